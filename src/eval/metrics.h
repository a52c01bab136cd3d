// The evaluation metrics of `cofs evaluate` as pure functions on plain inputs, so that
// each is testable on hand-made values (tests/eval/metrics_test.cpp):
//   - category KL divergence of class histograms (the COFS supplement's formula);
//   - Frechet distance and kernel (KID) distance of two feature sets (clean-fid's
//     definitions: np.cov with ddof 1, the full matrix square root, KID's cubic
//     polynomial kernel with unbiased MMD over random subsets);
//   - the physical plausibility rates: collisions between floor objects and objects
//     leaving the floor plan;
//   - the synthetic generator's rule checker summarised over layouts.
// Not here: rendering, features, classifiers (features.h, cas.h) and the pipeline.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/constants.h"
#include "layout/layout.h"

namespace cofs {

// A row-major (rows, cols) matrix of features, one row per image.
struct FeatureMatrix {
  int64_t rows = 0;
  int64_t cols = 0;
  std::vector<float> data;  // rows * cols

  const float* row(int64_t i) const { return data.data() + i * cols; }
  // The rows listed in `index` (any order, repeats allowed).
  FeatureMatrix select(const std::vector<int64_t>& index) const;
};

// Mean and population standard deviation (np.std, ddof 0, as ATISS reports it).
struct MeanStd {
  double mean = 0;
  double std = 0;
  int n = 0;
};
MeanStd mean_std(const std::vector<double>& values);

// Counts of each class of `classes` over all objects of the layouts; labels not in
// `classes` are counted in `unknown` (if given).
std::vector<double> class_histogram(const std::vector<Layout>& layouts,
                                    const std::vector<std::string>& classes,
                                    int64_t* unknown = nullptr);
// Divides by the sum (all zeros stay zeros).
std::vector<double> normalize_histogram(const std::vector<double>& counts);
// KL(gt || gen) = sum_i gt_i log((gt_i + eps) / (gen_i + eps)) over the normalised
// histograms (the supplement's formula; terms with gt_i = 0 are 0). Throws
// InputError when the lengths differ.
double category_kl(const std::vector<double>& gt_counts, const std::vector<double>& gen_counts,
                   double eps = 1e-6);

// The KL a sampler that reproduces the data distribution exactly would still score
// against `gt_counts` at this sample size: KL(gt || histogram of n_rooms rooms drawn from
// `pool`, one class-count vector per real room of other splits), once per repeat. Drawn
// without replacement when the pool holds n_rooms rooms, else with replacement. With
// K classes and N objects on each side the value is about (K - 1) / 2 * (1 / N_gt +
// 1 / N_gen) (second-order expansion), e.g. 36e-3 for 21 classes and 551 objects: a KL
// target below that floor cannot be measured on the split. Throws InputError on an
// empty pool, n_rooms < 1, or class counts of another length.
std::vector<double> kl_sampling_floor(const std::vector<double>& gt_counts,
                                      const std::vector<std::vector<double>>& pool, int64_t n_rooms,
                                      int repeats, uint64_t seed);

// Frechet distance between N(mu1, sigma1) and N(mu2, sigma2), in double precision:
// |mu1 - mu2|^2 + tr(S1) + tr(S2) - 2 tr sqrt(sqrt(S1) S2 sqrt(S1)), the symmetric form
// of tr sqrtm(S1 S2) (both square roots by eigendecomposition, negative eigenvalues of
// the PSD matrices clipped at 0). mu: (d), sigma: (d * d) row-major.
double frechet_distance(const std::vector<double>& mu1, const std::vector<double>& sigma1,
                        const std::vector<double>& mu2, const std::vector<double>& sigma2);
// Mean and covariance (ddof 1, np.cov(rowvar=False)) of the rows.
void feature_statistics(const FeatureMatrix& f, std::vector<double>& mu,
                        std::vector<double>& sigma);
// FID between two feature sets (at least 2 rows each, same width).
double fid_from_features(const FeatureMatrix& a, const FeatureMatrix& b);

// clean-fid's kernel_distance: `num_subsets` times, m = min(rows a, rows b,
// max_subset_size) rows of each drawn without replacement; kernel k(x, y) = (x.y / d + 1)^3;
// unbiased MMD^2; averaged. Deterministic for a seed.
double kid_from_features(const FeatureMatrix& a, const FeatureMatrix& b, int num_subsets = 100,
                         int max_subset_size = 1000, uint64_t seed = 1);

// ATISS's FID/KID protocol: `repeats` times, the generated set is resampled with
// replacement to the size of the real set and scored against it.
struct ResampledScores {
  std::vector<double> fid;
  std::vector<double> kid;
};
ResampledScores resampled_fid_kid(const FeatureMatrix& real, const FeatureMatrix& generated,
                                  int repeats, uint64_t seed, int kid_subsets = 100,
                                  int kid_subset_size = 1000);

// Physical plausibility.
struct PhysicalOptions {
  double collision_area = 0.05;  // m^2 of footprint overlap that counts as a collision
  double outside_margin = 0.1;   // m a footprint corner may leave the floor plan
};
// part / whole as a double; `empty` when whole is 0 (the rates below).
inline double share(int64_t part, int64_t whole, double empty = 0.0) {
  return whole > 0 ? static_cast<double>(part) / static_cast<double>(whole) : empty;
}

// One class's share of the physical plausibility numbers (PhysicalStats::by_class).
struct ClassPlausibility {
  int64_t objects = 0;
  int64_t colliding = 0;     // floor objects of the class in at least one colliding pair
  int64_t outside = 0;       // objects of the class outside the floor plan
  int64_t wall = 0;          // wall-standing objects of the class
  int64_t facing = 0;        // ... with their back to the nearest wall
  int64_t back_at_wall = 0;  // ... not facing, yet their back within kBackAtWall of a wall
};

struct PhysicalStats {
  int64_t scenes = 0;
  int64_t floor_objects = 0;      // objects that are not ceiling objects
  int64_t objects = 0;            // all objects
  int64_t colliding_scenes = 0;   // scenes with a colliding pair of floor objects
  int64_t colliding_objects = 0;  // floor objects in at least one colliding pair
  int64_t colliding_pairs = 0;
  int64_t outside_scenes = 0;       // scenes with an object outside the floor plan
  int64_t outside_objects = 0;      // objects (ceiling objects too) outside the floor plan
  int64_t wall_objects = 0;         // is_wall_standing() objects
  int64_t wall_objects_facing = 0;  // ... of them with their back to the nearest wall
  // ... of the others, those whose back is within kBackAtWall of the floor's boundary: turned
  // the right way, but a side is nearer to a wall than the back (in a corner, a few
  // centimetres off): a position error, not a yaw one (docs/quality.md, session 25).
  int64_t wall_objects_back_at_wall = 0;
  // Floor objects but angled seats (is_angled_seat) turned between kTiltMin and kTiltMax off
  // the floor plan's wall directions (yaw_off_walls): a bed a degree or two askew, which
  // every render showed and no other number here did (docs/quality.md, session 27). Larger
  // angles are taken as meant; the synthetic ground truth has none.
  int64_t tilted_objects = 0;
  // The same counts by class label, and the colliding pairs by their two labels ("a / b",
  // the names in alphabetical order): which furniture the failures come from.
  std::map<std::string, ClassPlausibility> by_class;
  std::map<std::string, int64_t> colliding_pairs_by_classes;
  // The colliding pairs by the label of the pair's later object in the layout's order: for
  // generated layouts, the one drawn second, whose placement failed (a bed drawn over a
  // nightstand counts for the bed; docs/quality.md, session 26).
  std::map<std::string, int64_t> colliding_pairs_by_later_class;
  double collision_scene_rate() const;
  double collision_object_rate() const;
  double outside_scene_rate() const;
  double outside_object_rate() const;
  // Share of wall-standing objects whose back faces the nearest wall (1 when none).
  double orientation_rate() const;
  // Share of wall-standing objects facing or with their back at a wall (1 when none): how
  // often the yaw is right, whatever the position's precision.
  double back_at_wall_rate() const;
  double tilted_rate() const;  // tilted_objects / floor_objects (angled seats in the denominator)
};
// The tilt that PhysicalStats::tilted_objects counts, radians: 0.5 to 10 degrees.
inline constexpr double kTiltMin = deg_to_rad(0.5);
inline constexpr double kTiltMax = deg_to_rad(10.0);
// How near a wall (m, |gap| between the back and the floor's boundary) an object's back must
// be to count in wall_objects_back_at_wall.
inline constexpr double kBackAtWall = 0.15;
// Collisions: pairs of floor objects (is_ceiling_object excluded) whose footprints
// overlap by more than `collision_area`. Out of boundary: outside_distance() above
// `outside_margin` (every object: a lamp hanging outside the room is wrong too).
// Orientation: back_faces_nearest_wall() over the is_wall_standing() objects; of those
// that fail it, the ones whose back is within kBackAtWall of the boundary are counted apart.
PhysicalStats physical_stats(const std::vector<Layout>& layouts, const PhysicalOptions& opts = {});
// One number for checkpoint choice (lower is better, 0 for the synthetic ground truth):
// the mean of the share of rooms with a collision, the share of objects out of the floor
// and the share of wall-standing objects not facing away from their nearest wall.
double implausibility(const PhysicalStats& s);

// check_layout() over layouts: mean score() and the share that passes every rule; the
// number of layouts breaking each rule.
struct RuleStats {
  int64_t layouts = 0;
  double mean_score = 0;
  double pass_rate = 0;
  std::vector<std::pair<std::string, int64_t>> violations_by_rule;  // sorted by rule id
};
RuleStats rule_stats(const std::vector<Layout>& layouts);

}  // namespace cofs
