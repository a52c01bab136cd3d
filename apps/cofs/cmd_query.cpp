// `cofs query`: object queries on a scene (paper, "Arbitrary Conditioning"). A partial
// object (e.g. only a position, or a class and a size) is appended to the scene's
// complete objects, and the model's predictive distribution of what is left open is
// reported: the class distribution (sample/query.h query_classes) and statistics of N
// sampled completions of that object (everything else fixed), with the most likely
// completions written as scene JSON + PNG.
//
// Heatmap mode (`--heatmap CLASS|argmax`): p(class | x, z) over a grid of floor points,
// one batched class_probabilities call per --chunk of points (sample/query.h
// class_heatmap), rendered over the scene as a translucent colour ramp with a colour bar
// (or the most likely class per cell in the class colours, with a legend:
// render/heatmap.h).
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>

#include "command.h"
#include "core/error.h"
#include "core/parse.h"
#include "layout/condition.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"
#include "render/heatmap.h"
#include "render/render.h"
#include "sample/query.h"
#include "sampling_cli.h"

namespace {

using namespace cofs;
namespace fs = std::filesystem;
using Json = nlohmann::json;

struct QueryArgs {
  cli::ModelArgs model;
  cli::SamplingArgs sampling;
  std::string scene, position, label, size, heatmap, out;
  std::optional<double> yaw, yaw_deg;
  int top = 5, samples = 32, write = 3, grid = HeatmapOptions{}.grid, png_size = 768,
      chunk = HeatmapOptions{}.chunk;
  bool json = false;
};

// "1.2,0.5" or "1.2,_,0.5": comma-separated numbers, "_" or nothing for a free component.
std::vector<std::optional<float>> parse_components(const std::string& text,
                                                   const std::string& option) {
  std::vector<std::optional<float>> out;
  size_t start = 0;
  while (true) {
    const size_t comma = text.find(',', start);
    std::string part =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    part.erase(0, part.find_first_not_of(" \t"));
    part.erase(part.find_last_not_of(" \t") + 1);
    if (part.empty() || part == "_") {
      out.emplace_back();
    } else {
      const auto v = parse_finite_in(part, -1e4, 1e4);
      if (!v)
        throw InputError(option + ": '" + part + "' is not a number in [-10000, 10000] (in '" +
                         text + "')");
      out.emplace_back(static_cast<float>(*v));
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

// The partial query object from --position/--class/--size/--yaw(-deg).
ObjectCondition query_object(const QueryArgs& a, const Tokenizer& tok) {
  ObjectCondition q;
  if (!a.position.empty()) {
    const auto p = parse_components(a.position, "--position");
    if (p.size() == 2) {
      q.values[kTx] = p[0];
      q.values[kTz] = p[1];
    } else if (p.size() == 3) {
      for (size_t i = 0; i < 3; ++i) q.values[kTx + i] = p[i];
    } else {
      throw InputError("--position: expected x,z or x,y,z, got '" + a.position + "'");
    }
  }
  if (!a.label.empty()) {
    if (std::find(tok.object_types.begin(), tok.object_types.end(), a.label) ==
        tok.object_types.end()) {
      std::string known;
      for (const auto& t : tok.object_types) known += (known.empty() ? "" : ", ") + t;
      throw InputError("--class: unknown class '" + a.label + "' for this model (known: " + known +
                       ")");
    }
    q.label = a.label;
  }
  if (!a.size.empty()) {
    const auto s = parse_components(a.size, "--size");
    if (s.size() != 3)
      throw InputError("--size: expected sx,sy,sz (full extents, _ = free), got '" + a.size + "'");
    for (size_t i = 0; i < 3; ++i) {
      if (!s[i]) continue;
      if (!(*s[i] > 0.0f)) throw InputError("--size: extents must be > 0, got '" + a.size + "'");
      q.values[kSx + i] = *s[i] * 0.5f;
    }
  }
  if (a.yaw && a.yaw_deg) throw InputError("give --yaw or --yaw-deg, not both");
  if (a.yaw) q.values[kYaw] = wrap_angle(static_cast<float>(*a.yaw));
  if (a.yaw_deg) q.values[kYaw] = wrap_angle(static_cast<float>(*a.yaw_deg * M_PI / 180.0));
  return q;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

// ---------------------------------------------------------------------------------
// Point query.

int run_point_query(const QueryArgs& a, const Layout& scene, ModelSession& session) {
  Sampler& sampler = *session.sampler;
  const ObjectCondition q = query_object(a, sampler.tokenizer());
  const SampleRequest req = query_request(scene, q);
  const size_t qi = scene.objects.size();
  const auto t0 = std::chrono::steady_clock::now();

  std::vector<ClassProbability> probs;
  if (!q.label) probs = query_classes(sampler, scene, q);

  std::vector<SampleRequest> reqs(static_cast<size_t>(a.samples), req);
  SampleStats st;
  const std::vector<Layout> layouts = sampler.sample(reqs, cli::sampling_config(a.sampling), &st);
  std::vector<Object> objs;
  std::vector<double> scores;
  for (const auto& l : layouts) {
    objs.push_back(l.objects[qi]);
    scores.push_back(sampler.object_scores(l, {static_cast<int>(qi)}).front().log_likelihood);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Sampled class frequencies.
  std::map<std::string, int> class_counts;
  for (const auto& o : objs) class_counts[o.label] += 1;
  std::vector<std::pair<std::string, int>> sampled_classes(class_counts.begin(),
                                                           class_counts.end());
  std::sort(sampled_classes.begin(), sampled_classes.end(), [](const auto& x, const auto& y) {
    return x.second != y.second ? x.second > y.second : x.first < y.first;
  });

  // Continuous attributes: position (m), full size (m), yaw (degrees, circular).
  static const char* const kNames[kNumAttrs] = {"position.x", "position.y", "position.z", "size.x",
                                                "size.y",     "size.z",     "yaw (deg)"};
  std::array<std::vector<double>, kNumAttrs> vals;
  for (const auto& o : objs) {
    const auto v = attr_values(o);
    for (size_t i = 0; i < kNumAttrs; ++i) {
      double x = v[i];
      if (i >= kSx && i <= kSz) x *= 2.0;
      if (i == kYaw) x *= 180.0 / M_PI;
      vals[i].push_back(x);
    }
  }
  // Yaw: circular mean, and the mode of a 16-bin histogram centred on 0, 22.5, ... degrees.
  double sx = 0, sz = 0;
  std::array<int, 16> yaw_bins{};
  for (double d : vals[kYaw]) {
    sx += std::sin(d * M_PI / 180.0);
    sz += std::cos(d * M_PI / 180.0);
    const int bin = static_cast<int>(std::lround(d / 22.5)) & 15;
    yaw_bins[static_cast<size_t>(bin)] += 1;
  }
  const double yaw_circ_mean = std::atan2(sx, sz) * 180.0 / M_PI;
  const size_t yaw_mode_bin =
      static_cast<size_t>(std::max_element(yaw_bins.begin(), yaw_bins.end()) - yaw_bins.begin());
  double yaw_mode = static_cast<double>(yaw_mode_bin) * 22.5;
  if (yaw_mode > 180.0) yaw_mode -= 360.0;
  const double yaw_mode_share =
      objs.empty() ? 0.0 : yaw_bins[yaw_mode_bin] / static_cast<double>(objs.size());

  // The most likely completions (by the query object's pseudo-log-likelihood).
  std::vector<size_t> order(layouts.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t x, size_t y) { return scores[x] > scores[y]; });
  const size_t n_best = std::min<size_t>(static_cast<size_t>(std::max(0, a.write)), order.size());
  std::vector<std::string> written;
  if (!a.out.empty() && n_best > 0) {
    FileBatch batch(a.out);  // all the completions or none
    RenderOptions ro;
    ro.size = a.png_size;
    ro.labels = true;
    ro.legend = true;
    for (size_t r = 0; r < n_best; ++r) {
      Layout l = layouts[order[r]];
      l.scene_id = scene.scene_id;
      l.floor.centroid = scene.floor.centroid;
      const std::string base = "query_best_" + std::to_string(r);
      write_scene_json(batch.stage(base + ".json"), l);
      render_png(l, batch.stage(base + ".png"), ro);
      written.push_back((fs::path(a.out) / (base + ".json")).string());
    }
    batch.commit();
  }

  if (a.json) {
    Json j;
    Json jq = Json::parse(condition_to_json(LayoutCondition{"", 0, {q}}))["objects"][0];
    j["query"] = jq;
    j["scene_objects"] = scene.objects.size();
    if (!q.label) {
      Json jp = Json::array();
      for (size_t i = 0; i < probs.size() && static_cast<int>(i) < a.top; ++i) {
        jp.push_back({{"class", probs[i].label}, {"probability", probs[i].probability}});
      }
      j["class_probabilities"] = jp;
    }
    j["samples"] = objs.size();
    Json jc = Json::array();
    for (const auto& [c, n] : sampled_classes) jc.push_back({{"class", c}, {"count", n}});
    j["sampled_classes"] = jc;
    Json ja = Json::object();
    for (size_t i = 0; i < kNumAttrs; ++i) {
      Json s = {{"fixed", q.values[i].has_value()},
                {"mean", mean_of(vals[i])},
                {"median", quantile(vals[i], 0.5)},
                {"p10", quantile(vals[i], 0.1)},
                {"p90", quantile(vals[i], 0.9)}};
      if (i == kYaw) {
        s["circular_mean"] = yaw_circ_mean;
        s["mode"] = yaw_mode;
        s["mode_share"] = yaw_mode_share;
      }
      ja[kNames[i]] = s;
    }
    j["attributes"] = ja;
    Json jb = Json::array();
    for (size_t r = 0;
         r < std::min<size_t>(order.size(), static_cast<size_t>(std::max(a.write, a.top))); ++r) {
      const Object& o = objs[order[r]];
      Json e = {{"class", o.label},
                {"position", {o.position.x, o.position.y, o.position.z}},
                {"size", {2 * o.half_size.x, 2 * o.half_size.y, 2 * o.half_size.z}},
                {"yaw", o.yaw},
                {"log_likelihood", scores[order[r]]}};
      if (r < written.size()) e["path"] = written[r];
      jb.push_back(e);
    }
    j["best"] = jb;
    j["seconds"] = seconds;
    std::cout << j.dump(2) << "\n";
    return 0;
  }

  std::cout << fmt::format("query: object {} of {} added to {} ({})\n", qi, qi + 1, a.scene,
                           q.label ? "class " + *q.label + " fixed" : std::string("class open"));
  if (!q.label) {
    std::cout << "\nclass probabilities (top "
              << std::min<size_t>(static_cast<size_t>(a.top), probs.size()) << ")\n";
    for (size_t i = 0; i < probs.size() && static_cast<int>(i) < a.top; ++i) {
      std::cout << fmt::format("  {:<20} {:6.2f} %\n", probs[i].label,
                               100.0 * probs[i].probability);
    }
  }
  std::cout << fmt::format("\n{} sampled completions ({} refresh, seed {}):\n", objs.size(),
                           a.sampling.refresh, a.sampling.seed);
  if (!q.label) {
    std::cout << "  sampled classes: ";
    for (size_t i = 0; i < sampled_classes.size(); ++i) {
      std::cout << (i ? ", " : "") << sampled_classes[i].first << " " << sampled_classes[i].second;
    }
    std::cout << "\n";
  }
  std::cout << fmt::format("  {:<12} {:>9} {:>9} {:>9} {:>9}\n", "attribute", "mean", "median",
                           "p10", "p90");
  for (size_t i = 0; i < kNumAttrs; ++i) {
    if (q.values[i]) {
      double v = *q.values[i];
      if (i >= kSx && i <= kSz) v *= 2.0;
      if (i == kYaw) v *= 180.0 / M_PI;
      std::cout << fmt::format("  {:<12} {:>9.3f} (fixed)\n", kNames[i], v);
      continue;
    }
    std::cout << fmt::format("  {:<12} {:>9.3f} {:>9.3f} {:>9.3f} {:>9.3f}\n", kNames[i],
                             i == kYaw ? yaw_circ_mean : mean_of(vals[i]), quantile(vals[i], 0.5),
                             quantile(vals[i], 0.1), quantile(vals[i], 0.9));
  }
  if (!q.values[kYaw]) {
    std::cout << fmt::format(
        "  yaw mode {:.1f} deg ({:.0f} % of samples within 11.25 deg; mean is circular)\n",
        yaw_mode, 100.0 * yaw_mode_share);
  }
  std::cout << "\nmost likely completions (pseudo-log-likelihood of the object, nats):\n";
  std::cout << fmt::format("  {:>4} {:<16} {:>17} {:>20} {:>7} {:>8}\n", "rank", "class",
                           "position x,z", "size x,y,z", "yaw", "loglik");
  for (size_t r = 0;
       r < order.size() && static_cast<int>(r) < std::max(a.top, static_cast<int>(n_best)); ++r) {
    const Object& o = objs[order[r]];
    std::cout << fmt::format(
        "  {:>4} {:<16} {:>8.2f},{:>8.2f} {:>6.2f},{:>6.2f},{:>6.2f} {:>7.1f} {:>8.2f}{}\n", r,
        o.label, o.position.x, o.position.z, 2 * o.half_size.x, 2 * o.half_size.y,
        2 * o.half_size.z, o.yaw * 180.0 / M_PI, scores[order[r]],
        r < written.size() ? "  " + written[r] : "");
  }
  spdlog::info("{} samples in {:.2f} s ({} encoder, {} decoder passes)", objs.size(), seconds,
               st.encoder_runs, st.decoder_runs);
  return 0;
}

// ---------------------------------------------------------------------------------
// Heatmap (computed by sample/query.h class_heatmap, drawn by render/heatmap.h).

// The options of --heatmap, checked before any model work.
void check_heatmap_options(const QueryArgs& a) {
  if (!a.position.empty())
    throw InputError("--heatmap: the position is what the heatmap varies; drop --position");
  if (!a.label.empty())
    throw InputError("--heatmap: the class is what the heatmap shows; drop --class");
  if (a.out.empty()) throw InputError("--heatmap needs --out FILE.png");
  if (a.grid < 4 || a.grid > 256)
    throw InputError("--grid must be in [4, 256], got " + std::to_string(a.grid));
  if (a.chunk < 1 || a.chunk > 65536) throw InputError("--chunk must be in [1, 65536]");
}

int run_heatmap(const QueryArgs& a, const Layout& scene, ModelSession& session) {
  Sampler& sampler = *session.sampler;
  const Tokenizer& tok = sampler.tokenizer();
  int class_id = -1;
  if (a.heatmap != "argmax") {
    const auto it = std::find(tok.object_types.begin(), tok.object_types.end(), a.heatmap);
    if (it == tok.object_types.end()) {
      std::string known;
      for (const auto& t : tok.object_types) known += (known.empty() ? "" : ", ") + t;
      throw InputError("--heatmap: unknown class '" + a.heatmap +
                       "' (use argmax or one of: " + known + ")");
    }
    class_id = static_cast<int>(it - tok.object_types.begin());
  }
  const ObjectCondition extra = query_object(a, tok);  // --size / --yaw may narrow the query

  const auto t0 = std::chrono::steady_clock::now();
  HeatmapOptions opts;
  opts.grid = a.grid;
  opts.chunk = a.chunk;
  const HeatmapGrid g = class_heatmap(sampler, scene, extra, opts);
  if (g.out_of_range > 0)
    spdlog::warn("{} floor points outside the model's position range skipped", g.out_of_range);
  const std::vector<HeatCell>& cells = g.cells;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  double pmax = 0, psum = 0, pmin = 1;
  size_t best = 0;
  for (size_t i = 0; i < cells.size(); ++i) {
    if (class_id < 0) break;
    const double p = cells[i].p[static_cast<size_t>(class_id)];
    psum += p;
    pmin = std::min(pmin, p);
    if (p > pmax) {
      pmax = p;
      best = i;
    }
  }
  const float side = session.model.meta.room_side > 0
                         ? session.model.meta.room_side
                         : room_type(session.model.meta.room_type).room_side;
  const Image img = render_heatmap(scene, g, class_id, a.png_size, side);
  if (fs::path(a.out).has_parent_path()) fs::create_directories(fs::path(a.out).parent_path());
  write_png(img, a.out);
  spdlog::info("{} grid points ({}x{}, cell {:.3f} m) in {:.2f} s ({:.2f} ms per point)",
               cells.size(), g.nx, g.nz, g.cell, seconds,
               1000.0 * seconds / static_cast<double>(cells.size()));

  std::map<size_t, int> argmax_counts;
  for (const auto& hc : cells) argmax_counts[hc.argmax] += 1;
  if (a.json) {
    Json j;
    j["mode"] = class_id < 0 ? "argmax" : "class";
    if (class_id >= 0) j["class"] = a.heatmap;
    j["grid"] = a.grid;
    j["cell"] = g.cell;
    j["png"] = a.out;
    Json pts = Json::array();
    for (const auto& hc : cells) {
      Json p = {{"x", hc.x}, {"z", hc.z}};
      if (class_id >= 0) {
        p["p"] = hc.p[static_cast<size_t>(class_id)];
      } else {
        p["class"] = tok.object_types[hc.argmax];
        p["p"] = hc.p[hc.argmax];
      }
      pts.push_back(p);
    }
    j["points"] = pts;
    j["seconds"] = seconds;
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << a.out << ": " << cells.size() << " floor points, cell "
            << fmt::format("{:.3f}", g.cell) << " m\n";
  if (class_id >= 0) {
    std::cout << fmt::format(
        "p({} | x, z): max {:.4f} at ({:.2f}, {:.2f}), min {:.4f}, mean over the floor {:.4f}\n",
        a.heatmap, pmax, cells[best].x, cells[best].z, pmin,
        psum / static_cast<double>(cells.size()));
    std::vector<size_t> order(cells.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) {
      return cells[x].p[static_cast<size_t>(class_id)] > cells[y].p[static_cast<size_t>(class_id)];
    });
    std::cout << fmt::format("  {:>8} {:>8} {:>8}\n", "x", "z", "p");
    for (size_t r = 0; r < order.size() && static_cast<int>(r) < a.top; ++r) {
      const HeatCell& hc = cells[order[r]];
      std::cout << fmt::format("  {:>8.2f} {:>8.2f} {:>8.4f}\n", hc.x, hc.z,
                               hc.p[static_cast<size_t>(class_id)]);
    }
  } else {
    std::vector<std::pair<size_t, int>> entries(argmax_counts.begin(), argmax_counts.end());
    std::sort(entries.begin(), entries.end(),
              [](const auto& x, const auto& y) { return x.second > y.second; });
    std::cout << "most likely class per cell:\n";
    for (const auto& [cls, n] : entries) {
      std::cout << fmt::format("  {:<20} {:5d} cells ({:.1f} %)\n", tok.object_types[cls], n,
                               100.0 * n / static_cast<double>(cells.size()));
    }
  }
  return 0;
}

COFS_COMMAND(
    "query", "Object queries: what the model predicts for a partial object added to a scene",
    [](CLI::App& app) {
      auto a = std::make_shared<QueryArgs>();
      cli::add_model_options(app, a->model);
      cli::add_sampling_options(app, a->sampling);
      app.add_option("--scene", a->scene,
                     "scene JSON (its objects are kept; the query object is added last)")
          ->required();
      app.add_option(
          "--position", a->position,
          "query position x,z or x,y,z in metres (_ = free), relative to the floor centroid");
      app.add_option("--class", a->label, "query class (fixed)");
      app.add_option("--size", a->size, "query size sx,sy,sz: full extents in metres (_ = free)");
      app.add_option("--yaw", a->yaw, "query yaw, radians");
      app.add_option("--yaw-deg", a->yaw_deg, "query yaw, degrees");
      app.add_option("--top", a->top, "rows of the class / completion tables")
          ->capture_default_str();
      app.add_option("--samples", a->samples,
                     "completions to sample for the size/yaw/position statistics")
          ->capture_default_str();
      app.add_option("--write", a->write, "most likely completions to write to --out")
          ->capture_default_str();
      app.add_option("--heatmap", a->heatmap,
                     "CLASS or argmax: p(class | x, z) over a grid of floor points");
      app.add_option("--grid", a->grid, "heatmap cells along the longer floor side")
          ->capture_default_str();
      app.add_option("--chunk", a->chunk, "heatmap points per batched model call")
          ->capture_default_str();
      app.add_option("--out", a->out,
                     "point query: folder for the best completions (JSON + PNG); heatmap: the PNG");
      app.add_option("--png-size", a->png_size, "PNG size in pixels")->capture_default_str();
      app.add_flag("--json", a->json, "machine-readable output on stdout");
      return [a]() {
        if (a->top < 1 || a->top > 1000)
          throw InputError("--top must be in [1, 1000], got " + std::to_string(a->top));
        if (a->samples < 1 || a->samples > 4096) {
          throw InputError("--samples must be in [1, 4096], got " + std::to_string(a->samples));
        }
        if (a->write < 0 || a->write > a->samples)
          throw InputError("--write must be in [0, --samples]");
        check_render_size(a->png_size, "--png-size");
        if (!a->heatmap.empty()) check_heatmap_options(*a);
        if (a->heatmap.empty() &&
            !a->out.empty()) {  // --out must be writable before any model work
          try {
            FileBatch probe(a->out);
          } catch (const InputError& e) {
            rethrow_with_context("--out", e);
          }
        }
        const Layout scene = read_scene_json(a->scene);
        if (scene.floor.empty()) throw InputError(a->scene + ": the scene has no floor plan");
        if (a->model.room_type.empty() && a->model.model.empty())
          a->model.room_type = scene.room_type;
        auto session = cli::open_model(a->model);
        if (static_cast<int>(scene.objects.size()) + 1 > session->model.meta.config.max_objects) {
          throw InputError(
              a->scene + ": the scene has " + std::to_string(scene.objects.size()) +
              " objects; with the query object that is more than the model's maximum of " +
              std::to_string(session->model.meta.config.max_objects));
        }
        return a->heatmap.empty() ? run_point_query(*a, scene, *session)
                                  : run_heatmap(*a, scene, *session);
      };
    });

}  // namespace
