#include "train/batch.h"

#include <torch/torch.h>

namespace cofs {

uint64_t seed_mix(uint64_t a, uint64_t b, uint64_t c) {
  auto mix = [](uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  return mix(mix(mix(a) ^ b) ^ c);
}

ModelInput make_batch(const std::vector<const RoomTokens*>& rooms, const ModelConfig& cfg,
                      const MaskingOptions& masking, std::mt19937_64& rng,
                      const torch::Device& device) {
  const int64_t b = static_cast<int64_t>(rooms.size());
  TORCH_CHECK(b > 0, "make_batch: empty batch");
  int64_t k = 1;
  for (const auto* r : rooms) k = std::max<int64_t>(k, r->n_objects());
  TORCH_CHECK(k <= cfg.max_objects, "make_batch: a room has ", k, " objects, the model at most ",
              cfg.max_objects);
  const int64_t m = cfg.mask_size;
  auto floor = torch::zeros({b, 1, m, m});
  auto seq_cls = torch::zeros({b, k}, torch::kLong);
  auto seq_val = torch::zeros({b, k, 7});
  auto cond_cls = torch::full({b, k}, cfg.mask_token(), torch::kLong);
  auto cond_masked = torch::ones({b, k, 7}, torch::kBool);
  auto n_objects = torch::zeros({b}, torch::kLong);
  auto* f = floor.data_ptr<float>();
  auto* sc = seq_cls.data_ptr<int64_t>();
  auto* sv = seq_val.data_ptr<float>();
  auto* cc = cond_cls.data_ptr<int64_t>();
  auto* cm = cond_masked.data_ptr<bool>();
  auto* no = n_objects.data_ptr<int64_t>();
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int64_t i = 0; i < b; ++i) {
    const RoomTokens& r = *rooms[static_cast<size_t>(i)];
    TORCH_CHECK(static_cast<int64_t>(r.floor.size()) == m * m, "make_batch: floor mask of ",
                r.floor.size(), " values, expected ", m * m);
    std::copy(r.floor.begin(), r.floor.end(), f + i * m * m);
    const int64_t n = r.n_objects();
    no[i] = n;
    const double ratio = masking.min_ratio + (masking.max_ratio - masking.min_ratio) * unit(rng);
    for (int64_t j = 0; j < n; ++j) {
      sc[i * k + j] = r.cls[static_cast<size_t>(j)];
      cc[i * k + j] = unit(rng) < ratio ? cfg.mask_token() : r.cls[static_cast<size_t>(j)];
      for (int64_t a = 0; a < 7; ++a) {
        sv[(i * k + j) * 7 + a] = r.val[static_cast<size_t>(j * 7 + a)];
        cm[(i * k + j) * 7 + a] = unit(rng) < ratio;
      }
    }
  }
  ModelInput in;
  in.floor = floor.to(device);
  in.seq_cls = seq_cls.to(device);
  in.seq_val = seq_val.to(device);
  in.cond_cls = cond_cls.to(device);
  in.cond_val = in.seq_val;  // values under MASK are ignored by the encoder
  in.cond_masked = cond_masked.to(device);
  in.n_objects = n_objects.to(device);
  return in;
}

std::pair<double, double> teacher_forced_nll(CofsModel& model, const std::vector<RoomTokens>& rooms,
                                             const MaskingOptions& masking, uint64_t seed,
                                             size_t batch_size, const torch::Device& device) {
  TORCH_CHECK(batch_size > 0, "teacher_forced_nll: batch size 0");
  torch::NoGradGuard no_grad;
  const bool was_training = model->is_training();
  model->eval();
  double sum = 0, count = 0;
  for (size_t start = 0, bi = 0; start < rooms.size(); start += batch_size, ++bi) {
    std::vector<const RoomTokens*> batch;
    for (size_t i = start; i < std::min(rooms.size(), start + batch_size); ++i) batch.push_back(&rooms[i]);
    std::mt19937_64 rng(seed_mix(seed, 0xfa1, bi));
    ModelInput in = make_batch(batch, model->config(), masking, rng, device);
    TokenNll nll = model->token_nll(model->forward(in), in);
    sum += nll.sum().item<double>();
    count += nll.count().item<double>();
  }
  model->train(was_training);
  return {sum, count};
}

}  // namespace cofs
