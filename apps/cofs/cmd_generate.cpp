// `cofs generate` (layouts for a floor plan, optionally under an attribute-level
// condition) and `cofs complete` (add objects to a scene, keeping the given ones).
#include <spdlog/spdlog.h>

#include <iostream>
#include <map>
#include <memory>

#include "command.h"
#include "core/error.h"
#include "core/file_io.h"
#include "core/progress.h"
#include "eval/report.h"
#include "layout/condition.h"
#include "layout/scene_json.h"
#include "render/render.h"
#include "sample/chunked.h"
#include "sampling_cli.h"

namespace {

using namespace cofs;

void report(const std::vector<Layout>& layouts, const std::vector<std::string>& paths,
            const SampleStats& st) {
  for (size_t i = 0; i < layouts.size(); ++i) {
    std::map<std::string, int> counts;
    for (const auto& o : layouts[i].objects) counts[o.label] += 1;
    std::string classes;
    for (const auto& [c, n] : counts)
      classes += (classes.empty() ? "" : ", ") + (n > 1 ? std::to_string(n) + " " : "") + c;
    std::cout << paths[i] << ": " << layouts[i].objects.size() << " objects (" << classes << ")\n";
  }
  spdlog::info(
      "{} layouts, {} objects in {:.2f} s ({:.1f} ms per layout; {} encoder and {} decoder passes)",
      st.layouts, st.objects, st.seconds, 1000.0 * st.seconds / std::max<int64_t>(1, st.layouts),
      st.encoder_runs, st.decoder_runs);
  std::string by_test;
  for (int t = 0; t < kGuardTests; ++t) {
    by_test += fmt::format("{}{} {}", t > 0 ? ", " : "", guard_test_name(static_cast<GuardTest>(t)),
                           st.retries_by_test[static_cast<size_t>(t)]);
  }
  spdlog::info(
      "plausibility guard: {} objects resampled (by the test failed: {}); after the last retry "
      "{} left out and {} kept though still failing a test (a collision, the floor, a height, a "
      "wall or another relation); {} layouts drawn again for having several key pieces; {} "
      "yaws turned onto the walls' directions; {} tables drawn for chair sets that had none; {} "
      "objects given another class after half the retries",
      st.retries, by_test, st.dropped, st.unresolved, st.redrawn, st.snapped, st.tables_added,
      st.classes_redrawn);
}

// The layouts of `reqs`, kDefaultSampleChunk requests per batched pass (time linear in
// their number, memory bounded), with a progress bar on stderr when that is more than one pass.
ChunkedSample sample_with_progress(Sampler& sampler, const std::vector<SampleRequest>& reqs,
                                   const SamplingConfig& cfg, const Shard& shard = {}) {
  if (reqs.size() <= static_cast<size_t>(kDefaultSampleChunk))
    return sample_in_chunks(sampler, reqs, cfg, kDefaultSampleChunk, {}, shard);
  Progress bar("sampling", shard.owned_items(reqs.size(), kDefaultSampleChunk));
  ChunkedSample s = sample_in_chunks(
      sampler, reqs, cfg, kDefaultSampleChunk, [&](int64_t done, int64_t) { bar.set(done); },
      shard);
  bar.finish();
  return s;
}

struct GenerateArgs {
  cli::ModelArgs model;
  cli::SamplingArgs sampling;
  cli::OutputArgs out;
  std::string floorplan, condition, grid, shard;
  int objects = 0, num = 1, floors = 1;
};

// A contact sheet of the layouts: one column per floor plan, `per_floor` rows.
void write_grid(const std::vector<Layout>& layouts, int per_floor, const std::string& path) {
  RenderOptions ro;
  ro.size = 256;
  std::vector<Image> images;
  images.reserve(layouts.size());
  for (const auto& l : layouts) images.push_back(render_image(l, ro));
  std::vector<std::vector<const Image*>> columns;
  std::vector<std::string> names, rows;
  for (size_t i = 0; i < images.size(); ++i) {
    const size_t c = i / static_cast<size_t>(per_floor);
    if (columns.size() <= c) {
      columns.emplace_back();
      names.push_back("floor " + std::to_string(c));
    }
    columns[c].push_back(&images[i]);
  }
  for (int r = 0; r < per_floor; ++r) rows.push_back("layout " + std::to_string(r));
  write_file_atomic(path, plot_render_grid_png(names, columns, rows));
  std::cout << path << ": grid of " << layouts.size() << " layouts\n";
}

COFS_COMMAND(
    "generate", "Generate layouts for a floor plan (optionally with a --condition file)",
    [](CLI::App& app) {
      auto a = std::make_shared<GenerateArgs>();
      cli::add_model_options(app, a->model);
      cli::add_sampling_options(app, a->sampling);
      cli::add_output_options(app, a->out, true);
      cli::add_furniture_options(app, a->out.furniture);
      app.add_option("--floorplan", a->floorplan,
                     "floor plan: scene JSON, ATISS room folder or boxes.npz "
                     "(default: a procedural floor of the room type)");
      CLI::Option* objects = app.add_option(
          "--objects", a->objects,
          "number of objects, >= 1 (left out: drawn from the training data's histogram)");
      app.add_option("--num", a->num, "number of layouts per floor plan (batches of 32 requests)")
          ->capture_default_str();
      app.add_option("--floors", a->floors,
                     "number of procedural floor plans (seeds --seed, --seed + 1, ...; not with "
                     "--floorplan)")
          ->capture_default_str();
      app.add_option("--grid", a->grid,
                     "also write a PNG contact sheet of all layouts (one column per floor plan)");
      app.add_option("--condition", a->condition,
                     "condition JSON: fixed classes/positions/sizes/yaws (docs/condition-json.md)");
      app.add_option(
          "--shard", a->shard,
          "I/N: only shard I of N (chunks of 32 layouts c with c mod N == I), named by their index "
          "in "
          "the whole run: N shards write disjoint files that together are the unsharded run");
      return [a, objects]() {
        const Shard shard = a->shard.empty() ? Shard{} : parse_shard(a->shard);
        if (!shard.whole() && !a->grid.empty())
          throw InputError("--grid needs the whole run: drop --shard");
        if (a->num < 1 || a->num > 4096)
          throw InputError("--num must be in [1, 4096], got " + std::to_string(a->num));
        if (objects->count() > 0 && a->objects < 1) {
          throw InputError("--objects must be >= 1, got " + std::to_string(a->objects) +
                           " (leave it out to draw the count from the training data)");
        }
        if (a->floors < 1 || a->floors > 256)
          throw InputError("--floors must be in [1, 256], got " + std::to_string(a->floors));
        if (a->floors > 1 && !a->floorplan.empty())
          throw InputError("--floors > 1 needs procedural floors: drop --floorplan");
        if (static_cast<int64_t>(a->floors) * a->num > 4096)
          throw InputError("--floors x --num must be at most 4096");
        const SamplingConfig cfg = cli::sampling_config(a->sampling);  // before any model work
        const auto furniture = cli::open_furniture(a->out.furniture);
        const auto batch = cli::open_output(a->out);
        LayoutCondition cond;
        if (!a->condition.empty()) {
          cond = read_condition_json(a->condition);
          if (a->model.room_type.empty() && a->model.model.empty())
            a->model.room_type = cond.room_type;
        }
        auto session = cli::open_model(a->model);
        std::vector<SampleRequest> reqs;
        for (int f = 0; f < a->floors; ++f) {
          const FloorPlan floor = cli::floor_for(a->floorplan, session->model.meta.room_type,
                                                 a->sampling.seed + static_cast<uint64_t>(f));
          for (int i = 0; i < a->num; ++i) {
            SampleRequest r;
            r.floor = floor;
            r.n_objects = a->objects;
            r.condition = cond;
            reqs.push_back(std::move(r));
          }
        }
        const ChunkedSample s = sample_with_progress(*session->sampler, reqs, cfg, shard);
        const auto paths = cli::write_layouts(s.layouts, a->out, "layout", *batch, furniture.get(),
                                              shard.whole() ? nullptr : &s.indices);
        if (!a->grid.empty()) write_grid(s.layouts, a->num, a->grid);
        batch->commit();
        report(s.layouts, paths, s.stats);
        return 0;
      };
    });

struct CompleteArgs {
  cli::ModelArgs model;
  cli::SamplingArgs sampling;
  cli::OutputArgs out;
  std::string scene;
  int add = 1, num = 1;
};

COFS_COMMAND(
    "complete", "Add objects to a scene, keeping the given ones exactly", [](CLI::App& app) {
      auto a = std::make_shared<CompleteArgs>();
      cli::add_model_options(app, a->model);
      cli::add_sampling_options(app, a->sampling);
      cli::add_output_options(app, a->out, true);
      cli::add_furniture_options(app, a->out.furniture);
      app.add_option("--scene", a->scene, "scene JSON with the objects to keep")->required();
      app.add_option("--add", a->add, "number of objects to add")->capture_default_str();
      app.add_option("--num", a->num, "number of completions")->capture_default_str();
      return [a]() {
        if (a->add < 1) throw InputError("--add must be >= 1, got " + std::to_string(a->add));
        if (a->num < 1 || a->num > 4096) throw InputError("--num must be in [1, 4096]");
        const SamplingConfig cfg = cli::sampling_config(a->sampling);  // before any model work
        const auto furniture = cli::open_furniture(a->out.furniture);
        const auto batch = cli::open_output(a->out);
        const Layout scene = read_scene_json(a->scene);
        if (a->model.room_type.empty() && a->model.model.empty())
          a->model.room_type = scene.room_type;
        auto session = cli::open_model(a->model);
        SampleRequest r;
        r.floor = scene.floor;
        for (const auto& o : scene.objects)
          r.condition.objects.push_back(ObjectCondition::from_object(o));
        r.n_objects = static_cast<int>(scene.objects.size()) + a->add;
        const std::vector<SampleRequest> reqs(static_cast<size_t>(a->num), r);
        ChunkedSample s = sample_with_progress(*session->sampler, reqs, cfg);
        for (auto& l : s.layouts) {
          l.scene_id = scene.scene_id;
          l.floor.centroid = scene.floor.centroid;
        }
        const auto paths =
            cli::write_layouts(s.layouts, a->out, "completed", *batch, furniture.get());
        batch->commit();
        report(s.layouts, paths, s.stats);
        return 0;
      };
    });

}  // namespace
