// The 3D-FRONT importer (see front_import.h): four steps, each a function.
//   1. parse_houses     (parallel)   house JSON -> rooms of the wanted type + all ids
//   2. select_rooms     (sequential) parse-level drops, dedup of instance ids, the
//                                    filters that need no model
//   3. build_rooms      (parallel)   model bounds -> boxes, height filters, Layout, write
//   4. write_dataset_files            splits.csv, dataset_stats.txt, import_summary.json
#include "data/front_import.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include "core/error.h"
#include "core/file_io.h"
#include "core/progress.h"
#include "data/atiss_room.h"
#include "data/dataset.h"
#include "data/dataset_stats.h"
#include "data/front_categories.h"
#include "data/front_house.h"
#include "layout/room_type.h"

namespace cofs {

namespace {

namespace fs = std::filesystem;

// Runs f(i) for i in [0, n) on `jobs` threads. f handles its own InputErrors; any other
// exception stops the remaining work and is rethrown here.
template <typename F>
void parallel_for(size_t n, int jobs, F&& f) {
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&]() {
    for (size_t i; !failed && (i = next++) < n;) {
      try {
        f(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed = true;
      }
    }
  };
  const size_t t = std::min<size_t>(static_cast<size_t>(std::max(1, jobs)), std::max<size_t>(n, 1));
  std::vector<std::thread> pool;
  for (size_t j = 1; j < t; ++j) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

// A Progress shared by worker threads.
class SharedProgress {
 public:
  SharedProgress(const std::string& label, int64_t total, bool on) {
    if (on) bar_.emplace(label, total);
  }
  void tick() {
    const std::lock_guard<std::mutex> lock(m_);
    if (bar_) bar_->update(1);
  }
  void finish(const std::string& info) {
    if (bar_) bar_->finish(info);
  }

 private:
  std::mutex m_;
  std::optional<Progress> bar_;
};

// One id a line, stripped (ATISS: set(l.strip() for l in f)).
std::set<std::string> read_id_list(const fs::path& path) {
  std::set<std::string> out;
  if (path.empty()) return out;
  std::istringstream in(read_file(path));
  for (std::string line; std::getline(in, line);) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos) continue;
    const auto e = line.find_last_not_of(" \t\r");
    out.insert(line.substr(b, e - b + 1));
  }
  return out;
}

bool valid_name_part(const std::string& s) {
  if (s.empty() || s == "." || s == "..") return false;
  return std::none_of(s.begin(), s.end(), [](char c) {
    return c == '_' || c == '/' || c == '\\' || c == ',' || c == '\n' || c == '\r' || c == '\0' ||
           static_cast<unsigned char>(c) < 0x20;
  });
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Split of a room when no split CSV is given: a hash of its id, 80 / 10 / 10.
std::string hashed_split(const std::string& id) {
  uint64_t h = 1469598103934665603ULL;  // FNV-1a
  for (unsigned char c : id) h = (h ^ c) * 1099511628211ULL;
  const uint64_t k = h % 10;
  return k == 0 ? "test" : k == 1 ? "val" : "train";
}

// ------------------------------------------------------------------ model bounds cache

class BoundsCache {
 public:
  explicit BoundsCache(fs::path file) : file_(std::move(file)) {
    std::error_code ec;
    if (!fs::is_regular_file(file_, ec)) return;
    std::istringstream in(read_file(file_));
    for (std::string line; std::getline(in, line);) {
      std::istringstream ls(line);
      Entry e;
      std::string jid;
      if (ls >> jid >> e.size >> e.mtime >> e.b.min[0] >> e.b.min[1] >> e.b.min[2] >> e.b.max[0] >>
          e.b.max[1] >> e.b.max[2]) {
        entries_[jid] = e;
      }
    }
  }

  // The bounds of <future>/<jid>/raw_model.obj; InputError when missing or malformed.
  ObjBounds get(const fs::path& future_dir, const std::string& jid, FrontImportSummary& counts) {
    const fs::path obj = future_dir / jid / "raw_model.obj";
    std::error_code ec;
    const uint64_t size = fs::file_size(obj, ec);
    if (ec) throw InputError(obj.string() + ": missing (" + ec.message() + ")");
    const auto mtime =
        static_cast<int64_t>(fs::last_write_time(obj, ec).time_since_epoch().count());
    {
      const std::lock_guard<std::mutex> lock(m_);
      const auto it = entries_.find(jid);
      if (it != entries_.end() && it->second.size == size && it->second.mtime == mtime) {
        ++counts.models_cached;
        return it->second.b;
      }
    }
    const ObjBounds b = read_obj_bounds(obj);
    const std::lock_guard<std::mutex> lock(m_);
    // Another job may have read the same model meanwhile: the first to store it counts
    // the read, so the counts do not depend on the number of jobs or their timing.
    const auto it = entries_.find(jid);
    if (it != entries_.end() && it->second.size == size && it->second.mtime == mtime) {
      ++counts.models_cached;
      return it->second.b;
    }
    entries_[jid] = Entry{size, mtime, b};
    ++counts.models_read;
    if (++dirty_ >= 2000) save_locked();
    return b;
  }

  void save() {
    const std::lock_guard<std::mutex> lock(m_);
    if (dirty_ > 0) save_locked();
  }

 private:
  struct Entry {
    uint64_t size = 0;
    int64_t mtime = 0;
    ObjBounds b;
  };
  void save_locked() {
    std::ostringstream out;
    out.precision(17);
    for (const auto& [jid, e] : entries_) {
      if (jid.find_first_of(" \t\r\n") != std::string::npos) continue;
      out << jid << '\t' << e.size << '\t' << e.mtime;
      for (double v : e.b.min) out << '\t' << v;
      for (double v : e.b.max) out << '\t' << v;
      out << '\n';
    }
    write_file_atomic(file_, out.str());
    dirty_ = 0;
  }

  fs::path file_;
  std::mutex m_;
  std::map<std::string, Entry> entries_;
  size_t dirty_ = 0;
};

// ------------------------------------------------------------------ step 1: parse

struct ParsedHouse {
  std::string json_path;
  std::string error;             // malformed house: why
  std::vector<FrontRoom> rooms;  // every room; other types without pieces and floor
  std::vector<bool> wanted;      // rooms[i] is of the wanted type
};

ParsedHouse parse_one_house(const fs::path& file, const FrontRoomFilter& filter) {
  ParsedHouse out;
  const std::string name = file.filename().string();
  out.json_path = name.substr(0, name.find('.'));
  try {
    FrontHouse h = parse_front_house(read_file(file), out.json_path, file.string());
    for (auto& r : h.rooms) {
      const bool wanted = lower(r.type).find(filter.type_substring) != std::string::npos;
      if (!wanted) {  // keep what the dedup of instance ids needs only
        const size_t n = r.pieces.size();
        r.pieces.clear();
        r.pieces.resize(std::min<size_t>(n, 2));
        r.floor_vertices.clear();
        r.floor_faces.clear();
      }
      out.rooms.push_back(std::move(r));
      out.wanted.push_back(wanted);
    }
  } catch (const InputError& e) {
    out.error = e.what();
    out.rooms.clear();
    out.wanted.clear();
  }
  return out;
}

// ------------------------------------------------------------------ step 2: select

struct Candidate {
  std::string json_path;
  FrontRoom room;
  std::vector<std::string> labels;  // class per piece
  std::string split;
};

class Drops {
 public:
  explicit Drops(FrontImportSummary& s) : s_(s) {}
  void add(const std::string& house, const std::string& room, const std::string& reason,
           const std::string& detail) {
    const std::lock_guard<std::mutex> lock(m_);
    ++s_.dropped[reason];
    if (reason != "other_room_type") s_.drops.push_back({house, room, reason, detail});
  }

 private:
  FrontImportSummary& s_;
  std::mutex m_;
};

// "reason: detail" -> {reason, detail}
std::pair<std::string, std::string> split_reason(const std::string& s) {
  const size_t c = s.find(": ");
  if (c == std::string::npos) return {s, ""};
  return {s.substr(0, c), s.substr(c + 2)};
}

struct Lists {
  std::map<std::string, std::string> model_info;
  std::set<std::string> invalid_rooms, blacklist;
  std::map<std::string, std::string> splits;  // empty: hashed
  bool have_splits = false;
};

// The reason a room of the wanted type fails a filter that needs no model, or "".
std::string model_free_filters(Candidate& c, const FrontRoomFilter& f, const Lists& lists) {
  const FrontRoom& r = c.room;
  const auto n = static_cast<int>(r.pieces.size());
  if (n < f.min_objects) {
    return "too_few_objects: " + std::to_string(n) + " pieces, fewer than " +
           std::to_string(f.min_objects);
  }
  if (f.max_objects >= 0 && n > f.max_objects) {
    return "too_many_objects: " + std::to_string(n) + " pieces, more than " +
           std::to_string(f.max_objects);
  }
  for (const auto& p : r.pieces) {
    const auto info = lists.model_info.find(p.jid);
    if (info == lists.model_info.end()) {
      return "unmapped_category: piece " + p.uid + ": model " + p.jid +
             " is not in model_info.json";
    }
    const auto cls = f.categories.find(info->second);
    if (cls == f.categories.end()) {
      return "unmapped_category: piece " + p.uid + " (model " + p.jid + ") has the category '" +
             info->second + "', which " + f.room_type + " does not map";
    }
    c.labels.push_back(cls->second);
  }
  if (lists.invalid_rooms.count(r.instance_id)) return "invalid_room: listed in the invalid rooms";
  for (const auto& p : r.pieces) {
    if (lists.blacklist.count(p.jid))
      return "blacklisted_model: piece " + p.uid + " (model " + p.jid + ")";
  }
  if (!f.needs_one_of.empty() &&
      std::none_of(c.labels.begin(), c.labels.end(), [&](const std::string& l) {
        return std::find(f.needs_one_of.begin(), f.needs_one_of.end(), l) != f.needs_one_of.end();
      })) {
    return "missing_required_class: none of its pieces is a double, single or kids bed";
  }
  if (r.floor_faces.empty()) return "no_floor: the room has no Floor mesh";
  double lo_x = r.floor_vertices[0][0], hi_x = lo_x, lo_z = r.floor_vertices[0][2], hi_z = lo_z;
  for (const auto& v : r.floor_vertices) {
    lo_x = std::min(lo_x, v[0]);
    hi_x = std::max(hi_x, v[0]);
    lo_z = std::min(lo_z, v[2]);
    hi_z = std::max(hi_z, v[2]);
  }
  if (hi_x - lo_x > f.max_extent || hi_z - lo_z > f.max_extent) {
    return "floor_too_large: the floor spans " + std::to_string(hi_x - lo_x) + " x " +
           std::to_string(hi_z - lo_z) + " m, more than " + std::to_string(f.max_extent) +
           " per axis";
  }
  if (lists.have_splits) {
    const auto s = lists.splits.find(r.instance_id);
    if (s == lists.splits.end()) return "not_in_splits: the split CSV does not list it";
    c.split = s->second;
  } else {
    c.split = hashed_split(r.instance_id);
  }
  return "";
}

std::vector<Candidate> select_rooms(std::vector<ParsedHouse>& houses, const FrontRoomFilter& f,
                                    const Lists& lists, FrontImportSummary& s, Drops& drops) {
  std::set<std::string> unique_ids;
  std::vector<Candidate> out;
  for (auto& h : houses) {
    if (!h.error.empty()) {
      ++s.houses_failed;
      drops.add(h.json_path, "", "malformed_house", h.error);
      continue;
    }
    for (size_t i = 0; i < h.rooms.size(); ++i) {
      FrontRoom& r = h.rooms[i];
      ++s.rooms_seen;
      // ATISS's parse: invalid (scale) rooms and rooms with at most one piece are never
      // registered, then the first room of each instance id wins, whatever its type.
      std::string reason;
      if (!r.invalid.empty()) {
        reason = r.invalid;
      } else if (r.pieces.size() <= 1) {
        reason = "too_few_pieces: " + std::to_string(r.pieces.size()) +
                 " valid furniture piece(s), ATISS needs 2";
      } else if (!unique_ids.insert(r.instance_id).second) {
        reason = "duplicate_instance_id: an earlier room has the same instance id";
      }
      if (!h.wanted[i]) {
        drops.add(h.json_path, r.instance_id, "other_room_type", r.type);
        continue;
      }
      if (reason.empty() && (!valid_name_part(r.instance_id) || !valid_name_part(h.json_path))) {
        reason =
            "bad_name: the house name or instance id is empty or holds '_', '/', ',' or a control "
            "character";
      }
      Candidate c;
      c.json_path = h.json_path;
      c.room = std::move(r);
      if (reason.empty()) reason = model_free_filters(c, f, lists);
      if (!reason.empty()) {
        const auto [key, detail] = split_reason(reason);
        drops.add(h.json_path, c.room.instance_id, key, detail);
        continue;
      }
      out.push_back(std::move(c));
    }
    h.rooms.clear();
  }
  return out;
}

// ------------------------------------------------------------------ step 3: build

struct Built {
  bool ok = false;
  Layout layout;
  std::string split;
  std::string dir;
};

// Boxes, the height filters and the Layout of one candidate; "" or "reason: detail".
std::string build_room(const Candidate& c, const FrontImportOptions& opts, const RoomType& rt,
                       BoundsCache& cache, FrontImportSummary& counts, std::mutex& counts_mutex,
                       Built& out) {
  const FrontRoom& r = c.room;
  std::vector<FrontBox> boxes;
  double top = -std::numeric_limits<double>::infinity(),
         bottom = std::numeric_limits<double>::infinity();
  for (const auto& p : r.pieces) {
    ObjBounds b;
    try {
      FrontImportSummary local;
      b = cache.get(opts.future_dir, p.jid, local);
      const std::lock_guard<std::mutex> lock(counts_mutex);
      counts.models_read += local.models_read;
      counts.models_cached += local.models_cached;
    } catch (const InputError& e) {
      return std::string("missing_model: piece ") + p.uid + ": " + e.what();
    }
    try {
      boxes.push_back(front_piece_box(p, b));
    } catch (const InputError& e) {
      return std::string("tilted_piece: ") + e.what();
    }
    top = std::max(top, boxes.back().hi[1]);
    bottom = std::min(bottom, boxes.back().lo[1]);
  }
  if (top > kFrontMaxTop)
    return "too_tall: furniture reaches y = " + std::to_string(top) + " m, above 4 m";
  if (bottom < kFrontMinBottom) {
    return "below_floor: furniture reaches y = " + std::to_string(bottom) + " m, below -0.005 m";
  }

  const std::array<double, 3> centroid = front_floor_centroid(r.floor_vertices);
  Layout& l = out.layout;
  l.room_type = rt.name;
  l.scene_id = r.instance_id;
  try {
    l.floor = FloorPlan::from_triangles(
        r.floor_vertices, r.floor_faces,
        Vec3{static_cast<float>(centroid[0]), static_cast<float>(centroid[1]),
             static_cast<float>(centroid[2])});
  } catch (const InputError& e) {
    return std::string("bad_floor: ") + e.what();
  }
  AtissRoomInfo info;
  for (size_t i = 0; i < r.pieces.size(); ++i) {
    if (opts.without_lamps && (c.labels[i] == "ceiling_lamp" || c.labels[i] == "pendant_lamp"))
      continue;
    const FrontBox& b = boxes[i];
    Object o;
    o.label = c.labels[i];
    o.position = {static_cast<float>(b.centre[0] - centroid[0]),
                  static_cast<float>(b.centre[1] - centroid[1]),
                  static_cast<float>(b.centre[2] - centroid[2])};
    o.half_size = {static_cast<float>(b.half[0]), static_cast<float>(b.half[1]),
                   static_cast<float>(b.half[2])};
    o.yaw = static_cast<float>(b.yaw);
    if (!(o.half_size.x > 0 && o.half_size.y > 0 && o.half_size.z > 0)) {
      return "degenerate_model: piece " + r.pieces[i].uid + " (model " + r.pieces[i].jid +
             ") has a zero extent along an axis";
    }
    l.objects.push_back(std::move(o));
  }
  out.split = c.split;
  out.dir = c.json_path + "_" + r.instance_id;
  out.ok = true;
  return "";
}

}  // namespace

std::string FrontImportSummary::to_json() const {
  nlohmann::ordered_json j;
  j["houses"] = houses;
  j["houses_failed"] = houses_failed;
  j["rooms_seen"] = rooms_seen;
  j["rooms_written"] = rooms_written;
  j["rooms_kept_from_earlier_run"] = rooms_kept;
  j["rooms_per_split"] = rooms_per_split;
  j["models_read"] = models_read;
  j["models_cached"] = models_cached;
  j["dropped"] = dropped;
  auto& list = j["drops"] = nlohmann::ordered_json::array();
  for (const auto& d : drops) {
    list.push_back(
        {{"house", d.house}, {"room", d.room}, {"reason", d.reason}, {"detail", d.detail}});
  }
  return j.dump(1) + "\n";
}

FrontImportSummary import_3dfront(const FrontImportOptions& opts) {
  const FrontRoomFilter& filter = front_room_filter(opts.room_type);
  const RoomType& rt = room_type(opts.room_type);
  std::error_code ec;
  if (!fs::is_directory(opts.front_dir, ec))
    throw_input_error(opts.front_dir.string(), "not a folder (--front)");
  if (!fs::is_directory(opts.future_dir, ec))
    throw_input_error(opts.future_dir.string(), "not a folder (--future)");
  if (opts.out.empty()) throw InputError("no output folder (--out)");
  const fs::path info_path =
      opts.model_info.empty() ? opts.future_dir / "model_info.json" : opts.model_info;

  Lists lists;
  lists.model_info = parse_front_model_info(read_file(info_path), info_path.string());
  lists.invalid_rooms = read_id_list(opts.invalid_rooms);
  lists.blacklist = read_id_list(opts.blacklist);
  if (!opts.splits.empty()) {
    lists.splits = parse_split_csv(read_file(opts.splits), opts.splits.string());
    lists.have_splits = true;
  }

  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(opts.front_dir, ec)) {
    if (e.path().extension() == ".json" && e.is_regular_file(ec)) files.push_back(e.path());
  }
  if (ec) throw_input_error(opts.front_dir.string(), "cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());  // ATISS: sorted(os.listdir(...))
  fs::create_directories(opts.out, ec);
  if (ec) throw_input_error(opts.out.string(), "cannot create the output folder: " + ec.message());

  const int jobs = opts.jobs > 0
                       ? opts.jobs
                       : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  FrontImportSummary s;
  s.houses = files.size();
  Drops drops(s);

  // 1. Parse every house.
  std::vector<ParsedHouse> houses(files.size());
  {
    SharedProgress bar("houses", static_cast<int64_t>(files.size()), opts.progress);
    parallel_for(files.size(), jobs, [&](size_t i) {
      houses[i] = parse_one_house(files[i], filter);
      bar.tick();
    });
    bar.finish("");
  }

  // 2. Parse-level drops, dedup, the filters that need no model.
  std::vector<Candidate> cands = select_rooms(houses, filter, lists, s, drops);
  houses.clear();

  // 3. Boxes from the models, height filters, write the room folders.
  BoundsCache cache(opts.out / ".import-cache" / "raw_model_bounds.tsv");
  std::vector<Built> built(cands.size());
  std::mutex counts_mutex;
  std::atomic<size_t> written{0}, kept{0};
  {
    SharedProgress bar("rooms", static_cast<int64_t>(cands.size()), opts.progress);
    parallel_for(cands.size(), jobs, [&](size_t i) {
      const Candidate& c = cands[i];
      Built& b = built[i];
      std::string reason = build_room(c, opts, rt, cache, s, counts_mutex, b);
      if (reason.empty()) {
        const fs::path dir = opts.out / b.dir;
        std::error_code e2;
        if (fs::is_regular_file(dir / "boxes.npz", e2)) {
          ++kept;
        } else {
          AtissRoomInfo info;
          info.scene_id = c.room.instance_id;
          info.scene_type = lower(c.room.type);
          info.json_path = c.json_path;
          info.scene_uid = b.dir;
          for (size_t k = 0; k < c.room.pieces.size(); ++k) {
            if (opts.without_lamps &&
                (c.labels[k] == "ceiling_lamp" || c.labels[k] == "pendant_lamp"))
              continue;
            info.uids.push_back(c.room.pieces[k].uid);
            info.jids.push_back(c.room.pieces[k].jid);
          }
          info.floor_vertices = c.room.floor_vertices;
          info.floor_faces = c.room.floor_faces;
          info.floor_centroid = front_floor_centroid(c.room.floor_vertices);
          try {
            write_atiss_room(dir, b.layout, rt.class_labels(), rt.room_side, info);
            ++written;
          } catch (const InputError& e) {
            reason = std::string("bad_room: ") + e.what();
          }
        }
      }
      if (!reason.empty()) {
        b.ok = false;
        const auto [key, detail] = split_reason(reason);
        drops.add(c.json_path, c.room.instance_id, key, detail);
      }
      bar.tick();
    });
    bar.finish("");
  }
  cache.save();
  s.rooms_written = written;
  s.rooms_kept = kept;

  // 4. splits.csv, dataset_stats.txt (train + val), import_summary.json.
  std::vector<std::pair<std::string, std::string>> split_rows;
  std::vector<Layout> train_val;
  for (auto& b : built) {
    if (!b.ok) continue;
    split_rows.emplace_back(b.layout.scene_id, b.split);
    ++s.rooms_per_split[b.split];
    if (b.split == "train" || b.split == "val") train_val.push_back(std::move(b.layout));
  }
  std::sort(split_rows.begin(), split_rows.end());
  write_file_atomic(opts.out / "splits.csv", format_split_csv(split_rows));
  if (!train_val.empty())
    DatasetStats::compute(train_val, rt.object_types, rt.name)
        .write(opts.out / "dataset_stats.txt");
  std::sort(s.drops.begin(), s.drops.end(), [](const FrontDrop& a, const FrontDrop& b) {
    return std::tie(a.house, a.room, a.reason) < std::tie(b.house, b.room, b.reason);
  });
  write_file_atomic(opts.out / "import_summary.json", s.to_json());
  return s;
}

}  // namespace cofs
