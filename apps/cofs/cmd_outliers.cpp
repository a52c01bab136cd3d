// `cofs outliers` (paper, "Outlier Detection"): the pseudo-log-likelihood of every object
// of a scene (each token masked in turn, one batched pass: Sampler::object_scores),
// ranked lowest first; `--fix` resamples the least likely object, all of it or only the
// chosen attributes, conditioned on the rest. The resampled object goes LAST in the
// request's condition and every other object is complete (the supplement's "sampling
// trick"): the sampler copies the prefix and only decodes the masked tokens.
//
// `cofs score`: the exact negative log-likelihood of a whole layout (objects in the
// given order) under the refresh-token sampler (Sampler::layout_nll).
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>

#include "command.h"
#include "core/error.h"
#include "layout/condition.h"
#include "layout/scene_json.h"
#include "render/render.h"
#include "sampling_cli.h"

namespace {

using namespace cofs;
namespace fs = std::filesystem;
using Json = nlohmann::json;

const char* const kTokenNames[8] = {"class", "tx", "ty", "tz", "sx", "sy", "sz", "yaw"};

// Token groups of the report: class, position (tx ty tz), size (sx sy sz), yaw.
std::array<double, 4> groups(const ObjectScore& s) {
  const auto& t = s.token_log_likelihood;
  return {t[0], t[1] + t[2] + t[3], t[4] + t[5] + t[6], t[7]};
}

// "class,position,size,yaw" (any subset) -> which of the 8 tokens are resampled.
std::array<bool, 8> parse_fix_attributes(const std::string& text) {
  std::array<bool, 8> free{};
  std::stringstream ss(text);
  std::string item;
  bool any = false;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (item == "class") {
      free[0] = true;
    } else if (item == "position") {
      free[1] = free[2] = free[3] = true;
    } else if (item == "size") {
      free[4] = free[5] = free[6] = true;
    } else if (item == "yaw") {
      free[7] = true;
    } else if (item == "all") {
      free.fill(true);
    } else {
      throw InputError("--fix-attributes: unknown attribute '" + item + "' (use class, position, size, yaw, all)");
    }
    any = true;
  }
  if (!any) throw InputError("--fix-attributes: give at least one of class, position, size, yaw");
  return free;
}

std::vector<ObjectScore> ranked(std::vector<ObjectScore> s) {
  std::stable_sort(s.begin(), s.end(), [](const auto& a, const auto& b) { return a.log_likelihood < b.log_likelihood; });
  return s;
}

Json score_json(const ObjectScore& s, const Layout& l) {
  const Object& o = l.objects[static_cast<size_t>(s.index)];
  Json t = Json::object();
  for (size_t r = 0; r < 8; ++r) t[kTokenNames[r]] = s.token_log_likelihood[r];
  return {{"index", s.index}, {"class", o.label}, {"log_likelihood", s.log_likelihood}, {"tokens", t}};
}

void print_table(const std::vector<ObjectScore>& r, const Layout& l, int top) {
  std::cout << fmt::format("  {:>4} {:>5} {:<18} {:>9} {:>8} {:>9} {:>8} {:>8}\n", "rank", "index", "class", "loglik",
                           "class", "position", "size", "yaw");
  for (size_t i = 0; i < r.size() && static_cast<int>(i) < top; ++i) {
    const auto g = groups(r[i]);
    std::cout << fmt::format("  {:>4} {:>5} {:<18} {:>9.2f} {:>8.2f} {:>9.2f} {:>8.2f} {:>8.2f}\n", i, r[i].index,
                             l.objects[static_cast<size_t>(r[i].index)].label, r[i].log_likelihood, g[0], g[1], g[2],
                             g[3]);
  }
}

struct OutlierArgs {
  cli::ModelArgs model;
  cli::SamplingArgs sampling;
  std::string scene, fix_attributes = "all", out;
  int top = 5, candidates = 8, png_size = 768;
  bool fix = false, json = false;
};

COFS_COMMAND("outliers", "Rank a scene's objects by likelihood (lowest first); --fix resamples the worst", [](CLI::App& app) {
  auto a = std::make_shared<OutlierArgs>();
  cli::add_model_options(app, a->model);
  cli::add_sampling_options(app, a->sampling);
  app.add_option("--scene", a->scene, "scene JSON")->required();
  app.add_option("--top", a->top, "rows of the ranking")->capture_default_str();
  app.add_flag("--fix", a->fix, "resample the least likely object conditioned on the rest");
  app.add_option("--fix-attributes", a->fix_attributes,
                 "what --fix resamples: all, or any of class,position,size,yaw (the rest is kept)")
      ->capture_default_str();
  app.add_option("--candidates", a->candidates, "--fix samples this many candidates (one batch) and keeps the most likely")
      ->capture_default_str();
  app.add_option("--out", a->out, "folder for the fixed scene (fixed.json, fixed.png)");
  app.add_option("--png-size", a->png_size, "PNG size in pixels")->capture_default_str();
  app.add_flag("--json", a->json, "machine-readable output on stdout");
  return [a]() {
    if (a->top < 1) throw InputError("--top must be >= 1, got " + std::to_string(a->top));
    if (a->candidates < 1 || a->candidates > 1024) {
      throw InputError("--candidates must be in [1, 1024], got " + std::to_string(a->candidates));
    }
    const std::array<bool, 8> free = parse_fix_attributes(a->fix_attributes);
    if (!a->fix && !a->out.empty()) throw InputError("--out is where --fix writes the fixed scene: add --fix");
    check_render_size(a->png_size, "--png-size");
    std::unique_ptr<FileBatch> batch;  // opened before any model work: --out must be writable
    if (!a->out.empty()) {
      try {
        batch = std::make_unique<FileBatch>(a->out);
      } catch (const InputError& e) {
        rethrow_with_context("--out", e);
      }
    }
    const Layout scene = read_scene_json(a->scene);
    if (scene.floor.empty()) throw InputError(a->scene + ": the scene has no floor plan");
    if (scene.objects.empty()) throw InputError(a->scene + ": the scene has no objects");
    if (a->model.room_type.empty() && a->model.model.empty()) a->model.room_type = scene.room_type;
    auto session = cli::open_model(a->model);
    Sampler& sampler = *session->sampler;
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<ObjectScore> scores = ranked(sampler.object_scores(scene));
    const double score_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spdlog::info("{} objects scored in {:.2f} s ({} masked sequences)", scene.objects.size(), score_s,
                 8 * scene.objects.size());

    Json j;
    j["scene"] = a->scene;
    Json js = Json::array();
    for (const auto& s : scores) js.push_back(score_json(s, scene));
    j["objects"] = js;
    if (!a->json) {
      std::cout << a->scene << ": " << scene.objects.size()
                << " objects, pseudo-log-likelihood per object (nats, lowest first)\n";
      print_table(scores, scene, a->top);
    }
    if (!a->fix) {
      if (a->json) std::cout << j.dump(2) << "\n";
      return 0;
    }

    // --fix: the worst object last, its kept attributes fixed, every other object complete.
    const int w = scores.front().index;
    const size_t k = scene.objects.size();
    SampleRequest r;
    r.floor = scene.floor;
    for (size_t i = 0; i < k; ++i) {
      if (static_cast<int>(i) != w) r.condition.objects.push_back(ObjectCondition::from_object(scene.objects[i]));
    }
    ObjectCondition masked = ObjectCondition::from_object(scene.objects[static_cast<size_t>(w)]);
    if (free[0]) masked.label.reset();
    for (size_t t = 1; t < 8; ++t) {
      if (free[t]) masked.values[t - 1].reset();
    }
    r.condition.objects.push_back(masked);
    r.n_objects = static_cast<int>(k);
    std::vector<SampleRequest> reqs(static_cast<size_t>(a->candidates), r);
    SampleStats st;
    const auto layouts = sampler.sample(reqs, cli::sampling_config(a->sampling), &st);
    // Keep the candidate whose resampled object is most likely, put back at its index.
    double best_ll = -1e300;
    Layout fixed;
    for (const auto& l : layouts) {
      const double ll = sampler.object_scores(l, {static_cast<int>(k - 1)}).front().log_likelihood;
      if (ll > best_ll) {
        best_ll = ll;
        fixed = l;
      }
    }
    Object moved = fixed.objects.back();
    fixed.objects.pop_back();
    fixed.objects.insert(fixed.objects.begin() + w, moved);
    fixed.scene_id = scene.scene_id;
    fixed.floor.centroid = scene.floor.centroid;
    const std::vector<ObjectScore> after = ranked(sampler.object_scores(fixed));
    double before_total = 0, after_total = 0, new_ll = 0;
    int new_rank = 0;
    for (const auto& s : scores) before_total += s.log_likelihood;
    for (size_t i = 0; i < after.size(); ++i) {
      after_total += after[i].log_likelihood;
      if (after[i].index == w) {
        new_ll = after[i].log_likelihood;
        new_rank = static_cast<int>(i);
      }
    }
    std::string json_path;
    if (batch) {
      json_path = (fs::path(a->out) / "fixed.json").string();
      write_scene_json(batch->stage("fixed.json"), fixed);
      RenderOptions ro;
      ro.size = a->png_size;
      ro.labels = true;
      ro.legend = true;
      render_png(fixed, batch->stage("fixed.png"), ro);
      batch->commit();
    }
    const Object& o0 = scene.objects[static_cast<size_t>(w)];
    j["fix"] = {{"index", w},
                {"attributes", a->fix_attributes},
                {"before", {{"class", o0.label},
                            {"position", {o0.position.x, o0.position.y, o0.position.z}},
                            {"half_size", {o0.half_size.x, o0.half_size.y, o0.half_size.z}},
                            {"yaw", o0.yaw},
                            {"log_likelihood", scores.front().log_likelihood}}},
                {"after", {{"class", moved.label},
                           {"position", {moved.position.x, moved.position.y, moved.position.z}},
                           {"half_size", {moved.half_size.x, moved.half_size.y, moved.half_size.z}},
                           {"yaw", moved.yaw},
                           {"log_likelihood", new_ll},
                           {"rank", new_rank}}},
                {"scene_log_likelihood_before", before_total},
                {"scene_log_likelihood_after", after_total},
                {"candidates", a->candidates},
                {"sampling_seconds", st.seconds}};
    if (!json_path.empty()) j["fix"]["path"] = json_path;
    if (a->json) {
      std::cout << j.dump(2) << "\n";
      return 0;
    }
    std::cout << fmt::format(
        "\nfix: object {} ({}) resampled [{}], best of {} candidates ({:.2f} s, {} decoder passes)\n", w, o0.label,
        a->fix_attributes, a->candidates, st.seconds, st.decoder_runs);
    std::cout << fmt::format("  before: {:<16} position {:.2f},{:.2f},{:.2f}  size {:.2f},{:.2f},{:.2f}  yaw {:.1f} deg  loglik {:.2f}\n",
                             o0.label, o0.position.x, o0.position.y, o0.position.z, 2 * o0.half_size.x,
                             2 * o0.half_size.y, 2 * o0.half_size.z, o0.yaw * 180.0 / M_PI,
                             scores.front().log_likelihood);
    std::cout << fmt::format("  after:  {:<16} position {:.2f},{:.2f},{:.2f}  size {:.2f},{:.2f},{:.2f}  yaw {:.1f} deg  loglik {:.2f} (rank {} of {})\n",
                             moved.label, moved.position.x, moved.position.y, moved.position.z, 2 * moved.half_size.x,
                             2 * moved.half_size.y, 2 * moved.half_size.z, moved.yaw * 180.0 / M_PI, new_ll, new_rank,
                             after.size());
    std::cout << fmt::format("  scene pseudo-log-likelihood: {:.2f} -> {:.2f}\n", before_total, after_total);
    if (!json_path.empty()) std::cout << "  wrote " << json_path << " (+ fixed.png)\n";
    std::cout << "\nafter the fix:\n";
    print_table(after, fixed, a->top);
    return 0;
  };
});

struct ScoreArgs {
  cli::ModelArgs model;
  std::string scene;
  bool json = false;
};

COFS_COMMAND("score", "Negative log-likelihood of a whole layout under the model", [](CLI::App& app) {
  auto a = std::make_shared<ScoreArgs>();
  cli::add_model_options(app, a->model);
  app.add_option("--scene", a->scene, "scene JSON (objects scored in the order given)")->required();
  app.add_flag("--json", a->json, "machine-readable output on stdout");
  return [a]() {
    const Layout scene = read_scene_json(a->scene);
    if (scene.floor.empty()) throw InputError(a->scene + ": the scene has no floor plan");
    if (scene.objects.empty()) throw InputError(a->scene + ": the scene has no objects");
    if (a->model.room_type.empty() && a->model.model.empty()) a->model.room_type = scene.room_type;
    auto session = cli::open_model(a->model);
    const auto t0 = std::chrono::steady_clock::now();
    const auto [nll, tokens] = session->sampler->layout_nll(scene);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (a->json) {
      Json j = {{"scene", a->scene},     {"objects", scene.objects.size()}, {"tokens", tokens},
                {"nll", nll},            {"nll_per_token", nll / static_cast<double>(tokens)},
                {"model", session->path}, {"seconds", seconds}};
      std::cout << j.dump(2) << "\n";
      return 0;
    }
    std::cout << fmt::format("{}: NLL {:.3f} nats over {} tokens ({} objects), {:.4f} per token\n", a->scene, nll,
                             tokens, scene.objects.size(), nll / static_cast<double>(tokens));
    spdlog::info("scored in {:.2f} s", seconds);
    return 0;
  };
});

}  // namespace
