// Room types and their ATISS class lists, object-count limits and render windows.
//
// The table lives in room_type.cpp as data (one row per room type), taken from the
// ATISS configs (see shared/notes/atiss-3dfront.md). A dataset read from disk carries its
// own class list in dataset_stats.txt; these built-in rows are what the synthetic data
// generator, the default configs and the CLI use.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace cofs {

struct RoomType {
  std::string name;                       // "bedroom", "livingroom", "diningroom", "library"
  std::vector<std::string> object_types;  // sorted ATISS object types (no start/end)
  int min_objects = 3;                    // ATISS filter: fewer objects -> room dropped
  int max_objects = 13;                   // ATISS filter: more objects -> room dropped
  float room_side = 3.1f;                 // half width of the top-down window, metres
  float max_extent = 6.0f;                // floor extent limit per axis, metres

  int n_object_types() const { return static_cast<int>(object_types.size()); }
  // ATISS class_labels: object types + "start", "end" (in that order, last).
  std::vector<std::string> class_labels() const;
  // Index into object_types, or -1 for an unknown name.
  int class_index(std::string_view label) const;
  // Like class_index but throws InputError naming the label and the room type.
  int require_class(std::string_view label) const;
};

// All built-in room types, in a fixed order.
const std::vector<RoomType>& all_room_types();

// The built-in room type called `name` (also accepts ATISS spellings such as "living"
// or "dining"); throws InputError listing the known names.
const RoomType& room_type(std::string_view name);

// Objects hanging from the ceiling: their footprints may overlap floor furniture.
bool is_ceiling_object(std::string_view label);

// Beds: double, single and kids beds.
bool is_bed(std::string_view label);
// Furniture that stands with its back against a wall: wardrobes, shelves, bookshelves,
// cabinets, TV stands, wine cabinets, dressing and console tables (the synthetic rules).
bool is_wall_furniture(std::string_view label);
// is_bed or is_wall_furniture: the objects of the orientation metric.
bool is_wall_standing(std::string_view label);
// is_wall_standing of each of labels, as 1 / 0 (a model's per-class table: the classes the
// yaw fit's wall penalty applies to, network.angle_fit_walls "wall_standing").
std::vector<int> wall_standing_flags(const std::vector<std::string>& labels);
// Chairs of the chair-faces-table rule: dining, plain, Chinese and dressing chairs.
bool is_chair(std::string_view label);
// Chairs that come with a table (the chair_at_table rule): dining, plain and dressing
// chairs. Chinese chairs also stand alone as loose seats.
bool is_table_chair(std::string_view label);
// Tables such a chair is pulled up to: dining, plain and dressing tables, desks (is_table
// without the coffee table, which no chair of the generator stands at).
bool is_chair_table(std::string_view label);
// Tables of that rule: dining, plain, coffee and dressing tables, desks.
bool is_table(std::string_view label);
// The table a set of table chairs is drawn around when the set has none (the guard's chairs'
// pass, Sampler::reseat_chairs): dining_chair -> dining_table, dressing_chair ->
// dressing_table, chair -> desk, the pairs the synthetic data draws most; "" for other labels.
std::string_view table_for_chairs(std::string_view chair);
// Sofas: multi-seat, loveseat, L-shaped, chaise longue, lazy sofas.
bool is_sofa(std::string_view label);
// Seats set at a slight angle on purpose (pulled out from a table, turned to a corner): the
// chairs of is_chair, armchairs and lounge chairs. The only classes the synthetic rooms
// turn a few degrees off the walls (0.5-10 degrees: 64-85% of bedroom chairs, 45% of living
// armchairs, 1% of dining chairs; every other class 0%); the guard's yaw snap and the tilt
// metric leave them out.
bool is_angled_seat(std::string_view label);
// Furniture that may hang on a wall above the floor: cabinets, shelves, bookshelves, wine
// and children's cabinets, TV stands (3D-FRONT has wall-hung ones); every other floor
// object stands on the floor.
bool may_hang_on_wall(std::string_view label);
// The piece a room of the type must have (the synthetic rules bed_present, sofa_present,
// dining_table_present): a bed in a bedroom, a sofa in a living room, the dining table in
// a dining room; none for other types.
bool is_key_piece(std::string_view room_type, std::string_view label);

}  // namespace cofs
