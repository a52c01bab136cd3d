// `cofs check`: which interior-design rules (src/synth/rules.h) a layout breaks. Takes a
// scene JSON, an ATISS room folder (or its boxes.npz), or a whole dataset folder (then
// prints a summary per rule). Text or --json on stdout; exit 0, or 3 with --strict when
// any rule is broken.
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "command.h"
#include "core/error.h"
#include "data/atiss_room.h"
#include "data/dataset.h"
#include "data/dataset_stats.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"
#include "synth/rules.h"

namespace {

namespace fs = std::filesystem;

struct CheckArgs {
  std::string path, room_type;
  bool json = false, strict = false;
};

nlohmann::json report_json(const std::string& where, const cofs::Layout& l,
                           const cofs::RuleReport& r) {
  nlohmann::json v = nlohmann::json::array();
  for (const auto& x : r.violations)
    v.push_back({{"rule", x.rule}, {"objects", x.objects}, {"message", x.message}});
  return {{"path", where},
          {"room_type", l.room_type},
          {"objects", l.objects.size()},
          {"rules_checked", r.rules_checked},
          {"score", r.score()},
          {"ok", r.ok()},
          {"violations", v}};
}

void print_text(const std::string& where, const cofs::Layout& l, const cofs::RuleReport& r) {
  std::printf("%s: %s, %zu objects, %d checks, %zu violations, score %.3f\n", where.c_str(),
              l.room_type.empty() ? "(no room type)" : l.room_type.c_str(), l.objects.size(),
              r.rules_checked, r.violations.size(), r.score());
  for (const auto& x : r.violations) std::printf("  %-26s %s\n", x.rule.c_str(), x.message.c_str());
}

// The class labels to read an ATISS room with: the dataset's, else the room type's.
std::vector<std::string> class_labels_for(const fs::path& room_dir, const std::string& room_type) {
  const fs::path stats = room_dir.parent_path() / "dataset_stats.txt";
  if (fs::exists(stats)) return cofs::DatasetStats::read(stats).class_labels;
  if (!room_type.empty()) return cofs::room_type(room_type).class_labels();
  throw cofs::InputError(room_dir.string() +
                         ": no dataset_stats.txt beside the room folder; pass --room-type");
}

int check_dataset(const CheckArgs& a) {
  cofs::DatasetOptions opts;
  opts.splits = {"train", "val", "test"};
  const cofs::Dataset ds = cofs::Dataset::open(a.path, opts);
  std::map<std::string, int> by_rule;
  size_t passing = 0;
  double score = 0;
  nlohmann::json rooms = nlohmann::json::array();
  for (size_t i = 0; i < ds.size(); ++i) {
    cofs::Layout l = ds.load(i);
    if (!a.room_type.empty()) l.room_type = cofs::room_type(a.room_type).name;
    const cofs::RuleReport r = cofs::check_layout(l);
    passing += r.ok();
    score += r.score();
    for (const auto& v : r.violations) ++by_rule[v.rule];
    if (a.json) rooms.push_back(report_json(ds.room_name(i), l, r));
  }
  const double n = static_cast<double>(ds.size());
  if (a.json) {
    nlohmann::json j = {{"path", a.path},
                        {"rooms", ds.size()},
                        {"passing", passing},
                        {"mean_score", score / n},
                        {"violations_by_rule", by_rule},
                        {"per_room", rooms}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s: %zu rooms, %.1f%% pass every rule, mean score %.4f\n", a.path.c_str(),
                ds.size(), 100.0 * static_cast<double>(passing) / n, score / n);
    for (const auto& [rule, count] : by_rule) {
      std::printf("  %-26s %d violations (%.2f per room)\n", rule.c_str(), count, count / n);
    }
  }
  return a.strict && passing != ds.size() ? 3 : 0;
}

std::string rules_footer() {
  std::string s = "Rules:\n";
  for (const auto& [id, text] : cofs::rule_descriptions()) s += "  " + id + ": " + text + "\n";
  return s;
}

cofs::cli::Runner setup_check(CLI::App& app) {
  auto a = std::make_shared<CheckArgs>();
  app.add_option("path", a->path, "scene JSON, ATISS room folder / boxes.npz, or dataset folder")
      ->required();
  app.add_option("--room-type", a->room_type,
                 "room type (overrides the file's; needed for a room folder "
                 "without dataset_stats.txt beside it)");
  app.add_flag("--json", a->json, "JSON report on stdout");
  app.add_flag("--strict", a->strict, "exit with 3 when any rule is broken");
  app.footer(rules_footer());
  return [a]() {
    fs::path p = a->path;
    if (p.filename().empty()) p = p.parent_path();  // "room/" -> "room"
    if (!fs::exists(p)) throw cofs::InputError(a->path + ": no such file or folder");
    if (fs::is_directory(p) && !fs::exists(p / "boxes.npz") &&
        fs::exists(p / "dataset_stats.txt")) {
      return check_dataset(*a);
    }
    cofs::Layout l;
    if (fs::is_directory(p) || p.filename() == "boxes.npz") {
      const fs::path room = fs::is_directory(p) ? p : p.parent_path();
      if (!fs::exists(room / "boxes.npz"))
        throw cofs::InputError(a->path + ": no boxes.npz in the folder");
      l = cofs::read_atiss_room(room, class_labels_for(fs::absolute(room), a->room_type));
    } else {
      l = cofs::read_scene_json(p);
    }
    if (!a->room_type.empty()) l.room_type = cofs::room_type(a->room_type).name;
    const cofs::RuleReport r = cofs::check_layout(l);
    if (a->json) {
      std::printf("%s\n", report_json(a->path, l, r).dump(2).c_str());
    } else {
      print_text(a->path, l, r);
    }
    return a->strict && !r.ok() ? 3 : 0;
  };
}

COFS_COMMAND("check", "Report which interior-design rules a layout breaks", setup_check);

}  // namespace
