// The evaluation pipeline (see evaluate.h).
#include "eval/evaluate.h"
#include "runtime/device.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <optional>

#include "core/error.h"
#include "core/file_io.h"
#include "core/progress.h"
#include "data/dataset.h"
#include "eval/behaviour.h"
#include "eval/features.h"
#include "eval/report.h"
#include "layout/scene_json.h"
#include "model/checkpoint.h"
#include "model/tokenizer.h"
#include "render/render.h"
#include "train/batch.h"

namespace cofs {

namespace {

using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Json mean_std_json(const std::vector<double>& v, double scale = 1.0) {
  std::vector<double> s;
  for (double x : v) s.push_back(x * scale);
  const MeanStd m = mean_std(s);
  return Json{{"mean", m.mean}, {"std", m.std}, {"n", m.n}, {"values", s}};
}

// The guard's counts of one system as report.json and a shard's manifest spell them, and
// their sum over shards (a count a shard written before it existed reads as 0).
Json guard_counts_json(const SampleStats& st) {
  Json by_test = Json::object();
  for (int t = 0; t < kGuardTests; ++t) {
    by_test[guard_test_name(static_cast<GuardTest>(t))] =
        st.retries_by_test[static_cast<size_t>(t)];
  }
  return {{"objects", st.objects},
          {"resampled", st.retries},
          {"resampled_by_test", by_test},
          {"unresolved", st.unresolved},
          {"dropped", st.dropped},
          {"redrawn", st.redrawn},
          {"snapped", st.snapped},
          {"tables_added", st.tables_added},
          {"classes_redrawn", st.classes_redrawn},
          {"classes_redrawn_by_label", st.classes_redrawn_by_label}};
}
void add_guard_counts(const Json& j, SampleStats& st) {
  st.objects += j.at("objects").get<int64_t>();
  st.retries += j.at("resampled").get<int64_t>();
  st.unresolved += j.at("unresolved").get<int64_t>();
  st.dropped += j.value("dropped", int64_t{0});
  st.redrawn += j.value("redrawn", int64_t{0});
  st.snapped += j.value("snapped", int64_t{0});
  st.tables_added += j.value("tables_added", int64_t{0});
  st.classes_redrawn += j.value("classes_redrawn", int64_t{0});
  const Json by_label = j.value("classes_redrawn_by_label", Json::object());
  for (const auto& [label, n] : by_label.items())
    st.classes_redrawn_by_label[label] += n.get<int64_t>();
  const Json by_test = j.value("resampled_by_test", Json());
  if (!by_test.is_object()) return;
  for (int t = 0; t < kGuardTests; ++t) {
    st.retries_by_test[static_cast<size_t>(t)] +=
        by_test.value(guard_test_name(static_cast<GuardTest>(t)), int64_t{0});
  }
}

Json physical_json(const PhysicalStats& s, const PhysicalOptions& o) {
  Json by_class = Json::object();
  for (const auto& [label, c] : s.by_class) {
    by_class[label] = {{"objects", c.objects}, {"colliding", c.colliding},
                       {"outside", c.outside}, {"wall", c.wall},
                       {"facing", c.facing},   {"back_at_wall", c.back_at_wall}};
  }
  Json pairs = Json::object();
  for (const auto& [names, n] : s.colliding_pairs_by_classes) pairs[names] = n;
  Json later = Json::object();
  for (const auto& [label, n] : s.colliding_pairs_by_later_class) later[label] = n;
  return Json{{"scenes", s.scenes},
              {"objects", s.objects},
              {"floor_objects", s.floor_objects},
              {"collision_area_m2", o.collision_area},
              {"outside_margin_m", o.outside_margin},
              {"colliding_scenes", s.colliding_scenes},
              {"colliding_objects", s.colliding_objects},
              {"colliding_pairs", s.colliding_pairs},
              {"collision_scene_rate", s.collision_scene_rate()},
              {"collision_object_rate", s.collision_object_rate()},
              {"outside_scenes", s.outside_scenes},
              {"outside_objects", s.outside_objects},
              {"outside_scene_rate", s.outside_scene_rate()},
              {"outside_object_rate", s.outside_object_rate()},
              {"wall_objects", s.wall_objects},
              {"wall_objects_facing", s.wall_objects_facing},
              {"orientation_rate", s.orientation_rate()},
              {"back_at_wall_m", kBackAtWall},
              {"wall_objects_back_at_wall", s.wall_objects_back_at_wall},
              {"back_at_wall_rate", s.back_at_wall_rate()},
              {"tilted_objects", s.tilted_objects},
              {"tilted_rate", s.tilted_rate()},
              {"by_class", by_class},
              {"colliding_class_pairs", pairs},
              {"colliding_pairs_by_later_class", later}};
}

// Copy test, yaw and floor dependence, the fixed key piece, collision flagging and relation
// placement (behaviour.h; refresh object) on the evaluated rooms (the first 100).
Json behaviour_json(LoadedModel& lm, const std::vector<Layout>& rooms,
                    const torch::Device& device) {
  const std::vector<Layout> some(
      rooms.begin(),
      rooms.begin() + static_cast<std::ptrdiff_t>(std::min<size_t>(rooms.size(), 100)));
  const CopyStats c = copy_test(lm, some, 3.0, device);
  int64_t n = 0;
  const double dep = yaw_dependence(lm, some, device, &n);
  int64_t n_floor = 0;
  const double floor_dep = floor_dependence(lm, some, device, &n_floor);
  SamplingConfig raw;  // the paper's sampler: no guard, temperature 1
  raw.refresh = Refresh::kObject;
  const KeyPieceStats key = key_piece_respect(lm, some, raw, device);
  const CollisionFlagStats flag =
      collision_flagging(lm, some, raw.collision_area, raw.outside_margin, device);
  Json placement = Json::object();
  for (Placement p : kPlacements) {
    const PlacementStats st = relation_placement(lm, some, p, raw, device);
    placement[placement_name(p)] = {
        {"rooms", st.rooms}, {"met", st.rate()}, {"colliding", st.colliding_rate()}};
  }
  Json copy = {{"objects", c.objects}, {"tolerance_bins", 3.0}, {"class", c.class_rate()}};
  for (int a = 0; a < kNumAttrs; ++a) copy[attr_name(a)] = c.value_rate(a);
  return Json{{"copy", copy},
              {"yaw_dependence_tv", dep},
              {"yaw_dependence_rooms", n},
              {"floor_dependence_tv", floor_dep},
              {"floor_dependence_rooms", n_floor},
              {"key_piece",
               {{"rooms", key.rooms},
                {"overlapped", key.rate()},
                {"mirror_rooms", key.mirror_rooms},
                {"mirror_overlapped", key.mirror_rate()},
                {"refresh", "object"}}},
              {"collision_flagging",
               {{"rooms", flag.rooms},
                {"less_likely_on_it", flag.rate()},
                {"mean_gap_nats", flag.mean_gap}}},
              {"relation_placement", placement}};
}

Json rules_json(const RuleStats& r) {
  Json by = Json::object();
  for (const auto& [rule, n] : r.violations_by_rule) by[rule] = n;
  return Json{{"layouts", r.layouts},
              {"mean_score", r.mean_score},
              {"pass_rate", r.pass_rate},
              {"layouts_breaking_rule", by}};
}

// The trainer's validation pass (trainer.cpp validate()) on `rooms`: teacher forcing
// with the training config's masking ratio range, batch size and per-batch seeds.
struct NllSettings {
  double mask_min = 0, mask_max = 1;
  uint64_t seed = 1;
  size_t batch_size = 128;
};

NllSettings nll_settings(const LoadedModel& lm) {
  Json tc = Json::object();
  try {
    if (!lm.meta.train_config.empty()) tc = Json::parse(lm.meta.train_config);
  } catch (const std::exception&) {
    tc = Json::object();
  }
  auto get = [&](const char* sec, const char* key, double def) {
    if (tc.contains(sec) && tc[sec].contains(key) && tc[sec][key].is_number())
      return tc[sec][key].get<double>();
    return def;
  };
  NllSettings n;
  n.mask_min = get("training", "mask_min", 0.0);
  n.mask_max = get("training", "mask_max", 1.0);
  n.seed = static_cast<uint64_t>(get("training", "seed", 1));
  n.batch_size = static_cast<size_t>(std::max(1.0, get("validation", "batch_size", 128)));
  return n;
}

// The NLL sums of the validation batches `shard` owns (all of them unsharded).
NllBreakdown test_nll_sums(LoadedModel& lm, const std::vector<Layout>& rooms,
                           const torch::Device& device, const Shard& shard = {}) {
  const NllSettings n = nll_settings(lm);
  // Random object order per room (as training sees them), unrotated.
  const std::vector<RoomTokens> tokens =
      encode_for_scoring(lm.meta.tokenizer(), rooms, "none", n.seed);
  return teacher_forced_nll(lm.model, tokens, {n.mask_min, n.mask_max}, n.seed, n.batch_size,
                            device, shard.index, shard.count);
}

Json test_nll_json(const NllBreakdown& nll, LoadedModel& lm, const std::vector<Layout>& rooms,
                   const torch::Device& device) {
  const NllSettings n = nll_settings(lm);
  Json by_attribute;
  for (int g = 0; g < 4; ++g) by_attribute[NllBreakdown::group_name(g)] = nll.mean(g);
  return Json{
      {"per_token", nll.per_token()},
      {"per_room", rooms.empty() ? 0.0 : nll.total_sum() / static_cast<double>(rooms.size())},
      {"by_attribute", by_attribute},
      {"tokens", nll.total_count()},
      {"behaviour", behaviour_json(lm, rooms, device)},
      {"rooms", rooms.size()},
      {"masking", {n.mask_min, n.mask_max}},
      {"batch_size", n.batch_size},
      {"seed", n.seed}};
}

Json nll_sums_json(const NllBreakdown& b) {
  return Json{{"sum", std::vector<double>(b.sum, b.sum + 4)},
              {"count", std::vector<double>(b.count, b.count + 4)}};
}

std::vector<Image> render_all(const std::vector<Layout>& layouts, const std::string& label,
                              bool quiet) {
  const RenderOptions ro = fid_render_options();
  std::vector<Image> out;
  out.reserve(layouts.size());
  std::unique_ptr<Progress> p;
  if (!quiet) p = std::make_unique<Progress>(label, static_cast<int64_t>(layouts.size()));
  for (const auto& l : layouts) {
    out.push_back(render_image(l, ro));
    if (p) p->update();
  }
  if (p) p->finish();
  return out;
}

struct System {
  size_t model_index = 0;
  Refresh refresh = Refresh::kToken;
  std::string name;
  std::vector<Layout> layouts;
  std::vector<Image> renders;
};

std::string model_label(const std::vector<std::filesystem::path>& models, size_t i) {
  std::string s = models[i].filename().string();
  for (size_t j = 0; j < models.size(); ++j) {
    if (j != i && models[j].filename() == models[i].filename()) {
      s = models[i].parent_path().filename().string() + "/" + s;
      break;
    }
  }
  return s;
}

// Histogram panels of the 7 attributes and the object count.
// One system's layouts, generated in batches of opts.batch_size; batch b is seeded by b
// alone (seed_mix(seed, 0xe7a1, b)), so results depend neither on timing nor on
// sharding. Only the batches `opts.shard` owns; returns (room index, layout) in order.
std::vector<std::pair<size_t, Layout>> generate_system(Sampler& sampler, SamplingConfig cfg,
                                                       const std::vector<Layout>& gt,
                                                       const EvalOptions& opts, SampleStats* guard,
                                                       const std::string& label) {
  std::vector<std::pair<size_t, Layout>> out;
  const size_t bs = static_cast<size_t>(opts.batch_size);
  std::unique_ptr<Progress> p;
  if (!opts.quiet)
    p = std::make_unique<Progress>("generate " + label, opts.shard.owned_items(gt.size(), bs));
  for (size_t start = 0, bi = 0; start < gt.size(); start += bs, ++bi) {
    if (!opts.shard.owns_chunk(bi)) continue;
    std::vector<SampleRequest> reqs;
    for (size_t i = start; i < std::min(gt.size(), start + bs); ++i) {
      SampleRequest r;
      r.floor = gt[i].floor;
      r.n_objects = static_cast<int>(gt[i].objects.size());
      reqs.push_back(std::move(r));
    }
    cfg.seed = seed_mix(opts.seed, 0xe7a1, bi);
    SampleStats st;
    auto layouts = sampler.sample(reqs, cfg, &st);
    *guard += st;
    for (size_t k = 0; k < layouts.size(); ++k) {
      layouts[k].scene_id = gt[start + k].scene_id;
      layouts[k].floor.centroid = gt[start + k].floor.centroid;
      out.emplace_back(start + k, std::move(layouts[k]));
    }
    if (p) p->update(static_cast<int64_t>(reqs.size()));
  }
  if (p) p->finish();
  return out;
}

// What must agree between the shards of one run and its merge.
Json shard_key(const EvalOptions& opts, const std::vector<System>& systems, const Json& dataset) {
  Json names = Json::array();
  for (const auto& s : systems) names.push_back(s.name);
  Json models = Json::array();
  for (const auto& m : opts.models) models.push_back(m.filename().string());
  return Json{{"systems", names},
              {"models", models},
              {"split", opts.split},
              {"rooms_evaluated", dataset["rooms_evaluated"]},
              {"max_rooms", opts.max_rooms},
              {"room_type", dataset["room_type"]},
              {"batch_size", opts.batch_size},
              {"seed", opts.seed},
              {"temperature", opts.sampling.temperature},
              {"max_retries", opts.sampling.max_retries},
              {"drop_unresolved", opts.sampling.drop_unresolved},
              {"guard_orientation", opts.sampling.guard_orientation},
              {"guard_rules", opts.sampling.guard_rules},
              {"guard_relations", opts.sampling.guard_relations},
              {"key_piece_first", opts.sampling.key_piece_first},
              {"guard_heights", opts.sampling.guard_heights},
              {"exact_retries", opts.sampling.exact_retries},
              {"guard_chairs", guard_choice_name(opts.sampling.guard_chairs)},
              {"snap_yaw_deg", opts.sampling.snap_yaw_deg},
              {"nll", opts.nll}};
}

// The sampling settings of a system's generation.
SamplingConfig system_sampling(const EvalOptions& opts, Refresh refresh) {
  SamplingConfig cfg = opts.sampling;
  cfg.refresh = refresh;
  return cfg;
}

const char* kShardManifest = "shard.json";

std::filesystem::path shard_layout_path(const std::filesystem::path& dir, size_t system,
                                        size_t room) {
  return dir / "layouts" / ("s" + std::to_string(system)) / (std::to_string(room) + ".json");
}

// A sharded run's output: its layouts and sums, no report (see evaluate.h).
EvalSummary write_shard(const EvalOptions& opts, std::vector<LoadedModel>& models,
                        const std::vector<System>& systems, const std::vector<Layout>& gt,
                        const Json& dataset, const torch::Device& device,
                        Clock::time_point t_start) {
  AtomicDir dir(opts.out, opts.overwrite);
  Json manifest;
  manifest["cofs_evaluate_shard"] = 1;
  manifest["shard"] = {{"index", opts.shard.index}, {"count", opts.shard.count}};
  manifest["key"] = shard_key(opts, systems, dataset);
  manifest["command"] = opts.command;
  Json sys = Json::array();
  for (size_t k = 0; k < systems.size(); ++k) {
    const System& s = systems[k];
    Sampler sampler(models[s.model_index], device);
    const SamplingConfig cfg = system_sampling(opts, s.refresh);
    SampleStats guard;
    const auto t0 = Clock::now();
    const auto layouts = generate_system(sampler, cfg, gt, opts, &guard, refresh_name(s.refresh));
    const double gen_s = seconds_since(t0);
    std::filesystem::create_directories(shard_layout_path(dir.path(), k, 0).parent_path());
    Json rooms = Json::array();
    for (const auto& [i, l] : layouts) {
      write_scene_json(shard_layout_path(dir.path(), k, i), l);
      rooms.push_back(i);
    }
    sys.push_back({{"name", s.name},
                   {"rooms", rooms},
                   {"generation_seconds", gen_s},
                   {"guard", guard_counts_json(guard)}});
  }
  manifest["systems"] = sys;
  Json nll = Json::array();
  for (auto& lm : models)
    nll.push_back(opts.nll ? nll_sums_json(test_nll_sums(lm, gt, device, opts.shard)) : Json());
  manifest["nll"] = nll;
  const std::string text = manifest.dump(2) + "\n";
  write_file_atomic(dir.path() / kShardManifest, text);
  dir.commit();
  spdlog::info("shard {} of {} written to {}: merge the shard folders with evaluate --merge",
               opts.shard.index, opts.shard.count, opts.out.string());
  EvalSummary sum;
  sum.report_dir = opts.out;
  sum.report_json = text;
  sum.seconds = seconds_since(t_start);
  return sum;
}

// The shard folders of one run, read back for the merge: per system the layouts of every
// test room, the guard counts and generation time; per model the NLL sums.
struct MergedShards {
  std::vector<std::vector<Layout>> layouts;  // [system][room]
  std::vector<SampleStats> guard;            // [system]
  std::vector<double> generation_seconds;    // [system]
  std::vector<NllBreakdown> nll;             // [model]
};

MergedShards read_shards(const EvalOptions& opts, const std::vector<System>& systems,
                         const std::vector<Layout>& gt, const Json& dataset, size_t n_models) {
  const Json key = shard_key(opts, systems, dataset);
  MergedShards m;
  m.layouts.assign(systems.size(), std::vector<Layout>(gt.size()));
  m.guard.assign(systems.size(), SampleStats{});
  m.generation_seconds.assign(systems.size(), 0.0);
  m.nll.assign(n_models, NllBreakdown{});
  std::vector<std::vector<int>> seen(systems.size(), std::vector<int>(gt.size(), 0));
  int count = -1;
  std::vector<int> indices;
  for (const auto& dir : opts.merge) {
    const std::filesystem::path mp = dir / kShardManifest;
    if (!std::filesystem::exists(mp))
      throw InputError(dir.string() + ": not a shard folder (no " + kShardManifest + ")");
    Json j;
    try {
      j = Json::parse(read_file(mp));
    } catch (const Json::exception& e) {
      throw InputError(mp.string() + ": " + e.what());
    }
    try {
      const int c = j.at("shard").at("count").get<int>(),
                idx = j.at("shard").at("index").get<int>();
      if (count >= 0 && c != count) {
        throw InputError(mp.string() + ": shard of " + std::to_string(c) + ", the others of " +
                         std::to_string(count));
      }
      count = c;
      indices.push_back(idx);
      if (j.at("key") != key) {
        throw InputError(
            mp.string() +
            ": made with other options, models or test rooms than this merge:\n  shard: " +
            j.at("key").dump() + "\n  merge: " + key.dump());
      }
      const Json& sys = j.at("systems");
      for (size_t k = 0; k < systems.size(); ++k) {
        const Json& sj = sys.at(k);
        for (const auto& r : sj.at("rooms")) {
          const size_t i = r.get<size_t>();
          if (i >= gt.size())
            throw InputError(mp.string() + ": room index " + std::to_string(i) + " out of range");
          Layout l = read_scene_json(shard_layout_path(dir, k, i));
          if (l.scene_id != gt[i].scene_id) {
            throw InputError(shard_layout_path(dir, k, i).string() + ": layout of '" + l.scene_id +
                             "', expected '" + gt[i].scene_id + "'");
          }
          m.layouts[k][i] = std::move(l);
          ++seen[k][i];
        }
        add_guard_counts(sj.at("guard"), m.guard[k]);
        m.generation_seconds[k] += sj.at("generation_seconds").get<double>();
      }
      const Json& nll = j.at("nll");
      for (size_t mi = 0; mi < n_models && opts.nll; ++mi) {
        for (int g = 0; g < 4; ++g) {
          m.nll[mi].sum[g] += nll.at(mi).at("sum").at(g).get<double>();
          m.nll[mi].count[g] += nll.at(mi).at("count").at(g).get<double>();
        }
      }
    } catch (const Json::exception& e) {
      throw InputError(mp.string() + ": malformed shard manifest: " + e.what());
    }
  }
  std::sort(indices.begin(), indices.end());
  for (int i = 0; i < count; ++i) {
    if (i >= static_cast<int>(indices.size()) || indices[static_cast<size_t>(i)] != i ||
        static_cast<int>(indices.size()) != count) {
      std::string got;
      for (int x : indices) got += (got.empty() ? "" : ", ") + std::to_string(x);
      throw InputError("--merge: need shards 0.." + std::to_string(count - 1) + " of " +
                       std::to_string(count) + " once each, got " + got);
    }
  }
  for (size_t k = 0; k < systems.size(); ++k) {
    for (size_t i = 0; i < gt.size(); ++i) {
      if (seen[k][i] != 1) {
        throw InputError("--merge: room " + std::to_string(i) + " of system '" + systems[k].name +
                         "' is in " + std::to_string(seen[k][i]) + " shard folders, not 1");
      }
    }
  }
  return m;
}

std::vector<HistogramPanel> attribute_panels(
    const std::vector<std::pair<std::string, const std::vector<Layout>*>>& sets) {
  std::vector<HistogramPanel> panels(kNumAttrs + 1);
  const char* titles[kNumAttrs] = {"position x (m)",  "position y (m)",  "position z (m)",
                                   "half size x (m)", "half size y (m)", "half size z (m)",
                                   "yaw (deg)"};
  for (int a = 0; a < kNumAttrs; ++a) panels[static_cast<size_t>(a)].title = titles[a];
  panels[kNumAttrs].title = "objects per room";
  for (const auto& [name, layouts] : sets) {
    for (auto& p : panels) p.series.push_back({name, {}});
    for (const auto& l : *layouts) {
      for (const auto& o : l.objects) {
        const auto v = attr_values(o);
        for (int a = 0; a < kNumAttrs; ++a) {
          panels[static_cast<size_t>(a)].series.back().values.push_back(
              a == kYaw ? v[a] * 180.0 / M_PI : v[a]);
        }
      }
      panels[kNumAttrs].series.back().values.push_back(static_cast<double>(l.objects.size()));
    }
  }
  return panels;
}

// Seconds spent per phase, for the report's "timings".
struct PhaseSeconds {
  double render = 0, feature = 0, cas = 0, generate = 0;
};

// The feature network for FID/KID, or none (then *skipped says why). Opened first: a bad
// file should fail before minutes of generation.
std::optional<FeatureExtractor> open_feature_net(const EvalOptions& opts, std::string* skipped) {
  if (!opts.inception.empty()) return FeatureExtractor::inception(opts.inception);
  if (!opts.feature_net.empty()) return FeatureExtractor::custom(opts.feature_net);
  *skipped = "FID/KID skipped: no --inception file. " + inception_download_hint() + ".";
  spdlog::warn("{}", *skipped);
  return std::nullopt;
}

// The models to compare; they must share one room type.
std::vector<LoadedModel> load_models(const EvalOptions& opts, const torch::Device& device) {
  std::vector<LoadedModel> models;
  for (const auto& p : opts.models) models.push_back(load_checkpoint(p, device));
  const std::string& room_type = models[0].meta.room_type;
  for (size_t i = 1; i < models.size(); ++i) {
    if (models[i].meta.room_type != room_type) {
      throw InputError(opts.models[i].string() + ": room type '" + models[i].meta.room_type +
                       "', but " + opts.models[0].string() + " is '" + room_type + "'");
    }
  }
  return models;
}

// The test split's usable rooms (at most opts.max_rooms): rooms with more objects than
// some model holds, and rooms without objects or floor, are counted and skipped.
struct TestRooms {
  std::vector<Layout> rooms;
  std::vector<std::string> classes;
  size_t in_split = 0;
  int max_objects = 0;
  int64_t skipped_many = 0, skipped_empty = 0;
};

TestRooms load_test_rooms(const EvalOptions& opts, const std::vector<LoadedModel>& models) {
  DatasetOptions dopt;
  dopt.splits = {opts.split};
  const Dataset ds = Dataset::open(opts.data, dopt);
  TestRooms t;
  t.classes = ds.stats().object_types;
  t.in_split = ds.size();
  t.max_objects = models[0].meta.config.max_objects;
  for (const auto& m : models) t.max_objects = std::min(t.max_objects, m.meta.config.max_objects);
  const size_t n =
      opts.max_rooms > 0 ? std::min(ds.size(), static_cast<size_t>(opts.max_rooms)) : ds.size();
  std::unique_ptr<Progress> p;
  if (!opts.quiet) p = std::make_unique<Progress>("load " + opts.split, static_cast<int64_t>(n));
  for (size_t i = 0; i < n; ++i) {
    Layout l = ds.load(i);
    if (static_cast<int>(l.objects.size()) > t.max_objects) {
      ++t.skipped_many;
    } else if (l.objects.empty() || l.floor.empty()) {
      ++t.skipped_empty;
    } else {
      t.rooms.push_back(std::move(l));
    }
    if (p) p->update();
  }
  if (p) p->finish();
  if (t.rooms.size() < 2) {
    throw InputError(opts.data.string() + ": " + std::to_string(t.rooms.size()) +
                     " usable room(s) in split '" + opts.split + "' (need >= 2)");
  }
  if (t.skipped_many > 0) {
    spdlog::warn("skipped {} test room(s) with more than {} objects", t.skipped_many,
                 t.max_objects);
  }
  if (t.skipped_empty > 0)
    spdlog::warn("skipped {} test room(s) without objects or floor", t.skipped_empty);
  return t;
}

// The KL sampling floor (metrics.h kl_sampling_floor): real rooms of the dataset's other
// splits, as many as evaluated, drawn 20 times. Null when no other split has rooms.
Json kl_floor_json(const EvalOptions& opts, const std::vector<double>& gt_hist,
                   const std::vector<std::string>& classes, size_t n_rooms) {
  DatasetOptions popt;
  popt.splits.clear();
  for (const char* sp : {"train", "val", "test"})
    if (opts.split != sp) popt.splits.push_back(sp);
  std::optional<Dataset> ds;
  try {
    ds = Dataset::open(opts.data, popt);
  } catch (const InputError& e) {
    spdlog::info("KL sampling floor skipped: {}", e.what());
    return nullptr;
  }
  // Enough rooms that draws differ; bounded so a large dataset loads in seconds.
  const size_t n_pool = std::min(ds->size(), std::max<size_t>(2000, 10 * n_rooms));
  std::vector<std::vector<double>> pool;
  for (size_t i = 0; i < n_pool; ++i) pool.push_back(class_histogram({ds->load(i)}, classes));
  constexpr int kRepeats = 20;
  Json j = mean_std_json(kl_sampling_floor(gt_hist, pool, static_cast<int64_t>(n_rooms), kRepeats,
                                           seed_mix(opts.seed, 0x4b1)),
                         1e3);
  j["pool_rooms"] = n_pool;
  j["pool_splits"] = popt.splits;
  j["drawn_rooms"] = n_rooms;
  j["with_replacement"] = n_pool < n_rooms;
  return j;
}

// Systems: each model x each refresh mode.
std::vector<System> make_systems(const EvalOptions& opts) {
  std::vector<System> systems;
  for (size_t m = 0; m < opts.models.size(); ++m) {
    for (Refresh r : opts.refresh_modes) {
      System s;
      s.model_index = m;
      s.refresh = r;
      s.name = model_label(opts.models, m) + " / " + refresh_name(r);
      systems.push_back(std::move(s));
    }
  }
  return systems;
}

// What CAS shares across systems: the real training renders (the first N train+val
// rooms) and the classifier's sanity check (ground truth vs its shuffled positions).
struct CasShared {
  std::vector<Image> real_train;
  Json sanity = nullptr;
  bool meaningful = true;
};

CasShared prepare_cas(const EvalOptions& opts, const std::vector<Layout>& gt,
                      const std::vector<Image>& gt_renders, PhaseSeconds& t) {
  CasShared c;
  if (!opts.cas) return c;
  auto t0 = Clock::now();
  DatasetOptions topt;
  topt.splits = {"train", "val"};
  const Dataset train_ds = Dataset::open(opts.data, topt);
  // Every system generates one layout per ground-truth room.
  const int64_t need =
      cas_real_train_needed(static_cast<int64_t>(train_ds.size()), static_cast<int64_t>(gt.size()));
  std::vector<Layout> rooms;
  for (int64_t i = 0; i < need; ++i) rooms.push_back(train_ds.load(static_cast<size_t>(i)));
  c.real_train = render_all(rooms, "render train+val", opts.quiet);
  t.render += seconds_since(t0);
  if (opts.cas_sanity) {
    // The classifier must tell ground truth from the same rooms with shuffled positions
    // before its CAS means anything (cas.h).
    t0 = Clock::now();
    const std::vector<Image> shuffled =
        render_all(cas_shuffle_positions(gt, seed_mix(opts.seed, 0x5a)),
                   "render shuffled " + opts.split, opts.quiet);
    t.render += seconds_since(t0);
    t0 = Clock::now();
    CasOptions co = opts.cas_options;
    co.quiet = opts.quiet;
    spdlog::info("CAS sanity check: ground truth vs shuffled positions ({})", co.describe());
    const CasResult cr = classification_accuracy(c.real_train, gt_renders, shuffled, co);
    t.cas += seconds_since(t0);
    c.meaningful = cr.accuracy.mean >= opts.cas_sanity_threshold;
    c.sanity = mean_std_json(cr.accuracies);
    c.sanity["threshold"] = opts.cas_sanity_threshold;
    c.sanity["passed"] = c.meaningful;
    c.sanity["last_epoch_loss"] = cr.last_epoch_loss;
    c.sanity["train_per_class"] = cr.train_per_class;
    c.sanity["test_per_class"] = cr.test_per_class;
    c.sanity["steps_per_repeat"] = cr.steps_per_repeat;
    c.sanity["seconds"] = cr.seconds;
    c.sanity["negatives"] =
        "the " + opts.split +
        " ground-truth rooms with each room's object positions (x, z) "
        "permuted by a random cyclic permutation (cas_shuffle_positions), in place of the "
        "generated renders; same classifier, options and split sizes as CAS";
    if (c.meaningful) {
      spdlog::info("CAS sanity check passed: accuracy {:.3f} >= {:.2f} (last-epoch BCE {:.3f})",
                   cr.accuracy.mean, opts.cas_sanity_threshold, cr.last_epoch_loss);
    } else {
      spdlog::warn(
          "CAS sanity check FAILED: accuracy {:.3f} < {:.2f} on ground truth vs shuffled positions "
          "(last-epoch BCE {:.3f}): CAS below is not meaningful; try --cas-preset cpu, more rooms "
          "or epochs",
          cr.accuracy.mean, opts.cas_sanity_threshold, cr.last_epoch_loss);
    }
  }
  return c;
}

// What every system's evaluation reads.
struct EvalContext {
  const EvalOptions& opts;
  const torch::Device& device;
  const std::vector<Layout>& gt;
  const std::vector<std::string>& classes;
  const std::vector<Image>& gt_renders;
  const std::vector<double>& gt_hist;
  FeatureExtractor* fx;              // null: no FID/KID
  const FeatureMatrix* gt_features;  // with fx
  const CasShared& cas;
  const MergedShards* merged;  // null: generate here
};

// One system's report entry: its layouts (generated, or read from the merged shards),
// batch-1 timing, layout metrics, FID/KID, CAS and test NLL (once per model: the refresh
// modes of one model share it, in nll_by_model). Fills s.layouts and s.renders.
Json evaluate_system(const EvalContext& c, size_t k, System& s, LoadedModel& lm,
                     std::vector<Json>& nll_by_model, PhaseSeconds& t) {
  Sampler sampler(lm, c.device);
  SamplingConfig cfg = system_sampling(c.opts, s.refresh);
  Json sj;
  sj["name"] = s.name;
  sj["model"] = c.opts.models[s.model_index].string();
  sj["refresh"] = refresh_name(s.refresh);
  sj["parameters"] = count_parameters(*lm.model);
  try {
    sj["train_state"] = Json::parse(lm.meta.train_state.empty() ? "{}" : lm.meta.train_state);
  } catch (const std::exception&) {
    sj["train_state"] = Json::object();
  }
  if (c.merged == nullptr) spdlog::info("{}: generating {} layouts", s.name, c.gt.size());

  // Generation (or the merged shards' layouts).
  auto t0 = Clock::now();
  {
    SampleStats guard_stats;
    double gen_s = 0;
    if (c.merged != nullptr) {
      s.layouts = c.merged->layouts[k];
      guard_stats = c.merged->guard[k];
      gen_s = c.merged->generation_seconds[k];
    } else {
      for (auto& [i, l] :
           generate_system(sampler, cfg, c.gt, c.opts, &guard_stats, refresh_name(s.refresh))) {
        s.layouts.push_back(std::move(l));
      }
      gen_s = seconds_since(t0);
    }
    t.generate += gen_s;
    sj["time"] = {{"batch_size", c.opts.batch_size},
                  {"generation_seconds", gen_s},
                  {"batched_ms_per_layout", 1000.0 * gen_s / static_cast<double>(c.gt.size())}};
    sj["guard"] = guard_counts_json(guard_stats);
    sj["guard"].update(Json{{"max_retries", c.opts.sampling.max_retries},
                            {"snap_yaw_deg", c.opts.sampling.snap_yaw_deg},
                            {"drop_unresolved", c.opts.sampling.drop_unresolved},
                            {"orientation", c.opts.sampling.guard_orientation},
                            {"rules", c.opts.sampling.guard_rules},
                            {"relations", c.opts.sampling.guard_relations},
                            {"key_piece_first", c.opts.sampling.key_piece_first},
                            {"heights", c.opts.sampling.guard_heights},
                            {"exact_retries", c.opts.sampling.exact_retries},
                            {"chairs", sampler.resolved(cfg).guard_chairs.value_or(false)}});
  }
  // Batch-1 synthesis time: the first timing_rooms floor plans one at a time.
  if (c.opts.timing_rooms > 0) {
    const size_t n = std::min(c.gt.size(), static_cast<size_t>(c.opts.timing_rooms));
    t0 = Clock::now();
    for (size_t i = 0; i < n; ++i) {
      SampleRequest r;
      r.floor = c.gt[i].floor;
      r.n_objects = static_cast<int>(c.gt[i].objects.size());
      cfg.seed = seed_mix(c.opts.seed, 0x71e, i);
      sampler.sample({r}, cfg);
    }
    sj["time"]["batch1_layouts"] = n;
    sj["time"]["batch1_ms_per_layout"] = 1000.0 * seconds_since(t0) / static_cast<double>(n);
  }

  // Layout metrics.
  int64_t unknown = 0;
  const auto hist = class_histogram(s.layouts, c.classes, &unknown);
  int64_t n_obj = 0;
  for (const auto& l : s.layouts) n_obj += static_cast<int64_t>(l.objects.size());
  sj["objects"] = n_obj;
  sj["class_histogram"] = hist;
  sj["unknown_labels"] = unknown;
  sj["kl"] = category_kl(c.gt_hist, hist);
  sj["kl_x1e3"] = 1e3 * sj["kl"].get<double>();
  sj["physical"] = physical_json(physical_stats(s.layouts, c.opts.physical), c.opts.physical);
  sj["rules"] = rules_json(rule_stats(s.layouts));

  // Renders, FID / KID.
  t0 = Clock::now();
  s.renders = render_all(s.layouts, "render " + s.name, c.opts.quiet);
  t.render += seconds_since(t0);
  if (c.fx != nullptr) {
    t0 = Clock::now();
    const FeatureMatrix gen_f =
        c.fx->extract(s.renders, c.opts.feature_batch, c.opts.quiet ? "" : "features " + s.name);
    const ResampledScores sc =
        resampled_fid_kid(*c.gt_features, gen_f, c.opts.fid_repeats, seed_mix(c.opts.seed, 0xf1d),
                          c.opts.kid_subsets, c.opts.kid_subset_size);
    t.feature += seconds_since(t0);
    sj["fid"] = mean_std_json(sc.fid);
    sj["kid"] = mean_std_json(sc.kid);
    sj["kid_x1e3"] = mean_std_json(sc.kid, 1e3);
  } else {
    sj["fid"] = nullptr;
    sj["kid"] = nullptr;
    sj["kid_x1e3"] = nullptr;
  }

  // CAS.
  if (c.opts.cas) {
    t0 = Clock::now();
    CasOptions co = c.opts.cas_options;
    co.quiet = c.opts.quiet;
    const CasResult cr = classification_accuracy(c.cas.real_train, c.gt_renders, s.renders, co);
    t.cas += seconds_since(t0);
    sj["cas"] = mean_std_json(cr.accuracies);
    sj["cas"]["pretrained"] = cr.pretrained;
    sj["cas"]["weights"] = cr.weights;
    sj["cas"]["train_per_class"] = cr.train_per_class;
    sj["cas"]["test_per_class"] = cr.test_per_class;
    sj["cas"]["steps_per_repeat"] = cr.steps_per_repeat;
    sj["cas"]["last_epoch_loss"] = cr.last_epoch_loss;
    sj["cas"]["seconds"] = cr.seconds;
    // false: the classifier failed the sanity check, this CAS says nothing; null: not checked.
    sj["cas"]["meaningful"] = c.opts.cas_sanity ? Json(c.cas.meaningful) : Json(nullptr);
  } else {
    sj["cas"] = nullptr;
  }

  // Test NLL (teacher forced; once per model, refresh modes share it).
  if (c.opts.nll) {
    if (nll_by_model[s.model_index].is_null()) {
      nll_by_model[s.model_index] = test_nll_json(
          c.merged != nullptr ? c.merged->nll[s.model_index] : test_nll_sums(lm, c.gt, c.device),
          lm, c.gt, c.device);
    }
    sj["nll"] = nll_by_model[s.model_index];
  } else {
    sj["nll"] = nullptr;
  }
  return sj;
}

// How every number of the report was made.
Json protocol_json(const EvalOptions& opts, const FeatureExtractor* fx,
                   const std::string& fid_skipped) {
  Json protocol;
  protocol["generation"] =
      "one layout per " + opts.split + " floor plan with its ground-truth object count; " +
      std::to_string(opts.batch_size) + " requests per Sampler::sample call; seed " +
      std::to_string(opts.seed) + ", temperature " +
      std::to_string(opts.sampling.temperature).substr(0, 5) +
      (opts.sampling.max_retries == 0
           ? std::string(", raw sampler (no max-retries)")
           : ", plausibility guard --max-retries " + std::to_string(opts.sampling.max_retries) +
                 " (collisions, floor" +
                 (opts.sampling.guard_orientation ? std::string(", orientation") : std::string()) +
                 (opts.sampling.guard_rules
                      ? ", the rules' overlap / outside_floor / below_floor tests"
                      : "") +
                 (opts.sampling.guard_relations
                      ? ", the rules' wall / chair / nightstand / TV relations"
                      : "") +
                 (opts.sampling.guard_relations
                      ? std::string(", the chair-at-table test ") +
                            (opts.sampling.guard_chairs
                                 ? (*opts.sampling.guard_chairs ? "on" : "off")
                                 : "as the checkpoint records (guard.chairs)")
                      : std::string()) +
                 (opts.sampling.guard_heights ? ", floating floor objects and lamp heights" : "") +
                 (opts.sampling.key_piece_first
                      ? "; the first object of a layout is a key piece (a room ending with s of "
                        "them kept with chance 1 / s, else drawn again)"
                      : "") +
                 (opts.sampling.exact_retries
                      ? "; retries re-encode at every token"
                      : "; a retry re-encodes once, at its object's start") +
                 (opts.sampling.snap_yaw_deg > 0
                      ? "; a yaw within " + fmt::format("{:g}", opts.sampling.snap_yaw_deg) +
                            " degrees of the walls' directions turned onto them (not a seat's)"
                      : std::string("; yaws as drawn")) +
                 ")" +
                 (opts.sampling.drop_unresolved
                      ? "; objects still implausible after the last retry left out"
                      : "; objects still implausible after the last retry kept"));
  protocol["renders"] =
      "top-down 256x256 renders of ground truth and generated rooms with the same renderer "
      "(fid_render_options: black background, white floor, class-coloured boxes, ATISS window of "
      "+-room_side around the floor centroid)";
  protocol["kl"] =
      "KL(gt || gen) = sum_i gt_i log((gt_i + 1e-6) / (gen_i + 1e-6)) over normalised class "
      "histograms "
      "of all objects (COFS supplement), reported x1e3; the ground truth's sampling floor: the "
      "KL of as many real rooms of the other splits (20 random draws, mean +- std), what a "
      "sampler of the data distribution itself would score at this sample size";
  if (fx != nullptr) {
    protocol["features"] = fx->description();
    protocol["features_are_inception"] = fx->is_inception();
  } else {
    protocol["features"] = nullptr;
    protocol["features_are_inception"] = false;
  }
  protocol["fid_skipped"] = fid_skipped.empty() ? Json(nullptr) : Json(fid_skipped);
  protocol["fid"] =
      "Frechet distance of feature means/covariances (ddof 1), matrix square root by symmetric "
      "eigendecomposition in double precision; generated set resampled with replacement to the "
      "size of "
      "the real set, " +
      std::to_string(opts.fid_repeats) + " repeats, mean +- std (ATISS)";
  protocol["kid"] = "clean-fid kernel_distance: cubic polynomial kernel, unbiased MMD^2, " +
                    std::to_string(opts.kid_subsets) + " subsets of min(n, " +
                    std::to_string(opts.kid_subset_size) +
                    ") rows, on the same resampled sets; reported x1e3";
  if (opts.cas) {
    const CasOptions& c = opts.cas_options;
    protocol["cas"] = {
        {"epochs", c.epochs},
        {"repeats", c.repeats},
        {"batch_size", c.batch_size},
        {"lr", c.lr},
        {"image_size", c.image_size},
        {"net", cas_net_name(c.net)},
        {"augment", c.augment},
        {"pretrained", !c.alexnet_weights.empty()},
        {"atiss_defaults", c.is_atiss()},
        {"settings", c.describe()},
        {"sanity_check", opts.cas_sanity},
        {"sanity_threshold", opts.cas_sanity_threshold},
        {"description",
         std::string(
             c.net == CasNetKind::kAlexNet
                 ? "AlexNet features + 6x6 avgpool + Linear(9216, 1)"
                 : "small CNN (4 conv3x3+BN+ReLU blocks, global max-pool, Linear(64, 1); not "
                   "ATISS)") +
             ", BCE, Adam; real train = first N train+val renders, real test = test renders, "
             "generated "
             "renders split in half (train/test), balanced; test accuracy after the last epoch; "
             "each "
             "repeat a fresh network; 50% is ideal"}};
  } else {
    protocol["cas"] = nullptr;
  }
  protocol["physical"] =
      "collision: a pair of floor objects (ceiling_lamp / pendant_lamp excluded) whose footprints "
      "overlap by more than " +
      std::to_string(opts.physical.collision_area).substr(0, 5) +
      " m^2; out of boundary: a footprint corner more than " +
      std::to_string(opts.physical.outside_margin).substr(0, 5) +
      " m outside the floor plan (all objects)";
  protocol["rules"] =
      "the synthetic generator's rule checker (check_layout): mean score() = share of passed "
      "checks; "
      "pass rate = share of rooms breaking no rule";
  protocol["nll"] =
      "teacher-forced NLL per token on the evaluated rooms, exactly the trainer's validation pass "
      "(training config's masking range, validation batch size and per-batch seeds, no rotation)";
  protocol["time"] = "wall time on this machine (" + opts.device + ", " +
                     std::to_string(at::get_num_threads()) +
                     " torch threads): batched = generation of all rooms / rooms; batch 1 = first "
                     "rooms one at a time";
  return protocol;
}

// The report's figures: class histograms, a grid of renders, attribute histograms.
void write_plots(const std::filesystem::path& dir, const EvalOptions& opts,
                 const std::vector<Layout>& gt, const std::vector<Image>& gt_renders,
                 const std::vector<double>& gt_hist, const std::vector<System>& systems,
                 const Json& sys_json, const std::vector<std::string>& classes) {
  std::vector<PlotSeries> hs;
  hs.push_back({"ground truth", normalize_histogram(gt_hist)});
  for (const auto& sj : sys_json) {
    hs.push_back({sj["name"].get<std::string>(),
                  normalize_histogram(sj["class_histogram"].get<std::vector<double>>())});
  }
  write_file_atomic(dir / "class_histograms.png", plot_class_histograms_png(classes, hs));

  const size_t rows = std::min(gt.size(), static_cast<size_t>(opts.grid_rooms));
  if (rows > 0) {
    std::vector<std::string> cols = {"ground truth"}, row_names;
    std::vector<std::vector<const Image*>> cells(1);
    for (size_t r = 0; r < rows; ++r) {
      cells[0].push_back(&gt_renders[r]);
      row_names.push_back(gt[r].scene_id);
    }
    for (const auto& s : systems) {
      cols.push_back(s.name);
      cells.emplace_back();
      for (size_t r = 0; r < rows; ++r) cells.back().push_back(&s.renders[r]);
    }
    write_file_atomic(dir / "renders_grid.png", plot_render_grid_png(cols, cells, row_names));
  }
  std::vector<std::pair<std::string, const std::vector<Layout>*>> sets = {{"ground truth", &gt}};
  for (const auto& s : systems) sets.emplace_back(s.name, &s.layouts);
  write_file_atomic(dir / "attribute_histograms.png",
                    plot_histogram_panels_png(attribute_panels(sets)));
}

}  // namespace

void EvalOptions::validate() const {
  if (models.empty()) throw InputError("no model to evaluate (--model)");
  if (refresh_modes.empty()) throw InputError("no refresh mode (--refresh)");
  if (data.empty()) throw InputError("no dataset (--data)");
  if (out.empty()) throw InputError("no report folder (--out)");
  if (max_rooms < 0) throw InputError("--max-rooms must be >= 0, got " + std::to_string(max_rooms));
  if (batch_size < 1 || batch_size > 4096)
    throw InputError("--batch-size must be in [1, 4096], got " + std::to_string(batch_size));
  sampling.validate();  // temperature in (0, 10], max-retries in [0, 100]
  if (fid_repeats < 1)
    throw InputError("--fid-repeats must be >= 1, got " + std::to_string(fid_repeats));
  if (kid_subsets < 1 || kid_subset_size < 2)
    throw InputError("--kid-subsets must be >= 1 and the subset size >= 2");
  if (feature_batch < 1) throw InputError("feature batch size must be >= 1");
  if (timing_rooms < 0) throw InputError("--timing-rooms must be >= 0");
  if (grid_rooms < 0) throw InputError("--grid-rooms must be >= 0");
  if (!(physical.collision_area >= 0) || !(physical.outside_margin >= 0)) {
    throw InputError("--collision-area and --outside-margin must be >= 0");
  }
  if (!inception.empty() && !feature_net.empty())
    throw InputError("give --inception or --feature-net, not both");
  if (cas) cas_options.validate();
  if (!shard.whole() && !merge.empty()) throw InputError("--shard and --merge exclude each other");
  if (!(cas_sanity_threshold >= 0 && cas_sanity_threshold <= 1)) {
    throw InputError("--cas-sanity-threshold must be in [0, 1], got " +
                     std::to_string(cas_sanity_threshold));
  }
}

EvalSummary run_evaluation(const EvalOptions& opts) {
  opts.validate();
  const auto t_start = Clock::now();
  const torch::Device device = parse_device(opts.device);
  // Fail early on a report folder we may not replace.
  if (std::filesystem::exists(opts.out) && !opts.overwrite) {
    throw InputError(opts.out.string() + ": already exists (pass --overwrite to replace it)");
  }
  std::string fid_skipped;
  std::optional<FeatureExtractor> fx = open_feature_net(opts, &fid_skipped);
  std::vector<LoadedModel> models = load_models(opts, device);
  const TestRooms test = load_test_rooms(opts, models);
  const std::vector<Layout>& gt = test.rooms;
  const std::vector<std::string>& classes = test.classes;

  Json report;
  report["cofs_evaluate_version"] = 1;
  report["command"] = opts.command;
  report["classes"] = classes;
  report["dataset"] = {{"path", opts.data.string()},
                       {"split", opts.split},
                       {"room_type", models[0].meta.room_type},
                       {"rooms_in_split", test.in_split},
                       {"max_rooms", opts.max_rooms},
                       {"rooms_evaluated", gt.size()},
                       {"skipped_too_many_objects", test.skipped_many},
                       {"skipped_empty", test.skipped_empty},
                       {"max_objects", test.max_objects}};
  std::vector<System> systems = make_systems(opts);
  if (!opts.shard.whole())
    return write_shard(opts, models, systems, gt, report["dataset"], device, t_start);
  std::optional<MergedShards> merged;
  if (!opts.merge.empty())
    merged = read_shards(opts, systems, gt, report["dataset"], models.size());
  report["merged_shards"] =
      opts.merge.empty() ? Json(nullptr) : Json(static_cast<int64_t>(opts.merge.size()));

  // Ground truth.
  PhaseSeconds t;
  auto t0 = Clock::now();
  const std::vector<Image> gt_renders = render_all(gt, "render " + opts.split, opts.quiet);
  t.render += seconds_since(t0);
  const auto gt_hist = class_histogram(gt, classes);
  {
    int64_t n_obj = 0;
    for (const auto& l : gt) n_obj += static_cast<int64_t>(l.objects.size());
    report["ground_truth"] = {
        {"objects", n_obj},
        {"objects_per_room", static_cast<double>(n_obj) / static_cast<double>(gt.size())},
        {"class_histogram", gt_hist},
        {"kl_x1e3_sampling_floor", kl_floor_json(opts, gt_hist, classes, gt.size())},
        {"physical", physical_json(physical_stats(gt, opts.physical), opts.physical)},
        {"rules", rules_json(rule_stats(gt))}};
  }
  FeatureMatrix gt_features;
  if (fx) {
    t0 = Clock::now();
    gt_features =
        fx->extract(gt_renders, opts.feature_batch, opts.quiet ? "" : "features " + opts.split);
    t.feature += seconds_since(t0);
  }
  const CasShared cas = prepare_cas(opts, gt, gt_renders, t);
  report["cas_sanity"] = cas.sanity;

  // The systems.
  const EvalContext ctx{opts,
                        device,
                        gt,
                        classes,
                        gt_renders,
                        gt_hist,
                        fx ? &*fx : nullptr,
                        &gt_features,
                        cas,
                        merged ? &*merged : nullptr};
  std::vector<Json> nll_by_model(models.size());
  Json sys_json = Json::array();
  for (size_t k = 0; k < systems.size(); ++k) {
    sys_json.push_back(
        evaluate_system(ctx, k, systems[k], models[systems[k].model_index], nll_by_model, t));
  }
  report["systems"] = sys_json;
  report["protocol"] = protocol_json(opts, fx ? &*fx : nullptr, fid_skipped);

  // Report folder.
  AtomicDir dir(opts.out, opts.overwrite);
  write_plots(dir.path(), opts, gt, gt_renders, gt_hist, systems, sys_json, classes);
  report["timings"] = {{"total_seconds", seconds_since(t_start)},
                       {"generation_seconds", t.generate},
                       {"render_seconds", t.render},
                       {"feature_seconds", t.feature},
                       {"cas_seconds", t.cas}};
  report["plots"] =
      opts.grid_rooms > 0
          ? Json::array({"class_histograms.png", "renders_grid.png", "attribute_histograms.png"})
          : Json::array({"class_histograms.png", "attribute_histograms.png"});
  const std::string json_text = report.dump(2) + "\n";
  write_file_atomic(dir.path() / "report.json", json_text);
  write_file_atomic(dir.path() / "report.md", format_report_markdown(report));
  dir.commit();

  EvalSummary sum;
  sum.report_dir = opts.out;
  sum.report_json = json_text;
  sum.seconds = seconds_since(t_start);
  return sum;
}

}  // namespace cofs
