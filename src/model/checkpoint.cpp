#include "model/checkpoint.h"

#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include <sstream>

#include "core/error.h"
#include "core/file_io.h"
#include "core/zip.h"

namespace cofs {

namespace {

using Json = nlohmann::json;

// LibTorch's zip reader skips the CRC-32 of every record, so a flipped bit or an
// overwritten block in the weights loads silently; the CRCs it wrote are checked here
// first (every cofs checkpoint, old ones included, has them).
// The archive is read from the file after the CRC check, with the check's copy of the
// bytes released first: load_from(data, size) kept the whole file in memory beside every
// tensor it holds, which made sampling from a training checkpoint (weights + AdamW
// moments, 235 MB for the paper network) peak at 742 MiB of RSS.
torch::serialize::InputArchive open_archive(const std::filesystem::path& path) {
  {
    const std::string bytes = read_file(path);
    try {
      verify_zip_crcs(bytes, "not a readable cofs checkpoint");
    } catch (const InputError& e) {
      rethrow_with_context(path.string(), e);
    }
  }
  torch::serialize::InputArchive ar;
  try {
    ar.load_from(path.string());
  } catch (const std::exception& e) {
    std::string what = e.what();
    what = what.substr(0, what.find('\n'));
    throw InputError(path.string() + ": not a readable cofs checkpoint (" + what + ")");
  }
  return ar;
}

ModelMeta read_meta(torch::serialize::InputArchive& ar, const std::string& where) {
  c10::IValue v;
  if (!ar.try_read("meta", v) || !v.isString()) {
    throw InputError(where + ": not a cofs checkpoint (no 'meta' record)");
  }
  return ModelMeta::from_json(v.toStringRef(), where);
}

// A stored tensor fits its model slot: same shape as the config gives, a floating dtype
// for a floating parameter, and (floating) every value finite: NaN weights would only
// show later as a torch error deep in sampling.
void check_tensor(const torch::Tensor& t, const torch::Tensor& dst, const std::string& name,
                  const std::string& where) {
  if (t.sizes() != dst.sizes()) {
    std::ostringstream s;
    s << where << ": tensor '" << name << "' has shape " << t.sizes()
      << ", the model config expects " << dst.sizes();
    throw InputError(s.str());
  }
  if (t.is_floating_point() != dst.is_floating_point()) {
    std::ostringstream s;
    s << where << ": tensor '" << name << "' has dtype " << t.dtype() << ", expected "
      << dst.dtype();
    throw InputError(s.str());
  }
  if (!t.is_floating_point()) return;
  const torch::Tensor values = t.to(torch::kFloat);
  const int64_t n_nan = values.isnan().sum().item<int64_t>();
  const int64_t n_inf = values.isinf().sum().item<int64_t>();
  if (n_nan + n_inf > 0) {
    throw InputError(where + ": tensor '" + name + "' holds " + std::to_string(n_nan) +
                     " NaN and " + std::to_string(n_inf) + " infinite values (of " +
                     std::to_string(t.numel()) +
                     "): a corrupt checkpoint or a diverged training run");
  }
}

}  // namespace

std::string ModelMeta::to_json() const {
  Json j;
  j["format"] = "cofs-checkpoint";
  j["format_version"] = kCheckpointFormatVersion;
  j["model_config"] = Json::parse(config.to_json());
  j["room_type"] = room_type;
  j["object_types"] = object_types;
  j["bounds_lo"] = bounds.lo;
  j["bounds_hi"] = bounds.hi;
  j["room_side"] = room_side;
  j["object_counts"] = object_counts;
  j["train_state"] = train_state.empty() ? Json::object() : Json::parse(train_state);
  j["train_config"] = train_config.empty() ? Json::object() : Json::parse(train_config);
  j["command"] = command;
  j["derived_by"] = derived_by;
  j["sampling_defaults"] = Json{{"guard_chairs", guard_chairs}};
  return j.dump();
}

ModelMeta ModelMeta::from_json(const std::string& text, const std::string& where) {
  ModelMeta m;
  try {
    const Json j = Json::parse(text);
    if (j.value("format", "") != "cofs-checkpoint") throw InputError("not a cofs checkpoint");
    const int version = j.at("format_version").get<int>();
    if (version != kCheckpointFormatVersion) {
      throw InputError("checkpoint format version " + std::to_string(version) +
                       " is not supported (this build reads version " +
                       std::to_string(kCheckpointFormatVersion) + ")");
    }
    m.config = ModelConfig::from_json(j.at("model_config").dump(), where);
    m.room_type = j.at("room_type").get<std::string>();
    m.object_types = j.at("object_types").get<std::vector<std::string>>();
    m.bounds.lo = j.at("bounds_lo").get<std::array<float, kNumAttrs>>();
    m.bounds.hi = j.at("bounds_hi").get<std::array<float, kNumAttrs>>();
    m.room_side = j.at("room_side").get<float>();
    m.object_counts = j.value("object_counts", std::vector<int>{});
    m.train_state = j.value("train_state", Json::object()).dump();
    m.train_config = j.value("train_config", Json::object()).dump();
    m.command = j.value("command", "");
    m.derived_by = j.value("derived_by", std::vector<std::string>{});
    if (j.contains("sampling_defaults")) {
      const Json& d = j.at("sampling_defaults");
      if (!d.is_object()) throw InputError("sampling_defaults: not an object");
      m.guard_chairs = d.value("guard_chairs", false);
    }
  } catch (const InputError& e) {
    rethrow_with_context(where, e);
  } catch (const std::exception& e) {
    throw InputError(where + ": bad checkpoint metadata: " + e.what());
  }
  if (static_cast<int>(m.object_types.size()) != m.config.n_classes) {
    throw InputError(where + ": checkpoint lists " + std::to_string(m.object_types.size()) +
                     " classes but its model has " + std::to_string(m.config.n_classes));
  }
  return m;
}

namespace {

// Every parameter and buffer of `model` under `prefix` ("model/", "live/"), in binary16
// when `half`.
void write_tensors(torch::serialize::OutputArchive& ar, CofsModel& model, const std::string& prefix,
                   bool half) {
  auto store = [&](const std::string& name, const torch::Tensor& t, bool is_buffer) {
    auto cpu = t.detach().to(torch::kCPU);
    if (half && cpu.is_floating_point()) cpu = cpu.to(torch::kHalf);
    ar.write(prefix + name, cpu, is_buffer);
  };
  for (const auto& p : model->named_parameters()) store(p.key(), p.value(), false);
  for (const auto& b : model->named_buffers()) store(b.key(), b.value(), true);
}

// Every parameter and buffer of `model` from `prefix`, checked against its shape. A missing
// tensor is an InputError naming it (a model tensor by its own name, another set with its
// prefix), except that with `optional` a file without the first one returns false (it has
// no such set) and leaves the model as it was.
bool read_tensors(torch::serialize::InputArchive& ar, CofsModel& model, const std::string& prefix,
                  const std::string& where, bool optional) {
  bool first = true;
  auto restore = [&](const std::string& name, torch::Tensor& dst, bool is_buffer) {
    torch::Tensor t;
    const std::string shown = prefix == "model/" ? name : prefix + name;
    if (!ar.try_read(prefix + name, t, is_buffer)) {
      if (optional && first) return false;
      throw InputError(where + ": checkpoint has no tensor '" + shown + "'");
    }
    check_tensor(t, dst, shown, where);
    dst.copy_(t.to(dst.device(), dst.dtype()));
    first = false;
    return true;
  };
  for (auto& p : model->named_parameters()) {
    if (!restore(p.key(), p.value(), false)) return false;
  }
  for (auto& b : model->named_buffers()) {
    if (!restore(b.key(), b.value(), true)) return false;
  }
  return true;
}

}  // namespace

void save_checkpoint(const std::filesystem::path& path, CofsModel& model, const ModelMeta& meta,
                     torch::optim::Optimizer* optimizer, bool half, CofsModel* live) {
  torch::NoGradGuard no_grad;
  torch::serialize::OutputArchive ar;
  ar.write("meta", c10::IValue(meta.to_json()));
  write_tensors(ar, model, "model/", half);
  if (live != nullptr) write_tensors(ar, *live, "live/", false);
  if (optimizer != nullptr) {
    torch::serialize::OutputArchive opt;
    optimizer->save(opt);
    ar.write("optimizer", opt);
  }
  std::ostringstream os;
  ar.save_to(os);
  write_file_atomic(path, os.str());
}

ModelMeta read_checkpoint_meta(const std::filesystem::path& path) {
  auto ar = open_archive(path);
  return read_meta(ar, path.string());
}

LoadedModel load_checkpoint(const std::filesystem::path& path, const torch::Device& device) {
  auto ar = open_archive(path);
  LoadedModel out;
  out.meta = read_meta(ar, path.string());
  out.model = CofsModel(out.meta.config);
  torch::NoGradGuard no_grad;
  read_tensors(ar, out.model, "model/", path.string(), false);
  out.model->to(device);
  out.model->eval();
  return out;
}

bool load_live_weights(const std::filesystem::path& path, CofsModel& model) {
  auto ar = open_archive(path);
  torch::NoGradGuard no_grad;
  return read_tensors(ar, model, "live/", path.string(), true);
}

bool load_optimizer_state(const std::filesystem::path& path, torch::optim::Optimizer& optimizer) {
  auto ar = open_archive(path);
  torch::serialize::InputArchive opt;
  if (!ar.try_read("optimizer", opt)) return false;
  try {
    optimizer.load(opt);
  } catch (const std::exception& e) {
    std::string what = e.what();
    throw InputError(path.string() +
                     ": optimizer state does not fit: " + what.substr(0, what.find('\n')));
  }
  // A NaN moment would turn every weight it touches into NaN at the first step.
  int64_t bad = 0;
  for (const auto& entry : optimizer.state()) {
    const auto* adamw = dynamic_cast<const torch::optim::AdamWParamState*>(entry.second.get());
    const auto* adam = dynamic_cast<const torch::optim::AdamParamState*>(entry.second.get());
    std::vector<torch::Tensor> moments;
    if (adamw != nullptr)
      moments = {adamw->exp_avg(), adamw->exp_avg_sq(), adamw->max_exp_avg_sq()};
    if (adam != nullptr) moments = {adam->exp_avg(), adam->exp_avg_sq(), adam->max_exp_avg_sq()};
    for (const auto& t : moments) {
      if (t.defined() && t.is_floating_point())
        bad += t.numel() - torch::isfinite(t).sum().item<int64_t>();
    }
  }
  if (bad > 0) {
    throw InputError(path.string() + ": optimizer state holds " + std::to_string(bad) +
                     " NaN or infinite values: a corrupt checkpoint or a diverged training run");
  }
  return true;
}

}  // namespace cofs
