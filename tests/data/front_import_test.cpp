// Tests of the raw 3D-FRONT importer (src/data/front_import.h and its helpers
// front_house.h, front_categories.h, obj_bounds.h) on the hand-made fixture
// tests/fixtures/3dfront/ (written by make_3dfront_fixture.py; each room exercises one
// ATISS filter), with numpy recomputing the expected arrays ATISS's way where available.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "core/file_io.h"
#include "data/atiss_room.h"
#include "data/dataset.h"
#include "data/front_categories.h"
#include "data/front_house.h"
#include "data/front_import.h"
#include "data/obj_bounds.h"
#include "data_test_util.h"
#include "layout/room_type.h"

namespace cofs {
namespace {

using testing::TempDir;
namespace fs = std::filesystem;

const fs::path kFix = fs::path(COFS_FIXTURES) / "3dfront";
const std::string kHouseA = "a1b2c3d4-0000-4000-8000-000000000001";
const std::string kHouseB = "b1b2c3d4-0000-4000-8000-000000000002";

FrontImportOptions fixture_options(const fs::path& out, int jobs = 2) {
  FrontImportOptions o;
  o.front_dir = kFix / "front";
  o.future_dir = kFix / "future";
  o.out = out;
  o.room_type = "bedroom";
  o.splits = kFix / "splits.csv";
  o.invalid_rooms = kFix / "invalid_rooms.txt";
  o.blacklist = kFix / "blacklist.txt";
  o.jobs = jobs;
  o.progress = false;
  return o;
}

std::map<std::string, std::string> reason_by_room(const FrontImportSummary& s) {
  std::map<std::string, std::string> m;
  for (const auto& d : s.drops) m[d.house.substr(0, 1) + ":" + d.room] = d.reason;
  return m;
}

std::set<std::string> files_under(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) out.insert(e.path().string());
  return out;
}

// ------------------------------------------------------------------ whole import

TEST(FrontImport, FixtureKeepsTheRoomsAtissKeepsAndSaysWhyTheOthersGo) {
  TempDir tmp;
  const auto before = files_under(kFix);
  const FrontImportSummary s = import_3dfront(fixture_options(tmp / "out"));
  EXPECT_EQ(files_under(kFix), before) << "the importer wrote into the input folders";
  EXPECT_EQ(s.houses, 3u);
  EXPECT_EQ(s.houses_failed, 1u);
  EXPECT_EQ(s.rooms_written, 3u);
  EXPECT_EQ(s.rooms_kept, 0u);
  EXPECT_EQ(s.rooms_per_split,
            (std::map<std::string, size_t>{{"test", 1}, {"train", 1}, {"val", 1}}));
  const std::map<std::string, size_t> dropped = {{"below_floor", 0},
                                                 {"blacklisted_model", 1},
                                                 {"duplicate_instance_id", 1},
                                                 {"floor_too_large", 1},
                                                 {"invalid_room", 1},
                                                 {"malformed_house", 1},
                                                 {"missing_model", 1},
                                                 {"missing_required_class", 1},
                                                 {"no_floor", 1},
                                                 {"not_in_splits", 1},
                                                 {"other_room_type", 2},
                                                 {"scale_out_of_range", 1},
                                                 {"too_few_pieces", 1},
                                                 {"too_tall", 1},
                                                 {"unmapped_category", 1}};
  for (const auto& [reason, n] : dropped)
    EXPECT_EQ(s.dropped.count(reason) ? s.dropped.at(reason) : 0u, n) << reason;
  const auto by_room = reason_by_room(s);
  EXPECT_EQ(by_room.at("a:SecondBedroom-102"), "scale_out_of_range");
  EXPECT_EQ(by_room.at("a:Bedroom-103"), "too_few_pieces");
  EXPECT_EQ(by_room.at("a:Bedroom-105"), "missing_model");
  EXPECT_EQ(by_room.at("a:Bedroom-107"), "unmapped_category");
  EXPECT_EQ(by_room.at("a:Bedroom-108"), "no_floor");
  EXPECT_EQ(by_room.at("b:MasterBedroom-101"), "duplicate_instance_id");
  EXPECT_EQ(by_room.at("b:Bedroom-202"), "too_tall");
  EXPECT_EQ(by_room.at("b:Bedroom-203"), "not_in_splits");
  EXPECT_EQ(by_room.at("b:Bedroom-204"), "missing_required_class");
  EXPECT_EQ(by_room.at("b:Bedroom-206"), "invalid_room");
  EXPECT_EQ(by_room.at("b:Bedroom-207"), "blacklisted_model");
  EXPECT_EQ(by_room.at("b:Bedroom-208"), "floor_too_large");
  EXPECT_EQ(by_room.at("c:"), "malformed_house");
  for (const auto& d : s.drops) {
    std::string want;
    if (d.reason == "missing_model") want = "m-missing";
    if (d.reason == "unmapped_category") want = "'tea table'";
    if (d.reason == "malformed_house") want = "malformed JSON";
    EXPECT_NE(d.detail.find(want), std::string::npos) << d.detail;
  }

  // The folder is a dataset cofs reads: every split, the stats' class list.
  DatasetOptions dopts;
  dopts.splits = {"train", "val", "test"};
  const Dataset ds = Dataset::open(tmp / "out", dopts);
  ASSERT_EQ(ds.size(), 3u);
  EXPECT_EQ(ds.room_name(0), kHouseA + "_MasterBedroom-101");
  AtissRoomInfo info;
  const Layout l = read_atiss_room(ds.room_path(0), ds.stats().class_labels, &info);
  ASSERT_EQ(l.objects.size(), 6u);  // the invalid piece is not a piece
  EXPECT_EQ(l.objects[0].label, "double_bed");
  EXPECT_EQ(l.objects[4].label, "pendant_lamp");
  EXPECT_EQ(l.objects[5].label, "chair");
  // Bed: model x [-1, 1], z [-1.1, 1.1] turned by +90 degrees about +y at (2, 0, 1.5);
  // floor centroid (2, 0, 2.5).
  EXPECT_NEAR(l.objects[0].yaw, M_PI / 2, 1e-5);
  EXPECT_NEAR(l.objects[0].position.x, 0.0, 1e-5);
  EXPECT_NEAR(l.objects[0].position.y, 0.25, 1e-5);
  EXPECT_NEAR(l.objects[0].position.z, -1.0, 1e-5);
  EXPECT_NEAR(l.objects[0].half_size.x, 1.0, 1e-6);
  EXPECT_NEAR(l.objects[0].half_size.z, 1.1, 1e-6);
  EXPECT_NEAR(l.objects[5].half_size.x, 0.36, 1e-6);  // the chair's scale 1.2 along x
  EXPECT_NEAR(l.floor.area(), 4 * 3 + 2 * 2, 1e-6);   // two floor meshes, one L
  EXPECT_EQ(info.scene_type, "masterbedroom");
  EXPECT_EQ(info.jids[3], "m-wardrobe");
  EXPECT_TRUE(fs::is_regular_file(tmp / "out" / "import_summary.json"));
  EXPECT_TRUE(fs::is_regular_file(tmp / "out" / ".import-cache" / "raw_model_bounds.tsv"));
}

TEST(FrontImport, NumpyRecomputesTheArraysAtissWay) {
  if (!testing::have_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy not available";
  TempDir tmp;
  import_3dfront(fixture_options(tmp / "out"));
  int rc = 0;
  const std::string out = testing::run_python(
      tmp.path(),
      "import runpy, sys\nsys.argv = ['check', '" + kFix.string() + "', '" +
          (tmp / "out").string() + "']\nrunpy.run_path('" +
          (kFix / "check_3dfront_import.py").string() + "', run_name='__main__')\n",
      &rc);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("ok"), std::string::npos) << out;
}

TEST(FrontImport, RerunResumesWithoutRewritingOrRemeasuring) {
  TempDir tmp;
  const FrontImportSummary first = import_3dfront(fixture_options(tmp / "out"));
  EXPECT_GT(first.models_read, 0u);
  const fs::path room = tmp / "out" / (kHouseB + "_Bedroom-201");
  const std::string bytes = read_file(room / "boxes.npz");
  fs::remove_all(tmp / "out" / (kHouseB + "_Bedroom-205"));  // as if interrupted before it

  const FrontImportSummary again = import_3dfront(fixture_options(tmp / "out", 1));
  EXPECT_EQ(again.rooms_written, 1u);
  EXPECT_EQ(again.rooms_kept, 2u);
  EXPECT_EQ(again.models_read, 0u);
  EXPECT_EQ(again.models_cached, first.models_read + first.models_cached);
  EXPECT_EQ(again.dropped, first.dropped);
  EXPECT_EQ(read_file(room / "boxes.npz"), bytes);
  EXPECT_TRUE(fs::is_regular_file(tmp / "out" / (kHouseB + "_Bedroom-205") / "boxes.npz"));
}

TEST(FrontImport, ResultDoesNotDependOnTheNumberOfJobs) {
  TempDir tmp;
  const FrontImportSummary a = import_3dfront(fixture_options(tmp / "one", 1));
  const FrontImportSummary b = import_3dfront(fixture_options(tmp / "four", 4));
  EXPECT_EQ(a.to_json(), b.to_json());
  for (const char* f : {"dataset_stats.txt", "splits.csv"}) {
    EXPECT_EQ(read_file(tmp / "one" / f), read_file(tmp / "four" / f)) << f;
  }
  const std::string room = kHouseA + "_MasterBedroom-101/boxes.npz";
  EXPECT_EQ(read_npz(tmp / "one" / room).at("translations").data,
            read_npz(tmp / "four" / room).at("translations").data);
}

TEST(FrontImport, WithoutSplitsKeepsEveryRoomAndWithoutLampsRemovesLamps) {
  TempDir tmp;
  FrontImportOptions o = fixture_options(tmp / "out");
  o.splits.clear();
  o.without_lamps = true;
  const FrontImportSummary s = import_3dfront(o);
  EXPECT_EQ(s.rooms_written, 4u);  // Bedroom-203 too
  EXPECT_EQ(s.dropped.count("not_in_splits"), 0u);
  const auto z = read_npz(tmp / "out" / (kHouseA + "_MasterBedroom-101") / "boxes.npz");
  EXPECT_EQ(z.at("class_labels").shape, (std::vector<int64_t>{5, 23}));
  EXPECT_EQ(z.at("jids").to_strings("jids").size(), 5u);
}

TEST(FrontImport, BadOptionsAreInputErrorsBeforeAnyWork) {
  TempDir tmp;
  FrontImportOptions o = fixture_options(tmp / "out");
  o.front_dir = tmp / "nowhere";
  EXPECT_INPUT_ERROR(import_3dfront(o), "not a folder (--front)");
  o = fixture_options(tmp / "out");
  o.model_info = tmp / "missing.json";
  EXPECT_THROW(import_3dfront(o), InputError);
  o = fixture_options(tmp / "out");
  o.room_type = "kitchen";
  EXPECT_THROW(import_3dfront(o), InputError);
  write_file_atomic(tmp / "bad.csv", "Bedroom-1 train\n");
  o = fixture_options(tmp / "out");
  o.splits = tmp / "bad.csv";
  EXPECT_THROW(import_3dfront(o), InputError);
  EXPECT_FALSE(fs::exists(tmp / "out" / "dataset_stats.txt"));
}

// ------------------------------------------------------------------ house JSON

const char* kHouse = R"({
  "furniture": [{"uid": "f1", "jid": "bed", "valid": true}, {"uid": "f2", "jid": "x", "valid": false},
                {"uid": "f3", "jid": "night"}],
  "mesh": [{"uid": "w", "type": "WallInner", "xyz": [0, 0, 0, 9, 9, 9, 1, 1, 1], "faces": [0, 1, 2], "uv": [0, 0]},
           {"xyz": [0, 0, 0, 2, 0, 0, 2, 0, 2], "faces": [0, 1, 2], "normal": [0, 1, 0], "uid": "fl", "type": "Floor"},
           {"uid": "fl2", "type": "Floor", "uv": [1], "xyz": [2, 0, 2, 0, 0, 2, 0, 0, 0], "faces": [0, 1, 2]}],
  "scene": {"room": [{"type": "Bedroom", "instanceid": "Bedroom-1", "children": [
      {"ref": "f1", "pos": [1, 0, 1], "rot": [0, 0, 0, 1], "scale": [1, 1, 1]},
      {"ref": "f2", "pos": [1, 0, 1], "rot": [0, 0, 0, 1], "scale": [1, 1, 1]},
      {"ref": "f3", "pos": [1, 0, 1], "rot": [0, 0, 0, 1], "scale": [1, 1, 1]},
      {"ref": "w", "pos": [0, 0, 0], "rot": [0, 0, 0, 1], "scale": [1, 1, 1]},
      {"ref": "fl", "pos": [5, 5, 5], "rot": [0, 1, 0, 0], "scale": [3, 3, 3]},
      {"ref": "fl2", "pos": [0, 0, 0], "rot": [0, 0, 0, 1], "scale": [1, 1, 1]},
      {"ref": "unknown", "pos": [0, 0, 0], "rot": [0, 0, 0, 1], "scale": [1, 1, 1]}]},
    {"type": "Bedroom", "instanceid": "Bedroom-2", "children": [{"ref": "f1", "pos": [1, 0], "rot": [0, 0, 0, 1]}]}
  ]}})";

TEST(FrontHouse, KeepsValidPiecesAndRawFloorMeshesOnly) {
  const FrontHouse h = parse_front_house(kHouse, "house", "house.json");
  ASSERT_EQ(h.rooms.size(), 2u);
  const FrontRoom& r = h.rooms[0];
  ASSERT_EQ(r.pieces.size(), 1u);  // f2 invalid, f3 without "valid"
  EXPECT_EQ(r.pieces[0].jid, "bed");
  ASSERT_EQ(r.floor_vertices.size(), 6u);  // the wall is not floor
  EXPECT_EQ(r.floor_vertices[1][0], 2.0);  // raw xyz: the child's transform is ignored
  EXPECT_EQ(r.floor_faces[1], (std::array<int64_t, 3>{3, 4, 5}));  // offset into the concatenation
  EXPECT_TRUE(r.invalid.empty());
  EXPECT_EQ(h.rooms[1].invalid.rfind(
                "malformed_room: scene.room[1].children[0].pos: expected 3 numbers", 0),
            0u)
      << h.rooms[1].invalid;
}

TEST(FrontHouse, MalformedHousesNameTheProblem) {
  const std::string text = kHouse;
  EXPECT_INPUT_ERROR(parse_front_house(text.substr(0, text.size() / 2), "h", "h.json"),
                     "h.json: malformed JSON");
  EXPECT_INPUT_ERROR(parse_front_house("[1, 2]", "h", "h.json"), "h.json: expected a JSON object");
  EXPECT_INPUT_ERROR(parse_front_house(R"({"furniture": {}, "mesh": []})", "h", "h.json"),
                     "furniture: expected an array");
  EXPECT_INPUT_ERROR(parse_front_house(R"({"furniture": [], "mesh": []})", "h", "h.json"),
                     "scene.room: expected an array");
  EXPECT_INPUT_ERROR(
      parse_front_house(R"({"furniture": [{"uid": 3, "jid": "a", "valid": true}], "mesh": []})",
                        "h", "h.json"),
      "furniture[0].uid: expected a string");
  const FrontHouse bad_floor = parse_front_house(
      R"({"furniture": [], "mesh": [{"uid": "m", "type": "Floor", "xyz": [0, 0, 0], "faces": [0, 1, 2]}],
          "scene": {"room": [{"type": "Bedroom", "instanceid": "B-1", "children": [{"ref": "m"}]}]}})",
      "h", "h.json");
  EXPECT_NE(bad_floor.rooms[0].invalid.find("mesh[0].faces[1]: expected a vertex index below 1"),
            std::string::npos)
      << bad_floor.rooms[0].invalid;
}

TEST(FrontHouse, ZeroScaleMarksTheRoom) {
  const FrontHouse h = parse_front_house(
      R"({"furniture": [{"uid": "f", "jid": "j", "valid": true}], "mesh": [],
          "scene": {"room": [{"type": "Bedroom", "instanceid": "B-1", "children": [
              {"ref": "f", "pos": [0, 0, 0], "rot": [0, 0, 0, 1], "scale": [1, 0, 1]}]}]}})",
      "h", "h.json");
  EXPECT_EQ(h.rooms[0].invalid.rfind("scale_out_of_range: ", 0), 0u) << h.rooms[0].invalid;
}

TEST(FrontHouse, PieceBoxFollowsTheToolboxRotation) {
  ObjBounds m;
  m.min = {-1.0, 0.0, -0.5};
  m.max = {3.0, 1.0, 0.5};  // local centre (1, 0.5, 0)
  FrontPiece p;
  p.pos = {10, 0, 20};
  p.scale = {0.5, 2.0, 1.0};
  const double t = M_PI / 2;
  p.rot = {0, std::sin(t / 2), 0, std::cos(t / 2)};
  FrontBox b = front_piece_box(p, m);
  EXPECT_NEAR(b.yaw, M_PI / 2, 1e-12);
  // scaled centre (0.5, 1, 0) turned by +90 degrees: x' = z = 0, z' = -x = -0.5
  EXPECT_NEAR(b.centre[0], 10.0, 1e-12);
  EXPECT_NEAR(b.centre[1], 1.0, 1e-12);
  EXPECT_NEAR(b.centre[2], 19.5, 1e-12);
  EXPECT_NEAR(b.half[0], 1.0, 1e-12);
  EXPECT_NEAR(b.half[1], 1.0, 1e-12);
  EXPECT_NEAR(b.half[2], 0.5, 1e-12);
  EXPECT_NEAR(b.hi[1], 2.0, 1e-12);
  p.rot = {0, -std::sin(t / 2), 0, std::cos(t / 2)};
  EXPECT_NEAR(front_piece_box(p, m).yaw, -M_PI / 2, 1e-12);
  p.rot = {0, 1, 0, 0};  // 180 degrees: theta = pi wraps to -pi
  EXPECT_NEAR(front_piece_box(p, m).yaw, -M_PI, 1e-12);
  p.rot = {0, 0, 0, 1.0000001};  // |w| > 1 from rounding: no rotation
  EXPECT_EQ(front_piece_box(p, m).yaw, 0.0);
  p.rot = {0.7071, 0, 0.7071, 0};
  EXPECT_INPUT_ERROR(front_piece_box(p, m), "is not rotated about +y only");
}

// ------------------------------------------------------------------ model info, OBJ, tables

TEST(FrontModelInfo, NormalisesCategories) {
  const auto m = parse_front_model_info(
      R"([{"model_id": "a", "category": "Lounge Chair / Cafe Chair / Office Chair", "super-category": "Chair"},
          {"model_id": "b", "category": null}, {"model_id": "c", "category": "King-size Bed"}])",
      "model_info.json");
  EXPECT_EQ(m.at("a"), "lounge chair/cafe chair/office chair");
  EXPECT_EQ(m.at("b"), "");
  EXPECT_EQ(m.at("c"), "king-size bed");
  EXPECT_INPUT_ERROR(parse_front_model_info(R"([{"category": "x"}])", "mi.json"),
                     "mi.json: [0].model_id");
  EXPECT_INPUT_ERROR(parse_front_model_info("{", "mi.json"), "mi.json: malformed JSON");
}

TEST(FrontCategories, TablesMapOntoTheRoomTypesClasses) {
  for (const char* name : {"bedroom", "livingroom", "diningroom", "library"}) {
    const FrontRoomFilter& f = front_room_filter(name);
    std::set<std::string> classes;
    for (const auto& [cat, cls] : f.categories) {
      classes.insert(cls);
      EXPECT_EQ(normalize_front_category(cat), cat);
    }
    const auto& types = room_type(name).object_types;
    EXPECT_EQ(classes, std::set<std::string>(types.begin(), types.end())) << name;
  }
  EXPECT_EQ(front_room_filter("bedroom").categories.at("king-size bed"), "double_bed");
  EXPECT_EQ(front_room_filter("library").max_objects, -1);
  EXPECT_EQ(front_room_filter("diningroom").max_extent, 12.0);
}

TEST(ObjBoundsTest, ReadsVertexRecordsOnly) {
  const ObjBounds b = parse_obj_bounds(
      "# c\nmtllib a.mtl\nv 1 2 3\nvt 9 9\nvn 0 -7 0\nv -1.5 +4 0.25 1.0\r\nv\t0 0 -2\nf 1 2 3\n",
      "m.obj");
  EXPECT_EQ(b.min, (std::array<double, 3>{-1.5, 0, -2}));
  EXPECT_EQ(b.max, (std::array<double, 3>{1, 4, 3}));
  EXPECT_INPUT_ERROR(parse_obj_bounds("vt 1 2\nf 1 2 3\n", "m.obj"), "m.obj: no vertices");
  EXPECT_INPUT_ERROR(parse_obj_bounds("v 1 2\n", "m.obj"), "m.obj: line 1: vertex coordinate 3");
  EXPECT_INPUT_ERROR(parse_obj_bounds("v 1 nan 2\n", "m.obj"),
                     "line 1: vertex coordinate 2 is not a finite number");
  EXPECT_INPUT_ERROR(read_obj_bounds("/nonexistent/raw_model.obj"), "/nonexistent/raw_model.obj");
}

}  // namespace
}  // namespace cofs
