// Scene JSON: exact round trips (every float bit pattern that is finite reads back
// identically), holes, the compact form, and every bad-input case: each must raise
// InputError whose message names the file and the JSON path of the offending field.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>

#include "core/error.h"
#include "layout/geometry.h"
#include "layout/scene_json.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

const char* kBase = R"({
  "format": "cofs-scene", "version": 1, "units": "m", "up": "+y",
  "room_type": "bedroom", "scene_id": "MasterBedroom-1",
  "floor": {"centroid": [1.5, 0, -2.25],
            "polygons": [[[-2, -1.5], [2, -1.5], [2, 1.5], [-2, 1.5]]]},
  "objects": [
    {"class": "double_bed", "position": [0, 0.45, -0.4], "half_size": [0.9, 0.45, 1.05], "yaw": 0},
    {"class": "nightstand", "position": [1.2, 0.25, -1.3], "half_size": [0.25, 0.25, 0.2], "yaw": 0.5}
  ]
})";

void expect_same(const Layout& a, const Layout& b) {
  EXPECT_EQ(a.room_type, b.room_type);
  EXPECT_EQ(a.scene_id, b.scene_id);
  ASSERT_EQ(a.floor.polygons.size(), b.floor.polygons.size());
  for (size_t i = 0; i < a.floor.polygons.size(); ++i) {
    const auto& pa = a.floor.polygons[i];
    const auto& pb = b.floor.polygons[i];
    ASSERT_EQ(pa.outer.size(), pb.outer.size());
    for (size_t k = 0; k < pa.outer.size(); ++k) {
      EXPECT_EQ(pa.outer[k].x, pb.outer[k].x);
      EXPECT_EQ(pa.outer[k].z, pb.outer[k].z);
    }
    ASSERT_EQ(pa.holes.size(), pb.holes.size());
    for (size_t h = 0; h < pa.holes.size(); ++h) {
      ASSERT_EQ(pa.holes[h].size(), pb.holes[h].size());
      for (size_t k = 0; k < pa.holes[h].size(); ++k) {
        EXPECT_EQ(pa.holes[h][k].x, pb.holes[h][k].x);
        EXPECT_EQ(pa.holes[h][k].z, pb.holes[h][k].z);
      }
    }
  }
  EXPECT_EQ(std::memcmp(&a.floor.centroid, &b.floor.centroid, sizeof(Vec3)), 0);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t i = 0; i < a.objects.size(); ++i) {
    const Object& oa = a.objects[i];
    const Object& ob = b.objects[i];
    EXPECT_EQ(oa.label, ob.label);
    // Bitwise: also tells -0 from 0.
    EXPECT_EQ(std::memcmp(&oa.position, &ob.position, sizeof(Vec3)), 0) << i;
    EXPECT_EQ(std::memcmp(&oa.half_size, &ob.half_size, sizeof(Vec3)), 0) << i;
    EXPECT_EQ(std::memcmp(&oa.yaw, &ob.yaw, sizeof(float)), 0) << i;
  }
}

TEST(SceneJson, ReadsTheBaseDocument) {
  const Layout l = scene_from_json(kBase, "scene.json");
  EXPECT_EQ(l.room_type, "bedroom");
  EXPECT_EQ(l.scene_id, "MasterBedroom-1");
  ASSERT_EQ(l.floor.polygons.size(), 1u);
  EXPECT_NEAR(l.floor.area(), 12.0, 1e-12);
  EXPECT_EQ(l.floor.centroid.x, 1.5f);
  EXPECT_EQ(l.floor.centroid.z, -2.25f);
  ASSERT_EQ(l.objects.size(), 2u);
  EXPECT_EQ(l.objects[1].label, "nightstand");
  EXPECT_EQ(l.objects[1].yaw, 0.5f);
  EXPECT_EQ(l.objects[0].half_size.z, 1.05f);
}

TEST(SceneJson, RoundTripIsExact) {
  const Layout a = scene_from_json(kBase, "scene.json");
  for (int indent : {2, 0, -1, 4}) {
    const std::string text = scene_to_json(a, indent);
    const Layout b = scene_from_json(text, "round.json");
    expect_same(a, b);
    EXPECT_EQ(scene_to_json(b, indent), text);
  }
  // The pretty form keeps one object per line.
  const std::string pretty = scene_to_json(a);
  EXPECT_NE(pretty.find("\n    {\"class\": \"double_bed\", \"position\": [0, 0.45, -0.4]"),
            std::string::npos)
      << pretty;
  EXPECT_EQ(scene_to_json(a, -1).find('\n'), std::string::npos);
}

TEST(SceneJson, RandomFloatsRoundTripBitExactly) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<uint32_t> bits;
  Layout a = scene_from_json(kBase, "scene.json");
  a.objects.clear();
  auto random_float = [&](bool positive) {
    for (;;) {
      const uint32_t u = bits(rng);
      float f;
      std::memcpy(&f, &u, 4);
      if (!std::isfinite(f) || std::abs(f) > 1e3f) continue;
      if (positive && !(f > 0.0f)) continue;
      return f;
    }
  };
  for (int i = 0; i < 3000; ++i) {
    Object o;
    o.label = "wardrobe";
    o.position = {random_float(false), random_float(false), random_float(false)};
    o.half_size = {random_float(true), random_float(true), random_float(true)};
    o.yaw = std::fmod(random_float(false), 3.0f);
    a.objects.push_back(o);
  }
  a.objects.push_back({"wardrobe", {-0.0f, 1e-45f, 3.4e-38f}, {1e-45f, 999.99994f, 0.1f}, -0.0f});
  a.floor.centroid = {random_float(false), random_float(false), random_float(false)};
  const Layout b = scene_from_json(scene_to_json(a, -1), "round.json");
  expect_same(a, b);
}

TEST(SceneJson, HolesAndSeveralPolygons) {
  json j = json::parse(kBase);
  j["floor"]["polygons"] = json::parse("[[[-3,-3],[3,-3],[3,3],[-3,3]], [[4,0],[5,0],[5,1]]]");
  j["floor"]["holes"] = json::parse("[[[[-1,-1],[1,-1],[1,1],[-1,1]]], []]");
  const Layout a = scene_from_json(j.dump(), "holes.json");
  ASSERT_EQ(a.floor.polygons.size(), 2u);
  ASSERT_EQ(a.floor.polygons[0].holes.size(), 1u);
  EXPECT_LT(signed_area(a.floor.polygons[0].holes[0]), 0.0);  // clockwise
  EXPECT_NEAR(a.floor.area(), 36.0 - 4.0 + 0.5, 1e-9);
  EXPECT_FALSE(a.floor.contains({0.0, 0.0}));
  const std::string text = scene_to_json(a);
  EXPECT_NE(text.find("\"holes\""), std::string::npos);
  expect_same(a, scene_from_json(text, "round.json"));
  // Without holes, the writer leaves the key out.
  EXPECT_EQ(scene_to_json(scene_from_json(kBase, "scene.json")).find("holes"), std::string::npos);
}

TEST(SceneJson, OptionalFieldsAndWrappedYaw) {
  json j = json::parse(kBase);
  j.erase("units");
  j.erase("up");
  j.erase("scene_id");
  j["floor"].erase("centroid");
  j["objects"][0]["yaw"] = 2 * M_PI + 0.25;
  j["objects"][1]["x_note"] = "unknown keys are ignored";
  j["room_type"] = "living";  // ATISS spelling
  j["objects"] = json::parse(
      R"([{"class": "coffee_table", "position": [0, 0.2, 0], "half_size": [0.5, 0.2, 0.3], "yaw": 7.0}])");
  const Layout l = scene_from_json(j.dump(), "opt.json");
  EXPECT_EQ(l.room_type, "livingroom");
  EXPECT_EQ(l.scene_id, "");
  EXPECT_EQ(l.floor.centroid.x, 0.0f);
  EXPECT_NEAR(l.objects[0].yaw, 7.0 - 2 * M_PI, 1e-6);
  // An empty room (a floor plan to furnish) is valid.
  j["objects"] = json::array();
  EXPECT_TRUE(scene_from_json(j.dump(), "empty.json").objects.empty());
}

TEST(SceneJson, ExampleFileReads) {
  const Layout l = read_scene_json(fs::path(COFS_SOURCE_DIR) / "examples" / "bedroom_scene.json");
  EXPECT_EQ(l.room_type, "bedroom");
  EXPECT_GE(l.objects.size(), 5u);
}

TEST(SceneJson, FilesAreWrittenAtomically) {
  const fs::path dir = fs::path(COFS_BINARY_DIR) / "test-tmp" / "scene_json";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const Layout a = scene_from_json(kBase, "scene.json");
  write_scene_json(dir / "a.json", a);
  expect_same(a, read_scene_json(dir / "a.json"));
  std::ofstream(dir / "file.txt") << "x";
  EXPECT_ANY_THROW(write_scene_json(dir / "file.txt" / "b.json", a));
  Layout bad = a;
  bad.objects[0].position.y = std::nanf("");
  EXPECT_THROW(write_scene_json(dir / "c.json", bad), InputError);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}),
            2);  // a.json, file.txt
  try {
    read_scene_json(dir / "missing.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.json"), std::string::npos) << e.what();
  }
}

struct BadCase {
  const char* name;
  std::function<void(json&)> mutate;  // applied to the base document
  const char* message;                // expected substring of the error
};

void expect_error(const std::string& text, const std::string& message, const std::string& name) {
  try {
    scene_from_json(text, "scene.json");
    ADD_FAILURE() << name << ": no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("scene.json: ", 0), 0u) << name << ": " << what;
    EXPECT_NE(what.find(message), std::string::npos)
        << name << ": got \"" << what << "\", want \"" << message << "\"";
  } catch (const std::exception& e) {
    ADD_FAILURE() << name << ": not an InputError: " << e.what();
  }
}

TEST(SceneJson, EveryBadInputNamesTheField) {
  const std::vector<BadCase> cases = {
      {"negative size", [](json& j) { j["objects"][1]["half_size"][1] = -0.2; },
       "scene.json: objects[1].half_size[1]: must be > 0, got -0.2"},
      {"zero size", [](json& j) { j["objects"][0]["half_size"][0] = 0; },
       "objects[0].half_size[0]: must be > 0, got 0"},
      {"size underflows float", [](json& j) { j["objects"][0]["half_size"][2] = 1e-50; },
       "objects[0].half_size[2]: must be > 0, got 1e-50"},
      {"size huge", [](json& j) { j["objects"][0]["half_size"][2] = 5e3; },
       "objects[0].half_size[2]: must be within"},
      {"string number", [](json& j) { j["objects"][0]["position"][2] = "0.5"; },
       "objects[0].position[2]: must be a number, got string \"0.5\""},
      {"null number", [](json& j) { j["objects"][0]["position"][0] = nullptr; },
       "objects[0].position[0]: must be a number, got null"},
      {"bool number", [](json& j) { j["objects"][0]["yaw"] = true; },
       "objects[0].yaw: must be a number, got boolean"},
      {"huge number", [](json& j) { j["objects"][0]["position"][0] = 1e300; },
       "objects[0].position[0]: must be within"},
      {"position not array", [](json& j) { j["objects"][0]["position"] = 3; },
       "objects[0].position: must be an array"},
      {"position short", [](json& j) { j["objects"][0]["position"].erase(2); },
       "objects[0].position: must have at least 3 elements, got 2"},
      {"position long", [](json& j) { j["objects"][0]["position"].push_back(1); },
       "objects[0].position: must have at most 3 elements, got 4"},
      {"missing yaw", [](json& j) { j["objects"][1].erase("yaw"); }, "objects[1].yaw: missing"},
      {"missing class", [](json& j) { j["objects"][0].erase("class"); },
       "objects[0].class: missing"},
      {"missing half_size", [](json& j) { j["objects"][0].erase("half_size"); },
       "objects[0].half_size: missing"},
      {"unknown class", [](json& j) { j["objects"][1]["class"] = "toilet"; },
       "objects[1].class: unknown class 'toilet' for room type bedroom"},
      {"class of another room type", [](json& j) { j["objects"][1]["class"] = "dining_table"; },
       "objects[1].class: unknown class 'dining_table'"},
      {"class not string", [](json& j) { j["objects"][0]["class"] = 5; },
       "objects[0].class: must be a string, got number 5"},
      {"object not object", [](json& j) { j["objects"][1] = 7; },
       "objects[1]: must be an object, got number 7"},
      {"objects not array", [](json& j) { j["objects"] = json::object(); },
       "objects: must be an array, got object"},
      {"missing objects", [](json& j) { j.erase("objects"); }, "objects: missing"},
      {"unknown room type", [](json& j) { j["room_type"] = "kitchen"; },
       "room_type: unknown room type 'kitchen'"},
      {"room type not string", [](json& j) { j["room_type"] = json::array(); },
       "room_type: must be a string, got array"},
      {"missing room type", [](json& j) { j.erase("room_type"); }, "room_type: missing"},
      {"bad version", [](json& j) { j["version"] = 2; }, "version: unsupported version 2"},
      {"version as string", [](json& j) { j["version"] = "1"; }, "version: must be the integer 1"},
      {"version as float", [](json& j) { j["version"] = 1.5; }, "version: must be the integer 1"},
      {"missing version", [](json& j) { j.erase("version"); }, "version: missing"},
      {"bad format", [](json& j) { j["format"] = "atiss"; },
       "format: must be \"cofs-scene\", got \"atiss\""},
      {"missing format", [](json& j) { j.erase("format"); }, "format: missing"},
      {"bad units", [](json& j) { j["units"] = "cm"; }, "units: must be \"m\""},
      {"bad up", [](json& j) { j["up"] = "+z"; }, "up: must be \"+y\""},
      {"scene id not string", [](json& j) { j["scene_id"] = 12; }, "scene_id: must be a string"},
      {"missing floor", [](json& j) { j.erase("floor"); }, "floor: missing"},
      {"floor not object", [](json& j) { j["floor"] = json::array(); }, "floor: must be an object"},
      {"missing polygons", [](json& j) { j["floor"].erase("polygons"); },
       "floor.polygons: missing"},
      {"no polygons", [](json& j) { j["floor"]["polygons"] = json::array(); },
       "floor.polygons: must have at least 1 elements, got 0"},
      {"self-intersecting floor",
       [](json& j) { j["floor"]["polygons"][0] = json::parse("[[-2,-2],[2,1],[2,-2],[-2,2]]"); },
       "floor.polygons[0]: polygon is self-intersecting"},
      {"two-point polygon",
       [](json& j) { j["floor"]["polygons"][0] = json::parse("[[0,0],[1,1]]"); },
       "floor.polygons[0]: must have at least 3 elements, got 2"},
      {"zero-area polygon",
       [](json& j) { j["floor"]["polygons"][0] = json::parse("[[0,0],[1,1],[2,2]]"); },
       "floor.polygons[0]: polygon has zero area"},
      {"point with three coords",
       [](json& j) { j["floor"]["polygons"][0][1] = json::parse("[2,-1.5,0]"); },
       "floor.polygons[0][1]: must have at most 2 elements, got 3"},
      {"point coordinate string", [](json& j) { j["floor"]["polygons"][0][2][1] = "x"; },
       "floor.polygons[0][2][1]: must be a number"},
      {"centroid short", [](json& j) { j["floor"]["centroid"] = json::parse("[1,2]"); },
       "floor.centroid: must have at least 3 elements"},
      {"holes count", [](json& j) { j["floor"]["holes"] = json::parse("[[], []]"); },
       "floor.holes: must have at most 1 elements, got 2"},
      {"hole outside",
       [](json& j) { j["floor"]["holes"] = json::parse("[[[[5,5],[6,5],[6,6],[5,6]]]]"); },
       "floor.holes[0]: holes must lie inside polygon 0"},
      {"hole self-intersecting",
       [](json& j) { j["floor"]["holes"] = json::parse("[[[[-1,-1],[1,0.5],[1,-1],[-1,1]]]]"); },
       "floor.holes[0][0]: polygon is self-intersecting"},
      {"overlapping polygons",
       [](json& j) { j["floor"]["polygons"].push_back(json::parse("[[0,0],[3,0],[3,3],[0,3]]")); },
       "floor.polygons: polygons must not overlap"},
      {"document not object",
       [](json& j) {
         j = json::array({1, 2});
       },
       "the document must be a JSON object, got array"},
  };
  for (const auto& c : cases) {
    json j = json::parse(kBase);
    c.mutate(j);
    expect_error(j.dump(), c.message, c.name);
  }
}

TEST(SceneJson, BadTextNamesTheProblem) {
  expect_error("", "not valid JSON", "empty");
  expect_error("{\"format\": ", "not valid JSON", "truncated");
  expect_error("{} trailing", "not valid JSON", "trailing");
  expect_error("{\"a\": \"\xff\"}", "not valid JSON", "invalid UTF-8");
  expect_error(std::string(20, '[') + std::string(20, ']'), "the document must be a JSON object",
               "nested");
  // Out-of-range number literals.
  std::string text = kBase;
  text.replace(text.find("[0, 0.45, -0.4]"), 15, "[1e400, 0.45, -0.4]");
  try {
    scene_from_json(text, "scene.json");
    ADD_FAILURE() << "1e400 accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("not valid JSON: number overflow parsing '1e400'"), std::string::npos)
        << what;
  }
  // Deep nesting must not overflow the stack.
  std::string deep = "{\"format\": " + std::string(100000, '[') + std::string(100000, ']') + "}";
  expect_error(deep, "not valid JSON: nested deeper than 32 levels", "deep");
}

}  // namespace
}  // namespace cofs
