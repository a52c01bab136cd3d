// Reads the layout behind a CLI argument (scene JSON, ATISS room folder, boxes.npz);
// see layout_input.h.
#include "layout_input.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>

#include "core/error.h"
#include "data/dataset_stats.h"
#include "data/npz.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"

namespace cofs::cli {

namespace fs = std::filesystem;

std::string lower_extension(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

std::string guess_room_type(const std::string& name) {
  std::string n = name;
  std::transform(n.begin(), n.end(), n.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const auto& rt : all_room_types()) {
    if (rt.name == n) return rt.name;
  }
  if (n == "living") return "livingroom";
  if (n == "dining") return "diningroom";
  // 3D-FRONT room types, lower-cased: "masterbedroom", "livingdiningroom", ...
  if (n.find("bedroom") != std::string::npos) return "bedroom";
  if (n.find("living") != std::string::npos) return "livingroom";
  if (n.find("dining") != std::string::npos) return "diningroom";
  if (n.find("library") != std::string::npos) return "library";
  return "";
}

LayoutInput read_layout_input(const std::string& path, const std::string& room_type_name) {
  fs::path p = path;
  if (p.filename().empty()) p = p.parent_path();  // "room/" -> "room"
  std::error_code ec;
  if (!fs::exists(p, ec)) throw InputError(path + ": no such file or folder");
  LayoutInput in;
  const std::string ext = lower_extension(p);
  if (!fs::is_directory(p, ec) && ext == ".json") {
    in.layout = read_scene_json(p);
    in.class_labels = room_type(in.layout.room_type).class_labels();
    return in;
  }
  fs::path npz;
  if (fs::is_directory(p, ec)) {
    npz = p / "boxes.npz";
    if (!fs::exists(npz, ec))
      throw InputError(path + ": a folder without boxes.npz (not an ATISS room folder)");
  } else if (ext == ".npz") {
    npz = p;
  } else {
    throw InputError(path + ": unknown input type '" + ext +
                     "' (expected a scene .json, an ATISS room folder or "
                     "boxes.npz)");
  }
  const fs::path stats = fs::absolute(npz).parent_path().parent_path() / "dataset_stats.txt";
  std::string rt_name;
  if (fs::exists(stats, ec)) {
    in.class_labels = DatasetStats::read(stats).class_labels;
    spdlog::debug("{}: class labels from {}", path, stats.string());
  } else if (!room_type_name.empty()) {
    rt_name = room_type(room_type_name).name;
    in.class_labels = room_type(rt_name).class_labels();
  } else {
    const Npz z = read_npz(npz);
    const auto it = z.find("scene_type");
    const std::string scene_type =
        it == z.end() ? "" : it->second.to_string(npz.string() + ": scene_type");
    rt_name = guess_room_type(scene_type);
    if (rt_name.empty()) {
      throw InputError(npz.string() + ": no dataset_stats.txt in " + stats.parent_path().string() +
                       " and the scene_type '" + scene_type +
                       "' is no built-in room type: pass --room-type");
    }
    in.class_labels = room_type(rt_name).class_labels();
    spdlog::info("{}: no dataset_stats.txt beside the room; using the built-in {} class list", path,
                 rt_name);
  }
  in.layout = read_atiss_room(npz, in.class_labels, &in.info);
  in.atiss = true;
  if (!room_type_name.empty()) rt_name = room_type(room_type_name).name;
  if (rt_name.empty()) rt_name = guess_room_type(in.layout.room_type);
  if (!rt_name.empty()) in.layout.room_type = rt_name;
  return in;
}

}  // namespace cofs::cli
