// Evaluation metrics (see metrics.h). The linear algebra of FID/KID runs in double
// precision with torch (linalg_eigh for the symmetric square roots).
#include "eval/metrics.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>

#include "core/error.h"
#include "layout/geometry.h"
#include "layout/room_type.h"
#include "synth/rules.h"

namespace cofs {

namespace {

torch::Tensor to_double_tensor(const FeatureMatrix& f) {
  if (f.rows < 0 || f.cols < 0 || static_cast<int64_t>(f.data.size()) != f.rows * f.cols) {
    throw InputError("feature matrix: " + std::to_string(f.data.size()) + " values for " +
                     std::to_string(f.rows) + " x " + std::to_string(f.cols));
  }
  if (f.rows == 0 || f.cols == 0) return torch::zeros({f.rows, f.cols}, torch::kFloat64);
  // from_blob does not own the data: clone before the matrix goes away.
  return torch::from_blob(const_cast<float*>(f.data.data()), {f.rows, f.cols}, torch::kFloat32)
      .to(torch::kFloat64)
      .clone();
}

// Square root of a symmetric PSD matrix by eigendecomposition (negative eigenvalues,
// numerical noise of a PSD matrix, are clipped at 0).
torch::Tensor sqrt_psd(const torch::Tensor& m) {
  auto [evals, evecs] = torch::linalg_eigh(0.5 * (m + m.t()));
  return torch::matmul(evecs * evals.clamp_min(0).sqrt().unsqueeze(0), evecs.t());
}

void check_finite(const torch::Tensor& t, const char* what) {
  if (!torch::isfinite(t).all().item<bool>())
    throw InputError(std::string(what) + " contain NaN or infinity");
}

}  // namespace

FeatureMatrix FeatureMatrix::select(const std::vector<int64_t>& index) const {
  FeatureMatrix out;
  out.cols = cols;
  out.rows = static_cast<int64_t>(index.size());
  out.data.resize(static_cast<size_t>(out.rows * cols));
  for (size_t i = 0; i < index.size(); ++i) {
    if (index[i] < 0 || index[i] >= rows) {
      throw InputError("feature row " + std::to_string(index[i]) + " out of range [0, " +
                       std::to_string(rows) + ")");
    }
    std::copy(row(index[i]), row(index[i]) + cols,
              out.data.begin() + static_cast<int64_t>(i) * cols);
  }
  return out;
}

MeanStd mean_std(const std::vector<double>& values) {
  MeanStd r;
  r.n = static_cast<int>(values.size());
  if (values.empty()) return r;
  r.mean = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
  double ss = 0;
  for (double v : values) ss += (v - r.mean) * (v - r.mean);
  r.std = std::sqrt(ss / static_cast<double>(values.size()));
  return r;
}

std::vector<double> class_histogram(const std::vector<Layout>& layouts,
                                    const std::vector<std::string>& classes, int64_t* unknown) {
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < classes.size(); ++i) index.emplace(classes[i], i);
  std::vector<double> counts(classes.size(), 0.0);
  int64_t n_unknown = 0;
  for (const auto& l : layouts) {
    for (const auto& o : l.objects) {
      auto it = index.find(o.label);
      if (it == index.end()) {
        ++n_unknown;
      } else {
        counts[it->second] += 1;
      }
    }
  }
  if (unknown) *unknown = n_unknown;
  return counts;
}

std::vector<double> normalize_histogram(const std::vector<double>& counts) {
  const double sum = std::accumulate(counts.begin(), counts.end(), 0.0);
  std::vector<double> p(counts.size(), 0.0);
  if (sum > 0) {
    for (size_t i = 0; i < counts.size(); ++i) p[i] = counts[i] / sum;
  }
  return p;
}

double category_kl(const std::vector<double>& gt_counts, const std::vector<double>& gen_counts,
                   double eps) {
  if (gt_counts.size() != gen_counts.size()) {
    throw InputError("category KL: histograms of " + std::to_string(gt_counts.size()) + " and " +
                     std::to_string(gen_counts.size()) + " classes");
  }
  for (const auto* h : {&gt_counts, &gen_counts}) {
    for (double v : *h) {
      if (!std::isfinite(v) || v < 0)
        throw InputError("category KL: histogram value " + std::to_string(v));
    }
  }
  const auto gt = normalize_histogram(gt_counts);
  const auto gen = normalize_histogram(gen_counts);
  double kl = 0;
  for (size_t i = 0; i < gt.size(); ++i) {
    if (gt[i] > 0) kl += gt[i] * std::log((gt[i] + eps) / (gen[i] + eps));
  }
  return kl;
}

std::vector<double> kl_sampling_floor(const std::vector<double>& gt_counts,
                                      const std::vector<std::vector<double>>& pool, int64_t n_rooms,
                                      int repeats, uint64_t seed) {
  if (pool.empty()) throw InputError("KL sampling floor: no rooms to draw from");
  if (n_rooms < 1) throw InputError("KL sampling floor: n_rooms " + std::to_string(n_rooms));
  if (repeats < 1) throw InputError("KL sampling floor: repeats " + std::to_string(repeats));
  for (const auto& r : pool) {
    if (r.size() != gt_counts.size()) {
      throw InputError("KL sampling floor: a room of " + std::to_string(r.size()) +
                       " classes for a histogram of " + std::to_string(gt_counts.size()));
    }
  }
  std::mt19937_64 rng(seed);
  const bool replace = static_cast<int64_t>(pool.size()) < n_rooms;
  std::vector<size_t> idx(pool.size());
  std::vector<double> out;
  for (int r = 0; r < repeats; ++r) {
    std::vector<double> h(gt_counts.size(), 0.0);
    std::iota(idx.begin(), idx.end(), size_t{0});
    for (int64_t k = 0; k < n_rooms; ++k) {
      size_t pick;
      if (replace) {
        pick = std::uniform_int_distribution<size_t>(0, pool.size() - 1)(rng);
      } else {  // partial Fisher-Yates
        const size_t j =
            std::uniform_int_distribution<size_t>(static_cast<size_t>(k), pool.size() - 1)(rng);
        std::swap(idx[static_cast<size_t>(k)], idx[j]);
        pick = idx[static_cast<size_t>(k)];
      }
      for (size_t c = 0; c < h.size(); ++c) h[c] += pool[pick][c];
    }
    out.push_back(category_kl(gt_counts, h));
  }
  return out;
}

namespace {

// The Frechet distance with sqrt(S1) given (reused when S1 is fixed across repeats).
double frechet_from_tensors(const torch::Tensor& m1, const torch::Tensor& s1,
                            const torch::Tensor& r1, const torch::Tensor& m2,
                            const torch::Tensor& s2) {
  auto inner = torch::matmul(torch::matmul(r1, s2), r1);
  auto evals = torch::linalg_eigvalsh(0.5 * (inner + inner.t()));
  const double tr_covmean = evals.clamp_min(0).sqrt().sum().item<double>();
  const auto diff = m1 - m2;
  return diff.dot(diff).item<double>() + s1.trace().item<double>() + s2.trace().item<double>() -
         2 * tr_covmean;
}

// Mean (d) and covariance (d, d), ddof 1, of the rows, in double precision.
std::pair<torch::Tensor, torch::Tensor> statistics_tensors(const FeatureMatrix& f) {
  if (f.rows < 2)
    throw InputError("feature statistics need at least 2 rows, got " + std::to_string(f.rows));
  const auto x = to_double_tensor(f);
  check_finite(x, "features");
  const auto m = x.mean(0);
  const auto xc = x - m;
  return {m, torch::matmul(xc.t(), xc) / static_cast<double>(f.rows - 1)};
}

}  // namespace

double frechet_distance(const std::vector<double>& mu1, const std::vector<double>& sigma1,
                        const std::vector<double>& mu2, const std::vector<double>& sigma2) {
  const int64_t d = static_cast<int64_t>(mu1.size());
  if (mu2.size() != mu1.size() || sigma1.size() != static_cast<size_t>(d * d) ||
      sigma2.size() != static_cast<size_t>(d * d) || d == 0) {
    throw InputError("Frechet distance: means of " + std::to_string(mu1.size()) + " and " +
                     std::to_string(mu2.size()) + " values, covariances of " +
                     std::to_string(sigma1.size()) + " and " + std::to_string(sigma2.size()));
  }
  torch::NoGradGuard ng;
  const auto opt = torch::TensorOptions().dtype(torch::kFloat64);
  auto m1 = torch::tensor(mu1, opt), m2 = torch::tensor(mu2, opt);
  auto s1 = torch::tensor(sigma1, opt).view({d, d}), s2 = torch::tensor(sigma2, opt).view({d, d});
  check_finite(m1, "Frechet distance: means");
  check_finite(m2, "Frechet distance: means");
  check_finite(s1, "Frechet distance: covariances");
  check_finite(s2, "Frechet distance: covariances");
  return frechet_from_tensors(m1, s1, sqrt_psd(s1), m2, s2);
}

void feature_statistics(const FeatureMatrix& f, std::vector<double>& mu,
                        std::vector<double>& sigma) {
  torch::NoGradGuard ng;
  const auto [m, cov] = statistics_tensors(f);
  mu.assign(m.data_ptr<double>(), m.data_ptr<double>() + f.cols);
  const auto c = cov.contiguous();
  sigma.assign(c.data_ptr<double>(), c.data_ptr<double>() + f.cols * f.cols);
}

double fid_from_features(const FeatureMatrix& a, const FeatureMatrix& b) {
  if (a.cols != b.cols) {
    throw InputError("FID: features of width " + std::to_string(a.cols) + " and " +
                     std::to_string(b.cols));
  }
  torch::NoGradGuard ng;
  const auto [m1, s1] = statistics_tensors(a);
  const auto [m2, s2] = statistics_tensors(b);
  return frechet_from_tensors(m1, s1, sqrt_psd(s1), m2, s2);
}

namespace {

// m distinct indices of [0, n) (partial Fisher-Yates).
std::vector<int64_t> choose_without_replacement(int64_t n, int64_t m, std::mt19937_64& rng) {
  std::vector<int64_t> all(static_cast<size_t>(n));
  std::iota(all.begin(), all.end(), 0);
  for (int64_t i = 0; i < m; ++i) {
    std::uniform_int_distribution<int64_t> pick(i, n - 1);
    std::swap(all[static_cast<size_t>(i)], all[static_cast<size_t>(pick(rng))]);
  }
  all.resize(static_cast<size_t>(m));
  return all;
}

}  // namespace

namespace {

// clean-fid's cubic polynomial kernel k(x, y) = (x.y / d + 1)^3 between all rows of two
// sets, (rows a, rows b) doubles: computed once, then every subset only gathers from it.
torch::Tensor poly_kernel(const torch::Tensor& a, const torch::Tensor& b) {
  const double d = static_cast<double>(a.size(1));
  return (torch::matmul(a, b.t()) / d + 1).pow(3).contiguous();
}

// KID over subsets of two sets given as row maps into precomputed kernels: set A's row i
// is kernel row map_a[i] (kaa, and kab's rows), set B's row j is map_b[j] (kbb, kab's
// columns). As clean-fid: x drawn from B, y from A, m rows each without replacement.
double kid_from_kernels(const torch::Tensor& kaa, const torch::Tensor& kbb,
                        const torch::Tensor& kab, const std::vector<int64_t>& map_a,
                        const std::vector<int64_t>& map_b, int num_subsets, int max_subset_size,
                        uint64_t seed) {
  const int64_t na = static_cast<int64_t>(map_a.size()), nb = static_cast<int64_t>(map_b.size());
  const int64_t m = std::min<int64_t>({na, nb, max_subset_size});
  if (m < 2)
    throw InputError("KID needs at least 2 rows in each set, got " +
                     std::to_string(std::min(na, nb)));
  const double* A = kaa.data_ptr<double>();
  const double* B = kbb.data_ptr<double>();
  const double* AB = kab.data_ptr<double>();
  const int64_t sa = kaa.size(1), sb = kbb.size(1), sab = kab.size(1);
  std::mt19937_64 rng(seed);
  std::vector<int64_t> xb(static_cast<size_t>(m)), ya(static_cast<size_t>(m));
  double t = 0;
  for (int s = 0; s < num_subsets; ++s) {
    const auto ix = choose_without_replacement(nb, m, rng);
    const auto iy = choose_without_replacement(na, m, rng);
    for (int64_t i = 0; i < m; ++i) {
      xb[static_cast<size_t>(i)] = map_b[static_cast<size_t>(ix[static_cast<size_t>(i)])];
      ya[static_cast<size_t>(i)] = map_a[static_cast<size_t>(iy[static_cast<size_t>(i)])];
    }
    double sum_a = 0, diag_a = 0, sum_b = 0;
    for (int64_t i = 0; i < m; ++i) {
      const double* bx = B + xb[static_cast<size_t>(i)] * sb;
      const double* ay = A + ya[static_cast<size_t>(i)] * sa;
      const double* aby = AB + ya[static_cast<size_t>(i)] * sab;
      for (int64_t j = 0; j < m; ++j) {
        sum_a += bx[xb[static_cast<size_t>(j)]] + ay[ya[static_cast<size_t>(j)]];
        sum_b += aby[xb[static_cast<size_t>(j)]];
      }
      diag_a += bx[xb[static_cast<size_t>(i)]] + ay[ya[static_cast<size_t>(i)]];
    }
    t += (sum_a - diag_a) / static_cast<double>(m - 1) - sum_b * 2 / static_cast<double>(m);
  }
  return t / num_subsets / static_cast<double>(m);
}

std::vector<int64_t> identity_map(int64_t n) {
  std::vector<int64_t> v(static_cast<size_t>(n));
  std::iota(v.begin(), v.end(), 0);
  return v;
}

}  // namespace

double kid_from_features(const FeatureMatrix& a, const FeatureMatrix& b, int num_subsets,
                         int max_subset_size, uint64_t seed) {
  if (a.cols != b.cols || a.cols == 0) {
    throw InputError("KID: features of width " + std::to_string(a.cols) + " and " +
                     std::to_string(b.cols));
  }
  if (num_subsets < 1 || max_subset_size < 2)
    throw InputError("KID: need >= 1 subset of >= 2 rows");
  if (std::min(a.rows, b.rows) < 2) {
    throw InputError("KID needs at least 2 rows in each set, got " +
                     std::to_string(std::min(a.rows, b.rows)));
  }
  torch::NoGradGuard ng;
  const auto fa = to_double_tensor(a), fb = to_double_tensor(b);
  check_finite(fa, "features");
  check_finite(fb, "features");
  return kid_from_kernels(poly_kernel(fa, fa), poly_kernel(fb, fb), poly_kernel(fa, fb),
                          identity_map(a.rows), identity_map(b.rows), num_subsets, max_subset_size,
                          seed);
}

ResampledScores resampled_fid_kid(const FeatureMatrix& real, const FeatureMatrix& generated,
                                  int repeats, uint64_t seed, int kid_subsets,
                                  int kid_subset_size) {
  if (generated.rows < 1) throw InputError("FID: no generated features");
  if (real.cols != generated.cols) {
    throw InputError("FID: features of width " + std::to_string(real.cols) + " and " +
                     std::to_string(generated.cols));
  }
  torch::NoGradGuard ng;
  ResampledScores r;
  // The real set is fixed: its statistics and sqrt(S1) are computed once.
  const auto [m1, s1] = statistics_tensors(real);
  const auto r1 = sqrt_psd(s1);
  if (kid_subsets < 1 || kid_subset_size < 2)
    throw InputError("KID: need >= 1 subset of >= 2 rows");
  const auto fa = to_double_tensor(real), fb = to_double_tensor(generated);
  check_finite(fb, "features");
  const auto kaa = poly_kernel(fa, fa), kbb = poly_kernel(fb, fb), kab = poly_kernel(fa, fb);
  const auto real_map = identity_map(real.rows);
  std::mt19937_64 rng(seed);
  for (int i = 0; i < repeats; ++i) {
    std::vector<int64_t> pick(static_cast<size_t>(real.rows));
    std::uniform_int_distribution<int64_t> d(0, generated.rows - 1);
    for (auto& p : pick) p = d(rng);
    const FeatureMatrix g = generated.select(pick);
    const auto [m2, s2] = statistics_tensors(g);
    r.fid.push_back(frechet_from_tensors(m1, s1, r1, m2, s2));
    r.kid.push_back(
        kid_from_kernels(kaa, kbb, kab, real_map, pick, kid_subsets, kid_subset_size, rng()));
  }
  return r;
}

double PhysicalStats::collision_scene_rate() const {
  return share(colliding_scenes, scenes);
}
double PhysicalStats::collision_object_rate() const {
  return share(colliding_objects, floor_objects);
}
double PhysicalStats::outside_scene_rate() const {
  return share(outside_scenes, scenes);
}
double PhysicalStats::outside_object_rate() const {
  return share(outside_objects, objects);
}

double PhysicalStats::orientation_rate() const {
  return share(wall_objects_facing, wall_objects, 1.0);
}
double PhysicalStats::back_at_wall_rate() const {
  return share(wall_objects_facing + wall_objects_back_at_wall, wall_objects, 1.0);
}
double PhysicalStats::tilted_rate() const {
  return share(tilted_objects, floor_objects);
}

namespace {
// |gap| (m) between an object's back and the floor's boundary behind it (infinity when
// nothing is behind it).
double back_gap(const Object& o, const FloorPlan& floor) {
  const Vec2 front = front_direction(o.yaw);
  return std::abs(
      ray_distance_to_boundary(floor, {o.position.x, o.position.z}, {-front.x, -front.z}) -
      o.half_size.z);
}
}  // namespace

PhysicalStats physical_stats(const std::vector<Layout>& layouts, const PhysicalOptions& opts) {
  PhysicalStats s;
  for (const auto& l : layouts) {
    s.scenes += 1;
    const size_t n = l.objects.size();
    std::vector<Footprint> fp(n);
    std::vector<bool> floor_obj(n), colliding(n, false);
    for (size_t i = 0; i < n; ++i) {
      fp[i] = footprint(l.objects[i]);
      floor_obj[i] = !is_ceiling_object(l.objects[i].label);
    }
    bool scene_collides = false, scene_outside = false;
    for (size_t i = 0; i < n; ++i) {
      const std::string& label = l.objects[i].label;
      ClassPlausibility& c = s.by_class[label];
      s.objects += 1;
      c.objects += 1;
      if (floor_obj[i]) {
        s.floor_objects += 1;
        const double tilt = l.floor.empty() || is_angled_seat(label)
                                ? 0.0
                                : std::abs(yaw_off_walls(l.objects[i].yaw, l.floor));
        if (tilt >= kTiltMin && tilt <= kTiltMax) s.tilted_objects += 1;
      }
      if (!l.floor.empty() && outside_distance(l.objects[i], l.floor) > opts.outside_margin) {
        s.outside_objects += 1;
        c.outside += 1;
        scene_outside = true;
      }
      if (is_wall_standing(label)) {
        s.wall_objects += 1;
        c.wall += 1;
        if (back_faces_nearest_wall(l.objects[i], l.floor)) {
          s.wall_objects_facing += 1;
          c.facing += 1;
        } else if (!l.floor.empty() && back_gap(l.objects[i], l.floor) <= kBackAtWall) {
          s.wall_objects_back_at_wall += 1;
          c.back_at_wall += 1;
        }
      }
      if (!floor_obj[i]) continue;
      for (size_t j = i + 1; j < n; ++j) {
        if (!floor_obj[j]) continue;
        if (overlap_area(fp[i], fp[j]) > opts.collision_area) {
          s.colliding_pairs += 1;
          const std::string& other = l.objects[j].label;
          s.colliding_pairs_by_classes[std::min(label, other) + " / " + std::max(label, other)] +=
              1;
          s.colliding_pairs_by_later_class[other] += 1;
          colliding[i] = colliding[j] = true;
          scene_collides = true;
        }
      }
    }
    for (size_t i = 0; i < n; ++i) {
      s.colliding_objects += colliding[i] ? 1 : 0;
      s.by_class[l.objects[i].label].colliding += colliding[i] ? 1 : 0;
    }
    s.colliding_scenes += scene_collides ? 1 : 0;
    s.outside_scenes += scene_outside ? 1 : 0;
  }
  return s;
}

double implausibility(const PhysicalStats& s) {
  return (s.collision_scene_rate() + s.outside_object_rate() + (1.0 - s.orientation_rate())) / 3.0;
}

RuleStats rule_stats(const std::vector<Layout>& layouts) {
  RuleStats r;
  std::map<std::string, int64_t> by_rule;
  double score_sum = 0;
  int64_t pass = 0;
  for (const auto& l : layouts) {
    const RuleReport rep = check_layout(l);
    r.layouts += 1;
    score_sum += rep.score();
    pass += rep.ok() ? 1 : 0;
    std::map<std::string, bool> seen;
    for (const auto& v : rep.violations) seen[v.rule] = true;
    for (const auto& [rule, _] : seen) by_rule[rule] += 1;
  }
  if (r.layouts > 0) {
    r.mean_score = score_sum / static_cast<double>(r.layouts);
    r.pass_rate = static_cast<double>(pass) / static_cast<double>(r.layouts);
  }
  r.violations_by_rule.assign(by_rule.begin(), by_rule.end());
  return r;
}

}  // namespace cofs
