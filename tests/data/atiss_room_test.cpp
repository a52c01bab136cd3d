// boxes.npz / room_mask.png of one ATISS room: the numpy-written fixture, round trips,
// numpy reading our files, and every malformed key.
#include "data/atiss_room.h"

#include <gtest/gtest.h>
#include <png.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>

#include "core/file_io.h"
#include "data/npz.h"
#include "data_test_util.h"
#include "layout/room_type.h"
#include "render/floor_mask.h"

namespace cofs {
namespace {

using testing::fixture;
using testing::TempDir;

const std::vector<std::string>& labels() {
  static const std::vector<std::string> l = room_type("bedroom").class_labels();
  return l;
}

TEST(AtissRoom, ReadsNumpyFixture) {
  AtissRoomInfo info;
  const Layout l = read_atiss_room(fixture("atiss_boxes.npz"), labels(), &info);
  ASSERT_EQ(l.objects.size(), 3u);
  EXPECT_EQ(l.objects[0].label, "double_bed");
  EXPECT_EQ(l.objects[1].label, "nightstand");
  EXPECT_EQ(l.objects[2].label, "wardrobe");
  EXPECT_FLOAT_EQ(l.objects[0].position.x, 0.1f);
  EXPECT_FLOAT_EQ(l.objects[0].position.y, 0.55f);
  EXPECT_FLOAT_EQ(l.objects[0].half_size.z, 1.1f);
  EXPECT_FLOAT_EQ(l.objects[1].yaw, static_cast<float>(M_PI / 2));
  EXPECT_FLOAT_EQ(l.objects[2].yaw, static_cast<float>(-M_PI));
  EXPECT_EQ(l.scene_id, "MasterBedroom-28057");
  EXPECT_EQ(l.room_type, "masterbedroom");  // ATISS scene_type, as stored
  EXPECT_NEAR(l.floor.area(), 4.0 * 3.4, 1e-6);
  EXPECT_FLOAT_EQ(l.floor.centroid.x, 12.0f);
  EXPECT_FLOAT_EQ(l.floor.centroid.z, -3.3f);
  const Bounds2 b = l.floor.bounds();
  EXPECT_NEAR(b.min_x, -2.0, 1e-6);
  EXPECT_NEAR(b.max_z, 1.7, 1e-6);
  EXPECT_EQ(info.json_path, "0a9f5311-49e1-414c-ba7b-b42a171459a3");
  EXPECT_EQ(info.scene_uid, "0a9f5311-49e1-414c-ba7b-b42a171459a3_MasterBedroom-28057");
  EXPECT_EQ(info.scene_type, "masterbedroom");
  EXPECT_EQ(info.uids, (std::vector<std::string>{"1000/model", "1001/model", "1002/model"}));
  EXPECT_EQ(info.jids[2], "jid-wardrobe-2");
}

TEST(AtissRoom, ReadsARoomFolder) {
  const Layout l = read_atiss_room(
      fixture("atiss_bedroom/1b2c3d4e-0000-4000-8000-000000000001_SecondBedroom-18509"), labels());
  ASSERT_EQ(l.objects.size(), 4u);
  EXPECT_EQ(l.objects[3].label, "ceiling_lamp");
}

// The numpy fixture's room_layout must agree with our rasteriser (same convention).
TEST(AtissRoom, RoomLayoutMatchesOurFloorMask) {
  const Npz z = read_npz(fixture("atiss_boxes.npz"));
  const Layout l = read_atiss_room(fixture("atiss_boxes.npz"), labels());
  const std::vector<uint8_t> ours = rasterize_floor_mask(l.floor, 3.1f, 256, false);
  const NpyArray& theirs = z.at("room_layout");
  ASSERT_EQ(theirs.shape, (std::vector<int64_t>{256, 256, 1}));
  size_t differ = 0;
  for (size_t i = 0; i < ours.size(); ++i) differ += ours[i] != theirs.data[i];
  EXPECT_LE(differ, 256u * 2) << "pixels differing from the numpy mask";
}

Layout sample_layout() {
  Layout l;
  l.room_type = "bedroom";
  l.scene_id = "Bedroom-7";
  l.floor = FloorPlan::from_points({{-2, -1.5}, {2, -1.5}, {2, 0}, {0.5, 0}, {0.5, 1.5}, {-2, 1.5}},
                                   {5.0f, 0.1f, -7.0f});
  l.objects = {{"double_bed", {-0.5f, 0.5f, 0}, {1, 0.5f, 1.1f}, 0.25f},
               {"wardrobe", {1.2f, 1, -1}, {0.6f, 1, 0.3f}, -3.0f}};
  return l;
}

std::vector<uint8_t> read_png_gray(const std::filesystem::path& p, int* w, int* h) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, p.c_str())) return {};
  img.format = PNG_FORMAT_GRAY;
  std::vector<uint8_t> buf(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, buf.data(), 0, nullptr)) return {};
  *w = static_cast<int>(img.width);
  *h = static_cast<int>(img.height);
  return buf;
}

TEST(AtissRoom, WriteReadRoundTrip) {
  TempDir tmp;
  const Layout l = sample_layout();
  AtissRoomInfo info;
  info.json_path = "house";
  info.uids = {"u0", "u1"};
  write_atiss_room(tmp / "house_Bedroom-7", l, labels(), 3.1f, info);
  AtissRoomInfo back_info;
  const Layout back = read_atiss_room(tmp / "house_Bedroom-7", labels(), &back_info);
  ASSERT_EQ(back.objects.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.objects[i].label, l.objects[i].label);
    EXPECT_EQ(back.objects[i].position.x, l.objects[i].position.x);
    EXPECT_EQ(back.objects[i].half_size.y, l.objects[i].half_size.y);
    EXPECT_EQ(back.objects[i].yaw, l.objects[i].yaw);
  }
  EXPECT_NEAR(back.floor.area(), l.floor.area(), 1e-6);
  EXPECT_FLOAT_EQ(back.floor.centroid.x, 5.0f);
  EXPECT_FLOAT_EQ(back.floor.centroid.y, 0.1f);
  EXPECT_EQ(back.scene_id, "Bedroom-7");
  EXPECT_EQ(back.room_type, "bedroom");
  EXPECT_EQ(back_info.scene_uid, "house_Bedroom-7");
  EXPECT_EQ(back_info.uids, info.uids);
  EXPECT_EQ(back_info.jids, (std::vector<std::string>{"", ""}));

  int w = 0, h = 0;
  const auto png = read_png_gray(tmp / "house_Bedroom-7" / "room_mask.png", &w, &h);
  EXPECT_EQ(w, 256);
  EXPECT_EQ(h, 256);
  EXPECT_EQ(png, rasterize_floor_mask(l.floor, 3.1f, 256, false));
}

// The keys and dtypes of our boxes.npz are exactly those of the ATISS file.
TEST(AtissRoom, WritesExactlyTheAtissKeysAndDtypes) {
  TempDir tmp;
  write_atiss_room(tmp.path(), sample_layout(), labels(), 3.1f, {});
  const Npz ours = read_npz(tmp / "boxes.npz");
  const Npz theirs = read_npz(fixture("atiss_boxes.npz"));
  ASSERT_EQ(ours.size(), theirs.size());
  for (const auto& [k, v] : theirs) {
    SCOPED_TRACE(k);
    ASSERT_TRUE(ours.count(k));
    EXPECT_EQ(ours.at(k).dtype, v.dtype);
    EXPECT_EQ(ours.at(k).shape.size(), v.shape.size());
  }
  EXPECT_EQ(ours.at("room_layout").shape, (std::vector<int64_t>{256, 256, 1}));
  EXPECT_EQ(ours.at("class_labels").shape, (std::vector<int64_t>{2, 23}));
  EXPECT_EQ(ours.at("angles").shape, (std::vector<int64_t>{2, 1}));
}

TEST(AtissRoom, NumpyReadsOurRoom) {
  if (!testing::have_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy not available";
  TempDir tmp;
  AtissRoomInfo info;
  info.json_path = "house";
  write_atiss_room(tmp / "room", sample_layout(), labels(), 3.1f, info);
  int rc = 0;
  const std::string out = testing::run_python(tmp.path(), R"PY(
import sys, numpy as np
d = sys.argv[0].rsplit('/', 1)[0]
D = np.load(d + '/room/boxes.npz')
assert D['class_labels'].dtype == np.float32 and D['class_labels'].shape == (2, 23)
assert D['class_labels'][0].argmax() == 8 and D['class_labels'][1].argmax() == 20
assert D['translations'].dtype == np.float32 and D['translations'].shape == (2, 3)
assert abs(D['translations'][1, 0] - 1.2) < 1e-6
assert D['sizes'].shape == (2, 3) and D['angles'].shape == (2, 1)
assert abs(D['angles'][1, 0] + 3.0) < 1e-6
assert D['room_layout'].dtype == np.uint8 and D['room_layout'].shape == (256, 256, 1)
assert set(np.unique(D['room_layout'])) == {0, 255}
v, f = D['floor_plan_vertices'], D['floor_plan_faces']
assert v.dtype == np.float64 and v.shape[1] == 3 and f.shape[1] == 3
c = D['floor_plan_centroid']
assert c.shape == (3,) and abs(c[0] - 5.0) < 1e-6
area = 0.0
for a, b, e in f:
    p, q, r = v[a], v[b], v[e]
    area += abs((q[0]-p[0])*(r[2]-p[2]) - (q[2]-p[2])*(r[0]-p[0])) / 2
assert abs(area - (4*3 - 1.5*1.5)) < 1e-6, area
assert str(D['scene_id']) == 'Bedroom-7' and str(D['scene_uid']) == 'house_Bedroom-7'
assert str(D['scene_type']) == 'bedroom' and str(D['json_path']) == 'house'
assert D['uids'].shape == (2,) and D['jids'].shape == (2,)
print('ok')
)PY",
                                              &rc);
  EXPECT_EQ(rc, 0) << out;
}

// --------------------------------------------------------------- malformed rooms

class BadRoom : public ::testing::Test {
 protected:
  void SetUp() override { z_ = read_npz(fixture("atiss_boxes.npz")); }
  // Writes the edited archive and expects read_atiss_room to fail naming `substr`.
  void expect_error(const std::string& substr) {
    write_npz(tmp_ / "boxes.npz", z_);
    EXPECT_INPUT_ERROR(read_atiss_room(tmp_.path(), labels()),
                       (tmp_ / "boxes.npz").string() + ": " + substr);
  }
  void set_float(const std::string& key, std::vector<float> v, std::vector<int64_t> shape) {
    z_[key] = NpyArray::from_float(v, std::move(shape));
  }
  Npz z_;
  TempDir tmp_;
};

TEST_F(BadRoom, MissingKey) {
  z_.erase("translations");
  expect_error("missing key 'translations'");
}
TEST_F(BadRoom, TranslationsNotLBy3) {
  set_float("translations", std::vector<float>(6), {3, 2});
  expect_error("translations: shape (3, 2), expected (3, 3)");
}
TEST_F(BadRoom, LMismatchBetweenArrays) {
  set_float("sizes", std::vector<float>(12, 1), {4, 3});
  expect_error("sizes: shape (4, 3), expected (3, 3)");
}
TEST_F(BadRoom, AnglesShape) {
  set_float("angles", std::vector<float>(6), {3, 2});
  expect_error("angles: shape (3, 2), expected (3, 1)");
}
TEST_F(BadRoom, WrongClassCount) {
  set_float("class_labels", std::vector<float>(3 * 20), {3, 20});
  expect_error("class_labels: shape (3, 20), expected (L, 23)");
}
TEST_F(BadRoom, NaNInAngles) {
  set_float("angles", {0, std::numeric_limits<float>::quiet_NaN(), 0}, {3, 1});
  expect_error("angles: row 1 holds nan (not finite)");
}
TEST_F(BadRoom, InfInTranslations) {
  set_float("translations", {0, 0, 0, 0, 0, 0, 0, std::numeric_limits<float>::infinity(), 0},
            {3, 3});
  expect_error("translations: row 2 holds inf");
}
TEST_F(BadRoom, StartTokenRow) {
  std::vector<float> v(3 * 23, 0);
  v[8] = v[23 + 12] = 1;
  v[46 + 21] = 1;  // "start"
  set_float("class_labels", v, {3, 23});
  expect_error("class_labels: row 2 is the 'start' token");
}
TEST_F(BadRoom, EndTokenRow) {
  std::vector<float> v(3 * 23, 0);
  v[22] = v[23 + 12] = v[46 + 3] = 1;
  set_float("class_labels", v, {3, 23});
  expect_error("class_labels: row 0 is the 'end' token");
}
TEST_F(BadRoom, AllZeroRow) {
  std::vector<float> v(3 * 23, 0);
  v[8] = v[46 + 3] = 1;
  set_float("class_labels", v, {3, 23});
  expect_error("class_labels: row 1 is all zero");
}
TEST_F(BadRoom, AmbiguousRow) {
  std::vector<float> v(3 * 23, 0);
  v[8] = v[9] = v[23 + 1] = v[46 + 3] = 1;
  set_float("class_labels", v, {3, 23});
  expect_error("class_labels: row 0 is not one-hot");
}
TEST_F(BadRoom, StringDtypeForNumbers) {
  z_["sizes"] = NpyArray::from_strings({"a", "b", "c", "d", "e", "f", "g", "h", "i"}, {3, 3});
  expect_error("sizes: expected a numeric array");
}
TEST_F(BadRoom, FloatFaces) {
  z_["floor_plan_faces"] = NpyArray::from_double({0, 1, 2, 0, 2, 3}, {2, 3});
  expect_error("floor_plan_faces: expected an integer array, got float64");
}
TEST_F(BadRoom, FaceIndexOutOfRange) {
  z_["floor_plan_faces"] = NpyArray::from_int64({0, 1, 2, 0, 2, 9}, {2, 3});
  expect_error("floor_plan_faces: face 1 has index 9");
}
TEST_F(BadRoom, NoFloorTriangles) {
  z_["floor_plan_faces"] = NpyArray::from_int64({}, {0, 3});
  expect_error("floor_plan_faces: no triangles");
}
TEST_F(BadRoom, NonPositiveSize) {
  set_float("sizes", {1, 1, 1, 0.2f, 0, 0.2f, 1, 1, 1}, {3, 3});
  expect_error("sizes: row 1 has the half size 0.000000");
}
TEST_F(BadRoom, CentroidShape) {
  z_["floor_plan_centroid"] = NpyArray::from_double({1, 2}, {2});
  expect_error("floor_plan_centroid: shape (2,), expected (3,)");
}
TEST_F(BadRoom, UidsLength) {
  z_["uids"] = NpyArray::from_strings({"a"}, {1});
  expect_error("uids: shape (1,), expected (3,)");
}

TEST(AtissRoom, CorruptFileNamesThePath) {
  TempDir tmp;
  std::string bytes = read_file(fixture("atiss_boxes.npz"));
  write_file_atomic(tmp / "boxes.npz", bytes.substr(0, bytes.size() / 2));
  EXPECT_INPUT_ERROR(read_atiss_room(tmp.path(), labels()), (tmp / "boxes.npz").string() + ": ");
  EXPECT_INPUT_ERROR(read_atiss_room(tmp / "nope", labels()), "nope: no such file");
}

TEST(AtissRoom, WriteRejectsUnknownClassWithoutOutput) {
  TempDir tmp;
  Layout l = sample_layout();
  l.objects[1].label = "piano";
  EXPECT_INPUT_ERROR(write_atiss_room(tmp / "r", l, labels(), 3.1f, {}),
                     "object 1 has the class 'piano'");
  EXPECT_FALSE(std::filesystem::exists(tmp / "r" / "boxes.npz"));
  l.objects[1].label = "start";
  EXPECT_INPUT_ERROR(write_atiss_room(tmp / "r", l, labels(), 3.1f, {}), "class 'start'");
  l = sample_layout();
  l.objects[0].half_size.x = -1;
  EXPECT_INPUT_ERROR(write_atiss_room(tmp / "r", l, labels(), 3.1f, {}), "half_size.x must be > 0");
  l = sample_layout();
  l.floor = {};
  EXPECT_INPUT_ERROR(write_atiss_room(tmp / "r", l, labels(), 3.1f, {}), "no floor plan");
}

// Issue 13: a boxes.npz whose room_layout is a zip bomb is rejected before inflating.
TEST_F(BadRoom, ZipBombIsRejectedQuickly) {
  z_.erase("room_layout");
  const auto t0 = std::chrono::steady_clock::now();
  std::ofstream(tmp_ / "boxes.npz", std::ios::binary)
      << testing::zero_bomb_npz(z_, "room_layout", {40000, 40000, 1});
  EXPECT_INPUT_ERROR(
      read_atiss_room(tmp_.path(), labels()),
      (tmp_ / "boxes.npz").string() + ": room_layout.npy: the arrays inflate to more than");
  // Under the cap but larger than any floor mask: rejected from its header.
  std::ofstream(tmp_ / "boxes.npz", std::ios::binary)
      << testing::zero_bomb_npz(z_, "room_layout", {8000, 8000, 1});
  EXPECT_INPUT_ERROR(
      read_atiss_room(tmp_.path(), labels()),
      (tmp_ / "boxes.npz").string() +
          ": room_layout: shape (8000, 8000, 1), expected (H, W, 1) with H, W <= 4096");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.0);
}

}  // namespace
}  // namespace cofs
