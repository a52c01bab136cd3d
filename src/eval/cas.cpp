// Real-vs-generated classifier (see cas.h): torchvision's AlexNet feature extractor
// rebuilt with torch::nn, parameter names as torchvision's state dict
// ("features.<i>.weight/bias") so that ImageNet weights load by name.
#include "eval/cas.h"

#include <spdlog/spdlog.h>
#include <torch/script.h>
#include <torch/serialize.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <numeric>
#include <random>
#include <sstream>

#include "core/error.h"
#include "core/file_io.h"
#include "core/progress.h"
#include "core/seed.h"
#include "eval/features.h"

namespace cofs {

namespace {

namespace nn = torch::nn;

// AlexNet as torchvision builds it, with ATISS's head: features -> AdaptiveAvgPool(6, 6)
// -> fc (9216 -> 1). Input (B, 3, S, S) in [0, 1]; output logits (B, 1).
struct CasNetImpl : nn::Module {
  CasNetImpl() {
    features = register_module(
        "features",
        nn::Sequential(
            nn::Conv2d(
                nn::Conv2dOptions(3, 64, 11).stride(4).padding(2)),  // features.0 (64, 3, 11, 11)
            nn::ReLU(nn::ReLUOptions(true)),                         // 1
            nn::MaxPool2d(nn::MaxPool2dOptions(3).stride(2)),        // 2
            nn::Conv2d(nn::Conv2dOptions(64, 192, 5).padding(2)),    // features.3 (192, 64, 5, 5)
            nn::ReLU(nn::ReLUOptions(true)),                         // 4
            nn::MaxPool2d(nn::MaxPool2dOptions(3).stride(2)),        // 5
            nn::Conv2d(nn::Conv2dOptions(192, 384, 3).padding(1)),   // features.6 (384, 192, 3, 3)
            nn::ReLU(nn::ReLUOptions(true)),                         // 7
            nn::Conv2d(nn::Conv2dOptions(384, 256, 3).padding(1)),   // features.8 (256, 384, 3, 3)
            nn::ReLU(nn::ReLUOptions(true)),                         // 9
            nn::Conv2d(nn::Conv2dOptions(256, 256, 3).padding(1)),   // features.10 (256, 256, 3, 3)
            nn::ReLU(nn::ReLUOptions(true)),                         // 11
            nn::MaxPool2d(nn::MaxPool2dOptions(3).stride(2))));      // 12
    avgpool =
        register_module("avgpool", nn::AdaptiveAvgPool2d(nn::AdaptiveAvgPool2dOptions({6, 6})));
    fc = register_module("fc", nn::Linear(9216, 1));  // "fc" (1, 9216)
  }
  torch::Tensor forward(const torch::Tensor& x) {
    auto h = avgpool(features->forward(x));
    return fc(h.flatten(1));
  }
  nn::Sequential features{nullptr};
  nn::AdaptiveAvgPool2d avgpool{nullptr};
  nn::Linear fc{nullptr};
};
TORCH_MODULE(CasNet);

// The CPU option (CasNetKind::kSmall): conv3x3 + BatchNorm + ReLU blocks, global
// max-pool (a misplaced box anywhere in the image is evidence), Linear(64, 1).
struct SmallCasNetImpl : nn::Module {
  SmallCasNetImpl() {
    nn::Sequential seq;
    const int channels[] = {16, 32, 64, 64};
    int in = 3;
    for (int i = 0; i < 4; ++i) {
      seq->push_back(nn::Conv2d(nn::Conv2dOptions(in, channels[i], 3).padding(1).bias(false)));
      seq->push_back(nn::BatchNorm2d(channels[i]));
      seq->push_back(nn::ReLU(nn::ReLUOptions(true)));
      if (i < 3) seq->push_back(nn::MaxPool2d(nn::MaxPool2dOptions(2)));
      in = channels[i];
    }
    features = register_module("features", seq);
    fc = register_module("fc", nn::Linear(in, 1));
  }
  torch::Tensor forward(const torch::Tensor& x) {
    return fc(torch::amax(features->forward(x), {2, 3}));
  }
  nn::Sequential features{nullptr};
  nn::Linear fc{nullptr};
};
TORCH_MODULE(SmallCasNet);

// One of the two networks behind one interface.
struct Classifier {
  CasNet alex{nullptr};
  SmallCasNet small{nullptr};
  explicit Classifier(CasNetKind k) {
    if (k == CasNetKind::kAlexNet) {
      alex = CasNet();
    } else {
      small = SmallCasNet();
    }
  }
  torch::nn::Module& module() { return alex ? static_cast<torch::nn::Module&>(*alex) : *small; }
  torch::Tensor forward(const torch::Tensor& x) {
    return alex ? alex->forward(x) : small->forward(x);
  }
};

// Each image of x (B, 3, S, S) under a random one of the 8 symmetries of the square
// (one batched transform per symmetry).
torch::Tensor random_dihedral(const torch::Tensor& x, std::mt19937_64& rng) {
  std::vector<std::vector<int64_t>> by_kind(8);
  for (int64_t i = 0; i < x.size(0); ++i) by_kind[rng() % 8].push_back(i);
  torch::Tensor out = torch::empty_like(x);
  for (size_t k = 0; k < 8; ++k) {
    if (by_kind[k].empty()) continue;
    const auto idx = torch::tensor(by_kind[k], torch::kLong);
    torch::Tensor t = x.index_select(0, idx);
    if (k & 1) t = t.flip({3});
    if (k & 2) t = t.flip({2});
    if (k & 4) t = t.transpose(2, 3);
    out.index_copy_(0, idx, t.contiguous());
  }
  return out;
}

// name -> tensor of the weights file (TorchScript module or a pickled dict).
std::map<std::string, torch::Tensor> read_alexnet_weights(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw InputError(path.string() + ": no such file");
  std::map<std::string, torch::Tensor> out;
  try {
    auto m = torch::jit::load(path.string(), torch::kCPU);
    for (const auto& p : m.named_parameters()) out[p.name] = p.value.detach().clone();
    return out;
  } catch (const c10::Error&) {
    // not TorchScript: try a state dict below
  }
  std::string bytes = read_file(path);
  torch::IValue v;
  try {
    v = torch::pickle_load(std::vector<char>(bytes.begin(), bytes.end()));
  } catch (const c10::Error& e) {
    std::string msg = e.what_without_backtrace();
    throw InputError(path.string() + ": neither TorchScript nor a readable state dict (" +
                     msg.substr(0, msg.find('\n')) +
                     "); save it with torch.jit.script(alexnet).save(...) "
                     "or torch.save(dict(alexnet.state_dict()), ...)");
  }
  if (!v.isGenericDict()) {
    throw InputError(
        path.string() + ": the pickle holds a " + v.tagKind() +
        ", not a dict of tensors (an OrderedDict reads as None here: save dict(state_dict))");
  }
  for (const auto& kv : v.toGenericDict()) {
    if (kv.key().isString() && kv.value().isTensor())
      out[kv.key().toStringRef()] = kv.value().toTensor();
  }
  return out;
}

// Copies features.* from `weights` (prefix "features." or "model.features."); returns
// the number of tensors copied. Throws when a tensor is missing or has the wrong shape.
int load_features(CasNet& net, const std::map<std::string, torch::Tensor>& weights,
                  const std::string& where) {
  torch::NoGradGuard ng;
  int copied = 0;
  for (auto& p : net->features->named_parameters()) {
    const std::string key = "features." + p.key();
    auto it = weights.find(key);
    if (it == weights.end()) it = weights.find("model." + key);
    if (it == weights.end())
      throw InputError(where + ": no tensor '" + key + "': not torchvision's alexnet");
    if (!it->second.sizes().equals(p.value().sizes())) {
      throw InputError(where + ": '" + key + "' has shape " + c10::str(it->second.sizes()) +
                       ", AlexNet needs " + c10::str(p.value().sizes()));
    }
    p.value().copy_(it->second.to(torch::kFloat32));
    ++copied;
  }
  return copied;
}

// (N, 3, S, S) floats in [0, 1].
torch::Tensor to_batch_tensor(const std::vector<const Image*>& images, int size) {
  auto out = torch::empty({static_cast<int64_t>(images.size()), 3, size, size}, torch::kFloat32);
  for (size_t i = 0; i < images.size(); ++i) {
    const Image& img = *images[i];
    if (img.width < 1 || img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3) {
      throw InputError("CAS: image " + std::to_string(i) + " has a bad size");
    }
    torch::Tensor t;
    if (img.width == size && img.height == size) {
      t = torch::from_blob(const_cast<uint8_t*>(img.rgb.data()), {size, size, 3}, torch::kUInt8)
              .permute({2, 0, 1})
              .to(torch::kFloat32);
    } else {
      auto v = resize_bicubic_pil(img, size, size);
      t = torch::from_blob(v.data(), {3, size, size}, torch::kFloat32).clamp(0, 255).clone();
    }
    out[static_cast<int64_t>(i)].copy_(t / 255.0);
  }
  return out;
}

uint64_t mix(uint64_t a, uint64_t b) {
  return splitmix64_finalise(a * kSplitMixGamma + b + 0x632be59bd9b4e019ULL);
}

}  // namespace

void CasOptions::validate() const {
  if (epochs < 1) throw InputError("--cas-epochs must be >= 1, got " + std::to_string(epochs));
  if (repeats < 1) throw InputError("--cas-repeats must be >= 1, got " + std::to_string(repeats));
  if (batch_size < 1)
    throw InputError("--cas-batch must be >= 1, got " + std::to_string(batch_size));
  if (!(lr > 0)) throw InputError("CAS learning rate must be > 0");
  if (net == CasNetKind::kSmall && !alexnet_weights.empty()) {
    throw InputError(
        "--alexnet weights need --cas-net alexnet (the small net has no ImageNet weights)");
  }
  if (net == CasNetKind::kSmall && (image_size < 16 || image_size > 1024)) {
    throw InputError("--cas-size must be in [16, 1024] for the small net, got " +
                     std::to_string(image_size));
  }
  if (net == CasNetKind::kAlexNet && (image_size < 63 || image_size > 1024)) {
    throw InputError("--cas-size must be in [63, 1024] (AlexNet needs >= 63 px), got " +
                     std::to_string(image_size));
  }
}

const char* cas_net_name(CasNetKind k) {
  return k == CasNetKind::kAlexNet ? "alexnet" : "small";
}

CasNetKind parse_cas_net(const std::string& s) {
  if (s == "alexnet") return CasNetKind::kAlexNet;
  if (s == "small") return CasNetKind::kSmall;
  throw InputError("--cas-net must be alexnet or small, got '" + s + "'");
}

std::string CasOptions::describe() const {
  std::ostringstream o;
  o << cas_net_name(net)
    << (net == CasNetKind::kAlexNet && !alexnet_weights.empty() ? " (ImageNet weights)" : "")
    << ", " << image_size << " px, " << epochs << " epochs, " << repeats << " repeats, batch "
    << batch_size << ", Adam lr " << lr
    << (augment ? ", flip/rotation augmentation" : ", no augmentation");
  return o.str();
}

bool CasOptions::is_atiss() const {
  const CasOptions a = cas_atiss_options();
  return epochs == a.epochs && repeats == a.repeats && batch_size == a.batch_size && lr == a.lr &&
         image_size == a.image_size && net == a.net && augment == a.augment &&
         !alexnet_weights.empty();
}

CasOptions cas_atiss_options() {
  return CasOptions{};
}

CasOptions cas_cpu_options() {
  CasOptions o;
  o.net = CasNetKind::kSmall;
  o.image_size = 64;
  o.epochs = 30;
  o.batch_size = 16;
  o.lr = 1e-3;
  o.augment = true;
  o.repeats = 3;
  return o;
}

CasOptions cas_preset(const std::string& name) {
  if (name == "atiss") return cas_atiss_options();
  if (name == "cpu") return cas_cpu_options();
  throw InputError("--cas-preset must be atiss or cpu, got '" + name + "'");
}

std::vector<Layout> cas_shuffle_positions(const std::vector<Layout>& rooms, uint64_t seed) {
  std::vector<Layout> out = rooms;
  for (size_t r = 0; r < out.size(); ++r) {
    std::mt19937_64 rng(mix(seed ^ 0x5a11, r));
    auto& objs = out[r].objects;
    const size_t n = objs.size();
    if (n == 1) {
      const Bounds2 b = out[r].floor.bounds();
      std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uz(b.min_z, b.max_z);
      objs[0].position.x = static_cast<float>(ux(rng));
      objs[0].position.z = static_cast<float>(uz(rng));
      continue;
    }
    // Sattolo's algorithm: a uniformly random n-cycle, so no object keeps its position.
    std::vector<size_t> perm(n);
    std::iota(perm.begin(), perm.end(), size_t{0});
    for (size_t i = n - 1; i > 0; --i) {
      std::uniform_int_distribution<size_t> u(0, i - 1);
      std::swap(perm[i], perm[u(rng)]);
    }
    for (size_t i = 0; i < n; ++i) {
      objs[i].position.x = rooms[r].objects[perm[i]].position.x;
      objs[i].position.z = rooms[r].objects[perm[i]].position.z;
    }
  }
  return out;
}

int64_t cas_real_train_needed(int64_t n_real_train, int64_t n_generated) {
  return std::max<int64_t>(0, std::min(n_real_train, n_generated / 2));
}

CasResult classification_accuracy(const std::vector<Image>& real_train,
                                  const std::vector<Image>& real_test,
                                  const std::vector<Image>& generated, const CasOptions& opts) {
  opts.validate();
  const auto t0 = std::chrono::steady_clock::now();
  CasResult r;
  const int64_t half = static_cast<int64_t>(generated.size()) / 2;
  r.train_per_class = std::min<int64_t>(static_cast<int64_t>(real_train.size()), half);
  r.test_per_class = std::min<int64_t>(static_cast<int64_t>(real_test.size()), half);
  if (r.train_per_class < 1 || r.test_per_class < 1) {
    throw InputError("CAS needs >= 2 generated renders and >= 1 real render per split (got " +
                     std::to_string(generated.size()) + " generated, " +
                     std::to_string(real_train.size()) + " real train, " +
                     std::to_string(real_test.size()) + " real test)");
  }
  // Generated renders: the first half trains, the second tests (ATISS: sorted file
  // names; here the order of the test rooms).
  std::vector<const Image*> train_imgs, test_imgs;
  for (int64_t i = 0; i < r.train_per_class; ++i)
    train_imgs.push_back(&real_train[static_cast<size_t>(i)]);
  for (int64_t i = 0; i < r.train_per_class; ++i)
    train_imgs.push_back(&generated[static_cast<size_t>(i)]);
  for (int64_t i = 0; i < r.test_per_class; ++i)
    test_imgs.push_back(&real_test[static_cast<size_t>(i)]);
  for (int64_t i = 0; i < r.test_per_class; ++i)
    test_imgs.push_back(&generated[static_cast<size_t>(half + i)]);
  const torch::Tensor x_train = to_batch_tensor(train_imgs, opts.image_size);
  const torch::Tensor x_test = to_batch_tensor(test_imgs, opts.image_size);
  auto labels = [](int64_t n) {  // real = 1, generated = 0
    return torch::cat({torch::ones({n, 1}), torch::zeros({n, 1})});
  };
  const torch::Tensor y_train = labels(r.train_per_class), y_test = labels(r.test_per_class);

  std::map<std::string, torch::Tensor> weights;
  if (!opts.alexnet_weights.empty()) {
    weights = read_alexnet_weights(opts.alexnet_weights);
    r.pretrained = true;
    r.weights = opts.alexnet_weights.string();
  } else {
    r.weights = opts.net == CasNetKind::kAlexNet
                    ? "none: AlexNet trained from scratch (no --alexnet)"
                    : "none: small net trained from scratch";
  }

  const int64_t n_train = x_train.size(0);
  const int64_t steps_per_epoch = (n_train + opts.batch_size - 1) / opts.batch_size;
  std::unique_ptr<Progress> progress;
  if (!opts.quiet)
    progress =
        std::make_unique<Progress>("CAS", int64_t{opts.repeats} * opts.epochs * steps_per_epoch);
  for (int rep = 0; rep < opts.repeats; ++rep) {
    torch::manual_seed(mix(opts.seed, static_cast<uint64_t>(rep)));
    Classifier net(opts.net);
    if (r.pretrained) load_features(net.alex, weights, opts.alexnet_weights.string());
    torch::optim::Adam adam(net.module().parameters(), torch::optim::AdamOptions(opts.lr));
    std::mt19937_64 rng(mix(opts.seed ^ 0xca5, static_cast<uint64_t>(rep)));
    std::vector<int64_t> perm(static_cast<size_t>(n_train));
    double last_loss = 0, epoch_loss = 0;
    for (int e = 0; e < opts.epochs; ++e) {
      net.module().train();
      epoch_loss = 0;
      std::iota(perm.begin(), perm.end(), 0);
      std::shuffle(perm.begin(), perm.end(), rng);
      for (int64_t s = 0; s < steps_per_epoch; ++s) {
        const int64_t lo = s * opts.batch_size, hi = std::min(n_train, lo + opts.batch_size);
        const auto idx =
            torch::tensor(std::vector<int64_t>(perm.begin() + lo, perm.begin() + hi), torch::kLong);
        adam.zero_grad();
        torch::Tensor xb = x_train.index_select(0, idx);
        if (opts.augment) xb = random_dihedral(xb, rng);
        auto loss =
            torch::binary_cross_entropy_with_logits(net.forward(xb), y_train.index_select(0, idx));
        loss.backward();
        adam.step();
        last_loss = loss.item<double>();
        epoch_loss += last_loss * static_cast<double>(hi - lo) / static_cast<double>(n_train);
        if (progress) {
          progress->update(1, "repeat " + std::to_string(rep + 1) + " epoch " +
                                  std::to_string(e + 1) + " loss " +
                                  std::to_string(last_loss).substr(0, 6));
        }
      }
    }
    torch::NoGradGuard ng;
    net.module().eval();
    int64_t correct = 0;
    for (int64_t lo = 0; lo < x_test.size(0); lo += opts.batch_size) {
      const int64_t hi = std::min(x_test.size(0), lo + opts.batch_size);
      auto p = torch::sigmoid(net.forward(x_test.slice(0, lo, hi)));
      correct += ((p - y_test.slice(0, lo, hi)).abs() < 0.5).sum().item<int64_t>();
    }
    r.accuracies.push_back(static_cast<double>(correct) / static_cast<double>(x_test.size(0)));
    r.last_epoch_loss += epoch_loss / opts.repeats;
    spdlog::debug("CAS repeat {}: accuracy {:.4f} (last train loss {:.4f})", rep + 1,
                  r.accuracies.back(), last_loss);
  }
  if (progress) progress->finish();
  r.steps_per_repeat = int64_t{opts.epochs} * steps_per_epoch;
  r.accuracy = mean_std(r.accuracies);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace cofs
