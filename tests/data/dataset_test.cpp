// Dataset folders: split CSV parsing, opening the numpy-written ATISS fixture, lazy
// loading, writing a dataset atomically and deterministically, and the error cases.
#include "data/dataset.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>

#include "core/file_io.h"
#include "data/atiss_room.h"
#include "data_test_util.h"
#include "layout/room_type.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;
using testing::fixture;
using testing::TempDir;

TEST(SplitCsv, ParsesAtissRows) {
  const auto m = parse_split_csv(
      "MasterBedroom-28057,train\r\nLivingRoom-1,val\r\n\r\nBedroom-2, test\n", "s.csv");
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m.at("MasterBedroom-28057"), "train");
  EXPECT_EQ(m.at("LivingRoom-1"), "val");
  EXPECT_EQ(m.at("Bedroom-2"), "test");
  EXPECT_EQ(parse_split_csv("a,train", "s").at("a"), "train");  // no trailing newline
  EXPECT_TRUE(parse_split_csv("", "s").empty());
  EXPECT_EQ(parse_split_csv("a,train\na,train\n", "s").size(), 1u);  // repeated row
  EXPECT_EQ(format_split_csv({{"a", "train"}, {"b", "test"}}), "a,train\nb,test\n");
}

TEST(SplitCsv, BadRowsNameTheLine) {
  EXPECT_INPUT_ERROR(parse_split_csv("a,train\nb\n", "s.csv"),
                     "s.csv: line 2: expected \"instanceid,split\", got \"b\"");
  EXPECT_INPUT_ERROR(parse_split_csv("a,train\r\n\r\nb,val,x\r\n", "s.csv"),
                     "s.csv: line 3: expected");
  EXPECT_INPUT_ERROR(parse_split_csv(",train\n", "s.csv"), "line 1: empty instance id");
  EXPECT_INPUT_ERROR(parse_split_csv("a,\n", "s.csv"), "line 1: empty split name");
  EXPECT_INPUT_ERROR(parse_split_csv("a,train\na,test\n", "s.csv"),
                     "line 2: instance id 'a' is in both 'train' and 'test'");
}

TEST(Dataset, OpensAtissFixture) {
  const Dataset d = Dataset::open(fixture("atiss_bedroom"));
  ASSERT_EQ(d.size(), 2u);  // train + val; the test room and the unlisted folder are left out
  EXPECT_EQ(d.room_name(0), "0a9f5311-49e1-414c-ba7b-b42a171459a3_MasterBedroom-28057");
  EXPECT_EQ(d.split_of(0), "train");
  EXPECT_EQ(d.room_name(1), "1b2c3d4e-0000-4000-8000-000000000001_SecondBedroom-18509");
  EXPECT_EQ(d.split_of(1), "val");
  EXPECT_EQ(d.stats().room_type, "bedroom");  // inferred from the class list
  EXPECT_EQ(d.stats().n_object_types(), 21);
  const Layout l = d.load(1);
  ASSERT_EQ(l.objects.size(), 4u);
  EXPECT_EQ(l.objects[1].label, "desk");
  EXPECT_EQ(l.room_type, "bedroom");
  EXPECT_EQ(l.scene_id, "SecondBedroom-18509");
  EXPECT_THROW(d.load(2), std::out_of_range);

  DatasetOptions test;
  test.splits = {"test"};
  const Dataset t = Dataset::open(fixture("atiss_bedroom"), test);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t.load(0).objects[0].label, "kids_bed");
}

// load_all: the rooms a model of a given capacity trains on, in order (the trainer's and
// `cofs strip`'s loader).
TEST(Dataset, LoadAllLeavesOutRoomsOverTheCapacity) {
  const Dataset d = Dataset::open(fixture("atiss_bedroom"));
  const size_t n0 = d.load(0).objects.size(), n1 = d.load(1).objects.size();
  ASSERT_NE(n0, n1);
  const auto all = d.load_all(64, "all", true);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].scene_id, d.load(0).scene_id);
  EXPECT_EQ(all[1].scene_id, d.load(1).scene_id);
  const auto small = d.load_all(static_cast<int>(std::min(n0, n1)), "small", true);
  ASSERT_EQ(small.size(), 1u);
  EXPECT_EQ(small[0].objects.size(), std::min(n0, n1));
  EXPECT_TRUE(d.load_all(static_cast<int>(std::min(n0, n1)) - 1, "none", true).empty());
}

void copy_fixture_dataset(const fs::path& to) {
  fs::copy(fixture("atiss_bedroom"), to, fs::copy_options::recursive);
}

TEST(Dataset, OpenErrors) {
  TempDir tmp;
  EXPECT_INPUT_ERROR(Dataset::open(tmp / "none"), "none: no such dataset folder");
  copy_fixture_dataset(tmp / "d");
  DatasetOptions none;
  none.splits = {"holdout"};
  EXPECT_INPUT_ERROR(Dataset::open(tmp / "d", none),
                     "no room folders in the splits holdout (4 folders, 3 ids in "
                     "bedroom_threed_front_splits.csv)");
  write_file_atomic(tmp / "d" / "other.csv", "x,train\n");
  EXPECT_INPUT_ERROR(Dataset::open(tmp / "d"),
                     "several split CSVs (bedroom_threed_front_splits.csv, other.csv)");
  DatasetOptions named;
  named.split_csv = tmp / "d" / "bedroom_threed_front_splits.csv";
  EXPECT_EQ(Dataset::open(tmp / "d", named).size(), 2u);
  fs::remove(tmp / "d" / "other.csv");
  fs::remove(tmp / "d" / "bedroom_threed_front_splits.csv");
  EXPECT_INPUT_ERROR(Dataset::open(tmp / "d"), "missing split CSV");
  write_file_atomic(tmp / "d" / "splits.csv", "MasterBedroom-28057,train\nbad row\n");
  EXPECT_INPUT_ERROR(Dataset::open(tmp / "d"), "splits.csv: line 2");
  fs::remove(tmp / "d" / "dataset_stats.txt");
  EXPECT_INPUT_ERROR(Dataset::open(tmp / "d"), "missing dataset statistics");

  fs::create_directories(tmp / "empty");
  write_file_atomic(tmp / "empty" / "dataset_stats.txt",
                    read_file(fixture("atiss_bedroom/dataset_stats.txt")));
  write_file_atomic(tmp / "empty" / "splits.csv", "");
  EXPECT_INPUT_ERROR(Dataset::open(tmp / "empty"),
                     "no room folders in the splits train, val (0 folders, 0 ids");
}

TEST(Dataset, LoadErrorsNameTheRoomFolder) {
  TempDir tmp;
  copy_fixture_dataset(tmp / "d");
  const std::string room = "1b2c3d4e-0000-4000-8000-000000000001_SecondBedroom-18509";
  const fs::path npz = tmp / "d" / room / "boxes.npz";
  const std::string bytes = read_file(npz);
  write_file_atomic(npz, bytes.substr(0, 100));
  const Dataset d = Dataset::open(tmp / "d");
  EXPECT_NO_THROW(d.load(0));
  EXPECT_INPUT_ERROR(d.load(1), room + "/boxes.npz: ");
  fs::remove(npz);
  EXPECT_INPUT_ERROR(d.load(1), room + "/boxes.npz: no such file");
}

std::vector<Layout> synthetic_rooms(int n) {
  std::vector<Layout> rooms;
  const char* classes[] = {"double_bed", "nightstand", "wardrobe", "desk", "chair"};
  for (int i = 0; i < n; ++i) {
    Layout l;
    l.room_type = "bedroom";
    l.scene_id = "Bedroom-" + std::to_string(100 + i);
    const double w = 2.0 + 0.1 * i;
    l.floor =
        FloorPlan::from_points({{-w, -2}, {w, -2}, {w, 2}, {-w, 2}}, {static_cast<float>(i), 0, 0});
    for (int k = 0; k < 3 + i % 3; ++k) {
      l.objects.push_back({classes[(i + k) % 5],
                           {0.1f * static_cast<float>(k), 0.4f, -0.2f * static_cast<float>(i % 4)},
                           {0.3f + 0.01f * static_cast<float>(i), 0.4f, 0.25f},
                           0.1f * static_cast<float>(k)});
    }
    rooms.push_back(std::move(l));
  }
  return rooms;
}

TEST(WriteDataset, WritesAnOpenableDeterministicDataset) {
  TempDir tmp;
  const auto rooms = synthetic_rooms(20);
  write_dataset(tmp / "a", rooms, "bedroom", {0.7, 0.15}, 42, false);
  write_dataset(tmp / "b", rooms, "bedroom", {0.7, 0.15}, 42, false);
  write_dataset(tmp / "c", rooms, "bedroom", {0.7, 0.15}, 43, false);
  const std::string csv = read_file(tmp / "a" / "splits.csv");
  EXPECT_EQ(csv, read_file(tmp / "b" / "splits.csv"));
  EXPECT_NE(csv, read_file(tmp / "c" / "splits.csv"));
  EXPECT_EQ(read_file(tmp / "a" / "dataset_stats.txt"), read_file(tmp / "b" / "dataset_stats.txt"));
  const std::string room = "synth_Bedroom-105";
  EXPECT_EQ(read_file(tmp / "a" / room / "boxes.npz"), read_file(tmp / "b" / room / "boxes.npz"));
  EXPECT_TRUE(fs::exists(tmp / "a" / room / "room_mask.png"));

  const auto split = parse_split_csv(csv, "csv");
  int n_train = 0, n_val = 0, n_test = 0;
  for (const auto& [id, s] : split) (s == "train" ? n_train : s == "val" ? n_val : n_test)++;
  EXPECT_EQ(n_train, 14);
  EXPECT_EQ(n_val, 3);
  EXPECT_EQ(n_test, 3);

  const Dataset d = Dataset::open(tmp / "a");
  EXPECT_EQ(d.size(), 17u);
  EXPECT_EQ(d.stats().room_type, "bedroom");
  EXPECT_EQ(d.stats().class_labels, room_type("bedroom").class_labels());
  // Statistics cover train + val only.
  float max_sx = 0;
  int n_objects = 0;
  for (const auto& r : rooms) {
    if (split.at(r.scene_id) == "test") continue;
    for (const auto& o : r.objects) max_sx = std::max(max_sx, o.half_size.x);
    n_objects += static_cast<int>(r.objects.size());
  }
  EXPECT_FLOAT_EQ(d.stats().bounds_sizes[3], max_sx);
  int counted = 0;
  for (const auto& [k, v] : d.stats().count_furniture) counted += v;
  EXPECT_EQ(counted, n_objects);
  for (size_t i = 0; i < d.size(); ++i) {
    const Layout l = d.load(i);
    const auto it = std::find_if(rooms.begin(), rooms.end(),
                                 [&](const Layout& r) { return r.scene_id == l.scene_id; });
    ASSERT_NE(it, rooms.end());
    ASSERT_EQ(l.objects.size(), it->objects.size());
    EXPECT_EQ(l.objects.back().label, it->objects.back().label);
    EXPECT_EQ(l.objects.back().position.z, it->objects.back().position.z);
    EXPECT_NEAR(l.floor.area(), it->floor.area(), 1e-6);
  }
}

size_t entries_in(const fs::path& dir) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) (void)e, ++n;
  return n;
}

TEST(WriteDataset, FailingWriteLeavesNoPartialOutput) {
  TempDir tmp;
  auto rooms = synthetic_rooms(10);
  rooms[7].objects[1].label = "piano";
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", rooms, "bedroom", {0.8, 0.1}, 1, false),
                     "unknown class 'piano'");
  EXPECT_FALSE(fs::exists(tmp / "out"));
  EXPECT_EQ(entries_in(tmp.path()), 0u) << "no staging folder left behind";

  rooms = synthetic_rooms(10);
  rooms[9].objects[0].half_size.y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", rooms, "bedroom", {0.0, 0.0}, 1, false),
                     "no room falls in train or val");
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", rooms, "bedroom", {1.0, 0.0}, 1, false),
                     "not finite");
  EXPECT_EQ(entries_in(tmp.path()), 0u);

  rooms = synthetic_rooms(3);
  rooms[2].scene_id = rooms[0].scene_id;
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", rooms, "bedroom", {}, 1, false),
                     "room 2: duplicate scene_id");
  rooms[2].scene_id = "has_underscore";
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", rooms, "bedroom", {}, 1, false),
                     "room 2: bad scene_id 'has_underscore'");
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", {}, "bedroom", {}, 1, false), "no rooms");
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", synthetic_rooms(3), "kitchen", {}, 1, false),
                     "unknown room type 'kitchen'");
  EXPECT_INPUT_ERROR(
      write_dataset(tmp / "out", synthetic_rooms(3), "bedroom", {0.9, 0.2}, 1, false),
      "bad split fractions");
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", synthetic_rooms(3), "bedroom", {}, 1, false, "a_b"),
                     "bad basename");
  EXPECT_EQ(entries_in(tmp.path()), 0u);

  write_dataset(tmp / "out", synthetic_rooms(3), "bedroom", {}, 1, false);
  EXPECT_INPUT_ERROR(write_dataset(tmp / "out", synthetic_rooms(4), "bedroom", {}, 1, false),
                     "already exists");
  write_dataset(tmp / "out", synthetic_rooms(4), "bedroom", {1.0, 0.0}, 1, true);
  EXPECT_EQ(Dataset::open(tmp / "out").size(), 4u);
}

// Not a benchmark, a guard: loading must stay cheap for the trainer's thousands of rooms.
TEST(Dataset, LoadIsFast) {
  const Dataset d = Dataset::open(fixture("atiss_bedroom"));
  const auto t0 = std::chrono::steady_clock::now();
  const int n = 200;
  for (int i = 0; i < n; ++i) (void)d.load(static_cast<size_t>(i) % d.size());
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / n;
  RecordProperty("load_ms", std::to_string(ms));
  EXPECT_LT(ms, 20.0) << "Dataset::load took " << ms << " ms per room";
}

}  // namespace
}  // namespace cofs
