// The COFS network: boundary encoder g_psi (ResNet-18 on the floor mask), condition
// encoder g_phi (bidirectional transformer over the condition C, with the boundary
// feature prepended), generative model f_theta (causal transformer decoder with
// cross-attention over the encoded condition C^g), and the output heads (class logits;
// logistic-mixture parameters for the continuous tokens).
//
// Embeddings (supplement): encoder  gamma(c_i) + E_r[R_i] + E_o[O_i];
//                          decoder  gamma(s_i) + E_p[P_i].
// gamma is the sinusoidal value encoding for continuous tokens and class_embedding for
// class tokens (rows: C classes, end, sos, mask); a MASK token in C, of any attribute,
// is the class_embedding row `mask`.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <array>
#include <vector>

#include "model/angle_fit.h"
#include "model/layers.h"
#include "model/model_config.h"
#include "model/occupancy.h"
#include "model/resnet.h"
#include "model/translation_grid.h"

namespace cofs {

// One batch of sequences (letters as in model_config.h). Objects j >= n_objects[b] are
// padding. A class of `mask_token()` or a true entry of cond_masked marks a MASK in C.
struct ModelInput {
  torch::Tensor floor;        // (B, 1, m, m) float in [0, 1]
  torch::Tensor cond_cls;     // (B, K) long: class in C, or mask_token
  torch::Tensor cond_val;     // (B, K, 7) float in [-1, 1] (ignored where masked)
  torch::Tensor cond_masked;  // (B, K, 7) bool: continuous token masked in C
  torch::Tensor seq_cls;      // (B, K) long: classes of S (teacher forcing)
  torch::Tensor seq_val;      // (B, K, 7) float in [-1, 1]
  torch::Tensor n_objects;    // (B) long, in [0, K]
};

struct ModelOutput {
  torch::Tensor cls_logits;  // (B, K + 1, C + 1): object j's class (j < K), or end
  torch::Tensor mix_params;  // (B, K, 7, 3M), M = cfg.mixture_components()
};

// Per-token negative log-likelihood (nats) and which tokens count.
struct TokenNll {
  torch::Tensor cls;            // (B, K + 1)
  torch::Tensor cont;           // (B, K, 7)
  torch::Tensor cls_valid;      // (B, K + 1) bool: j <= n_objects
  torch::Tensor obj_valid;      // (B, K) bool: j < n_objects
  torch::Tensor sum() const;    // scalar: sum over valid tokens
  torch::Tensor count() const;  // scalar: number of valid tokens
};

// State of incremental decoding (the sampler's cache; see CofsModelImpl::decode_step).
// Per decoder layer the self-attention keys/values of the positions fed so far and the
// cross-attention keys/values of the memory; layer 0's residual stream after its
// self-attention block, which depends on the tokens alone and so stays valid when the
// memory changes (refresh per token), while every later layer depends on the memory.
// Letters: B' rows kept, T' memory positions, L positions fed, dh = D / H.
struct DecoderCache {
  std::vector<AttentionKV>
      self_kv;  // per layer (B', H, L_l, dh): L_0 = length, later layers deep_length
  std::vector<AttentionKV> memory_kv;  // per layer (B', H, T', dh)
  torch::Tensor memory_mask;           // (B', 1, 1, T'), undefined when it masks nothing
  torch::Tensor layer0;                // (B', length, D): layer 0 after its self-attention block
  int64_t length = 0;                  // positions fed through layer 0's self-attention block
  int64_t deep_length = 0;  // positions whose later-layer keys/values match the current memory
  // cfg.occupancy only: the layouts' rasters (B', 2, m, m) = CofsModelImpl::occupancy_scene,
  // set by the caller before the first decode_step, and the occupancy feature (B', D) of
  // object occupancy_object (-1: none), valid while objects < it are unchanged.
  torch::Tensor scene;
  torch::Tensor occupancy_feature;
  torch::Tensor occupancy_cells;  // (B', C_L, G, G): cfg.translation_grid only
  int64_t occupancy_object = -1;

  // Keeps the rows `rows` (B'') long, in that order.
  void keep_rows(const torch::Tensor& rows);
  // Forgets every position >= `positions` (their inputs changed).
  void truncate(int64_t positions);
};

// The occupancy CNN run on the rasters of objects j0 .. j0 + n - 1 (cfg.occupancy).
struct OccupancyPass {
  torch::Tensor feature;  // (B, n, D): added to the decoder inputs of each object
  torch::Tensor cells;    // (B, n, C_L, G, G): the translation grid's cell features, or undefined
  int64_t j0 = 0;
};

class CofsModelImpl : public torch::nn::Module {
 public:
  explicit CofsModelImpl(const ModelConfig& cfg);

  // Teacher-forced pass over whole sequences.
  ModelOutput forward(const ModelInput& in);
  // The same with the boundary feature (B, D) given (in.floor is not read): distributed
  // training computes it on the whole global batch, so that BatchNorm sees the batch one
  // process would.
  ModelOutput forward(const ModelInput& in, const torch::Tensor& boundary);

  // Encoder: memory (B, T + 1, D) and its additive padding mask (B, 1, 1, T + 1).
  std::pair<torch::Tensor, torch::Tensor> encode(const ModelInput& in);
  // The same with the boundary feature (B, D) = boundary_feature(in.floor) given (the
  // sampler computes it once per layout; in.floor is not read).
  std::pair<torch::Tensor, torch::Tensor> encode(const ModelInput& in,
                                                 const torch::Tensor& boundary);
  // g_psi: floor masks (B, 1, m, m) -> boundary features (B, D).
  torch::Tensor boundary_feature(const torch::Tensor& floor);
  // Decoder over the first `length` positions (SOS + length - 1 tokens of S): (B, L, D).
  // With cfg.occupancy, `scene` is occupancy_scene(in) (B, 2, m, m); ignored otherwise.
  // `pass` (or null): the occupancy CNN already run on objects covering the positions.
  torch::Tensor decode(const torch::Tensor& memory, const torch::Tensor& memory_mask,
                       const torch::Tensor& seq_cls, const torch::Tensor& seq_val, int64_t length,
                       const torch::Tensor& scene = {}, const OccupancyPass* pass = nullptr);
  // The per-layout part of the occupancy raster (B, 2, m, m): floor and the footprints C
  // fixes (model/occupancy.h); undefined without cfg.occupancy.
  torch::Tensor occupancy_scene(const ModelInput& in) const;
  // Incremental decoding. set_memory: the memory (B', T', D) and its mask (B', 1, 1, T')
  // the decoder attends to from now on (computes every layer's cross-attention keys and
  // values; the later layers' self-attention caches become stale). decode_step: the
  // decoder state (B', D) at `position`, equal to decode(memory, memory_mask, seq_cls,
  // seq_val, position + 1).select(1, position) up to float rounding, computing only what
  // the cache lacks: layer 0's self-attention for positions not yet fed, and the later
  // layers for positions not yet computed under the current memory (all positions after
  // set_memory; in the last layer only `position` queries). seq_cls (B', K), seq_val
  // (B', K, 7) hold the tokens before `position`. Eval mode only (no dropout).
  void set_memory(DecoderCache& cache, const torch::Tensor& memory,
                  const torch::Tensor& memory_mask);
  torch::Tensor decode_step(DecoderCache& cache, const torch::Tensor& seq_cls,
                            const torch::Tensor& seq_val, int64_t position);
  // Decoder inputs (B, b - a, D) of positions [a, b): SOS, then the tokens of S shifted
  // by one, plus E_p (decode() builds them through it). Each object's tokens come in the
  // decoder's order (cfg.attribute_order; seq_val stays in the fixed order). With
  // cfg.object_summary, position 8 (j + 1), which reads object j's last token, also gets
  // object_summary(object j's 8 token embeddings). With cfg.occupancy, positions 8 j ..
  // 8 j + 7 (and 8 K for j = K) also get occupancy(floor, objects 0..j-1, C's fixed
  // footprints) from `scene` (occupancy_scene); `cache` (or null) keeps the last object's
  // feature across calls.
  torch::Tensor decoder_inputs(const torch::Tensor& seq_cls, const torch::Tensor& seq_val,
                               int64_t a, int64_t b, const torch::Tensor& scene = {},
                               DecoderCache* cache = nullptr, const OccupancyPass* pass = nullptr);
  // The occupancy CNN on the rasters of objects j0..j1 (cfg.occupancy): their features
  // (B, n, D) and, with cfg.translation_grid, their cell features (B, n, C_L, G, G), or
  // without object j1's (B, n - 1, ...) when !cells_of_last (teacher forcing: object K is
  // the end's, which has no translation). The fit channel of the "class" footprint
  // (cfg.translation_fit_footprint) reads the objects' classes seq_cls (B, K).
  OccupancyPass occupancy_pass(const torch::Tensor& seq_val, const torch::Tensor& scene, int64_t j0,
                               int64_t j1, bool cells_of_last = true,
                               const torch::Tensor& seq_cls = {});
  // The cell features (B', C_L, G, G) of object j for the cached sampler: the cache's, or
  // computed (from the cache's scene and seq_val (B', K, 7)) and kept there; the fit channel
  // from seq_val or seq_cls (B', K) now.
  torch::Tensor grid_cells_step(DecoderCache& cache, const torch::Tensor& seq_val, int64_t j,
                                const torch::Tensor& seq_cls = {});

  // Heads on decoder states h (..., D); M = cfg.mixture_components().
  // With cfg.translation_grid, tx and tz (attr 0 and 2) read the object's cell features
  // `cells` (B, C_L, G, G) for h (B, D), and tz also the object's `tx` (B). With
  // cfg.angle_fit the yaw (attr 6) reads the floor masks `floor` (B, 1, m, m) and the
  // object's values `val` (B, 7) (its tx, tz, sx, sz) and, with cfg.angle_fit_walls
  // "wall_standing", its class `cls` (B), for h (B, D).
  torch::Tensor class_logits(const torch::Tensor& h);  // (..., C + 1)
  torch::Tensor mixture_params(const torch::Tensor& h, int attr, const torch::Tensor& cells = {},
                               const torch::Tensor& tx = {}, const torch::Tensor& floor = {},
                               const torch::Tensor& val = {},
                               const torch::Tensor& cls = {});  // (..., 3M), attr in 0..6
  // The same heads for the cached sampler, equal up to float rounding (through
  // linear_rows: a single row is a matrix-vector product).
  torch::Tensor class_logits_step(const torch::Tensor& h);  // (..., C + 1)
  torch::Tensor mixture_params_step(const torch::Tensor& h, int attr,
                                    const torch::Tensor& cells = {}, const torch::Tensor& tx = {},
                                    const torch::Tensor& floor = {}, const torch::Tensor& val = {},
                                    const torch::Tensor& cls = {});  // (..., 3M)
  // Heads for full sequences from decoder states (B, 8K + 1, D); with cfg.translation_grid
  // `cells` (B, K' >= K, C_L, G, G) of the objects and seq_val (B, K, 7) (tz reads tx);
  // with cfg.angle_fit seq_val and the floor masks `floor` (B, 1, m, m) (and seq_cls (B, K'
  // >= K) with cfg.angle_fit_walls "wall_standing").
  ModelOutput heads(const torch::Tensor& h, int64_t k, const torch::Tensor& cells = {},
                    const torch::Tensor& seq_val = {}, const torch::Tensor& floor = {},
                    const torch::Tensor& seq_cls = {});
  // The grid's tx / tz parameters (..., 3M) for h (..., D), cells (..., C_L, G, G), tx (...).
  torch::Tensor grid_params(const torch::Tensor& h, int attr, const torch::Tensor& cells,
                            const torch::Tensor& tx = {});

  TokenNll token_nll(const ModelOutput& out, const ModelInput& in) const;

  const ModelConfig& config() const { return cfg_; }

  // Token embeddings (B, K, 8, D) of classes (B, K) and values (B, K, 7); `masked`
  // (B, K, 8) bool or undefined.
  torch::Tensor embed_tokens(const torch::Tensor& cls, const torch::Tensor& val,
                             const torch::Tensor& masked);

  // decoder_inputs for one position a > 0 on raw floats (a decoding step on the CPU; the
  // occupancy feature, if any, from `cache`), or an undefined tensor where it does not apply.
  torch::Tensor one_position_input(const torch::Tensor& seq_cls, const torch::Tensor& seq_val,
                                   int64_t a, const DecoderCache* cache, const OccupancyPass* pass);

  ModelConfig cfg_;
  std::vector<float> value_sigma_;                      // value_encoding's frequencies
  std::array<int, kTokensPerObject> decoder_tokens_{};  // cfg_.decoder_tokens()
  std::array<int, kTokensPerObject> decoder_slots_{};   // cfg_.decoder_slots()
  bool paper_order_ = true;                             // decoder_tokens_ is the identity
  ResNet18 boundary_encoder{nullptr};                   // "boundary_encoder"
  torch::nn::Embedding class_embedding{nullptr};        // "class_embedding" (C + 3, D)
  torch::nn::Embedding attribute_embedding{nullptr};    // "attribute_embedding" E_r (8, D)
  torch::nn::Embedding object_embedding{nullptr};       // "object_embedding" E_o (k_max, D)
  torch::nn::Embedding position_embedding{nullptr};     // "position_embedding" E_p (8 k_max + 1, D)
  torch::nn::Linear object_summary{nullptr};  // "object_summary" (D, 8 D), cfg.object_summary only
  OccupancyEncoder occupancy{nullptr};        // "occupancy", cfg.occupancy only
  TranslationGrid translation_grid{nullptr};  // "translation_grid", cfg.translation_grid only
  AngleFit angle_fit{nullptr};                // "angle_fit", cfg.angle_fit only
  torch::nn::ModuleList encoder_layers{nullptr};    // "encoder_layers.<i>"
  torch::nn::ModuleList decoder_layers{nullptr};    // "decoder_layers.<i>"
  torch::nn::Linear class_head{nullptr};            // "class_head" (C + 1, D)
  torch::nn::Sequential translation_head{nullptr};  // MLP D -> h1 -> h2 -> 3M
  torch::nn::Sequential size_head{nullptr};
  torch::nn::Sequential angle_head{nullptr};
  // Packed weights of the heads for class_logits_step / mixture_params_step: the class
  // head, then the three Linears of the translation, size and angle heads.
  PackedLinearCache pack_class;
  std::array<std::array<PackedLinearCache, 3>, 3> pack_heads;
};
TORCH_MODULE(CofsModel);

// Names of the parameters whose shape depends on the number of classes (re-initialised
// from N(0, 0.01) when transferring between room types).
bool is_class_dependent_parameter(const std::string& name);

int64_t count_parameters(torch::nn::Module& m);

}  // namespace cofs
