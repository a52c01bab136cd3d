// The COFS sampler and the likelihood queries built on the same network.
//
// Sampling (supplement, "Our Sampling"): C starts as MASK everywhere except the tokens the
// user fixed; tokens are generated one at a time in sequence order, and after every
// sampled token the encoder re-runs on the updated C (`Refresh::kToken`, the default).
// `kObject` re-runs it once per object and `kOnce` runs it once (the standard
// conditional sampler): cheaper approximations. Fixed tokens are copied, not sampled, and
// a step whose tokens are all fixed costs nothing (the paper's "sampling trick" for a
// resampled object placed last). N layouts are generated in one batched pass.
//
// Likelihoods: token_log_likelihoods() gives the pseudo-log-likelihood of every token
// (masking one token at a time, one batched pass: outlier detection), layout_nll() the
// exact NLL of a layout under the refresh-token sampler, class_probabilities() the class
// distribution of a partially specified object (object queries, heatmaps).
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "layout/condition.h"
#include "layout/layout.h"
#include "model/checkpoint.h"
#include "model/tokenizer.h"
#include "sample/deadline.h"

namespace cofs {

enum class Refresh { kToken, kObject, kOnce };
Refresh parse_refresh(const std::string& s);  // "token", "object", "once"
const char* refresh_name(Refresh r);
// A guard test whose default comes with the model (SamplingConfig::guard_chairs): "model"
// (unset: the checkpoint's choice), "on", "off"; anything else is an InputError.
std::optional<bool> parse_guard_choice(const std::string& s, const std::string& what);
const char* guard_choice_name(const std::optional<bool>& c);  // "model", "on", "off"

// The plausibility guard's retries that `generate`, `complete`, the editor and the other
// applications use by default (SamplingConfig itself defaults to the paper's raw
// sampler). 32: on 100 synthetic test bedrooms the shipped model's rooms with a
// collision went 8% -> 4% -> 1% for 8 / 16 / 32 retries (session 4, docs/quality.md).
inline constexpr int kDefaultGuardRetries = 32;
// How many times key_piece_first draws a room again for having several key pieces (each
// time with chance 1 - 1 / s; the last draw stays).
inline constexpr int kKeyPieceRedraws = 4;
// SamplingConfig::snap_yaw_deg's default.
inline constexpr double kDefaultSnapYawDeg = 5.0;

struct SamplingConfig {
  Refresh refresh = Refresh::kToken;
  double temperature = 1.0;  // class logits / T; mixture weights / T, scales * T
  uint64_t seed = 1;
  int max_retries = 0;           // resample an object that collides or leaves the floor (the
                                 // first max_retries / 2 times keeping its class, then all of it)
  double collision_area = 0.05;  // m^2 of footprint overlap that counts as a collision
  double outside_margin = 0.1;   // m a footprint may leave the floor plan
  // With max_retries > 0, also resample a wall-standing object (bed, wardrobe, shelf, ...:
  // is_wall_standing) whose back does not face its nearest wall (back_faces_nearest_wall).
  bool guard_orientation = true;
  // With max_retries > 0, also resample an object that breaks the rules checker's
  // footprint and height tests (layout/plausibility.h): a footprint overlap above
  // max(0.01 m^2, 5% of the smaller footprint) (whatever the heights), more than 10% of
  // the footprint outside the floor, a floor object's bottom more than 0.05 m below the
  // floor. collision_area and outside_margin alone let nightstands 9 cm into the wall
  // and chairs into tables: guarded rooms broke the rules' overlap / outside_floor test
  // in 24-69 / 17-42 of 100 (docs/quality.md, session 17).
  bool guard_rules = true;
  // With max_retries > 0, also resample a floor object that floats more than kFloating
  // above the floor, unless its class may hang on a wall (may_hang_on_wall: cabinets,
  // shelves, TV stands; 3D-FRONT has wall-hung ones), and a ceiling or pendant lamp at a
  // wrong height (lamp_height_ok) -- the rules checker's floating and lamp_height tests.
  // Without it 10-13 of 100 guarded living and dining rooms had a chair or table floating
  // and 5-12 a lamp too low (docs/quality.md, session 19).
  bool guard_heights = true;
  // With max_retries > 0, also resample an object that breaks a relation test of the
  // rules checker (layout/plausibility.h) against the objects kept before it: a bed or
  // wall furniture (is_wall_standing) without its back against a wall, a chair within
  // 0.5 m of a table that faces more than 60 degrees away from it, a nightstand not
  // beside the head of a kept bed, a TV stand that no kept sofa or bed faces within 45
  // degrees; and the other way round, a table that a kept chair near it faces away from, a
  // bed that a nightstand drawn before any bed is not beside, a seat that does not face a
  // TV stand drawn before any seat. With guard_rules alone, guarded dining rooms had
  // chairs facing away in 45 of 100 and wall furniture off the wall in 21, living rooms
  // TV stands unwatched in 25 (docs/quality.md, session 19).
  bool guard_relations = true;
  // With max_retries > 0 and guard_relations: also resample a dining, plain or dressing
  // chair (is_table_chair) drawn after a table or desk (is_chair_table) that stands at none
  // of the kept ones (chair_at: centre within 0.5 m), and, at the end of the layout (with
  // drop_unresolved), draw a drawn chair that no table came to again after the whole
  // layout (class kept, the rest fixed, the same guard), leaving it out if that fails
  // (session 22; session 21 left every such chair out). A room with two or more such chairs
  // and no table draws the table they go with in the first one's slot (table_for_chairs;
  // session 28; before, they all left); a lone one leaves. Unset: the
  // checkpoint's choice (ModelMeta::guard_chairs; Sampler::resolved). It suits a model
  // that can place a chair at its table: 1000 test rooms, shipped models (session 21):
  // dining rooms with a chair at no table from most to none, dining chairs 5400 -> 4698
  // (ground truth 4993), KL x1e3 16.4 -> 10.5, 0.9% of objects left out; but living rooms
  // kept 201 of 2970 dining chairs (gt 2638; 25% of all objects left out) and bedrooms 42
  // of 133 desk chairs (gt 138).
  std::optional<bool> guard_chairs;
  // With max_retries > 0: a layout with no fixed token (generate without a condition) draws
  // its first object's class among the room type's key pieces (is_key_piece: a bed, a
  // sofa, a dining table), so it is sampled from the model given that it has one. The
  // models are trained on random object orders, so the first object is any of the room's
  // with equal chance. Without it, 15 / 16 of 100 guarded living / dining rooms had no
  // sofa / table (docs/quality.md, session 19). Room types without a key piece (library)
  // are unaffected. As a room with s key pieces is then s times as likely as the model
  // makes it, it is kept with chance 1 / s and otherwise drawn again (up to
  // kKeyPieceRedraws times; SampleStats::redrawn).
  bool key_piece_first = true;
  // With max_retries > 0: a drawn yaw within snap_yaw_deg degrees of the floor plan's wall
  // directions (yaw_off_walls) is turned onto them before the guard's tests and before the
  // model sees it (SampleStats::snapped; 0 = off), but a chair's or armchair's
  // (is_angled_seat: the data turns those a few degrees on purpose). The yaw's one-bin training
  // noise leaves beds and wardrobes one or two degrees off the walls (1.4 degrees a bin), which
  // shows in every render (docs/quality.md, session 27); 5 degrees is well below the angles a
  // designer gives on purpose.
  double snap_yaw_deg = kDefaultSnapYawDeg;
  // With max_retries > 0 and refresh kToken: a retry of the guard re-runs the encoder once,
  // at the start of the object, as kObject does, instead of before every token (the
  // object's first draw stays exact). false: every retry as exact as the first draw.
  bool exact_retries = false;
  // With max_retries > 0: an object still implausible after the last retry is left out
  // of the layout (SampleStats::dropped), unless one of its tokens was fixed by the
  // condition, no object is kept before it (a room is never left empty), or it is the
  // room's lone key piece (a bed, a sofa: a room without one is
  // worse than one with a collision); such a key piece instead has the free objects drawn
  // before it that it collides with, or whose relation it fails, left out. Later objects
  // are checked against the
  // objects kept. false keeps them all (SampleStats::unresolved).
  bool drop_unresolved = true;
  // Incremental decoding (decoder K/V cache, finished layouts dropped, encoder at the
  // live layouts' real length). Same layouts as without it up to float rounding.
  bool use_cache = true;
  // Checked before every token step: sample() throws DeadlineExceeded once it passes
  // (the server's request timeout). None by default.
  Deadline deadline;
  void validate() const;
};

// One layout to generate: a floor plan, the number of objects k, and the condition (its
// objects come first in the sequence, in order; the rest of the k objects are free).
struct SampleRequest {
  FloorPlan floor;
  int n_objects = 0;  // 0 = draw from the model's training histogram (>= condition size)
  LayoutCondition condition;
};

// The plausibility guard's tests, in the order it applies them to a drawn object: overlap
// with an object before it, the floor (corners outside it, or sunk below it), a wall
// object's orientation, heights (floating, lamps), a relation with the objects before it.
enum class GuardTest : int { kCollision = 0, kFloor, kOrientation, kHeight, kRelation };
inline constexpr int kGuardTests = 5;
const char* guard_test_name(GuardTest t);  // "collision", "floor", ...

struct SampleStats {
  int64_t layouts = 0;
  int64_t objects = 0;
  int64_t retries = 0;  // objects resampled because of --max-retries
  // The same by the first test each failed (index GuardTest; they sum to retries).
  std::array<int64_t, kGuardTests> retries_by_test{};
  int64_t unresolved = 0;    // objects still failing a guard test after the retries, kept in
                             // the layout
  int64_t dropped = 0;       // objects implausible after the retries and left out (drop_unresolved)
  int64_t redrawn = 0;       // layouts drawn again for having several key pieces (key_piece_first)
  int64_t snapped = 0;       // yaw draws turned onto a wall direction (snap_yaw_deg; retries and
                             // the chairs' second pass each count)
  int64_t tables_added = 0;  // tables drawn for a set of chairs that had none (guard_chairs)
  // Objects whose class the guard drew again (after max_retries / 2 retries with it): each
  // can move the class histogram away from the model's (the lone key piece and a table
  // awaited by chairs before it keep theirs).
  int64_t classes_redrawn = 0;
  std::map<std::string, int64_t> classes_redrawn_by_label;  // ... by the class given up
  int64_t encoder_runs = 0;
  int64_t decoder_runs = 0;
  double seconds = 0;
  SampleStats& operator+=(const SampleStats& o);  // every count and the seconds summed
};

struct ObjectScore {
  int index = 0;                               // object index in the layout
  double log_likelihood;                       // sum over its 8 tokens (nats)
  std::array<double, 8> token_log_likelihood;  // class, tx, ty, tz, sx, sy, sz, yaw
};

struct ClassProbability {
  std::string label;
  double probability;
};

class Sampler {
 public:
  // The model stays owned by the caller; `device` is where it lives.
  Sampler(LoadedModel& model, torch::Device device);

  const ModelMeta& meta() const { return model_.meta; }
  // `cfg` with the choices it leaves to the checkpoint filled in from meta()
  // (SamplingConfig::guard_chairs). sample() samples with resolved(cfg).
  SamplingConfig resolved(SamplingConfig cfg) const;
  const Tokenizer& tokenizer() const { return tok_; }

  // Generates one layout per request, all in one batched pass. Fixed values appear
  // exactly in the output. Bad requests (unknown class, value outside the model's
  // bounds, too many objects) are InputErrors naming the request and field.
  std::vector<Layout> sample(const std::vector<SampleRequest>& requests, const SamplingConfig& cfg,
                             SampleStats* stats = nullptr);

  // Pseudo-log-likelihood of every object of `layout` (one batched pass of 8k sequences).
  std::vector<ObjectScore> object_scores(const Layout& layout);
  // The same for the listed objects only (8 sequences each), in the order given; an
  // index outside the layout is an InputError.
  std::vector<ObjectScore> object_scores(const Layout& layout, const std::vector<int>& objects);
  // Exact negative log-likelihood of the layout (objects in the given order) under the
  // refresh-token sampler, with k given: sum over tokens, and the token count.
  std::pair<double, int64_t> layout_nll(const Layout& layout);
  // Class distribution of the last object of each request (its other attributes as the
  // request fixes them; the objects before it must be complete). Sorted, highest first.
  std::vector<std::vector<ClassProbability>> class_probabilities(
      const std::vector<SampleRequest>& requests);

  // Validates a request and returns its object count (drawing it if 0).
  int resolve_count(const SampleRequest& r, std::mt19937_64& rng, const std::string& where) const;

 private:
  // One batched pass of `sample` with the counts resolved and the generator seeded with
  // `seed`; adds its guard and pass counts to `st`.
  std::vector<Layout> sample_pass(const std::vector<SampleRequest>& requests,
                                  const std::vector<int>& counts, const SamplingConfig& cfg,
                                  uint64_t seed, SampleStats& st);
  // SamplingConfig::guard_chairs at the end of sample(): the drawn chairs of each layout
  // that stand at no table (drawn before it) are drawn again after the whole layout, the
  // rest fixed and their class kept. In a room without a table, two or more such chairs
  // get one back: the first becomes the table the set goes with (table_for_chairs, when the
  // model has that class), drawn in the same pass before them (SampleStats::tables_added).
  // Those still implausible, a lone chair without a table, and a table that does not fit
  // are left out (SampleStats::dropped).
  void reseat_chairs(const std::vector<SampleRequest>& requests, std::vector<Layout>& out,
                     const SamplingConfig& cfg, SampleStats& st);

  LoadedModel& model_;
  torch::Device device_;
  Tokenizer tok_;
};

}  // namespace cofs
