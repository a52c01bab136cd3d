#include "model/cofs_model.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "layout/layout.h"
#include "model/mixture.h"

namespace cofs {

namespace nn = torch::nn;

namespace {

nn::Sequential make_head(const ModelConfig& c) {
  return nn::Sequential(nn::Linear(c.d_model, c.head_hidden), nn::ReLU(),
                        nn::Linear(c.head_hidden, c.head_hidden2), nn::ReLU(),
                        nn::Linear(c.head_hidden2, 3 * c.n_mixtures));
}

// Slots of x along `dim` reordered: slot r of the result is slot from[r] of x (runs of
// consecutive slots as one narrow).
torch::Tensor reorder_slots(const torch::Tensor& x, int64_t dim,
                            const std::array<int, kTokensPerObject>& from) {
  std::vector<torch::Tensor> parts;
  for (size_t r = 0; r < from.size();) {
    size_t e = r + 1;
    while (e < from.size() && from[e] == from[e - 1] + 1) ++e;
    parts.push_back(x.narrow(dim, from[r], static_cast<int64_t>(e - r)));
    r = e;
  }
  return parts.size() == 1 ? parts[0] : torch::cat(parts, dim);
}

}  // namespace

torch::Tensor TokenNll::sum() const {
  return (cls * cls_valid).sum() + (cont * obj_valid.unsqueeze(-1)).sum();
}

torch::Tensor TokenNll::count() const {
  return cls_valid.sum() + obj_valid.sum() * (kTokensPerObject - 1);
}

CofsModelImpl::CofsModelImpl(const ModelConfig& cfg) : cfg_(cfg) {
  cfg_.validate();
  decoder_tokens_ = cfg_.decoder_tokens();
  decoder_slots_ = cfg_.decoder_slots();
  for (int r = 0; r < kTokensPerObject; ++r)
    paper_order_ = paper_order_ && decoder_tokens_[static_cast<size_t>(r)] == r;
  const int64_t d = cfg_.d_model;
  const auto sigma = value_encoding_frequencies(cfg_.value_encoding_dims,
                                                cfg_.value_encoding_min_freq);  // (dims/2)
  value_sigma_.assign(sigma.data_ptr<float>(), sigma.data_ptr<float>() + sigma.numel());
  boundary_encoder = register_module("boundary_encoder", ResNet18(1, cfg_.resnet_width, d));
  class_embedding = register_module("class_embedding", nn::Embedding(cfg_.n_classes + 3, d));
  attribute_embedding = register_module("attribute_embedding", nn::Embedding(kTokensPerObject, d));
  object_embedding = register_module("object_embedding", nn::Embedding(cfg_.max_objects, d));
  position_embedding = register_module("position_embedding", nn::Embedding(cfg_.n_positions(), d));
  if (cfg_.object_summary) {
    object_summary =
        register_module("object_summary", nn::Linear(kTokensPerObject * d, d));  // zero: no-op
    torch::NoGradGuard no_grad;
    object_summary->weight.zero_();
    object_summary->bias.zero_();
  }
  if (cfg_.occupancy) occupancy = register_module("occupancy", OccupancyEncoder(cfg_));
  if (cfg_.translation_grid > 0)
    translation_grid = register_module("translation_grid", TranslationGrid(cfg_));
  if (cfg_.angle_fit) angle_fit = register_module("angle_fit", AngleFit(cfg_));
  encoder_layers = register_module("encoder_layers", nn::ModuleList());
  for (int i = 0; i < cfg_.n_encoder_layers; ++i) {
    encoder_layers->push_back(
        EncoderLayer(d, cfg_.n_heads, cfg_.d_ff, cfg_.dropout, cfg_.norm_first));
  }
  decoder_layers = register_module("decoder_layers", nn::ModuleList());
  for (int i = 0; i < cfg_.n_decoder_layers; ++i) {
    decoder_layers->push_back(
        DecoderLayer(d, cfg_.n_heads, cfg_.d_ff, cfg_.dropout, cfg_.norm_first));
  }
  class_head = register_module("class_head", nn::Linear(d, cfg_.n_classes + 1));
  translation_head = register_module("translation_head", make_head(cfg_));
  size_head = register_module("size_head", make_head(cfg_));
  angle_head = register_module("angle_head", make_head(cfg_));
}

torch::Tensor CofsModelImpl::embed_tokens(const torch::Tensor& cls, const torch::Tensor& val,
                                          const torch::Tensor& masked) {
  const int64_t d = cfg_.d_model;
  auto cls_emb = class_embedding(cls).unsqueeze(2);  // (B, K, 1, D)
  auto val_emb =
      value_encoding(val, cfg_.value_encoding_dims, cfg_.value_encoding_min_freq);  // (B, K, 7, D)
  auto tok = torch::cat({cls_emb, val_emb}, 2);                                     // (B, K, 8, D)
  if (masked.defined()) {
    auto mask_vec = class_embedding->weight[cfg_.mask_token()].view({1, 1, 1, d});
    tok = torch::where(masked.unsqueeze(-1), mask_vec, tok);
  }
  return tok;
}

std::pair<torch::Tensor, torch::Tensor> CofsModelImpl::encode(const ModelInput& in) {
  return encode(in, boundary_feature(in.floor));
}

torch::Tensor CofsModelImpl::boundary_feature(const torch::Tensor& floor) {
  // Eval mode without autograd (sampling, scoring): through oneDNN, BatchNorm folded.
  return boundary_encoder->forward_eval(floor);  // (B, D)
}

std::pair<torch::Tensor, torch::Tensor> CofsModelImpl::encode(const ModelInput& in,
                                                              const torch::Tensor& boundary_bd) {
  const int64_t b = in.cond_cls.size(0), k = in.cond_cls.size(1), d = cfg_.d_model;
  TORCH_CHECK(k <= cfg_.max_objects, "encode: ", k, " objects exceed the model's max_objects ",
              cfg_.max_objects);
  auto masked = torch::cat({(in.cond_cls == cfg_.mask_token()).unsqueeze(-1), in.cond_masked},
                           -1);  // (B, K, 8)
  auto cls = in.cond_cls;
  auto tok = embed_tokens(cls, in.cond_val, masked);  // (B, K, 8, D)
  auto dev = tok.device();
  auto r = attribute_embedding->weight.view({1, 1, kTokensPerObject, d});
  auto o = object_embedding->weight.narrow(0, 0, k).view({1, k, 1, d});
  tok = (tok + r + o).reshape({b, k * kTokensPerObject, d});  // (B, T, D)
  auto boundary = boundary_bd.unsqueeze(1);                   // (B, 1, D)
  auto x = torch::cat({boundary, tok}, 1);                    // (B, T + 1, D)
  auto obj = torch::arange(k, torch::TensorOptions().dtype(torch::kLong).device(dev));
  auto obj_pad = obj.unsqueeze(0) >= in.n_objects.unsqueeze(1);  // (B, K)
  auto tok_pad =
      obj_pad.unsqueeze(-1).expand({b, k, kTokensPerObject}).reshape({b, k * kTokensPerObject});
  auto pad = torch::cat({torch::zeros({b, 1}, tok_pad.options()), tok_pad}, 1);  // (B, T + 1)
  auto mask = padding_mask(pad, x.options());                                    // (B, 1, 1, T + 1)
  // Eval mode without autograd (sampling, scoring): through the packed weights.
  const bool eval_path = !is_training() && !torch::GradMode::is_enabled();
  for (auto& layer : *encoder_layers) {
    auto* l = layer->as<EncoderLayer>();
    x = eval_path ? l->forward_eval(x, mask) : l->forward(x, mask);
  }
  return {x, mask};
}

torch::Tensor CofsModelImpl::decode(const torch::Tensor& memory, const torch::Tensor& memory_mask,
                                    const torch::Tensor& seq_cls, const torch::Tensor& seq_val,
                                    int64_t length, const torch::Tensor& scene,
                                    const OccupancyPass* pass) {
  const int64_t k = seq_cls.size(1);
  TORCH_CHECK(length >= 1 && length <= k * kTokensPerObject + 1, "decode: length ", length,
              " outside [1, ", k * kTokensPerObject + 1, "]");
  auto x = decoder_inputs(seq_cls, seq_val, 0, length, scene, nullptr, pass);  // (B, L, D)
  auto self_mask = causal_mask(length, x.options());
  for (auto& layer : *decoder_layers) {
    x = layer->as<DecoderLayer>()->forward(x, memory, self_mask, memory_mask);
  }
  return x;
}

torch::Tensor CofsModelImpl::occupancy_scene(const ModelInput& in) const {
  if (!cfg_.occupancy) return {};
  return cofs::occupancy_scene(in.floor, in.cond_val, in.cond_masked, in.n_objects, cfg_);
}

namespace {

// cfg.translation_fit: log(fit) (B n, 1, G, G) of objects j0 .. j0 + n - 1 (their values in
// seq_val (B, K', 7), their classes in seq_cls (B, K'') for the "class" footprint; objects
// past either, which draw no translation, get zeros / a point) over the free floor each
// sees: floor * (1 - occupied), both (B n, 1, m, m) (occupied: the objects before it).
torch::Tensor object_fit(const torch::Tensor& seq_cls, const torch::Tensor& seq_val,
                         const torch::Tensor& floor, const torch::Tensor& occupied, int64_t j0,
                         const ModelConfig& c) {
  const int64_t b = seq_val.size(0), n = floor.size(0) / b, m = c.mask_size;
  const auto free = (floor * (1.0 - occupied)).reshape({b * n, 1, m, m});
  // Rows j0 .. j0 + n - 1 of x (B, K', ...), padded with `fill` past K'.
  auto objects = [&](const torch::Tensor& x, double fill) {
    const int64_t have = std::clamp<int64_t>(x.size(1) - j0, 0, n);
    std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
    shape[1] = n - have;
    auto rest = torch::full(shape, fill, x.options());
    if (have == 0) return rest;
    auto got = x.narrow(1, j0, have);
    return have < n ? torch::cat({got, rest}, 1) : got;  // (B, n, ...)
  };
  if (c.translation_fit_footprint == "class") {
    TORCH_CHECK(seq_cls.defined() && seq_cls.size(0) == b,
                "object_fit: the class footprint needs the classes (B, K), got ",
                seq_cls.defined() ? seq_cls.sizes() : torch::IntArrayRef{});
    auto floor_free = free;  // the occupied floor of floor objects only (cfg.class_overhead)
    if (!c.class_overhead.empty()) {
      const int64_t j1 = std::min<int64_t>(j0 + n - 1, std::min(seq_val.size(1), seq_cls.size(1)));
      auto occ =
          prefix_floor_occupancy(seq_cls, seq_val, std::min(j0, j1), j1, c);  // (B, n', m, m)
      if (occ.size(1) < n) {  // objects past the sequence: the last union again
        occ = torch::cat(
            {occ, occ.narrow(1, occ.size(1) - 1, 1).expand({b, n - occ.size(1), m, m})}, 1);
      }
      floor_free =
          (floor.reshape({b, n, m, m}) * (1.0 - occ.narrow(1, 0, n))).reshape({b * n, 1, m, m});
    }
    return class_footprint_fit(floor_free, objects(seq_cls, -1.0).reshape({b * n}),
                               c.translation_grid, c);  // (B n, 1, G, G)
  }
  return footprint_fit(free, objects(seq_val, 0.0).reshape({b * n, kNumAttrs}), c.translation_grid,
                       c);  // (B n, 1, G, G)
}

}  // namespace

OccupancyPass CofsModelImpl::occupancy_pass(const torch::Tensor& seq_val,
                                            const torch::Tensor& scene, int64_t j0, int64_t j1,
                                            bool cells_of_last, const torch::Tensor& seq_cls) {
  TORCH_CHECK(cfg_.occupancy, "occupancy_pass: the model has no occupancy input");
  TORCH_CHECK(
      scene.defined() && scene.dim() == 4 && scene.size(0) == seq_val.size(0) && scene.size(1) == 2,
      "occupancy: the scene raster (B, 2, m, m) is needed (occupancy_scene), got ",
      scene.defined() ? scene.sizes() : torch::IntArrayRef{});
  const int64_t b = seq_val.size(0), n = j1 - j0 + 1, m = cfg_.mask_size;
  auto prefix = prefix_occupancy(seq_val, j0, j1, cfg_).unsqueeze(2);  // (B, n, 1, m, m)
  auto fixed = scene.unsqueeze(1).expand({b, n, 2, m, m});             // (B, n, 2, m, m)
  auto images = torch::cat({fixed.narrow(2, 0, 1), prefix, fixed.narrow(2, 1, 1)}, 2)
                    .reshape({b * n, 3, m, m});  // floor, objects < j, fixed in C
  OccupancyPass pass;
  pass.j0 = j0;
  if (!translation_grid) {
    pass.feature = occupancy->forward(images).view({b, n, cfg_.d_model});  // (B, n, D)
    return pass;
  }
  OccupancyMaps maps;
  pass.feature = occupancy->forward(images, &maps).view({b, n, cfg_.d_model});  // (B, n, D)
  const int64_t nc = cells_of_last ? n : n - 1;  // rasters that need cell features
  const int64_t g = cfg_.translation_grid,
                cl = TranslationGridImpl::kChannels + (cfg_.translation_fit ? 1 : 0);
  if (nc == 0) {
    pass.cells = torch::zeros({b, 0, cl, g, g}, pass.feature.options());
    return pass;
  }
  if (nc < n) {  // the first nc rasters of each row: (B n, ...) -> (B nc, ...)
    auto first = [&](const torch::Tensor& t) {
      std::vector<int64_t> shape(t.sizes().begin(), t.sizes().end());
      shape[0] = b * nc;
      return t.view({b, n, -1}).narrow(1, 0, nc).reshape(shape);  // (B nc, ...)
    };
    maps = {first(maps.raster), first(maps.c1), first(maps.c2), first(maps.c3)};
  }
  auto cells = translation_grid->cell_features(maps);  // (B nc, C_L, G, G)
  if (cfg_.translation_fit) {  // the raster's channels 0 and 1: the floor, objects < j
    cells = torch::cat({cells, object_fit(seq_cls, seq_val, maps.raster.narrow(1, 0, 1),
                                          maps.raster.narrow(1, 1, 1), j0, cfg_)},
                       1);
  }
  pass.cells = cells.view({b, nc, cl, g, g});
  return pass;
}

torch::Tensor CofsModelImpl::grid_cells_step(DecoderCache& cache, const torch::Tensor& seq_val,
                                             int64_t j, const torch::Tensor& seq_cls) {
  TORCH_CHECK(translation_grid, "grid_cells_step: the model has no translation grid");
  if (cache.occupancy_object != j || !cache.occupancy_cells.defined()) {
    OccupancyPass pass = occupancy_pass(seq_val, cache.scene, j, j);
    cache.occupancy_object = j;
    cache.occupancy_feature = pass.feature.select(1, 0);
    cache.occupancy_cells = pass.cells.select(1, 0);
  }
  if (!cfg_.translation_fit) return cache.occupancy_cells;  // (B', C_L, G, G)
  // The fit reads object j's sizes and yaw (or its class), drawn after the cells were cached
  // at its first position: computed from seq_val (seq_cls) now.
  auto fit = object_fit(seq_cls, seq_val, cache.scene.narrow(1, 0, 1),
                        prefix_occupancy(seq_val, j, j, cfg_), j, cfg_);  // (B', 1, G, G)
  return torch::cat({cache.occupancy_cells.narrow(1, 0, TranslationGridImpl::kChannels), fit},
                    1);  // (B', C_L + 1, G, G)
}

torch::Tensor CofsModelImpl::one_position_input(const torch::Tensor& seq_cls,
                                                const torch::Tensor& seq_val, int64_t a,
                                                const DecoderCache* cache,
                                                const OccupancyPass* pass) {
  const auto& pe = position_embedding->weight;  // (P, D)
  const auto& ce = class_embedding->weight;     // (C + 3, D)
  const bool applies =
      a > 0 && !cfg_.object_summary && seq_val.device().is_cpu() &&
      seq_val.scalar_type() == torch::kFloat && seq_cls.scalar_type() == torch::kLong &&
      pe.scalar_type() == torch::kFloat && ce.scalar_type() == torch::kFloat &&
      pe.is_contiguous() && ce.is_contiguous() &&
      !(torch::GradMode::is_enabled() && (pe.requires_grad() || ce.requires_grad())) &&
      static_cast<int64_t>(value_sigma_.size()) * 2 == cfg_.d_model &&
      (!cfg_.occupancy ||
       (cache != nullptr && pass == nullptr && cache->occupancy_object == a / kTokensPerObject &&
        cache->occupancy_feature.scalar_type() == torch::kFloat));
  if (!applies) return {};
  const int64_t b = seq_cls.size(0), d = cfg_.d_model, half = d / 2, t = a - 1;
  const int64_t j = t / kTokensPerObject;
  const int slot = decoder_tokens_[static_cast<size_t>(t % kTokensPerObject)];  // fixed order
  const auto cls = seq_cls.accessor<int64_t, 2>();                              // (B, K)
  const auto val = seq_val.accessor<float, 3>();                                // (B, K, 7)
  torch::Tensor occ;                                                            // (B, D)
  if (cfg_.occupancy) occ = cache->occupancy_feature.contiguous();
  auto out = torch::empty({b, 1, d}, seq_val.options());  // (B, 1, D)
  float* y = out.data_ptr<float>();
  const float* pos = pe.data_ptr<float>() + a * d;
  for (int64_t r = 0; r < b; ++r) {
    float* yr = y + r * d;
    if (slot == 0) {  // a class token: its embedding row
      const int64_t c = cls[r][j];
      TORCH_CHECK(c >= 0 && c < ce.size(0), "decoder_inputs: class index ", c, " outside [0, ",
                  ce.size(0), ")");
      std::memcpy(yr, ce.data_ptr<float>() + c * d, sizeof(float) * static_cast<size_t>(d));
    } else {  // a value token: [sin(sigma_i v), cos(sigma_i v)]
      const float v = val[r][j][slot - 1];
      for (int64_t i = 0; i < half; ++i) {
        const float arg = v * value_sigma_[static_cast<size_t>(i)];
        yr[i] = std::sin(arg);
        yr[half + i] = std::cos(arg);
      }
    }
    for (int64_t i = 0; i < d; ++i) yr[i] += pos[i];
    if (occ.defined()) {
      const float* o = occ.data_ptr<float>() + r * d;
      for (int64_t i = 0; i < d; ++i) yr[i] += o[i];
    }
  }
  return out;
}

torch::Tensor CofsModelImpl::decoder_inputs(const torch::Tensor& seq_cls,
                                            const torch::Tensor& seq_val, int64_t a, int64_t b_end,
                                            const torch::Tensor& scene, DecoderCache* cache,
                                            const OccupancyPass* pass) {
  const int64_t b = seq_cls.size(0), k = seq_cls.size(1), d = cfg_.d_model;
  TORCH_CHECK(a >= 0 && a < b_end && b_end <= k * kTokensPerObject + 1,
              "decoder_inputs: positions [", a, ", ", b_end, ") outside [0, ",
              k * kTokensPerObject + 1, ")");
  // A decoding step (one position): on raw floats, not the twenty small ATen ops below,
  // which cost more than the arithmetic at batch 1. The same values up to the rounding of
  // sin and cos.
  if (b_end - a == 1) {
    auto x = one_position_input(seq_cls, seq_val, a, cache, pass);
    if (x.defined()) return x;
  }
  std::vector<torch::Tensor> parts;
  if (a == 0)
    parts.push_back(class_embedding->weight[cfg_.sos_token()].view({1, 1, d}).expand({b, 1, d}));
  // Position i > 0 reads token i - 1: tokens [t0, t1) of objects [j0, j1].
  const int64_t t0 = std::max<int64_t>(a - 1, 0), t1 = b_end - 1;
  torch::Tensor summary;  // (B, n, D) at positions 8 (js + 1) ...
  int64_t js = 0;
  if (t1 > t0) {
    const int64_t j0 = t0 / kTokensPerObject, j1 = (t1 - 1) / kTokensPerObject;
    auto emb = embed_tokens(seq_cls.narrow(1, j0, j1 - j0 + 1), seq_val.narrow(1, j0, j1 - j0 + 1),
                            torch::Tensor());  // (B, objects, 8, D), tokens in the fixed order
    // In the decoder's order (cfg.attribute_order); the summary reads the fixed order.
    auto dec = paper_order_ ? emb : reorder_slots(emb, 2, decoder_tokens_);  // (B, objects, 8, D)
    auto tok = dec.reshape({b, (j1 - j0 + 1) * kTokensPerObject, d});        // (B, objects * 8, D)
    parts.push_back(tok.narrow(1, t0 - j0 * kTokensPerObject, t1 - t0));
    if (cfg_.object_summary) {
      // Objects whose summary position 8 (j + 1) lies in [a, b): all their tokens are read
      // at or before it, so they lie in [j0, j1].
      js = std::max<int64_t>((a + kTokensPerObject - 1) / kTokensPerObject, 1) - 1;
      const int64_t je = (b_end - 1) / kTokensPerObject - 1;
      if (je >= js) {
        summary = object_summary(
            emb.narrow(1, js - j0, je - js + 1).reshape({b, je - js + 1, kTokensPerObject * d}));
      }
    }
  }
  auto x = parts.size() == 1 ? parts[0] : torch::cat(parts, 1);  // (B, b - a, D)
  x = x + position_embedding->weight.narrow(0, a, b_end - a).unsqueeze(0);
  if (summary.defined()) {
    auto at = torch::arange(summary.size(1),
                            torch::TensorOptions().dtype(torch::kLong).device(x.device()))
                  .mul(kTokensPerObject)
                  .add(kTokensPerObject * (js + 1) - a);  // (n) offsets in [0, b - a)
    x = x.index_add(1, at, summary);
  }
  if (cfg_.occupancy) {
    // Position i belongs to object i / 8 (position 8 K, the end, to K).
    const int64_t j0 = a / kTokensPerObject, j1 = (b_end - 1) / kTokensPerObject;
    torch::Tensor feat;  // (B, j1 - j0 + 1, D)
    if (pass) {
      TORCH_CHECK(pass->j0 <= j0 && pass->j0 + pass->feature.size(1) > j1,
                  "decoder_inputs: the occupancy pass of objects from ", pass->j0, " (",
                  pass->feature.size(1), ") lacks objects ", j0, "..", j1);
      feat = pass->feature.narrow(1, j0 - pass->j0, j1 - j0 + 1);
    } else if (cache && j0 == j1 && cache->occupancy_object == j0) {
      feat = cache->occupancy_feature.unsqueeze(1);
    } else {
      OccupancyPass p = occupancy_pass(seq_val, scene, j0, j1, true, seq_cls);
      feat = p.feature;
      if (cache) {
        cache->occupancy_object = j1;
        cache->occupancy_feature = feat.select(1, j1 - j0);
        cache->occupancy_cells = p.cells.defined() ? p.cells.select(1, j1 - j0) : torch::Tensor();
      }
    }
    x = x + feat.repeat_interleave(kTokensPerObject, 1)
                .narrow(1, a - j0 * kTokensPerObject, b_end - a);  // (B, b - a, D)
  }
  return x;
}

void DecoderCache::keep_rows(const torch::Tensor& rows) {
  for (auto& kv : self_kv) kv.keep_rows(rows);
  for (auto& kv : memory_kv) kv.keep_rows(rows);
  if (memory_mask.defined()) memory_mask = memory_mask.index_select(0, rows);
  if (layer0.defined()) layer0 = layer0.index_select(0, rows);
  if (scene.defined()) scene = scene.index_select(0, rows);
  if (occupancy_feature.defined()) occupancy_feature = occupancy_feature.index_select(0, rows);
  if (occupancy_cells.defined()) occupancy_cells = occupancy_cells.index_select(0, rows);
}

void DecoderCache::truncate(int64_t positions) {
  length = std::min(length, positions);
  deep_length = std::min(deep_length, positions);
  for (size_t l = 0; l < self_kv.size(); ++l) self_kv[l].truncate(l == 0 ? length : deep_length);
  if (layer0.defined() && layer0.size(1) > length)
    layer0 = length == 0 ? torch::Tensor() : layer0.narrow(1, 0, length);
  // Object j's occupancy reads tokens < 8 j, the inputs of positions <= 8 j.
  if (occupancy_object >= 0 && positions <= kTokensPerObject * occupancy_object) {
    occupancy_object = -1;
    occupancy_feature = torch::Tensor();
    occupancy_cells = torch::Tensor();
  }
}

void CofsModelImpl::set_memory(DecoderCache& cache, const torch::Tensor& memory,
                               const torch::Tensor& memory_mask) {
  const size_t n_layers = decoder_layers->size();
  cache.self_kv.resize(n_layers);
  cache.memory_kv.resize(n_layers);
  for (size_t l = 0; l < n_layers; ++l) {
    cache.memory_kv[l] =
        decoder_layers[l]->as<DecoderLayer>()->cross_attn->project_kv(memory);  // (B', H, T', dh)
  }
  // A mask without padding adds zeros (at batch 1 the encoder runs at the real length):
  // leaving it out gives the same scores.
  const bool masks = memory_mask.defined() && memory_mask.ne(0).any().item<bool>();
  cache.memory_mask = masks ? memory_mask : torch::Tensor();
  cache.deep_length = 0;
  for (size_t l = 1; l < n_layers; ++l) cache.self_kv[l].truncate(0);  // stale: keep the store
}

torch::Tensor CofsModelImpl::decode_step(DecoderCache& cache, const torch::Tensor& seq_cls,
                                         const torch::Tensor& seq_val, int64_t position) {
  const int64_t n_layers = static_cast<int64_t>(decoder_layers->size());
  TORCH_CHECK(static_cast<int64_t>(cache.memory_kv.size()) == n_layers,
              "decode_step: no memory set");
  TORCH_CHECK(!is_training(), "decode_step: eval mode only");
  const int64_t t = position, end = t + 1;
  cache.truncate(end);                              // nothing beyond `position` is kept
  if (cache.deep_length == end) cache.truncate(t);  // position t itself is recomputed
  auto opts = cache.memory_kv[0].k.options();
  // Rows [from, end) of the causal mask over keys [0, end): (end - from, end), none for one row.
  auto rows_mask = [&](int64_t from) {
    return end - from == 1 ? torch::Tensor() : causal_mask(end, opts).narrow(0, from, end - from);
  };
  auto layer = [&](int64_t l) {
    return decoder_layers[static_cast<size_t>(l)]->as<DecoderLayer>();
  };
  // Layer 0's self-attention block for the positions not fed yet.
  if (cache.length < end) {
    const int64_t from = cache.length;
    auto x_new = decoder_inputs(seq_cls, seq_val, from, end, cache.scene,
                                &cache);  // (B', end - from, D)
    auto y = layer(0)->self_block(x_new, cache.self_kv[0], rows_mask(from),
                                  end - from);                        // (B', end - from, D)
    cache.layer0 = from == 0 ? y : torch::cat({cache.layer0, y}, 1);  // (B', end, D)
    cache.length = end;
  }
  // The rest of the network for positions [from, end) under the current memory.
  const int64_t from = cache.deep_length;
  auto h = cache.layer0.narrow(1, from, end - from);  // (B', n, D)
  for (int64_t l = 0; l < n_layers; ++l) {
    const bool last = l == n_layers - 1;
    if (l > 0) {
      const int64_t n_query = last ? 1 : end - from;
      h = layer(l)->self_block(h, cache.self_kv[static_cast<size_t>(l)], rows_mask(end - n_query),
                               n_query);
    } else if (last) {
      h = h.narrow(1, end - from - 1, 1);  // (B', 1, D)
    }
    h = layer(l)->cross_block(h, cache.memory_kv[static_cast<size_t>(l)], cache.memory_mask);
  }
  cache.deep_length = end;
  return h.select(1, h.size(1) - 1);  // (B', D)
}

torch::Tensor CofsModelImpl::class_logits(const torch::Tensor& h) {
  return class_head(h);
}

torch::Tensor CofsModelImpl::grid_params(const torch::Tensor& h, int attr,
                                         const torch::Tensor& cells, const torch::Tensor& tx) {
  TORCH_CHECK(cells.defined(), "mixture_params: the translation grid needs the object's cells");
  auto rows = h.reshape({-1, h.size(-1)});  // (N, D)
  auto c = cells.reshape({rows.size(0), cells.size(-3), cells.size(-2), cells.size(-1)});
  torch::Tensor p;
  if (attr == kTx) {
    p = translation_grid->tx_params(rows, c);
  } else {
    TORCH_CHECK(tx.defined(), "mixture_params: tz on the translation grid needs tx");
    p = translation_grid->tz_params(rows, c, tx.reshape({-1}));
  }
  std::vector<int64_t> shape(h.sizes().begin(), h.sizes().end() - 1);
  shape.push_back(p.size(-1));
  return pad_mixture(p.view(shape), cfg_.mixture_components());  // (..., 3M)
}

namespace {

// cfg.angle_fit: the yaw parameters p (..., 3M) of states h (..., D) reweighted by the floor
// masks floor (G, 1, m, m; G divides N, each floor shared by N / G consecutive rows) and the
// objects' values val (N, 7) and classes cls (N, or undefined), N = the rows of h.
torch::Tensor fit_angle(AngleFit& fit, const torch::Tensor& h, const torch::Tensor& p,
                        const torch::Tensor& floor, const torch::Tensor& val,
                        const torch::Tensor& cls) {
  TORCH_CHECK(floor.defined() && val.defined(),
              "mixture_params: the yaw with angle_fit needs the floor masks and the object's "
              "values");
  auto rows = h.reshape({-1, h.size(-1)});  // (N, D)
  const int64_t n = rows.size(0);
  TORCH_CHECK(floor.dim() == 4 && floor.size(0) > 0 && n % floor.size(0) == 0 &&
                  val.numel() == n * kNumAttrs,
              "mixture_params: angle_fit needs floor masks (G, 1, m, m) with G dividing ", n,
              " and values (", n, ", 7), got ", floor.sizes(), " and ", val.sizes());
  return fit
      ->forward(rows, p.reshape({n, p.size(-1)}), floor, val.reshape({n, kNumAttrs}),
                cls.defined() ? cls.reshape({-1}) : cls)
      .view(p.sizes());  // (..., 3M)
}

}  // namespace

torch::Tensor CofsModelImpl::mixture_params(const torch::Tensor& h, int attr,
                                            const torch::Tensor& cells, const torch::Tensor& tx,
                                            const torch::Tensor& floor, const torch::Tensor& val,
                                            const torch::Tensor& cls) {
  TORCH_CHECK(attr >= 0 && attr < kTokensPerObject - 1, "mixture_params: attr ", attr);
  const int64_t m = cfg_.mixture_components();
  if (translation_grid && (attr == kTx || attr == kTz)) return grid_params(h, attr, cells, tx);
  if (attr < 3) return pad_mixture(translation_head->forward(h), m);
  if (attr < 6) return pad_mixture(size_head->forward(h), m);
  auto p = pad_mixture(angle_head->forward(h), m);
  return angle_fit ? fit_angle(angle_fit, h, p, floor, val, cls) : p;
}

torch::Tensor CofsModelImpl::class_logits_step(const torch::Tensor& h) {
  return linear_rows(h, class_head->weight, class_head->bias, pack_class);
}

torch::Tensor CofsModelImpl::mixture_params_step(
    const torch::Tensor& h, int attr, const torch::Tensor& cells, const torch::Tensor& tx,
    const torch::Tensor& floor, const torch::Tensor& val, const torch::Tensor& cls) {
  TORCH_CHECK(attr >= 0 && attr < kTokensPerObject - 1, "mixture_params_step: attr ", attr);
  if (translation_grid && (attr == kTx || attr == kTz)) return grid_params(h, attr, cells, tx);
  const size_t which = attr < 3 ? 0 : attr < 6 ? 1 : 2;
  nn::Sequential& head = which == 0 ? translation_head : which == 1 ? size_head : angle_head;
  // make_head: Linear, ReLU, Linear, ReLU, Linear.
  auto lin = [&](size_t i, const torch::Tensor& x) {
    auto& l = *head[i]->as<nn::Linear>();
    return linear_rows(x, l.weight, l.bias, pack_heads[which][i / 2]);
  };
  auto p = pad_mixture(lin(4, torch::relu(lin(2, torch::relu(lin(0, h))))),
                       cfg_.mixture_components());  // (..., 3M)
  return attr == kYaw && angle_fit ? fit_angle(angle_fit, h, p, floor, val, cls) : p;
}

ModelOutput CofsModelImpl::heads(const torch::Tensor& h, int64_t k, const torch::Tensor& cells,
                                 const torch::Tensor& seq_val, const torch::Tensor& floor,
                                 const torch::Tensor& seq_cls) {
  const int64_t b = h.size(0), d = cfg_.d_model;
  auto slots =
      h.narrow(1, 0, k * kTokensPerObject).view({b, k, kTokensPerObject, d});  // (B, K, 8, D)
  // Decoder slots back to the fixed token order (cfg.attribute_order).
  if (!paper_order_) slots = reorder_slots(slots, 2, decoder_slots_);  // (B, K, 8, D)
  auto cls_h =
      torch::cat({slots.select(2, 0), h.narrow(1, k * kTokensPerObject, 1)}, 1);  // (B, K + 1, D)
  ModelOutput out;
  out.cls_logits = class_head(cls_h);
  const int64_t m = cfg_.mixture_components();
  auto sizes = pad_mixture(size_head->forward(slots.narrow(2, 1 + kSx, 3)), m);    // (B, K, 3, 3M)
  auto angle = pad_mixture(angle_head->forward(slots.narrow(2, 1 + kYaw, 1)), m);  // (B, K, 1, 3M)
  if (angle_fit) {
    TORCH_CHECK(seq_val.defined() && seq_val.size(1) >= k && floor.defined() &&
                    (floor.size(0) == b || floor.size(0) == b * k),
                "heads: angle_fit needs the objects' values and the floor masks (B, 1, m, m), "
                "or angle_fit_floor's (B K, 2, m, m)");
    // Rows b K .. b K + K - 1 share floor b: wall_gaps samples it without a copy per object
    // (with angle_fit_overlap each row has its own: the objects drawn before it differ).
    angle =
        fit_angle(angle_fit, slots.select(2, 1 + kYaw), angle.squeeze(2), floor,
                  seq_val.narrow(1, 0, k), seq_cls.defined() ? seq_cls.narrow(1, 0, k) : seq_cls)
            .unsqueeze(2);  // (B, K, 1, 3M)
  }
  if (!translation_grid) {
    out.mix_params = torch::cat(
        {pad_mixture(translation_head->forward(slots.narrow(2, 1 + kTx, 3)), m), sizes, angle},
        2);  // (B, K, 7, 3M)
    return out;
  }
  TORCH_CHECK(cells.defined() && cells.size(1) >= k && seq_val.defined(),
              "heads: the translation grid needs the objects' cells and values");
  auto c = cells.narrow(1, 0, k);  // (B, K, C_L, G, G)
  auto tx = grid_params(slots.select(2, 1 + kTx), kTx, c);
  auto tz = grid_params(slots.select(2, 1 + kTz), kTz, c, seq_val.select(2, kTx));
  auto ty = pad_mixture(translation_head->forward(slots.select(2, 1 + kTy)), m);  // (B, K, 3M)
  out.mix_params = torch::cat({torch::stack({tx, ty, tz}, 2), sizes, angle}, 2);  // (B, K, 7, 3M)
  return out;
}

ModelOutput CofsModelImpl::forward(const ModelInput& in) {
  return forward(in, boundary_feature(in.floor));
}

ModelOutput CofsModelImpl::forward(const ModelInput& in, const torch::Tensor& boundary) {
  auto [memory, memory_mask] = encode(in, boundary);
  const int64_t k = in.seq_cls.size(1);
  const torch::Tensor scene = occupancy_scene(in);
  if (!cfg_.occupancy)
    return heads(decode(memory, memory_mask, in.seq_cls, in.seq_val, k * kTokensPerObject + 1), k);
  const torch::Tensor floor = scene.narrow(1, 0, 1);  // (B, 1, m, m): the floor masks
  // Objects 0..K (K: the end's position, which draws no translation: no cells for it).
  const OccupancyPass pass =
      occupancy_pass(in.seq_val, scene, 0, k, /*cells_of_last=*/false, in.seq_cls);
  auto h =
      decode(memory, memory_mask, in.seq_cls, in.seq_val, k * kTokensPerObject + 1, scene, &pass);
  return heads(
      h, k, pass.cells, in.seq_val,
      cfg_.angle_fit ? angle_fit_floor(floor, in.seq_cls, in.seq_val, 0, k - 1, cfg_) : floor,
      in.seq_cls);
}

TokenNll CofsModelImpl::token_nll(const ModelOutput& out, const ModelInput& in) const {
  const int64_t b = in.seq_cls.size(0), k = in.seq_cls.size(1);
  auto opts = in.seq_cls.options();
  auto j = torch::arange(k + 1, opts).unsqueeze(0);  // (1, K + 1)
  auto n = in.n_objects.unsqueeze(1);                // (B, 1)
  auto target = torch::cat({in.seq_cls, torch::full({b, 1}, cfg_.end_token(), opts)}, 1);
  target = torch::where(j == n, torch::full_like(target, cfg_.end_token()), target);
  TokenNll t;
  t.cls_valid = j <= n;
  target = torch::where(t.cls_valid, target, torch::zeros_like(target));
  t.cls = -torch::log_softmax(out.cls_logits, -1).gather(-1, target.unsqueeze(-1)).squeeze(-1);
  t.obj_valid = j.narrow(1, 0, k) < n;
  t.cont = mixture_nll(out.mix_params, in.seq_val);
  return t;
}

bool is_class_dependent_parameter(const std::string& name) {
  return name.rfind("class_embedding.", 0) == 0 || name.rfind("class_head.", 0) == 0;
}

int64_t count_parameters(torch::nn::Module& m) {
  int64_t n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

}  // namespace cofs
