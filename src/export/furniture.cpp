// The 3D-FUTURE furniture catalogue and its retrieval (see furniture.h). The bounds cache
// is a TSV file, one model a line: "size<TAB>mtime<TAB>min x y z<TAB>max x y z<TAB>path"
// (the path last, so that it may hold spaces); an unparsable line is ignored.
#include "export/furniture.h"

#include <spdlog/spdlog.h>

#include <cstdlib>
#include <limits>
#include <sstream>

#include "core/error.h"
#include "core/file_io.h"
#include "data/front_categories.h"
#include "data/front_house.h"
#include "data/obj_bounds.h"

namespace cofs {

namespace fs = std::filesystem;

FurnitureFit furniture_fit(std::string_view name) {
  if (name == "box") return FurnitureFit::box;
  if (name == "model") return FurnitureFit::model;
  throw InputError("unknown furniture fit '" + std::string(name) + "' (use box or model)");
}

fs::path default_furniture_cache() {
  const char* xdg = std::getenv("XDG_CACHE_HOME");
  if (xdg != nullptr && *xdg != '\0') return fs::path(xdg) / "cofs" / "future_bounds.tsv";
  const char* home = std::getenv("HOME");
  if (home != nullptr && *home != '\0')
    return fs::path(home) / ".cache" / "cofs" / "future_bounds.tsv";
  return {};
}

class FurnitureCatalog::BoundsCache {
 public:
  explicit BoundsCache(fs::path file) : file_(std::move(file)) {
    std::error_code ec;
    if (file_.empty() || !fs::is_regular_file(file_, ec)) return;
    std::string text;
    try {
      text = read_file(file_);
    } catch (const InputError& e) {
      spdlog::warn("furniture: ignoring the bounds cache: {}", e.what());
      return;
    }
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) {
      const size_t tab = line.rfind('\t');
      if (tab == std::string::npos) continue;
      std::istringstream ls(line.substr(0, tab));
      Entry e;
      if (ls >> e.size >> e.mtime >> e.b.min[0] >> e.b.min[1] >> e.b.min[2] >> e.b.max[0] >>
          e.b.max[1] >> e.b.max[2]) {
        entries_[line.substr(tab + 1)] = e;
      }
    }
  }

  // Bounds of an existing OBJ; InputError when it cannot be parsed.
  ObjBounds get(const fs::path& obj, uint64_t size, FurnitureIndexSummary& s) {
    std::error_code ec;
    const auto mtime =
        static_cast<int64_t>(fs::last_write_time(obj, ec).time_since_epoch().count());
    const std::string key = fs::absolute(obj, ec).lexically_normal().string();
    const auto it = entries_.find(key);
    if (it != entries_.end() && it->second.size == size && it->second.mtime == mtime) {
      ++s.cached;
      return it->second.b;
    }
    const ObjBounds b = read_obj_bounds(obj);
    ++s.read;
    entries_[key] = Entry{size, mtime, b};
    dirty_ = true;
    return b;
  }

  // Best effort: a cache that cannot be written only costs time later.
  void save() {
    if (file_.empty() || !dirty_) return;
    std::ostringstream out;
    out.precision(std::numeric_limits<double>::max_digits10);
    for (const auto& [path, e] : entries_) {
      out << e.size << '\t' << e.mtime << '\t' << e.b.min[0] << ' ' << e.b.min[1] << ' '
          << e.b.min[2] << '\t' << e.b.max[0] << ' ' << e.b.max[1] << ' ' << e.b.max[2] << '\t'
          << path << '\n';
    }
    try {
      write_file_atomic(file_, out.str());
      dirty_ = false;
    } catch (const std::exception& e) {
      spdlog::warn("furniture: cannot write the bounds cache: {}", e.what());
    }
  }

 private:
  struct Entry {
    uint64_t size = 0;
    int64_t mtime = 0;
    ObjBounds b;
  };
  fs::path file_;
  std::map<std::string, Entry> entries_;
  bool dirty_ = false;
};

namespace {

// Whether `p` is `dir` or lies below it (both made absolute and normal; symlinks resolved
// where they exist).
bool is_inside(const fs::path& p, const fs::path& dir) {
  std::error_code ec;
  const fs::path a = fs::weakly_canonical(fs::absolute(p, ec), ec);
  const fs::path d = fs::weakly_canonical(fs::absolute(dir, ec), ec);
  auto ai = a.begin();
  for (auto di = d.begin(); di != d.end(); ++di, ++ai) {
    if (di->empty()) continue;  // a trailing separator
    if (ai == a.end() || *ai != *di) return false;
  }
  return true;
}

}  // namespace

FurnitureCatalog::FurnitureCatalog(FurnitureCatalogOptions opts) : opts_(std::move(opts)) {
  std::error_code ec;
  if (opts_.future_dir.empty()) throw InputError("--future: give the 3D-FUTURE-model folder");
  if (!fs::is_directory(opts_.future_dir, ec)) {
    throw InputError(opts_.future_dir.string() +
                     ": not a folder (expected the 3D-FUTURE-model/ folder)");
  }
  if (opts_.model_info.empty()) opts_.model_info = opts_.future_dir / "model_info.json";
  const std::string where = opts_.model_info.string();
  info_ = parse_front_model_info(read_file(opts_.model_info), where);
  if (!opts_.cache.empty() && is_inside(opts_.cache, opts_.future_dir)) {
    throw InputError(opts_.cache.string() +
                     ": the bounds cache may not be written inside the 3D-FUTURE "
                     "folder " +
                     opts_.future_dir.string());
  }
  cache_ = std::make_unique<BoundsCache>(opts_.cache);
}

FurnitureCatalog::~FurnitureCatalog() = default;

const FurnitureIndexSummary& FurnitureCatalog::index(std::string_view room_type) {
  const FrontRoomFilter& filter = front_room_filter(room_type);
  const auto found = indexes_.find(filter.room_type);
  if (found != indexes_.end()) return found->second.summary;

  Index idx;
  size_t warned = 0;
  for (const auto& [id, category] : info_) {
    const auto cls = filter.categories.find(category);
    if (cls == filter.categories.end()) continue;
    FurnitureModel m;
    m.model_id = id;
    m.label = cls->second;
    m.obj = opts_.future_dir / id / "raw_model.obj";
    std::error_code ec;
    const uint64_t size = fs::file_size(m.obj, ec);
    if (ec) {
      ++idx.summary.missing;
      continue;
    }
    try {
      const ObjBounds b = cache_->get(m.obj, size, idx.summary);
      for (int k = 0; k < 3; ++k) m.half[k] = (b.max[k] - b.min[k]) / 2.0;
    } catch (const InputError& e) {
      ++idx.summary.unreadable;
      if (warned++ < 5) spdlog::warn("furniture: skipping a model: {}", e.what());
      continue;
    }
    idx.by_label[m.label].push_back(std::move(m));
    ++idx.summary.models;
  }
  cache_->save();
  return indexes_.emplace(filter.room_type, std::move(idx)).first->second.summary;
}

const std::vector<FurnitureModel>& FurnitureCatalog::models(std::string_view room_type,
                                                            std::string_view label) {
  static const std::vector<FurnitureModel> kNone;
  index(room_type);
  const Index& idx = indexes_.find(front_room_filter(room_type).room_type)->second;
  const auto it = idx.by_label.find(label);
  return it == idx.by_label.end() ? kNone : it->second;
}

const FurnitureModel* FurnitureCatalog::closest(std::string_view room_type, std::string_view label,
                                                const Vec3& half_size) {
  const double q[3] = {half_size.x, half_size.y, half_size.z};
  const FurnitureModel* best = nullptr;
  double best_d = std::numeric_limits<double>::infinity();
  for (const FurnitureModel& m : models(room_type, label)) {
    double d = 0.0;
    for (int k = 0; k < 3; ++k) d += (m.half[k] - q[k]) * (m.half[k] - q[k]);
    if (d < best_d) {  // strict: the first model wins a tie
      best_d = d;
      best = &m;
    }
  }
  return best;
}

}  // namespace cofs
