#include "layout/room_type.h"

#include <algorithm>
#include <initializer_list>

#include "core/error.h"

namespace cofs {

namespace {

std::vector<RoomType> make_room_types() {
  const std::vector<std::string> bedroom = {
      "armchair",         "bookshelf",    "cabinet",    "ceiling_lamp", "chair",
      "children_cabinet", "coffee_table", "desk",       "double_bed",   "dressing_chair",
      "dressing_table",   "kids_bed",     "nightstand", "pendant_lamp", "shelf",
      "single_bed",       "sofa",         "stool",      "table",        "tv_stand",
      "wardrobe"};
  const std::vector<std::string> living = {"armchair",
                                           "bookshelf",
                                           "cabinet",
                                           "ceiling_lamp",
                                           "chaise_longue_sofa",
                                           "chinese_chair",
                                           "coffee_table",
                                           "console_table",
                                           "corner_side_table",
                                           "desk",
                                           "dining_chair",
                                           "dining_table",
                                           "l_shaped_sofa",
                                           "lazy_sofa",
                                           "lounge_chair",
                                           "loveseat_sofa",
                                           "multi_seat_sofa",
                                           "pendant_lamp",
                                           "round_end_table",
                                           "shelf",
                                           "stool",
                                           "tv_stand",
                                           "wardrobe",
                                           "wine_cabinet"};
  std::vector<std::string> library;
  for (const auto& c : living) {
    if (c != "tv_stand") library.push_back(c);
  }
  library.push_back("dressing_chair");
  library.push_back("dressing_table");
  std::sort(library.begin(), library.end());

  std::vector<RoomType> rows;
  rows.push_back({"bedroom", bedroom, 3, 13, 3.1f, 6.0f});
  rows.push_back({"livingroom", living, 3, 21, 6.2f, 12.0f});
  rows.push_back({"diningroom", living, 3, 21, 6.2f, 12.0f});
  // ATISS gives libraries no upper object limit; 21 (as living/dining) bounds the
  // sequence length of the model.
  rows.push_back({"library", library, 3, 21, 3.1f, 6.0f});
  return rows;
}

}  // namespace

std::vector<std::string> RoomType::class_labels() const {
  std::vector<std::string> labels = object_types;
  labels.push_back("start");
  labels.push_back("end");
  return labels;
}

int RoomType::class_index(std::string_view label) const {
  const auto it = std::find(object_types.begin(), object_types.end(), label);
  return it == object_types.end() ? -1 : static_cast<int>(it - object_types.begin());
}

int RoomType::require_class(std::string_view label) const {
  const int i = class_index(label);
  if (i < 0) {
    throw InputError("unknown class '" + std::string(label) + "' for room type " + name);
  }
  return i;
}

const std::vector<RoomType>& all_room_types() {
  static const std::vector<RoomType> rows = make_room_types();
  return rows;
}

const RoomType& room_type(std::string_view name) {
  std::string n(name);
  if (n == "living") n = "livingroom";
  if (n == "dining") n = "diningroom";
  for (const auto& rt : all_room_types()) {
    if (rt.name == n) return rt;
  }
  std::string known;
  for (const auto& rt : all_room_types()) known += (known.empty() ? "" : ", ") + rt.name;
  throw InputError("unknown room type '" + std::string(name) + "' (known: " + known + ")");
}

bool is_ceiling_object(std::string_view label) {
  return label == "ceiling_lamp" || label == "pendant_lamp";
}

namespace {

bool is_one_of(std::string_view label, std::initializer_list<const char*> labels) {
  for (const char* l : labels) {
    if (label == l) return true;
  }
  return false;
}

}  // namespace

bool is_bed(std::string_view label) {
  return is_one_of(label, {"double_bed", "single_bed", "kids_bed"});
}

bool is_sofa(std::string_view label) {
  return is_one_of(label, {"multi_seat_sofa", "loveseat_sofa", "l_shaped_sofa",
                           "chaise_longue_sofa", "lazy_sofa", "sofa"});
}

bool is_key_piece(std::string_view room_type, std::string_view label) {
  if (room_type == "bedroom") return is_bed(label);
  if (room_type == "livingroom") return is_sofa(label);
  if (room_type == "diningroom") return label == "dining_table";
  return false;
}

bool is_wall_furniture(std::string_view label) {
  return is_one_of(label, {"wardrobe", "bookshelf", "shelf", "cabinet", "children_cabinet",
                           "tv_stand", "wine_cabinet", "dressing_table", "console_table"});
}

bool is_chair(std::string_view label) {
  return is_one_of(label, {"dining_chair", "chair", "chinese_chair", "dressing_chair"});
}

bool is_angled_seat(std::string_view label) {
  return is_chair(label) || is_one_of(label, {"armchair", "lounge_chair"});
}

bool is_table_chair(std::string_view label) {
  return is_one_of(label, {"dining_chair", "chair", "dressing_chair"});
}

bool is_chair_table(std::string_view label) {
  return is_one_of(label, {"dining_table", "table", "desk", "dressing_table"});
}

std::string_view table_for_chairs(std::string_view chair) {
  if (chair == "dining_chair") return "dining_table";
  if (chair == "dressing_chair") return "dressing_table";
  if (chair == "chair") return "desk";
  return "";
}

bool is_table(std::string_view label) {
  return is_one_of(label, {"dining_table", "table", "desk", "dressing_table", "coffee_table"});
}

bool may_hang_on_wall(std::string_view label) {
  return is_one_of(
      label, {"cabinet", "shelf", "bookshelf", "children_cabinet", "wine_cabinet", "tv_stand"});
}

bool is_wall_standing(std::string_view label) {
  return is_bed(label) || is_wall_furniture(label);
}

std::vector<int> wall_standing_flags(const std::vector<std::string>& labels) {
  std::vector<int> flags;
  flags.reserve(labels.size());
  for (const auto& l : labels) flags.push_back(is_wall_standing(l) ? 1 : 0);
  return flags;
}

}  // namespace cofs
