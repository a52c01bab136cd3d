// dataset_stats.txt: the ATISS file (written by json.dump in the fixture script),
// compute / write / parse round trips, normalisation, and malformed files.
#include "data/dataset_stats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "core/file_io.h"
#include "data_test_util.h"
#include "layout/room_type.h"

namespace cofs {
namespace {

using testing::fixture;

TEST(DatasetStats, ReadsAtissFile) {
  const DatasetStats s = DatasetStats::read(fixture("atiss_bedroom/dataset_stats.txt"));
  EXPECT_FLOAT_EQ(s.bounds_translations[0], -1.3f);
  EXPECT_FLOAT_EQ(s.bounds_translations[4], 2.6f);
  EXPECT_FLOAT_EQ(s.bounds_sizes[1], 0.1f);
  EXPECT_FLOAT_EQ(s.bounds_sizes[5], 1.1f);
  EXPECT_FLOAT_EQ(s.bounds_angles[0], static_cast<float>(-M_PI));
  EXPECT_FLOAT_EQ(s.bounds_angles[1], static_cast<float>(M_PI));
  EXPECT_EQ(s.class_labels, room_type("bedroom").class_labels());
  EXPECT_EQ(s.object_types, room_type("bedroom").object_types);
  EXPECT_EQ(s.n_object_types(), 21);
  EXPECT_EQ(s.count_furniture.size(), 7u);  // ATISS lists only the classes that occur
  EXPECT_EQ(s.count_furniture.at("double_bed"), 1);
  EXPECT_EQ(s.class_order.at("ceiling_lamp"), 6);
  EXPECT_NEAR(s.class_frequencies.at("desk"), 1.0 / 7.0, 1e-12);
  EXPECT_TRUE(s.room_type.empty());
  EXPECT_TRUE(s.object_counts.empty());
  EXPECT_EQ(s.class_index("start"), 21);
  EXPECT_EQ(s.class_index("double_bed"), 8);
  EXPECT_EQ(s.class_index("piano"), -1);
}

Layout room(std::vector<Object> objects) {
  Layout l;
  l.room_type = "bedroom";
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  l.objects = std::move(objects);
  return l;
}

TEST(DatasetStats, ComputeMatchesAtissDefinitions) {
  const auto& rt = room_type("bedroom");
  const std::vector<Layout> rooms = {
      room({{"double_bed", {0, 0.5f, 0}, {1, 0.5f, 1.1f}, 0.0f},
            {"nightstand", {-1.2f, 0.3f, -1}, {0.2f, 0.3f, 0.2f}, 1.5f}}),
      room({{"nightstand", {1, 0.3f, 1}, {0.25f, 0.3f, 0.2f}, -3.0f},
            {"nightstand", {1, 0.3f, -1}, {0.25f, 0.3f, 0.2f}, 0.0f},
            {"wardrobe", {0, 1, 1.5f}, {0.6f, 1, 0.3f}, 3.1f}})};
  const DatasetStats s = DatasetStats::compute(rooms, rt.object_types, "bedroom");
  EXPECT_EQ(s.class_labels, rt.class_labels());
  EXPECT_EQ(s.bounds_translations, (std::array<float, 6>{-1.2f, 0.3f, -1, 1, 1, 1.5f}));
  EXPECT_EQ(s.bounds_sizes, (std::array<float, 6>{0.2f, 0.3f, 0.2f, 1, 1, 1.1f}));
  EXPECT_EQ(s.bounds_angles, (std::array<float, 2>{-3.0f, 3.1f}));
  EXPECT_EQ(s.count_furniture.at("nightstand"), 3);
  EXPECT_EQ(s.count_furniture.at("sofa"), 0);
  EXPECT_EQ(s.class_order.at("nightstand"), 0);
  EXPECT_EQ(s.class_order.at("double_bed"), 1);  // ties by name: double_bed < wardrobe
  EXPECT_EQ(s.class_order.at("wardrobe"), 2);
  EXPECT_DOUBLE_EQ(s.class_frequencies.at("nightstand"), 0.6);
  EXPECT_EQ(s.object_counts, (std::vector<int>{0, 0, 1, 1}));
  EXPECT_EQ(s.room_type, "bedroom");

  EXPECT_INPUT_ERROR(DatasetStats::compute({room({{"piano", {0, 0, 0}, {1, 1, 1}, 0}})},
                                           rt.object_types, "bedroom"),
                     "unknown class 'piano'");
  EXPECT_INPUT_ERROR(DatasetStats::compute({room({})}, rt.object_types, "bedroom"), "no objects");
}

// The class footprints of translation_fit_footprint "class": per class, a quantile of its
// objects' half sizes x and z; a class no room has gets zeros.
TEST(DatasetStats, ClassFootprintQuantiles) {
  const std::vector<Layout> rooms = {
      room({{"double_bed", {0, 0.5f, 0}, {1, 0.5f, 1.1f}, 0.0f},
            {"nightstand", {-1.2f, 0.3f, -1}, {0.2f, 0.3f, 0.2f}, 1.5f}}),
      room({{"nightstand", {1, 0.3f, 1}, {0.25f, 0.3f, 0.3f}, -3.0f},
            {"nightstand", {1, 0.3f, -1}, {0.3f, 0.3f, 0.25f}, 0.0f}})};
  const std::vector<std::string> types = {"double_bed", "nightstand", "sofa"};
  const auto f = class_footprint_quantiles(rooms, types, 0.5);
  ASSERT_EQ(f.size(), 6u);
  EXPECT_FLOAT_EQ(static_cast<float>(f[0]), 1.0f);
  EXPECT_FLOAT_EQ(static_cast<float>(f[1]), 1.1f);
  EXPECT_FLOAT_EQ(static_cast<float>(f[2]), 0.25f);  // x of 0.2, 0.25, 0.3
  EXPECT_FLOAT_EQ(static_cast<float>(f[3]), 0.25f);  // z of 0.2, 0.3, 0.25
  EXPECT_EQ(f[4], 0.0);
  EXPECT_EQ(f[5], 0.0);
  const auto low = class_footprint_quantiles(rooms, types, 0.0);
  EXPECT_FLOAT_EQ(static_cast<float>(low[2]), 0.2f);
  EXPECT_FLOAT_EQ(static_cast<float>(low[3]), 0.2f);
  EXPECT_INPUT_ERROR(class_footprint_quantiles(rooms, types, 1.5), "quantile");
  // Per-class quantiles (session 31): the nightstands at their smallest widths and largest
  // depths, the bed and the sofa as the others.
  const auto own = class_footprint_quantiles(rooms, types, 0.5, -1.0, {{"nightstand", {0.0, 1.0}}});
  EXPECT_FLOAT_EQ(static_cast<float>(own[0]), 1.0f);
  EXPECT_FLOAT_EQ(static_cast<float>(own[1]), 1.1f);
  EXPECT_FLOAT_EQ(static_cast<float>(own[2]), 0.2f);
  EXPECT_FLOAT_EQ(static_cast<float>(own[3]), 0.3f);
  const auto one = class_footprint_quantiles(rooms, types, 0.5, -1.0, {{"nightstand", {1.0}}});
  EXPECT_FLOAT_EQ(static_cast<float>(one[2]), 0.3f);  // one quantile: widths and depths
  EXPECT_FLOAT_EQ(static_cast<float>(one[3]), 0.3f);
  EXPECT_INPUT_ERROR(class_footprint_quantiles(rooms, types, 0.5, -1.0, {{"piano", {0.5}}}),
                     "'piano': no such class");
  EXPECT_INPUT_ERROR(class_footprint_quantiles(rooms, types, 0.5, -1.0, {{"sofa", {0.5, 2.0}}}),
                     "'sofa' must be in [0, 1]");
  EXPECT_INPUT_ERROR(class_footprint_quantiles(rooms, types, 0.5, -1.0, {{"sofa", {}}}),
                     "one quantile or two");
}

// Classes whose objects hang above the floor (the median bottom above 1 m): left out of the
// class footprint's occupied floor.
TEST(DatasetStats, OverheadClasses) {
  const std::vector<Layout> rooms = {
      room({{"double_bed", {0, 0.5f, 0}, {1, 0.5f, 1.1f}, 0.0f},
            {"pendant_lamp", {0, 2.4f, 0}, {0.3f, 0.3f, 0.3f}, 0.0f}}),
      room({{"pendant_lamp", {0, 2.2f, 0}, {0.3f, 0.5f, 0.3f}, 0.0f},
            {"pendant_lamp", {0, 0.3f, 0}, {0.3f, 0.2f, 0.3f}, 0.0f}})};  // one on the floor
  EXPECT_EQ(overhead_classes(rooms, {"double_bed", "pendant_lamp", "sofa"}, 1.0),
            (std::vector<int>{0, 1, 0}));
}

TEST(DatasetStats, WritesAtissKeysInOrderAndRoundTrips) {
  const auto& rt = room_type("bedroom");
  const DatasetStats s =
      DatasetStats::compute({room({{"double_bed", {0, 0.045f, 0}, {1, 0.5f, 1.1f}, 0.0f},
                                   {"nightstand", {-1, 0.3f, -1}, {0.2f, 0.3f, 0.2f}, 1.5f},
                                   {"nightstand", {1, 0.3f, -1}, {0.2f, 0.3f, 0.2f}, 1.5f}})},
                            rt.object_types, "bedroom");
  const std::string text = s.to_json();
  const auto j = nlohmann::ordered_json::parse(text);
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  EXPECT_EQ(keys, (std::vector<std::string>{"bounds_translations", "bounds_sizes", "bounds_angles",
                                            "class_labels", "object_types", "class_frequencies",
                                            "class_order", "count_furniture", "room_type",
                                            "object_counts"}));
  EXPECT_EQ(j["count_furniture"].begin().key(), "nightstand");  // descending count, as ATISS
  EXPECT_TRUE(j["count_furniture"]["nightstand"].is_number_integer());
  EXPECT_TRUE(j["class_order"]["nightstand"].is_number_integer());
  EXPECT_TRUE(j["class_frequencies"]["nightstand"].is_number_float());
  EXPECT_NE(text.find("0.045"), std::string::npos) << "floats written in shortest form: " << text;
  EXPECT_EQ(text.find("0.0450000"), std::string::npos);

  const DatasetStats back = DatasetStats::parse(text, "mem");
  EXPECT_EQ(back.bounds_translations, s.bounds_translations);
  EXPECT_EQ(back.bounds_sizes, s.bounds_sizes);
  EXPECT_EQ(back.bounds_angles, s.bounds_angles);
  EXPECT_EQ(back.class_labels, s.class_labels);
  EXPECT_EQ(back.object_types, s.object_types);
  EXPECT_EQ(back.class_frequencies, s.class_frequencies);
  EXPECT_EQ(back.class_order, s.class_order);
  EXPECT_EQ(back.count_furniture, s.count_furniture);
  EXPECT_EQ(back.room_type, "bedroom");
  EXPECT_EQ(back.object_counts, s.object_counts);

  testing::TempDir tmp;
  s.write(tmp / "dataset_stats.txt");
  EXPECT_EQ(read_file(tmp / "dataset_stats.txt"), text);
}

TEST(DatasetStats, PythonJsonReadsIt) {
  if (!testing::have_numpy()) GTEST_SKIP() << "/usr/bin/python3 not available";
  testing::TempDir tmp;
  DatasetStats::read(fixture("atiss_bedroom/dataset_stats.txt")).write(tmp / "dataset_stats.txt");
  int rc = 0;
  const std::string out = testing::run_python(tmp.path(), R"PY(
import json, sys
d = sys.argv[0].rsplit('/', 1)[0]
s = json.load(open(d + '/dataset_stats.txt'))
assert s['bounds_translations'][:3] == [-1.3, 0.3, -1.2], s['bounds_translations']
assert len(s['bounds_sizes']) == 6 and len(s['bounds_angles']) == 2
assert s['class_labels'][-2:] == ['start', 'end'] and len(s['object_types']) == 21
assert list(s['count_furniture'].values()) == sorted(s['count_furniture'].values(), reverse=True)
assert s['class_order']['ceiling_lamp'] == 6
print('ok')
)PY",
                                              &rc);
  EXPECT_EQ(rc, 0) << out;
}

std::string atiss_text() {
  return read_file(fixture("atiss_bedroom/dataset_stats.txt"));
}

std::string edit(const std::function<void(nlohmann::json&)>& f) {
  auto j = nlohmann::json::parse(atiss_text());
  f(j);
  return j.dump();
}

TEST(DatasetStats, RejectsMalformedFiles) {
  using J = nlohmann::json;
  EXPECT_INPUT_ERROR(DatasetStats::parse("{", "stats.txt"), "stats.txt: invalid JSON");
  EXPECT_INPUT_ERROR(DatasetStats::parse("[1]", "stats.txt"), "expected a JSON object");
  EXPECT_INPUT_ERROR(DatasetStats::parse(R"({"bounds_translations": [NaN]})", "s"), "invalid JSON");
  EXPECT_INPUT_ERROR(DatasetStats::parse(R"({"bounds_translations": [1e400]})", "s"),
                     "invalid JSON");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) { j.erase("bounds_sizes"); }), "s"),
                     "s: missing key 'bounds_sizes'");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) {
                                           j["bounds_angles"] = {1, 2, 3};
                                         }),
                                         "s"),
                     "bounds_angles: expected a list of 2 numbers, got 3 items");
  EXPECT_INPUT_ERROR(
      DatasetStats::parse(edit([](J& j) { j["bounds_translations"][2] = "x"; }), "s"),
      "bounds_translations[2]: expected a number, got string");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) { j["bounds_sizes"][0] = 5.0; }), "s"),
                     "bounds_sizes: min 5.000000 > max");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) { j["bounds_sizes"][0] = 1e300; }), "s"),
                     "is not a finite float");
  EXPECT_INPUT_ERROR(
      DatasetStats::parse(edit([](J& j) { j["class_labels"].erase(j["class_labels"].size() - 1); }),
                          "s"),
      "class_labels: must be the object types followed by");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) { j["class_labels"][0] = 3; }), "s"),
                     "class_labels: item 0 is not a non-empty string");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) { j["object_types"][0] = "zzz"; }), "s"),
                     "object_types: differs from class_labels");
  EXPECT_INPUT_ERROR(
      DatasetStats::parse(edit([](J& j) { j["count_furniture"]["piano"] = 1; }), "s"),
      "count_furniture: unknown class 'piano'");
  EXPECT_INPUT_ERROR(
      DatasetStats::parse(edit([](J& j) { j["count_furniture"]["desk"] = -1; }), "s"),
      "count_furniture.desk: value -1 is not a non-negative integer");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) { j["class_order"]["desk"] = 1.5; }), "s"),
                     "class_order.desk: value 1.5 is not a non-negative integer");
  EXPECT_INPUT_ERROR(
      DatasetStats::parse(edit([](J& j) { j["class_frequencies"]["desk"] = 2; }), "s"),
      "outside [0, 1]");
  EXPECT_INPUT_ERROR(
      DatasetStats::parse(edit([](J& j) { j["class_frequencies"] = J::array(); }), "s"),
      "class_frequencies: expected an object, got array");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) { j["room_type"] = 1; }), "s"),
                     "room_type: expected a string");
  EXPECT_INPUT_ERROR(DatasetStats::parse(edit([](J& j) {
                                           j["object_counts"] = {1, "x"};
                                         }),
                                         "s"),
                     "object_counts[1]");
  EXPECT_INPUT_ERROR(DatasetStats::read(fixture("nope/dataset_stats.txt")), "no such file");
  // An integral float count (3.0) is accepted.
  EXPECT_EQ(DatasetStats::parse(edit([](J& j) { j["count_furniture"]["desk"] = 3.0; }), "s")
                .count_furniture.at("desk"),
            3);
}

TEST(AttrBounds, NormalisesClipsAndInverts) {
  DatasetStats s = DatasetStats::read(fixture("atiss_bedroom/dataset_stats.txt"));
  s.bounds_translations = {-2, 0, -4, 2, 3, 4};
  const AttrBounds b = s.bounds();
  EXPECT_FLOAT_EQ(b.lo[kTz], -4);
  EXPECT_FLOAT_EQ(b.hi[kSz], 1.1f);
  EXPECT_FLOAT_EQ(b.lo[kYaw], static_cast<float>(-M_PI));  // from bounds_angles
  EXPECT_FLOAT_EQ(b.normalize(kTx, -2), -1);
  EXPECT_FLOAT_EQ(b.normalize(kTx, 0), 0);
  EXPECT_FLOAT_EQ(b.normalize(kTx, 1), 0.5f);
  EXPECT_FLOAT_EQ(b.normalize(kTx, 100), 1);  // clipped
  EXPECT_FLOAT_EQ(b.normalize(kTy, -5), -1);  // clipped
  EXPECT_FLOAT_EQ(b.normalize(kYaw, 0), 0);
  EXPECT_FLOAT_EQ(b.denormalize(kTz, 0.5f), 2);
  EXPECT_FLOAT_EQ(b.denormalize(kTz, 7), 4);  // unit clipped
  for (int k = 0; k < kNumAttrs; ++k) {
    const float v = 0.3f * b.lo[static_cast<size_t>(k)] + 0.7f * b.hi[static_cast<size_t>(k)];
    EXPECT_NEAR(b.denormalize(k, b.normalize(k, v)), v, 1e-5) << attr_name(k);
  }
  EXPECT_TRUE(b.contains(kTx, 2.00001f));
  EXPECT_FALSE(b.contains(kTx, 2.1f));
  AttrBounds flat;
  EXPECT_FLOAT_EQ(flat.normalize(kTx, 3), 0);  // degenerate range
  Object o{"desk", {1, 2, 3}, {0.4f, 0.5f, 0.6f}, 0.7f};
  const auto v = attr_values(o);
  EXPECT_EQ(v, (AttrValues{1, 2, 3, 0.4f, 0.5f, 0.6f, 0.7f}));
  Object p;
  set_attr_values(p, v);
  EXPECT_FLOAT_EQ(p.half_size.z, 0.6f);
  EXPECT_FLOAT_EQ(p.yaw, 0.7f);
  EXPECT_STREQ(attr_name(kYaw), "yaw");
  EXPECT_STREQ(attr_field(kSy), "half_size.y");  // the scene-JSON path errors name
  EXPECT_STREQ(attr_field(kNumAttrs), "?");
}

}  // namespace
}  // namespace cofs
