// The rules checker: the synthetic generator's interior-design rules as checks on any
// layout (generated, synthetic or from 3D-FRONT).
//
// Every check is one (rule, object) or (rule, room) test; a failed test is one
// violation, and RuleReport::score() is the share of tests that passed. What each rule
// tests: rule_descriptions() below (listed by `cofs check --help`); the thresholds of
// the footprint, height and relation tests, shared with the sampler's guard:
// layout/plausibility.h. The overlap test also needs the two height ranges to overlap by
// more than 5 cm (kOverlapHeight); one test per floor object (a violation lists the
// object, then those it overlaps).
// Objects with non-finite or non-positive values fail "valid_values" and skip the
// geometric tests; a layout without a floor fails "floor_plan" and skips the floor tests.
#include "synth/rules.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "layout/geometry.h"
#include "layout/plausibility.h"
#include "layout/room_type.h"

namespace cofs {

namespace {

// The overlap, outside-floor, height, wall, chair, nightstand and TV thresholds:
// layout/plausibility.h.
constexpr double kOverlapHeight = 0.05;  // m of shared height range

bool valid(const Object& o) {
  const float v[7] = {o.position.x,  o.position.y,  o.position.z, o.half_size.x,
                      o.half_size.y, o.half_size.z, o.yaw};
  for (float x : v) {
    if (!std::isfinite(x)) return false;
  }
  return !o.label.empty() && o.half_size.x > 0 && o.half_size.y > 0 && o.half_size.z > 0;
}

std::string fmt(double v, int digits = 2) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string name(const Layout& l, int i) {
  return l.objects[static_cast<size_t>(i)].label + " #" + std::to_string(i);
}

class Checker {
 public:
  explicit Checker(const Layout& l) : l_(l) {}

  void check(bool passed, const std::string& rule, std::vector<int> objects,
             const std::string& message) {
    ++r_.rules_checked;
    if (!passed) r_.violations.push_back({rule, std::move(objects), message});
  }

  RuleReport run();

 private:
  const Layout& l_;
  RuleReport r_;
};

RuleReport Checker::run() {
  const auto& objs = l_.objects;
  const int n = static_cast<int>(objs.size());
  const RoomType* rt = nullptr;
  for (const auto& t : all_room_types()) {
    if (t.name == l_.room_type) rt = &t;
  }
  std::vector<bool> ok(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    ok[static_cast<size_t>(i)] = valid(objs[static_cast<size_t>(i)]);
    check(ok[static_cast<size_t>(i)], "valid_values", {i},
          name(l_, i) + ": non-finite position/size/yaw, non-positive size or empty label");
  }
  auto obj = [&](int i) -> const Object& { return objs[static_cast<size_t>(i)]; };
  auto good = [&](int i) { return static_cast<bool>(ok[static_cast<size_t>(i)]); };
  bool floor_ok = !l_.floor.empty();
  if (floor_ok) {
    for (const auto& p : l_.floor.polygons) {
      for (const auto& v : p.outer) floor_ok = floor_ok && std::isfinite(v.x) && std::isfinite(v.z);
    }
  }
  check(floor_ok, "floor_plan", {}, "the layout has no (finite) floor plan");

  // Room-level rules.
  if (rt) {
    check(n >= rt->min_objects && n <= rt->max_objects, "object_count", {},
          std::to_string(n) + " objects, " + rt->name + " allows " +
              std::to_string(rt->min_objects) + ".." + std::to_string(rt->max_objects));
    for (int i = 0; i < n; ++i) {
      if (!good(i)) continue;
      check(rt->class_index(obj(i).label) >= 0, "known_class", {i},
            name(l_, i) + ": not a class of room type " + rt->name);
    }
  }
  auto any = [&](auto pred) {
    for (int i = 0; i < n; ++i) {
      if (good(i) && pred(obj(i).label)) return true;
    }
    return false;
  };
  if (l_.room_type == "bedroom") {
    check(any(is_bed), "bed_present", {}, "bedroom without a double_bed, single_bed or kids_bed");
  }
  if (l_.room_type == "livingroom")
    check(any(is_sofa), "sofa_present", {}, "living room without a sofa");
  if (l_.room_type == "diningroom") {
    check(any([](const std::string& s) { return s == "dining_table"; }), "dining_table_present", {},
          "dining room without a dining_table");
  }

  // Per-object rules.
  for (int i = 0; i < n; ++i) {
    if (!good(i)) continue;
    const Object& o = obj(i);
    const bool ceiling = is_ceiling_object(o.label);
    if (floor_ok) {
      double dist = 0, area = 0;
      check(on_floor(o, l_.floor, &dist, &area), "outside_floor", {i},
            name(l_, i) + " is outside the floor by " + fmt(dist) + " m (" + fmt(area) + " m^2)");
    }
    if (!ceiling) {
      std::vector<int> partners = {i};
      double worst = 0;
      for (int j = 0; j < n; ++j) {
        if (j == i || !good(j) || is_ceiling_object(obj(j).label)) continue;
        if (vertical_overlap(o, obj(j)) <= kOverlapHeight) continue;
        const double a = overlap_area(o, obj(j));
        if (a > overlap_limit(o, obj(j))) {
          partners.push_back(j);
          worst = std::max(worst, a);
        }
      }
      std::string with;
      for (size_t k = 1; k < partners.size(); ++k)
        with += (k > 1 ? ", " : "") + name(l_, partners[k]);
      check(partners.size() == 1, "overlap", partners,
            name(l_, i) + " overlaps " + with + " (up to " + fmt(worst, 3) + " m^2)");
      const double bottom = bottom_height(o);
      check(bottom <= kFloating, "floating", {i},
            name(l_, i) + " floats " + fmt(bottom) + " m above the floor");
      check(bottom >= -kBelowFloor, "below_floor", {i},
            name(l_, i) + " sinks " + fmt(-bottom) + " m below the floor");
    } else {
      const double top = o.position.y + o.half_size.y, bottom = o.position.y - o.half_size.y;
      const double min_bottom = o.label == "ceiling_lamp" ? kCeilingLampBottom : kPendantBottom;
      check(lamp_height_ok(o), "lamp_height", {i},
            name(l_, i) + " spans " + fmt(bottom) + ".." + fmt(top) + " m (top must be in " +
                fmt(kLampTopLo, 1) + ".." + fmt(kLampTopHi, 1) +
                ", bottom >= " + fmt(min_bottom, 1) + ")");
    }
    if (floor_ok && is_bed(o.label)) {
      double worst = 0;
      const bool at_wall = against_wall(o, l_.floor, &worst);
      check(at_wall, "bed_against_wall", {i},
            name(l_, i) + ": headboard not against a wall (back edge up to " + fmt(worst) +
                " m from it)");
    }
    if (floor_ok && is_wall_furniture(o.label)) {
      double worst = 0;
      const bool at_wall = against_wall(o, l_.floor, &worst);
      check(
          at_wall, "wall_objects_against_wall", {i},
          name(l_, i) + ": back not against a wall (back edge up to " + fmt(worst) + " m from it)");
    }
    if (o.label == "nightstand") {
      bool near = false;
      int nearest = -1;
      for (int j = 0; j < n && !near; ++j) {
        if (!good(j) || !is_bed(obj(j).label)) continue;
        nearest = j;
        near = nightstand_beside(o, obj(j));
      }
      std::vector<int> involved = {i};
      if (nearest >= 0) involved.push_back(nearest);
      check(near, "nightstand_near_bed", involved,
            name(l_, i) + " is not beside the head of a bed");
    }
    if (is_chair(o.label)) {
      const int table = table_of_chair(o, objs);
      if (is_table_chair(o.label)) {
        bool at = false;
        for (int j = 0; j < n && !at; ++j) at = j != i && good(j) && chair_at(o, obj(j));
        check(at, "chair_at_table", {i},
              name(l_, i) + " has no dining table, table, desk or dressing table within " +
                  fmt(kChairReach, 1) + " m");
      }
      if (table >= 0) {
        const double ang = chair_table_angle(o, obj(table));
        check(ang <= kChairAngle, "chair_faces_table", {i, table},
              name(l_, i) + " faces " + fmt(ang, 0) + " degrees away from " + name(l_, table));
      }
    }
  }

  // Every TV stand is watched from a sofa (or, in bedrooms, a bed).
  for (int i = 0; i < n; ++i) {
    if (!good(i) || obj(i).label != "tv_stand") continue;
    bool seats = false, faced = false;
    int nearest = -1;
    for (int j = 0; j < n && !faced; ++j) {
      if (!good(j) || !(is_sofa(obj(j).label) || is_bed(obj(j).label))) continue;
      seats = true;
      nearest = j;
      faced = seat_faces_tv(obj(j), obj(i));
    }
    if (!seats) continue;
    check(faced, "sofa_faces_tv", {i, nearest}, name(l_, i) + " is not faced by a sofa or bed");
  }
  return r_;
}

}  // namespace

double RuleReport::score() const {
  if (rules_checked <= 0) return 1.0;
  return std::clamp(1.0 - static_cast<double>(violations.size()) / rules_checked, 0.0, 1.0);
}

RuleReport check_layout(const Layout& layout) {
  return Checker(layout).run();
}

std::vector<std::pair<std::string, std::string>> rule_descriptions() {
  return {
      {"valid_values", "positions, sizes and yaws are finite, sizes positive, labels non-empty"},
      {"floor_plan", "the layout has a floor plan"},
      {"object_count",
       "the object count is within the room type's limits (bedroom 3..13, living/dining 3..21)"},
      {"known_class", "every label is a class of the room type"},
      {"bed_present", "a bedroom has a double_bed, single_bed or kids_bed"},
      {"sofa_present", "a living room has a sofa"},
      {"dining_table_present", "a dining room has a dining_table"},
      {"outside_floor",
       "no footprint corner more than 0.1 m, and no more than 10% of a footprint, outside the "
       "floor"},
      {"overlap",
       "no floor object overlaps another by more than max(0.01 m^2, 5% of the smaller footprint) "
       "(ceiling and pendant lamps excepted)"},
      {"floating", "floor objects stand on the floor (bottom at most 0.1 m above it)"},
      {"below_floor", "no object's bottom more than 0.05 m below the floor"},
      {"lamp_height",
       "lamp tops within 2.0..4.0 m; bottoms at least 1.8 m (ceiling lamps) or 1.2 m (pendants)"},
      {"bed_against_wall",
       "a bed's headboard (back edge) is within 0.15 m of a wall, with the wall behind it"},
      {"wall_objects_against_wall",
       "wardrobes, shelves, bookshelves, cabinets, TV stands, wine cabinets, dressing "
       "and console tables stand with their back within 0.15 m of a wall"},
      {"nightstand_near_bed", "a nightstand stands within 0.6 m of a bed, beside its head half"},
      {"chair_at_table",
       "every dining, plain or dressing chair stands within 0.5 m of a dining, plain or dressing "
       "table or a desk (Chinese chairs may stand alone)"},
      {"chair_faces_table", "a chair within 0.5 m of a table faces it (within 60 degrees)"},
      {"sofa_faces_tv",
       "a TV stand is faced (within 45 degrees) by a sofa or bed, where the room has one"},
  };
}

}  // namespace cofs
