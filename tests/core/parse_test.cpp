// Whole-string number parsing (core/parse.h): what the CLI, the environment reader and
// the server accept as a number.
#include "core/parse.h"

#include <gtest/gtest.h>

namespace cofs {
namespace {

TEST(Parse, IntegerTakesTheWholeString) {
  EXPECT_EQ(parse_integer("0"), 0);
  EXPECT_EQ(parse_integer("-12"), -12);
  EXPECT_EQ(parse_integer("9223372036854775807"), INT64_MAX);
  for (const char* bad :
       {"", " 1", "1 ", "+1", "12abc", "1.0", "0x10", "1e3", "9223372036854775808", "-"}) {
    EXPECT_FALSE(parse_integer(bad).has_value()) << "'" << bad << "'";
  }
}

TEST(Parse, UnsignedTakesTheWholeRange) {
  EXPECT_EQ(parse_unsigned("18446744073709551615"), UINT64_MAX);
  for (const char* bad : {"-1", "", "+1", "18446744073709551616", "1.5"}) {
    EXPECT_FALSE(parse_unsigned(bad).has_value()) << "'" << bad << "'";
  }
}

TEST(Parse, IntegerInRange) {
  EXPECT_EQ(parse_integer_in("3", 0, 3), 3);
  EXPECT_FALSE(parse_integer_in("4", 0, 3).has_value());
  EXPECT_FALSE(parse_integer_in("-1", 0, 3).has_value());
}

TEST(Parse, FiniteRejectsNanInfAndJunk) {
  EXPECT_DOUBLE_EQ(*parse_finite("0.5"), 0.5);
  EXPECT_DOUBLE_EQ(*parse_finite("-3"), -3.0);
  EXPECT_DOUBLE_EQ(*parse_finite("1e-3"), 1e-3);
  for (const char* bad : {"", "nan", "inf", "-inf", "1e999", "0.5m", " 0.5", "1,5", "."}) {
    EXPECT_FALSE(parse_finite(bad).has_value()) << "'" << bad << "'";
  }
  EXPECT_FALSE(parse_finite_in("2.5", -1, 1).has_value());
  EXPECT_DOUBLE_EQ(*parse_finite_in("-1", -1, 1), -1.0);
}

}  // namespace
}  // namespace cofs
