// OBJ vertex bounds (see obj_bounds.h): one pass over the lines, std::from_chars for the
// numbers (locale-free, no allocation).
#include "data/obj_bounds.h"

#include <charconv>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/file_io.h"

namespace cofs {

namespace {

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

}  // namespace

ObjBounds parse_obj_bounds(std::string_view text, const std::string& where) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  ObjBounds b;
  b.min = {kInf, kInf, kInf};
  b.max = {-kInf, -kInf, -kInf};
  size_t n = 0, line_no = 0, pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (line.size() < 2 || line[0] != 'v' || !is_space(line[1])) continue;  // not "v "
    const char* p = line.data() + 1;
    const char* e = line.data() + line.size();
    for (size_t k = 0; k < 3; ++k) {
      while (p < e && is_space(*p)) ++p;
      if (p < e && *p == '+') ++p;  // from_chars takes no '+'
      double v = 0;
      const auto [q, ec] = std::from_chars(p, e, v);
      if (ec != std::errc() || !std::isfinite(v)) {
        throw_input_error(where, "line " + std::to_string(line_no) + ": vertex coordinate " +
                                     std::to_string(k + 1) + " is not a finite number");
      }
      p = q;
      b.min[k] = std::min(b.min[k], v);
      b.max[k] = std::max(b.max[k], v);
    }
    ++n;
  }
  if (n == 0) throw_input_error(where, "no vertices");
  return b;
}

ObjBounds read_obj_bounds(const std::filesystem::path& path) {
  return parse_obj_bounds(read_file(path), path.string());
}

}  // namespace cofs
