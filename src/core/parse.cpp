#include "core/parse.h"

#include <charconv>
#include <cmath>
#include <system_error>

namespace cofs {

std::optional<int64_t> parse_integer(std::string_view text) {
  int64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc() || ptr != end) return std::nullopt;
  return v;
}

std::optional<uint64_t> parse_unsigned(std::string_view text) {
  uint64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc() || ptr != end) return std::nullopt;
  return v;
}

std::optional<double> parse_finite(std::string_view text) {
  double v = 0.0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc() || ptr != end || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<int64_t> parse_integer_in(std::string_view text, int64_t lo, int64_t hi) {
  const auto v = parse_integer(text);
  if (!v || *v < lo || *v > hi) return std::nullopt;
  return v;
}

std::optional<double> parse_finite_in(std::string_view text, double lo, double hi) {
  const auto v = parse_finite(text);
  if (!v || *v < lo || *v > hi) return std::nullopt;
  return v;
}

}  // namespace cofs
