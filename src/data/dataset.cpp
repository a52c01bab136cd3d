// ATISS-format dataset folders: split CSV, listing, lazy loading, and writing a whole
// dataset atomically (see dataset.h).
#include "data/dataset.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "core/error.h"
#include "core/file_io.h"
#include "core/progress.h"
#include "core/seed.h"
#include "data/atiss_room.h"
#include "layout/room_type.h"

namespace cofs {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

// ATISS's rule: the room's instance id is dirname.split("_")[1].
std::string instance_id_of(const std::string& dirname) {
  const size_t a = dirname.find('_');
  if (a == std::string::npos) return {};
  const size_t b = dirname.find('_', a + 1);
  return dirname.substr(a + 1, b == std::string::npos ? std::string::npos : b - a - 1);
}

bool valid_name_part(const std::string& s) {
  if (s.empty() || s == "." || s == "..") return false;
  return std::none_of(s.begin(), s.end(), [](char c) {
    return c == '_' || c == '/' || c == '\\' || c == ',' || c == '\n' || c == '\r' || c == '\0';
  });
}

}  // namespace

std::map<std::string, std::string> parse_split_csv(std::string_view text,
                                                   const std::string& where) {
  std::map<std::string, std::string> out;
  size_t line_no = 0, pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = trim(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty()) continue;
    const std::string at = "line " + std::to_string(line_no);
    const size_t comma = line.find(',');
    if (comma == std::string_view::npos || line.find(',', comma + 1) != std::string_view::npos) {
      throw_input_error(where, at + ": expected \"instanceid,split\", got \"" +
                                   std::string(line.substr(0, 80)) + "\"");
    }
    const std::string id(trim(line.substr(0, comma)));
    const std::string split(trim(line.substr(comma + 1)));
    if (id.empty() || split.empty()) {
      throw_input_error(where,
                        at + ": empty " + std::string(id.empty() ? "instance id" : "split name"));
    }
    const auto [it, inserted] = out.emplace(id, split);
    if (!inserted && it->second != split) {
      throw_input_error(where, at + ": instance id '" + id + "' is in both '" + it->second +
                                   "' and '" + split + "'");
    }
  }
  return out;
}

std::string format_split_csv(const std::vector<std::pair<std::string, std::string>>& rows) {
  std::string out;
  for (const auto& [id, split] : rows) out += id + "," + split + "\n";
  return out;
}

Dataset Dataset::open(const std::filesystem::path& dir, const DatasetOptions& opts) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const std::string where = dir.string();
  if (!fs::is_directory(dir, ec)) throw_input_error(where, "no such dataset folder");

  const fs::path stats_path = opts.stats_path.empty() ? dir / "dataset_stats.txt" : opts.stats_path;
  if (!fs::is_regular_file(stats_path, ec)) {
    throw_input_error(where, "missing dataset statistics " + stats_path.string());
  }
  fs::path csv = opts.split_csv;
  if (csv.empty()) {
    if (fs::is_regular_file(dir / "splits.csv", ec)) {
      csv = dir / "splits.csv";
    } else {
      std::vector<std::string> found;
      for (const auto& e : fs::directory_iterator(dir, ec)) {
        if (e.is_regular_file(ec) && e.path().extension() == ".csv")
          found.push_back(e.path().filename().string());
      }
      std::sort(found.begin(), found.end());
      if (found.empty())
        throw_input_error(where, "missing split CSV (no splits.csv or other *.csv file)");
      if (found.size() > 1) {
        throw_input_error(
            where, "several split CSVs (" + join(found) + "): name one with the split_csv option");
      }
      csv = dir / found[0];
    }
  }
  if (!fs::is_regular_file(csv, ec)) throw_input_error(csv.string(), "missing split CSV");
  const auto split_of = parse_split_csv(read_file(csv), csv.string());

  Dataset d;
  d.dir_ = dir;
  d.stats_ = DatasetStats::read(stats_path);
  if (d.stats_.room_type.empty()) {
    // ATISS files carry no room type: take the built-in one with the same classes, if
    // exactly one matches (living and dining rooms share a class list).
    const RoomType* match = nullptr;
    int n = 0;
    for (const auto& rt : all_room_types()) {
      if (rt.object_types == d.stats_.object_types) {
        match = &rt;
        ++n;
      }
    }
    if (n == 1) d.stats_.room_type = match->name;
  }
  const std::set<std::string> wanted(opts.splits.begin(), opts.splits.end());
  size_t n_folders = 0;
  std::vector<std::pair<std::string, std::string>> rooms;
  fs::directory_iterator it(dir, ec);
  if (ec) throw_input_error(where, "cannot list the folder: " + ec.message());
  for (const auto& e : it) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name[0] == '.' || !e.is_directory(ec)) continue;  // hidden / staging
    ++n_folders;
    const auto s = split_of.find(instance_id_of(name));
    if (s != split_of.end() && wanted.count(s->second)) rooms.emplace_back(name, s->second);
  }
  if (rooms.empty()) {
    throw_input_error(where, "no room folders in the splits " + join(opts.splits) + " (" +
                                 std::to_string(n_folders) + " folders, " +
                                 std::to_string(split_of.size()) + " ids in " +
                                 csv.filename().string() + ")");
  }
  std::sort(rooms.begin(), rooms.end());
  d.rooms_.reserve(rooms.size());
  d.splits_.reserve(rooms.size());
  for (auto& [name, split] : rooms) {
    d.rooms_.push_back(std::move(name));
    d.splits_.push_back(std::move(split));
  }
  return d;
}

std::vector<Layout> Dataset::load_all(int max_objects, const std::string& what, bool quiet) const {
  std::vector<Layout> rooms;
  rooms.reserve(size());
  Progress progress("load " + what, static_cast<int64_t>(size()));
  size_t dropped = 0;
  for (size_t i = 0; i < size(); ++i) {
    Layout l = load(i);
    if (static_cast<int>(l.objects.size()) > max_objects) {
      ++dropped;
    } else {
      rooms.push_back(std::move(l));
    }
    if (!quiet) progress.update();
  }
  if (!quiet) progress.finish();
  if (dropped > 0) {
    spdlog::warn("{}: skipped {} room(s) with more than {} objects", what, dropped, max_objects);
  }
  return rooms;
}

Layout Dataset::load(size_t i) const {
  if (i >= rooms_.size()) {
    throw std::out_of_range("Dataset::load: index " + std::to_string(i) +
                            " >= " + std::to_string(rooms_.size()));
  }
  Layout l = read_atiss_room(room_path(i) / "boxes.npz", stats_.class_labels);
  if (!stats_.room_type.empty()) l.room_type = stats_.room_type;
  return l;
}

void write_dataset(const std::filesystem::path& out, const std::vector<Layout>& rooms,
                   const std::string& room_type_name, const SplitFractions& fractions,
                   uint64_t seed, bool overwrite, const std::string& basename) {
  const std::string where = out.string();
  const RoomType& rt = room_type(room_type_name);
  if (rooms.empty()) throw_input_error(where, "no rooms to write");
  if (!(fractions.train >= 0 && fractions.val >= 0 &&
        fractions.train + fractions.val <= 1.0 + 1e-9)) {
    throw_input_error(where, "bad split fractions train " + std::to_string(fractions.train) +
                                 ", val " + std::to_string(fractions.val) +
                                 " (need >= 0 with a sum <= 1)");
  }
  if (!valid_name_part(basename)) {
    throw_input_error(where, "bad basename '" + basename + "' (non-empty, no '_', '/', ',')");
  }
  std::set<std::string> ids;
  for (size_t i = 0; i < rooms.size(); ++i) {
    const std::string& id = rooms[i].scene_id;
    if (!valid_name_part(id)) {
      throw_input_error(where, "room " + std::to_string(i) + ": bad scene_id '" + id +
                                   "' (non-empty, no '_', '/', ',')");
    }
    if (!ids.insert(id).second)
      throw_input_error(where, "room " + std::to_string(i) + ": duplicate scene_id '" + id + "'");
  }

  // Deterministic split: a seeded Fisher-Yates permutation, then train, val, test.
  const size_t n = rooms.size();
  std::vector<size_t> perm(n);
  for (size_t i = 0; i < n; ++i) perm[i] = i;
  uint64_t state = seed;
  for (size_t i = n; i > 1; --i) std::swap(perm[i - 1], perm[splitmix64_next(state) % i]);
  size_t n_train = static_cast<size_t>(std::floor(fractions.train * static_cast<double>(n) + 0.5));
  n_train = std::min(n_train, n);
  size_t n_val = static_cast<size_t>(std::floor(fractions.val * static_cast<double>(n) + 0.5));
  n_val = std::min(n_val, n - n_train);
  std::vector<std::string> split(n, "test");
  for (size_t k = 0; k < n_train + n_val; ++k) split[perm[k]] = k < n_train ? "train" : "val";

  std::vector<Layout> train_val;
  for (size_t i = 0; i < n; ++i) {
    if (split[i] != "test") train_val.push_back(rooms[i]);
  }
  if (train_val.empty())
    throw_input_error(where, "no room falls in train or val: the statistics need some");
  DatasetStats stats;
  try {
    stats = DatasetStats::compute(train_val, rt.object_types, rt.name);
  } catch (const InputError& e) {
    rethrow_with_context(where, e);
  }
  AtomicDir dir(out, overwrite);
  const std::vector<std::string> labels = rt.class_labels();
  std::vector<std::pair<std::string, std::string>> rows;
  Progress progress("writing " + where, static_cast<int64_t>(n));
  for (size_t i = 0; i < n; ++i) {
    AtissRoomInfo info;
    info.scene_id = rooms[i].scene_id;
    info.json_path = basename;
    info.scene_uid = basename + "_" + rooms[i].scene_id;
    info.scene_type = rt.name;
    write_atiss_room(dir.path() / info.scene_uid, rooms[i], labels, rt.room_side, info);
    rows.emplace_back(rooms[i].scene_id, split[i]);
    progress.update();
  }
  std::sort(rows.begin(), rows.end());
  write_file_atomic(dir.path() / "splits.csv", format_split_csv(rows));
  stats.write(dir.path() / "dataset_stats.txt");
  dir.commit();
  progress.finish();
}

}  // namespace cofs
