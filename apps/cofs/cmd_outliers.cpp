// `cofs outliers` (paper, "Outlier Detection"): the pseudo-log-likelihood of every object
// of a scene (each token masked in turn, one batched pass: Sampler::object_scores),
// ranked lowest first; `--fix` resamples the least likely object, all of it or only the
// chosen attributes, conditioned on the rest (sample/outliers.h: fix_worst_object, with
// the supplement's "sampling trick": the sampler copies the kept prefix and only decodes
// the masked tokens).
//
// `cofs score`: the exact negative log-likelihood of a whole layout (objects in the
// given order) under the refresh-token sampler (Sampler::layout_nll).
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>

#include "command.h"
#include "core/error.h"
#include "layout/scene_json.h"
#include "render/render.h"
#include "sample/outliers.h"
#include "sampling_cli.h"

namespace {

using namespace cofs;
namespace fs = std::filesystem;
using Json = nlohmann::json;

const char* const kTokenNames[8] = {"class", "tx", "ty", "tz", "sx", "sy", "sz", "yaw"};

Json score_json(const ObjectScore& s, const Layout& l) {
  const Object& o = l.objects[static_cast<size_t>(s.index)];
  Json t = Json::object();
  for (size_t r = 0; r < 8; ++r) t[kTokenNames[r]] = s.token_log_likelihood[r];
  return {
      {"index", s.index}, {"class", o.label}, {"log_likelihood", s.log_likelihood}, {"tokens", t}};
}

// An object of the --fix report and its pseudo-log-likelihood.
Json object_json(const Object& o, double log_likelihood) {
  return {{"class", o.label},
          {"position", {o.position.x, o.position.y, o.position.z}},
          {"half_size", {o.half_size.x, o.half_size.y, o.half_size.z}},
          {"yaw", o.yaw},
          {"log_likelihood", log_likelihood}};
}

std::string object_line(const Object& o, double log_likelihood) {
  return fmt::format(
      "{:<16} position {:.2f},{:.2f},{:.2f}  size {:.2f},{:.2f},{:.2f}  yaw {:.1f} deg  loglik "
      "{:.2f}",
      o.label, o.position.x, o.position.y, o.position.z, 2 * o.half_size.x, 2 * o.half_size.y,
      2 * o.half_size.z, o.yaw * 180.0 / M_PI, log_likelihood);
}

void print_table(const std::vector<ObjectScore>& r, const Layout& l, int top) {
  std::cout << fmt::format("  {:>4} {:>5} {:<18} {:>9} {:>8} {:>9} {:>8} {:>8}\n", "rank", "index",
                           "class", "loglik", "class", "position", "size", "yaw");
  for (size_t i = 0; i < r.size() && static_cast<int>(i) < top; ++i) {
    const auto g = score_groups(r[i]);
    std::cout << fmt::format("  {:>4} {:>5} {:<18} {:>9.2f} {:>8.2f} {:>9.2f} {:>8.2f} {:>8.2f}\n",
                             i, r[i].index, l.objects[static_cast<size_t>(r[i].index)].label,
                             r[i].log_likelihood, g[0], g[1], g[2], g[3]);
  }
}

struct OutlierArgs {
  cli::ModelArgs model;
  cli::SamplingArgs sampling;
  std::string scene, fix_attributes = "all", out;
  int top = 5, candidates = 8, png_size = 768;
  bool fix = false, json = false;
};

COFS_COMMAND(
    "outliers", "Rank a scene's objects by likelihood (lowest first); --fix resamples the worst",
    [](CLI::App& app) {
      auto a = std::make_shared<OutlierArgs>();
      cli::add_model_options(app, a->model);
      cli::add_sampling_options(app, a->sampling);
      app.add_option("--scene", a->scene, "scene JSON")->required();
      app.add_option("--top", a->top, "rows of the ranking")->capture_default_str();
      app.add_flag("--fix", a->fix, "resample the least likely object conditioned on the rest");
      app.add_option(
             "--fix-attributes", a->fix_attributes,
             "what --fix resamples: all, or any of class,position,size,yaw (the rest is kept)")
          ->capture_default_str();
      app.add_option("--candidates", a->candidates,
                     "--fix samples this many candidates (one batch) and keeps the most likely")
          ->capture_default_str();
      app.add_option("--out", a->out, "folder for the fixed scene (fixed.json, fixed.png)");
      app.add_option("--png-size", a->png_size, "PNG size in pixels")->capture_default_str();
      app.add_flag("--json", a->json, "machine-readable output on stdout");
      return [a]() {
        if (a->top < 1) throw InputError("--top must be >= 1, got " + std::to_string(a->top));
        if (a->candidates < 1 || a->candidates > 1024) {
          throw InputError("--candidates must be in [1, 1024], got " +
                           std::to_string(a->candidates));
        }
        const TokenMask free = parse_token_mask(a->fix_attributes, "--fix-attributes");
        if (!a->fix && !a->out.empty())
          throw InputError("--out is where --fix writes the fixed scene: add --fix");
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
        if (a->model.room_type.empty() && a->model.model.empty())
          a->model.room_type = scene.room_type;
        auto session = cli::open_model(a->model);
        Sampler& sampler = *session->sampler;
        const auto t0 = std::chrono::steady_clock::now();
        const std::vector<ObjectScore> scores = rank_scores(sampler.object_scores(scene));
        const double score_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        spdlog::info("{} objects scored in {:.2f} s ({} masked sequences)", scene.objects.size(),
                     score_s, 8 * scene.objects.size());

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

        // --fix: the worst object resampled, conditioned on every other one.
        const OutlierFix fx = fix_worst_object(sampler, scene, scores, free, a->candidates,
                                               cli::sampling_config(a->sampling));
        std::string json_path;
        if (batch) {
          json_path = (fs::path(a->out) / "fixed.json").string();
          write_scene_json(batch->stage("fixed.json"), fx.fixed);
          RenderOptions ro;
          ro.size = a->png_size;
          ro.labels = true;
          ro.legend = true;
          render_png(fx.fixed, batch->stage("fixed.png"), ro);
          batch->commit();
        }
        Json after = object_json(fx.after, fx.after_log_likelihood);
        after["rank"] = fx.after_rank;
        j["fix"] = {{"index", fx.index},
                    {"attributes", a->fix_attributes},
                    {"before", object_json(fx.before, fx.before_log_likelihood)},
                    {"after", after},
                    {"scene_log_likelihood_before", fx.scene_before},
                    {"scene_log_likelihood_after", fx.scene_after},
                    {"candidates", a->candidates},
                    {"sampling_seconds", fx.stats.seconds}};
        if (!json_path.empty()) j["fix"]["path"] = json_path;
        if (a->json) {
          std::cout << j.dump(2) << "\n";
          return 0;
        }
        std::cout << fmt::format(
            "\nfix: object {} ({}) resampled [{}], best of {} candidates ({:.2f} s, {} decoder "
            "passes)\n",
            fx.index, fx.before.label, a->fix_attributes, a->candidates, fx.stats.seconds,
            fx.stats.decoder_runs);
        std::cout << "  before: " << object_line(fx.before, fx.before_log_likelihood) << "\n";
        std::cout << "  after:  " << object_line(fx.after, fx.after_log_likelihood)
                  << fmt::format(" (rank {} of {})\n", fx.after_rank, fx.ranked_after.size());
        std::cout << fmt::format("  scene pseudo-log-likelihood: {:.2f} -> {:.2f}\n",
                                 fx.scene_before, fx.scene_after);
        if (!json_path.empty()) std::cout << "  wrote " << json_path << " (+ fixed.png)\n";
        std::cout << "\nafter the fix:\n";
        print_table(fx.ranked_after, fx.fixed, a->top);
        return 0;
      };
    });

struct ScoreArgs {
  cli::ModelArgs model;
  std::string scene;
  bool json = false;
};

COFS_COMMAND("score", "Negative log-likelihood of a whole layout under the model",
             [](CLI::App& app) {
               auto a = std::make_shared<ScoreArgs>();
               cli::add_model_options(app, a->model);
               app.add_option("--scene", a->scene, "scene JSON (objects scored in the order given)")
                   ->required();
               app.add_flag("--json", a->json, "machine-readable output on stdout");
               return [a]() {
                 const Layout scene = read_scene_json(a->scene);
                 if (scene.floor.empty())
                   throw InputError(a->scene + ": the scene has no floor plan");
                 if (scene.objects.empty())
                   throw InputError(a->scene + ": the scene has no objects");
                 if (a->model.room_type.empty() && a->model.model.empty())
                   a->model.room_type = scene.room_type;
                 auto session = cli::open_model(a->model);
                 const auto t0 = std::chrono::steady_clock::now();
                 const auto [nll, tokens] = session->sampler->layout_nll(scene);
                 const double seconds =
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                 if (a->json) {
                   Json j = {{"scene", a->scene},
                             {"objects", scene.objects.size()},
                             {"tokens", tokens},
                             {"nll", nll},
                             {"nll_per_token", nll / static_cast<double>(tokens)},
                             {"model", session->path},
                             {"seconds", seconds}};
                   std::cout << j.dump(2) << "\n";
                   return 0;
                 }
                 std::cout << fmt::format(
                     "{}: NLL {:.3f} nats over {} tokens ({} objects), {:.4f} per token\n",
                     a->scene, nll, tokens, scene.objects.size(),
                     nll / static_cast<double>(tokens));
                 spdlog::info("scored in {:.2f} s", seconds);
                 return 0;
               };
             });

}  // namespace
