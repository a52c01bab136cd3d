#include "train/batch.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "model/mixture.h"

namespace cofs {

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
  auto seq_val = torch::zeros({b, k, kNumAttrs});
  auto cond_cls = torch::full({b, k}, cfg.mask_token(), torch::kLong);
  auto cond_masked = torch::ones({b, k, kNumAttrs}, torch::kBool);
  auto n_objects = torch::zeros({b}, torch::kLong);
  auto* f = floor.data_ptr<float>();
  auto* sc = seq_cls.data_ptr<int64_t>();
  auto* sv = seq_val.data_ptr<float>();
  auto* cc = cond_cls.data_ptr<int64_t>();
  auto* cm = cond_masked.data_ptr<bool>();
  auto* no = n_objects.data_ptr<int64_t>();
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const auto slots = cfg.decoder_slots();  // token -> decoder slot
  for (int64_t i = 0; i < b; ++i) {
    const RoomTokens& r = *rooms[static_cast<size_t>(i)];
    TORCH_CHECK(static_cast<int64_t>(r.floor.size()) == m * m, "make_batch: floor mask of ",
                r.floor.size(), " values, expected ", m * m);
    std::copy(r.floor.begin(), r.floor.end(), f + i * m * m);
    const int64_t n = r.n_objects();
    no[i] = n;
    const double ratio = masking.min_ratio + (masking.max_ratio - masking.min_ratio) * unit(rng);
    // Prefix masking: a token is masked iff its decoder position is >= cut (object j's
    // class at 8 j, its attribute a at 8 j + slots[1 + a]: cfg.attribute_order).
    int64_t cut = -1;
    if (masking.prefix_share > 0 && unit(rng) < masking.prefix_share)
      cut = std::uniform_int_distribution<int64_t>(0, n * (1 + kNumAttrs))(rng);
    for (int64_t j = 0; j < n; ++j) {
      const int64_t t0 = j * (1 + kNumAttrs);
      sc[i * k + j] = r.cls[static_cast<size_t>(j)];
      const bool cls_masked = cut >= 0 ? t0 >= cut : unit(rng) < ratio;
      cc[i * k + j] = cls_masked ? cfg.mask_token() : r.cls[static_cast<size_t>(j)];
      for (int64_t a = 0; a < kNumAttrs; ++a) {
        sv[(i * k + j) * kNumAttrs + a] = r.val[static_cast<size_t>(j * kNumAttrs + a)];
        cm[(i * k + j) * kNumAttrs + a] =
            cut >= 0 ? t0 + slots[static_cast<size_t>(1 + a)] >= cut : unit(rng) < ratio;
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

double draw_rotation(const std::string& mode, std::mt19937_64& rng) {
  if (mode == "none") return 0.0;
  if (mode == "quarter") return static_cast<double>(rng() % 4) * M_PI / 2.0;
  return std::uniform_real_distribution<double>(0.0, 2.0 * M_PI)(rng);
}

std::vector<int> draw_object_order(const Layout& room, double size_order_share,
                                   std::mt19937_64& rng) {
  std::vector<int> order(room.objects.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  if (size_order_share > 0 &&
      std::uniform_real_distribution<double>(0.0, 1.0)(rng) < size_order_share) {
    auto area = [&](int i) {
      const Vec3& h = room.objects[static_cast<size_t>(i)].half_size;
      return static_cast<double>(h.x) * static_cast<double>(h.z);
    };
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return area(a) > area(b); });
  }
  return order;
}

std::vector<RoomTokens> encode_for_scoring(const Tokenizer& tok, const std::vector<Layout>& rooms,
                                           const std::string& augment_rotation, uint64_t seed) {
  std::vector<RoomTokens> out;
  out.reserve(rooms.size());
  for (size_t i = 0; i < rooms.size(); ++i) {
    std::mt19937_64 rng(seed_mix(seed, 0x5c0e, i));
    const double angle = draw_rotation(augment_rotation, rng);
    out.push_back(tok.encode(rooms[i], angle, draw_object_order(rooms[i], 0.0, rng)));
  }
  return out;
}

void dequantize(RoomTokens& room, double bins, double angle_bins, std::mt19937_64& rng) {
  if (bins <= 0 && angle_bins <= 0) return;
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (size_t i = 0; i < room.val.size(); ++i) {
    const double w = (i % kNumAttrs == kYaw ? angle_bins : bins) * kMixtureBinWidth;
    if (w <= 0) continue;
    room.val[i] = static_cast<float>(std::clamp(room.val[i] + w * unit(rng), -1.0, 1.0));
  }
}

double NllBreakdown::per_token() const {
  const double c = total_count();
  return c > 0 ? total_sum() / c : 0.0;
}

double NllBreakdown::mean(int group) const {
  return count[group] > 0 ? sum[group] / count[group] : 0.0;
}

const char* NllBreakdown::group_name(int group) {
  static const char* names[4] = {"class", "translation", "size", "angle"};
  return names[group];
}

void NllBreakdown::add(const TokenNll& nll) {
  auto cls = (nll.cls * nll.cls_valid).sum();
  torch::Tensor cont =
      (nll.cont * nll.obj_valid.unsqueeze(-1)).sum(std::vector<int64_t>{0, 1});  // (7)
  const double n_obj = nll.obj_valid.sum().item<double>();
  sum[kClass] += cls.item<double>();
  count[kClass] += nll.cls_valid.sum().item<double>();
  sum[kTranslation] += cont.narrow(0, 0, 3).sum().item<double>();
  sum[kSize] += cont.narrow(0, 3, 3).sum().item<double>();
  sum[kAngle] += cont.narrow(0, 6, 1).sum().item<double>();
  count[kTranslation] += 3 * n_obj;
  count[kSize] += 3 * n_obj;
  count[kAngle] += n_obj;
}

NllBreakdown teacher_forced_nll(CofsModel& model, const std::vector<RoomTokens>& rooms,
                                const MaskingOptions& masking, uint64_t seed, size_t batch_size,
                                const torch::Device& device, int shard, int shards) {
  TORCH_CHECK(batch_size > 0, "teacher_forced_nll: batch size 0");
  TORCH_CHECK(shards >= 1 && shard >= 0 && shard < shards, "teacher_forced_nll: shard ", shard,
              " of ", shards);
  torch::NoGradGuard no_grad;
  const bool was_training = model->is_training();
  model->eval();
  NllBreakdown out;
  for (size_t start = 0, bi = 0; start < rooms.size(); start += batch_size, ++bi) {
    if (static_cast<int>(bi % static_cast<size_t>(shards)) != shard) continue;
    std::vector<const RoomTokens*> batch;
    for (size_t i = start; i < std::min(rooms.size(), start + batch_size); ++i)
      batch.push_back(&rooms[i]);
    std::mt19937_64 rng(seed_mix(seed, 0xfa1, bi));
    ModelInput in = make_batch(batch, model->config(), masking, rng, device);
    out.add(model->token_nll(model->forward(in), in));
  }
  model->train(was_training);
  return out;
}

// Rows [a, b) of a batch, cut to the longest room among them (the rows' results do not
// depend on the padding). Its floor rows serve the occupancy input; the boundary feature
// is computed on the whole batch's floor (the trainer and ParallelGradient pass it in).
ModelInput batch_rows(const ModelInput& in, int64_t a, int64_t b) {
  ModelInput r;
  const int64_t n = b - a;
  r.n_objects = in.n_objects.narrow(0, a, n);
  const int64_t k = std::max<int64_t>(1, r.n_objects.max().item<int64_t>());
  auto cut = [&](const torch::Tensor& t) { return t.narrow(0, a, n).narrow(1, 0, k); };
  r.floor = in.floor.narrow(0, a, n);
  r.cond_cls = cut(in.cond_cls);
  r.cond_val = cut(in.cond_val);
  r.cond_masked = cut(in.cond_masked);
  r.seq_cls = cut(in.seq_cls);
  r.seq_val = cut(in.seq_val);
  return r;
}

}  // namespace cofs
