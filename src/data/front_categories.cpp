// The ATISS category tables and room filters (see front_categories.h for the source).
#include "data/front_categories.h"

#include <cctype>

#include "core/error.h"
#include "layout/room_type.h"

namespace cofs {

namespace {

// THREED_FRONT_BEDROOM_FURNITURE (ATISS base.py).
const std::map<std::string, std::string> kBedroom = {
    {"desk", "desk"},
    {"nightstand", "nightstand"},
    {"king-size bed", "double_bed"},
    {"single bed", "single_bed"},
    {"kids bed", "kids_bed"},
    {"ceiling lamp", "ceiling_lamp"},
    {"pendant lamp", "pendant_lamp"},
    {"bookcase/jewelry armoire", "bookshelf"},
    {"tv stand", "tv_stand"},
    {"wardrobe", "wardrobe"},
    {"lounge chair/cafe chair/office chair", "chair"},
    {"dining chair", "chair"},
    {"classic chinese chair", "chair"},
    {"armchair", "armchair"},
    {"dressing table", "dressing_table"},
    {"dressing chair", "dressing_chair"},
    {"corner/side table", "table"},
    {"dining table", "table"},
    {"round end table", "table"},
    {"drawer chest/corner cabinet", "cabinet"},
    {"sideboard/side cabinet/console table", "cabinet"},
    {"children cabinet", "children_cabinet"},
    {"shelf", "shelf"},
    {"footstool/sofastool/bed end stool/stool", "stool"},
    {"coffee table", "coffee_table"},
    {"loveseat sofa", "sofa"},
    {"three-seat/multi-seat sofa", "sofa"},
    {"l-shaped sofa", "sofa"},
    {"lazy sofa", "sofa"},
    {"chaise longue sofa", "sofa"},
};

// THREED_FRONT_LIVINGROOM_FURNITURE (ATISS base.py); also the dining-room table.
const std::map<std::string, std::string> kLivingroom = {
    {"bookcase/jewelry armoire", "bookshelf"},
    {"desk", "desk"},
    {"pendant lamp", "pendant_lamp"},
    {"ceiling lamp", "ceiling_lamp"},
    {"lounge chair/cafe chair/office chair", "lounge_chair"},
    {"dining chair", "dining_chair"},
    {"dining table", "dining_table"},
    {"corner/side table", "corner_side_table"},
    {"classic chinese chair", "chinese_chair"},
    {"armchair", "armchair"},
    {"shelf", "shelf"},
    {"sideboard/side cabinet/console table", "console_table"},
    {"footstool/sofastool/bed end stool/stool", "stool"},
    {"barstool", "stool"},
    {"round end table", "round_end_table"},
    {"loveseat sofa", "loveseat_sofa"},
    {"drawer chest/corner cabinet", "cabinet"},
    {"wardrobe", "wardrobe"},
    {"three-seat/multi-seat sofa", "multi_seat_sofa"},
    {"wine cabinet", "wine_cabinet"},
    {"coffee table", "coffee_table"},
    {"lazy sofa", "lazy_sofa"},
    {"children cabinet", "cabinet"},
    {"chaise longue sofa", "chaise_longue_sofa"},
    {"l-shaped sofa", "l_shaped_sofa"},
    {"tv stand", "tv_stand"},
};

// THREED_FRONT_LIBRARY_FURNITURE (ATISS base.py): the living-room table without the TV
// stand, plus the dressing table and chair.
const std::map<std::string, std::string> kLibrary = {
    {"bookcase/jewelry armoire", "bookshelf"},
    {"desk", "desk"},
    {"pendant lamp", "pendant_lamp"},
    {"ceiling lamp", "ceiling_lamp"},
    {"lounge chair/cafe chair/office chair", "lounge_chair"},
    {"dining chair", "dining_chair"},
    {"dining table", "dining_table"},
    {"corner/side table", "corner_side_table"},
    {"classic chinese chair", "chinese_chair"},
    {"armchair", "armchair"},
    {"shelf", "shelf"},
    {"sideboard/side cabinet/console table", "console_table"},
    {"footstool/sofastool/bed end stool/stool", "stool"},
    {"barstool", "stool"},
    {"round end table", "round_end_table"},
    {"loveseat sofa", "loveseat_sofa"},
    {"drawer chest/corner cabinet", "cabinet"},
    {"wardrobe", "wardrobe"},
    {"three-seat/multi-seat sofa", "multi_seat_sofa"},
    {"wine cabinet", "wine_cabinet"},
    {"coffee table", "coffee_table"},
    {"lazy sofa", "lazy_sofa"},
    {"children cabinet", "cabinet"},
    {"chaise longue sofa", "chaise_longue_sofa"},
    {"l-shaped sofa", "l_shaped_sofa"},
    {"dressing table", "dressing_table"},
    {"dressing chair", "dressing_chair"},
};

// filter_function of ATISS __init__.py: threed_front_{bedroom,livingroom,diningroom,library}.
const std::vector<FrontRoomFilter>& filters() {
  static const std::vector<FrontRoomFilter> rows = {
      {"bedroom", "bed", 3, 13, 6.0, {"double_bed", "single_bed", "kids_bed"}, kBedroom},
      {"livingroom", "living", 3, 21, 12.0, {}, kLivingroom},
      {"diningroom", "dining", 3, 21, 12.0, {}, kLivingroom},
      {"library", "library", 3, -1, 6.0, {}, kLibrary},
  };
  return rows;
}

}  // namespace

const FrontRoomFilter& front_room_filter(std::string_view room_type_name) {
  const std::string& name = room_type(room_type_name).name;  // canonical name or InputError
  for (const auto& f : filters()) {
    if (f.room_type == name) return f;
  }
  throw InputError("no 3D-FRONT filter for the room type '" + name + "'");
}

std::string normalize_front_category(std::string_view raw) {
  std::string s;
  s.reserve(raw.size());
  for (char c : raw) s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    if (s.compare(i, 3, " / ") == 0) {
      out += '/';
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

}  // namespace cofs
