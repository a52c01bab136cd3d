// Hyper-parameters of the COFS network (one plain struct), validated and serialised to
// JSON; it travels inside every checkpoint so a checkpoint alone is enough to sample.
//
// Shape letters used throughout src/model, src/train and src/sample:
//   B  batch size
//   K  objects per sequence (padded to the longest in the batch), K <= max_objects
//   T  condition tokens, T = 8 K (8 tokens per object: class, tx, ty, tz, sx, sy, sz, yaw)
//   S  decoder positions, S = T + 1 (SOS followed by the T tokens; the last position
//      predicts EOS)
//   D  d_model;  C  object classes (without start/end);  M  mixture components
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

namespace cofs {

// Tokens per object, in this order: class, tx, ty, tz, sx, sy, sz, yaw.
constexpr int kTokensPerObject = 8;
// ATISS's lowest value-encoding frequency, 2 pi.
constexpr double kAtissMinFrequency = 6.283185307179586;

struct ModelConfig {
  int n_classes = 21;    // C: object classes of the room type (ATISS object_types)
  int max_objects = 13;  // k_max: rows of E_o; decoder positions = 8 k_max + 1
  int d_model = 256;     // D
  int n_heads = 4;
  int d_ff = 1024;           // feed-forward width
  int n_encoder_layers = 4;  // condition encoder g_phi (bidirectional)
  int n_decoder_layers = 4;  // generative model f_theta (causal + cross-attention)
  double dropout = 0.1;      // as ATISS's transformer layers
  bool norm_first = false;   // post-norm (BART / the paper); true = pre-norm
  int n_mixtures = 10;       // M logistic components per continuous token
  int head_hidden = 512;     // MLP 256 -> 512 -> 256 -> 3M (paper); hidden sizes
  int head_hidden2 = 256;
  int resnet_width = 64;          // ResNet-18 base width (64 = the standard ResNet-18)
  int mask_size = 64;             // floor mask input, pixels
  int value_encoding_dims = 256;  // gamma: 128 frequencies x (sin, cos); must equal d_model
  // gamma's lowest angular frequency; the highest stays ATISS's 2 pi 10^((D-2)/D), with
  // geometric spacing between them. ATISS (FixedPositionalEncoding) starts at 2 pi, so a
  // value and the value 1 away (x = -0.5 and 0.5: opposite walls) share the coarse bands;
  // pi / 2 makes the lowest band monotone over [-1, 1] (a deviation, docs/quality.md).
  // Checkpoints without the field are ATISS's: kAtissMinFrequency.
  double value_encoding_min_freq = 1.5707963267948966;
  // Beyond the paper (docs/quality.md, session 9): the decoder position that reads an
  // object's last token (its yaw) also gets a linear projection of all 8 of that object's
  // token embeddings, so one key / value carries the object's whole footprint. Causal (every
  // token of the object has been fed by then) and cache-compatible. The projection starts at
  // zero, so a model with it equals the model without it until it trains (--init-from).
  bool object_summary = false;
  // The order of an object's attribute groups in the decoder, after its class: a
  // permutation of "translation", "size" and "angle", comma-separated (within a group
  // x, y, z). The paper's order is the default; its method is order-free ("any order of
  // the attributes"), and e.g. "size,angle,translation" draws an object's footprint before
  // where it goes (docs/quality.md, session 12). The encoder's condition C, the tensors
  // (B, K, 7) and every API keep the order tx ty tz sx sy sz yaw; only the decoder's
  // sequence (teacher forcing, sampling, prefix masking) follows this.
  std::string attribute_order = "translation,size,angle";
  // Beyond the paper (docs/quality.md, session 13; model/occupancy.h): every decoder
  // position of object j also gets a CNN feature of a raster of the floor, the footprints
  // of objects 0..j-1 and the footprints C fixes. Starts as a no-op (zero last layer).
  bool occupancy = false;
  // The raster's frame, written by the trainer (Tokenizer::occupancy_frame): the bounds
  // lo, hi of tx, tz, sx, sz, yaw, then the floor-mask window half-side (11 numbers).
  // Required with occupancy.
  std::vector<double> occupancy_frame;
  // Beyond the paper (docs/quality.md, session 14; model/translation_grid.h): 0 = the
  // paper's MLP mixture head for tx and tz; G > 0 = a spatial head whose G components are
  // the cells of a G x G grid, weighted by the occupancy raster's features at each cell.
  // Needs occupancy.
  int translation_grid = 0;
  // Beyond the paper (docs/quality.md, session 15): with the grid, each cell's tx / tz
  // logit also gets fit_scale * log(fit), fit = the share of the object's own footprint
  // (its sizes and yaw, which attribute_order must put before translation) that lies on
  // free floor (the floor minus objects 0..j-1) with its centre at the cell: an object
  // that does not fit there is unlikely there, whatever the features learnt.
  bool translation_fit = false;
  // Whose footprint the fit measures (docs/quality.md, session 26): "own" = the object's
  // sizes and yaw (attribute_order must put size and angle before translation), the term
  // log(fit); "class" = a small footprint of its class (class_footprints) at the better of
  // two quarter turns, the term minus its area on occupied or off floor in units of 0.05 m^2
  // (model/occupancy.h: class_footprint_fit), so the paper's order (translation before size
  // and angle) keeps it: a bed drawn after a nightstand is unlikely where it would cover it.
  std::string translation_fit_footprint = "own";
  // translation_fit_footprint "class": the class_footprint_quantile of each class's half
  // sizes x, z (metres) in the training rooms, 2 n_classes numbers, written by the trainer
  // (and by `cofs strip --fit-footprint-quantile`).
  std::vector<double> class_footprints;
  // The quantile class_footprints were measured at: 0.05 (a small footprint of the class)
  // as the term was trained; larger ones at sampling cut the raw sampler's collisions and
  // objects out of the floor at some cost in NLL (docs/quality.md, session 30). The half
  // sizes along z (the depth, the side a wall object turns to the wall) are measured at
  // class_footprint_quantile_z, or at class_footprint_quantile where it is negative: a deep
  // footprint keeps the class off the wall.
  double class_footprint_quantile = 0.05;
  double class_footprint_quantile_z = -1.0;
  // Per-class exceptions to the two quantiles above: class name -> {q} (widths and depths)
  // or {q, qz}, each in [0, 1]. A wide class footprint keeps a bed off its nightstands but a
  // wardrobe off every wall too short for its widest kind (docs/quality.md, session 31).
  // The names are checked against the class list where the footprints are measured.
  std::map<std::string, std::vector<double>> class_footprint_quantile_by_class;
  // translation_fit_footprint "class": 1 for each class whose objects stand off the floor
  // (ceiling and pendant lamps: the median bottom above 1 m in the training rooms), 0 else;
  // written by the trainer, n_classes numbers or none (none: every class on the floor, as
  // the term was first trained). The term's occupied floor leaves these out, as the
  // collision metric does, and their own term is zero.
  std::vector<int> class_overhead;
  // Beyond the paper (docs/quality.md, session 34; model/angle_fit.h): the yaw mixture's
  // component logits get minus w(h) times a penalty for the object's footprint (its drawn
  // tx, tz, sx, sz) turned to the component's mean: how much further its back stands from the
  // floor boundary than its nearest side (the orientation metric's test), and how far it
  // pokes off the floor, both read from the floor mask. w(h) = angle_fit_scale
  // exp(angle_fit_gate(h)) per decoder state (so a chair can learn to ignore it), starting
  // at 1. Needs occupancy (its frame) and an attribute_order with angle after translation
  // and size (the paper's).
  bool angle_fit = false;
  // With angle_fit (session 35): the penalty also counts the area (in units of 0.05 m^2, the
  // collision metric's overlap) that the footprint turned to the component's mean covers of
  // the floor objects drawn before it (prefix_floor_occupancy), so of two quarter turns the
  // one that does not run into a chair or a bed wins. Its own weight w_o(h) = overlap_scale
  // exp(overlap_gate(h)), starting at 1 (cofs strip --angle-fit-overlap on adds it to a file).
  bool angle_fit_overlap = false;
  // With angle_fit (session 36): which classes the wall part of the penalty applies to.
  // "all" (as session 34 trained it; the gate must learn that a chair faces its table, not a
  // wall) or "wall_standing": only the classes of the orientation metric (is_wall_standing:
  // beds and wall furniture), listed in angle_fit_wall_classes.
  std::string angle_fit_walls = "all";
  // angle_fit_walls "wall_standing": 1 for each class the wall part applies to, 0 else,
  // n_classes numbers, written by the trainer (and by `cofs strip --angle-fit-walls`).
  std::vector<int> angle_fit_wall_classes;

  // Components of every continuous token's mixture (the heads are padded to it):
  // n_mixtures, or the grid's G where larger.
  int mixture_components() const {
    return translation_grid > n_mixtures ? translation_grid : n_mixtures;
  }

  // Decoder slot r of an object (0 = its class) -> the token it carries in the fixed order
  // (0 = class, 1 + a = attribute a). The identity for the paper's order.
  std::array<int, kTokensPerObject> decoder_tokens() const;
  // The inverse: token (0 = class, 1 + a) -> its decoder slot.
  std::array<int, kTokensPerObject> decoder_slots() const;

  int n_positions() const { return kTokensPerObject * max_objects + 1; }
  int mask_token() const { return n_classes + 2; }  // class_embedding rows: C, end, sos, mask
  int end_token() const { return n_classes; }
  int sos_token() const { return n_classes + 1; }

  // Throws InputError naming the first bad field.
  void validate() const;
  std::string to_json() const;
  // Missing fields keep their defaults; unknown fields are an error.
  static ModelConfig from_json(const std::string& text, const std::string& where);
  // Sets one field from a string ("d_model", "128"); throws InputError for unknown keys.
  void set(const std::string& key, const std::string& value);
};

}  // namespace cofs
