// `cofs inspect PATH`: what is in an ATISS-format dataset folder (rooms per split, classes
// with counts, object-count histogram, the normalisation bounds of dataset_stats.txt) or
// in one room (a room folder or its boxes.npz: objects with class, position, half size,
// yaw, and the floor area). Text, or --json on stdout. A dataset whose rooms do not all
// load is reported room by room and exits with 2.
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>

#include "command.h"
#include "core/error.h"
#include "data/atiss_room.h"
#include "data/dataset.h"
#include "data/dataset_stats.h"
#include "data/npz.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

struct InspectArgs {
  std::string path, room_type, split_csv;
  bool json = false;
};

constexpr double kRadToDeg = 57.29577951308232;

// Class labels for a lone room: the dataset's stats beside it, --room-type, or the
// built-in room type whose class count matches the one-hot width of class_labels.
std::vector<std::string> class_labels_for(const fs::path& npz, const fs::path& room_dir,
                                          const std::string& rt) {
  if (!rt.empty()) return cofs::room_type(rt).class_labels();
  const fs::path stats = fs::absolute(room_dir).parent_path() / "dataset_stats.txt";
  if (fs::exists(stats)) return cofs::DatasetStats::read(stats).class_labels;
  const cofs::Npz z = cofs::read_npz(npz);
  const auto it = z.find("class_labels");
  if (it != z.end() && it->second.shape.size() == 2) {
    for (const auto& t : cofs::all_room_types()) {
      if (static_cast<int64_t>(t.class_labels().size()) == it->second.shape[1]) {
        spdlog::info("{}: no dataset_stats.txt beside it; using the {} class list ({} classes)",
                     npz.string(), t.name, it->second.shape[1]);
        return t.class_labels();
      }
    }
  }
  throw cofs::InputError(npz.string() +
                         ": no dataset_stats.txt beside the room folder and no built-in room "
                         "type matches its class_labels width; pass --room-type");
}

// A float as the shortest decimal that reads back as the same float (0.4, not
// 0.4000000059604645).
double shortest(float v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf - 1, v);
  *r.ptr = '\0';
  return std::strtod(buf, nullptr);
}

ordered_json vec3(cofs::Vec3 v) {
  return ordered_json::array({shortest(v.x), shortest(v.y), shortest(v.z)});
}

int inspect_room(const InspectArgs& a, const fs::path& p) {
  const fs::path npz = fs::is_directory(p) ? p / "boxes.npz" : p;
  const fs::path room_dir = fs::is_directory(p) ? p : p.parent_path();
  if (!fs::exists(npz)) throw cofs::InputError(a.path + ": no boxes.npz in the folder");
  cofs::AtissRoomInfo info;
  const cofs::Layout l =
      cofs::read_atiss_room(npz, class_labels_for(npz, room_dir, a.room_type), &info);
  const cofs::Bounds2 b = l.floor.bounds();
  if (a.json) {
    ordered_json objs = ordered_json::array();
    for (const auto& o : l.objects) {
      objs.push_back({{"class", o.label},
                      {"position", vec3(o.position)},
                      {"half_size", vec3(o.half_size)},
                      {"yaw", shortest(o.yaw)}});
    }
    const ordered_json j = {{"path", a.path},
                            {"scene_id", l.scene_id},
                            {"scene_type", info.scene_type},
                            {"json_path", info.json_path},
                            {"floor_area", l.floor.area()},
                            {"floor_polygons", l.floor.polygons.size()},
                            {"floor_bounds", {b.min_x, b.min_z, b.max_x, b.max_z}},
                            {"floor_centroid", vec3(l.floor.centroid)},
                            {"objects", objs}};
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("%s: %s (%s), %zu objects\n", a.path.c_str(),
              l.scene_id.empty() ? "(no scene_id)" : l.scene_id.c_str(),
              info.scene_type.empty() ? "no scene_type" : info.scene_type.c_str(),
              l.objects.size());
  std::printf(
      "floor: %.3f m^2 in %zu polygon(s), x %.3f..%.3f, z %.3f..%.3f (centred), centroid (%.3f, "
      "%.3f, %.3f)\n",
      l.floor.area(), l.floor.polygons.size(), b.min_x, b.max_x, b.min_z, b.max_z,
      l.floor.centroid.x, l.floor.centroid.y, l.floor.centroid.z);
  std::printf("  %3s %-20s %26s %23s %16s\n", "#", "class", "position (x, y, z)",
              "half size (x, y, z)", "yaw rad (deg)");
  for (size_t i = 0; i < l.objects.size(); ++i) {
    const auto& o = l.objects[i];
    std::printf("  %3zu %-20s (%7.3f, %6.3f, %7.3f) (%5.3f, %5.3f, %5.3f) %7.3f (%6.1f)\n", i,
                o.label.c_str(), o.position.x, o.position.y, o.position.z, o.half_size.x,
                o.half_size.y, o.half_size.z, o.yaw, o.yaw * kRadToDeg);
  }
  return 0;
}

int inspect_dataset(const InspectArgs& a) {
  cofs::DatasetOptions opts;
  opts.splits = {"train", "val", "test"};
  if (!a.split_csv.empty()) opts.split_csv = a.split_csv;
  const cofs::Dataset ds = cofs::Dataset::open(a.path, opts);
  const cofs::DatasetStats& st = ds.stats();
  std::map<std::string, int> per_split;
  std::map<std::string, std::map<std::string, int>> classes;  // label -> split -> count
  std::vector<int> histogram;
  std::vector<std::pair<std::string, std::string>> errors;
  for (size_t i = 0; i < ds.size(); ++i) {
    ++per_split[ds.split_of(i)];
    try {
      const cofs::Layout l = ds.load(i);
      if (histogram.size() <= l.objects.size()) histogram.resize(l.objects.size() + 1, 0);
      ++histogram[l.objects.size()];
      for (const auto& o : l.objects) ++classes[o.label][ds.split_of(i)];
    } catch (const cofs::InputError& e) {
      errors.emplace_back(ds.room_name(i), e.what());
    }
  }
  const cofs::AttrBounds bounds = st.bounds();
  if (a.json) {
    ordered_json cls = ordered_json::object();
    for (const auto& t : st.object_types) {
      ordered_json c = {{"total", 0}};
      int total = 0;
      for (const auto& s : opts.splits) {
        const auto it = classes.find(t);
        const int n = it == classes.end() || !it->second.count(s) ? 0 : it->second.at(s);
        c[s] = n;
        total += n;
      }
      c["total"] = total;
      cls[t] = c;
    }
    ordered_json bj = ordered_json::object();
    for (int k = 0; k < cofs::kNumAttrs; ++k) {
      bj[cofs::attr_name(k)] = {shortest(bounds.lo[static_cast<size_t>(k)]),
                                shortest(bounds.hi[static_cast<size_t>(k)])};
    }
    ordered_json errs = ordered_json::array();
    for (const auto& [room, msg] : errors) errs.push_back({{"room", room}, {"error", msg}});
    const ordered_json j = {
        {"path", a.path}, {"room_type", st.room_type},  {"rooms", ds.size()}, {"splits", per_split},
        {"classes", cls}, {"object_counts", histogram}, {"bounds", bj},       {"errors", errs}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s: %zu rooms (%s), %d object types\n", a.path.c_str(), ds.size(),
                st.room_type.empty() ? "room type unknown" : st.room_type.c_str(),
                st.n_object_types());
    std::printf("splits:");
    for (const auto& s : opts.splits)
      std::printf(" %s %d", s.c_str(), per_split.count(s) ? per_split.at(s) : 0);
    std::printf("\n\nclasses (objects per split):\n  %-22s %7s %7s %7s %7s\n", "class", "train",
                "val", "test", "total");
    for (const auto& t : st.object_types) {
      const auto it = classes.find(t);
      auto get = [&](const char* s) {
        return it == classes.end() || !it->second.count(s) ? 0 : it->second.at(s);
      };
      std::printf("  %-22s %7d %7d %7d %7d\n", t.c_str(), get("train"), get("val"), get("test"),
                  get("train") + get("val") + get("test"));
    }
    std::printf("\nobjects per room:\n");
    int most = 0;
    for (int c : histogram) most = std::max(most, c);
    for (size_t n = 0; n < histogram.size(); ++n) {
      if (histogram[n] == 0) continue;
      const int bar = most > 0 ? static_cast<int>(std::lround(40.0 * histogram[n] / most)) : 0;
      std::printf("  %3zu %6d %s\n", n, histogram[n],
                  std::string(static_cast<size_t>(std::max(bar, 1)), '#').c_str());
    }
    std::printf("\nbounds (dataset_stats.txt, train+val):\n");
    for (int k = 0; k < cofs::kNumAttrs; ++k) {
      std::printf("  %-4s %9.4f .. %9.4f\n", cofs::attr_name(k), bounds.lo[static_cast<size_t>(k)],
                  bounds.hi[static_cast<size_t>(k)]);
    }
    if (!errors.empty()) std::printf("\n%zu rooms failed to load\n", errors.size());
  }
  for (const auto& [room, msg] : errors) spdlog::error("{}", msg);
  return errors.empty() ? 0 : 2;
}

cofs::cli::Runner setup_inspect(CLI::App& app) {
  auto a = std::make_shared<InspectArgs>();
  app.add_option("path", a->path,
                 "dataset folder, ATISS room folder, boxes.npz, or a checkpoint (.pt)")
      ->required();
  app.add_option("--room-type", a->room_type,
                 "class list for a room without dataset_stats.txt beside it");
  app.add_option("--split-csv", a->split_csv,
                 "split CSV of a dataset (default: splits.csv or the only *.csv)");
  app.add_flag("--json", a->json, "machine-readable JSON on stdout");
  return [a]() {
    fs::path p = a->path;
    if (p.filename().empty()) p = p.parent_path();  // "room/" -> "room"
    if (!fs::exists(p)) throw cofs::InputError(a->path + ": no such file or folder");
    if (p.extension() == ".pt") {  // a checkpoint: its self-describing metadata
      const nlohmann::json meta = nlohmann::json::parse(cofs::read_checkpoint_meta(p).to_json());
      std::printf("%s\n", meta.dump(a->json ? -1 : 2).c_str());
      return 0;
    }
    if (fs::is_directory(p) && !fs::exists(p / "boxes.npz")) {
      if (!fs::exists(p / "dataset_stats.txt")) {
        throw cofs::InputError(
            a->path +
            ": neither a dataset folder (no dataset_stats.txt) nor a room folder "
            "(no boxes.npz)");
      }
      return inspect_dataset(*a);
    }
    return inspect_room(*a, p);
  };
}

COFS_COMMAND("inspect", "Summarise an ATISS-format dataset folder, one room, or a checkpoint",
             setup_inspect);

}  // namespace
