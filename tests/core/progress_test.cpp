// Progress reporting (core/progress.h): the rate counts the units done in this run, so a
// resumed training run shows its real steps/s and ETA, not its whole count over minutes.
#include "core/progress.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace cofs {
namespace {

TEST(Progress, RateCountsFromTheStartOfThisRun) {
  // Resumed at 9000 of 10000; 10 more units done in this run.
  Progress p("test", 10000, /*plain_interval_s=*/1e9, /*start=*/9000);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  p.set(9010);
  const double before = p.elapsed_s();
  const double rate = p.rate();
  ASSERT_GT(before, 0.0);
  // rate = 10 / elapsed (elapsed taken at or after `before`); counting from 0 it would
  // be 9010 / elapsed.
  EXPECT_LE(rate, 10.0 / before);
  EXPECT_GT(rate, 0.0);
  p.finish();
}

TEST(Progress, NothingDoneIsZeroRate) {
  Progress p("test", 100, 1e9, 40);
  EXPECT_EQ(p.rate(), 0.0);
  p.finish();
}

}  // namespace
}  // namespace cofs
