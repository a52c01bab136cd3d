// Floor mask: pixel counts of known shapes, the ATISS orientation (+x right, +z down),
// holes, antialiased coverage, the PIL-exact bilinear resize (fixtures written by
// Pillow, tests/fixtures/render/make_pil_resize.py) and the speed of floor_mask_input.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

#include "core/error.h"
#include "render/floor_mask.h"

namespace cofs {
namespace {

FloorPlan rect(double x0, double z0, double x1, double z1) {
  return FloorPlan::from_points({{x0, z0}, {x1, z0}, {x1, z1}, {x0, z1}});
}

long count_on(const std::vector<uint8_t>& m) {
  long n = 0;
  for (uint8_t v : m) n += v == 255;
  return n;
}

std::vector<uint8_t> read_u8(const std::string& name) {
  const std::string path = std::string(COFS_FIXTURES) + "/render/" + name;
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << path;
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST(FloorMask, RectanglePixelCountMatchesArea) {
  const float side = 3.1f;
  const int n = 256;
  const double px = 2.0 * side / n;
  const FloorPlan f = rect(-1.0, -0.5, 2.0, 1.5);
  const auto m = rasterize_floor_mask(f, side, n);
  ASSERT_EQ(m.size(), static_cast<size_t>(n * n));
  const double expect = f.area() / (px * px);
  const double boundary = 2.0 * (3.0 + 2.0) / px + 4.0;  // pixels along the perimeter
  EXPECT_NEAR(static_cast<double>(count_on(m)), expect, boundary);
  // Exactly: columns whose centre is in [-1, 2), rows whose centre is in [-0.5, 1.5).
  auto centres_in = [&](double a, double b) {
    long k = 0;
    for (int i = 0; i < n; ++i) {
      const double c = -side + (i + 0.5) * px;
      k += (c >= a && c < b);
    }
    return k;
  };
  EXPECT_EQ(count_on(m), centres_in(-1.0, 2.0) * centres_in(-0.5, 1.5));
  for (uint8_t v : m) ASSERT_TRUE(v == 0 || v == 255);
}

TEST(FloorMask, LShapePixelCountMatchesArea) {
  const float side = 3.1f;
  const int n = 256;
  const double px = 2.0 * side / n;
  const FloorPlan f = FloorPlan::from_points(
      {{-2.5, -2.5}, {2.5, -2.5}, {2.5, 0.0}, {0.3, 0.0}, {0.3, 2.7}, {-2.5, 2.7}});
  const auto m = rasterize_floor_mask(f, side, n);
  const double expect = f.area() / (px * px);
  const double perimeter = 5.0 + 2.5 + 2.2 + 2.7 + 2.8 + 5.2;
  EXPECT_NEAR(static_cast<double>(count_on(m)), expect, perimeter / px + 6.0);
  // The notch (x > 0.3, z > 0) is empty, the rest of the L is floor.
  auto at = [&](double x, double z) {
    const int c = static_cast<int>((x + side) / px), r = static_cast<int>((z + side) / px);
    return m[static_cast<size_t>(r * n + c)];
  };
  EXPECT_EQ(at(1.5, 1.5), 0);
  EXPECT_EQ(at(1.5, -1.5), 255);
  EXPECT_EQ(at(-1.5, 1.5), 255);
  EXPECT_EQ(at(2.9, 2.9), 0);
}

TEST(FloorMask, PlusXIsRightColumnsPlusZIsBottomRows) {
  const float side = 3.1f;
  const int n = 64;
  const auto right = rasterize_floor_mask(rect(1.0, -1.0, 3.0, 1.0), side, n);
  const auto bottom = rasterize_floor_mask(rect(-1.0, 1.0, 1.0, 3.0), side, n);
  ASSERT_GT(count_on(right), 0);
  ASSERT_GT(count_on(bottom), 0);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      if (right[static_cast<size_t>(r * n + c)]) {
        EXPECT_GE(c, n / 2) << "floor at +x must be in the right half";
      }
      if (bottom[static_cast<size_t>(r * n + c)]) {
        EXPECT_GE(r, n / 2) << "floor at +z must be in the bottom half";
      }
    }
  }
  // A quarter turn (rotate_yaw: +x -> -z) moves the +x floor to the top rows.
  const auto turned = rasterize_floor_mask(rect(1.0, -1.0, 3.0, 1.0).rotated(M_PI / 2), side, n);
  ASSERT_GT(count_on(turned), 0);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      if (turned[static_cast<size_t>(r * n + c)]) {
        EXPECT_LT(r, n / 2);
      }
    }
  }
}

TEST(FloorMask, HoleIsEmptyAndMultiplePolygonsAreUnited) {
  FloorPlan f = rect(-2.0, -2.0, 2.0, 2.0);
  f.polygons[0].holes.push_back({{-0.5, -0.5}, {-0.5, 0.5}, {0.5, 0.5}, {0.5, -0.5}});
  const FloorPlan g = rect(2.5, 2.5, 3.0, 3.0);
  f.polygons.push_back(g.polygons[0]);
  const float side = 3.1f;
  const int n = 128;
  const double px = 2.0 * side / n;
  const auto m = rasterize_floor_mask(f, side, n);
  auto at = [&](double x, double z) {
    const int c = static_cast<int>((x + side) / px), r = static_cast<int>((z + side) / px);
    return m[static_cast<size_t>(r * n + c)];
  };
  EXPECT_EQ(at(0.0, 0.0), 0);
  EXPECT_EQ(at(1.0, 1.0), 255);
  EXPECT_EQ(at(2.75, 2.75), 255);
  EXPECT_EQ(at(2.25, 2.25), 0);
  EXPECT_NEAR(static_cast<double>(count_on(m)), (16.0 - 1.0 + 0.25) / (px * px), 4 * 16.0 / px);
}

TEST(FloorMask, AntialiasedCoverageSumsToArea) {
  const float side = 3.1f;
  const int n = 256;
  const double px = 2.0 * side / n;
  const FloorPlan f = FloorPlan::from_points({{-2.0, -1.0}, {2.2, -2.1}, {1.0, 2.3}});
  const auto m = rasterize_floor_mask(f, side, n, /*antialias=*/true);
  double sum = 0.0;
  int partial = 0;
  for (uint8_t v : m) {
    sum += v / 255.0;
    partial += (v > 0 && v < 255);
  }
  EXPECT_NEAR(sum, f.area() / (px * px), 0.01 * f.area() / (px * px));
  EXPECT_GT(partial, 100);  // edges are antialiased
}

TEST(FloorMask, EmptyFloorAndBadArguments) {
  EXPECT_EQ(count_on(rasterize_floor_mask(FloorPlan{}, 3.1f, 32)), 0);
  EXPECT_THROW(rasterize_floor_mask(FloorPlan{}, 0.0f, 32), std::invalid_argument);
  EXPECT_THROW(rasterize_floor_mask(FloorPlan{}, 3.1f, 0), std::invalid_argument);
  EXPECT_THROW(rasterize_floor_mask(FloorPlan{}, std::nanf(""), 32), std::invalid_argument);
  EXPECT_THROW(resize_mask(std::vector<uint8_t>(10), 4, 2), std::invalid_argument);
  EXPECT_THROW(resize_mask(std::vector<uint8_t>(16), 4, 0), std::invalid_argument);
}

void expect_pil(const std::string& name, int in, int out) {
  const auto src = read_u8(name + "_" + std::to_string(in) + ".u8");
  const auto want = read_u8(name + "_" + std::to_string(in) + "_to_" + std::to_string(out) + ".u8");
  ASSERT_EQ(src.size(), static_cast<size_t>(in * in));
  ASSERT_EQ(want.size(), static_cast<size_t>(out * out));
  const auto got = resize_mask(src, in, out);
  ASSERT_EQ(got.size(), want.size());
  int bad = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const float expect = static_cast<float>(want[i]) / 255.0f;
    if (got[i] != expect && bad++ < 5) {
      ADD_FAILURE() << name << " " << in << "->" << out << " pixel " << i << ": got "
                    << got[i] * 255.0f << ", PIL " << int(want[i]);
    }
  }
  EXPECT_EQ(bad, 0);
}

TEST(ResizeMask, MatchesPillowBilinearExactly) {
  expect_pil("random", 256, 64);
  expect_pil("random", 256, 100);
  expect_pil("random", 37, 64);
  expect_pil("floor", 256, 64);
}

// The straightforward PIL algorithm (Resample.c), to check the run-based fast path on
// shapes and sizes the Pillow fixtures do not cover.
std::vector<uint8_t> reference_resize(const std::vector<uint8_t>& src, int in, int out) {
  const int bits = 22;
  const double scale = static_cast<double>(in) / out, fs = std::max(scale, 1.0), support = fs;
  std::vector<std::vector<int32_t>> k(static_cast<size_t>(out));
  std::vector<int> xmin(static_cast<size_t>(out));
  for (int xx = 0; xx < out; ++xx) {
    const double center = (xx + 0.5) * scale;
    int lo = std::max(0, static_cast<int>(center - support + 0.5));
    int hi = std::min(in, static_cast<int>(center + support + 0.5));
    std::vector<double> w;
    double ww = 0.0;
    for (int x = lo; x < hi; ++x) {
      const double t = std::abs((x - center + 0.5) / fs);
      w.push_back(t < 1.0 ? 1.0 - t : 0.0);
      ww += w.back();
    }
    xmin[static_cast<size_t>(xx)] = lo;
    for (double v : w)
      k[static_cast<size_t>(xx)].push_back(
          static_cast<int32_t>(0.5 + (ww != 0.0 ? v / ww : v) * (1 << bits)));
  }
  auto clip = [&](int64_t v) {
    return static_cast<uint8_t>(v <= 0 ? 0 : v >= (int64_t{255} << bits) ? 255 : v >> bits);
  };
  std::vector<uint8_t> tmp(static_cast<size_t>(in * out)), res(static_cast<size_t>(out * out));
  for (int y = 0; y < in; ++y) {
    for (int xx = 0; xx < out; ++xx) {
      int64_t ss = 1 << (bits - 1);
      const auto& kx = k[static_cast<size_t>(xx)];
      for (size_t t = 0; t < kx.size(); ++t)
        ss += src[static_cast<size_t>(y * in + xmin[static_cast<size_t>(xx)]) + t] * int64_t{kx[t]};
      tmp[static_cast<size_t>(y * out + xx)] = clip(ss);
    }
  }
  for (int yy = 0; yy < out; ++yy) {
    for (int xx = 0; xx < out; ++xx) {
      int64_t ss = 1 << (bits - 1);
      const auto& ky = k[static_cast<size_t>(yy)];
      for (size_t t = 0; t < ky.size(); ++t) {
        ss += tmp[static_cast<size_t>((xmin[static_cast<size_t>(yy)] + static_cast<int>(t)) * out +
                                      xx)] *
              int64_t{ky[t]};
      }
      res[static_cast<size_t>(yy * out + xx)] = clip(ss);
    }
  }
  return res;
}

TEST(ResizeMask, FastPathEqualsTheReferenceOnRandomShapes) {
  std::mt19937 rng(3);
  const int sizes[][2] = {{256, 64}, {256, 100}, {37, 64},  {100, 7},
                          {300, 64}, {64, 1},    {50, 200}, {9, 4}};
  for (const auto& sz : sizes) {
    const int in = sz[0], out = sz[1];
    for (int trial = 0; trial < 6; ++trial) {
      // Random polygons (binary), some pixels with other values, or noise.
      std::vector<uint8_t> m;
      if (trial < 4) {
        std::uniform_real_distribution<double> u(-3.0, 3.0);
        std::vector<Vec2> pts;
        for (int i = 0; i < 3 + trial; ++i) pts.push_back({u(rng), u(rng)});
        FloorPlan f;
        try {
          f = FloorPlan::from_points(pts);
        } catch (const InputError&) {
          f = rect(-1, -1, 1, 2);
        }
        m = rasterize_floor_mask(f, 3.1f, in, trial == 3);
      } else {
        m.resize(static_cast<size_t>(in * in));
        for (auto& v : m) v = static_cast<uint8_t>(trial == 4 ? (rng() % 3) * 127 : rng() % 256);
      }
      const auto got = resize_mask(m, in, out);
      const auto want = reference_resize(m, in, out);
      for (size_t i = 0; i < want.size(); ++i) {
        ASSERT_EQ(got[i], static_cast<float>(want[i]) / 255.0f)
            << in << "->" << out << " trial " << trial << " at " << i;
      }
    }
  }
}

TEST(ResizeMask, FullFloorStaysOne) {
  const auto v = floor_mask_input(rect(-3.2, -3.2, 3.2, 3.2), 3.1f, 64);
  ASSERT_EQ(v.size(), 64u * 64u);
  for (float x : v) ASSERT_EQ(x, 1.0f);
}

TEST(FloorMaskInput, SpeedPerCall) {
  const FloorPlan f = FloorPlan::from_points(
      {{-2.5, -2.5}, {2.5, -2.5}, {2.5, 0.0}, {0.3, 0.0}, {0.3, 2.7}, {-2.5, 2.7}});
  const int iters = 2000;
  double checksum = 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < iters; ++i) {
    const auto v = floor_mask_input(f.rotated(0.001 * i), 3.1f, 64);
    checksum += v[32 * 64 + 32];
  }
  const double us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() /
      iters;
  std::printf("floor_mask_input (rotate + rasterise 256 + resize 64): %.1f us/call\n", us);
  RecordProperty("floor_mask_input_us", std::to_string(us));
  EXPECT_GT(checksum, 0.0);
}

}  // namespace
}  // namespace cofs
