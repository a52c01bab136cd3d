// Whole-string number parsing for the edges of the program: command-line options,
// environment variables, URL query parameters. The entire text must be the number
// (no leading blanks or '+', no trailing characters, no overflow), so "12abc", "1e999"
// and "" are rejected rather than read as 12, inf and 0. Callers turn an empty result
// into an InputError that names their option or field.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

namespace cofs {

// A decimal integer ("-12", "7"), or nothing.
std::optional<int64_t> parse_integer(std::string_view text);
// A decimal integer >= 0 up to 2^64 - 1 (seeds), or nothing; "-1" is nothing, not 2^64 - 1.
std::optional<uint64_t> parse_unsigned(std::string_view text);
// A finite decimal floating-point number ("0.5", "-3", "1e-3"), or nothing (nan and inf too).
std::optional<double> parse_finite(std::string_view text);

// The same, and inside [lo, hi].
std::optional<int64_t> parse_integer_in(std::string_view text, int64_t lo, int64_t hi);
std::optional<double> parse_finite_in(std::string_view text, double lo, double hi);

}  // namespace cofs
