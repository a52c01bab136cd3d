// Deadlines on long model work (see deadline.h).
#include "sample/deadline.h"

#include <cmath>

#include <fmt/format.h>

#include "core/error.h"

namespace cofs {

DeadlineExceeded::DeadlineExceeded(const std::string& during, double limit_s)
    : std::runtime_error(fmt::format("ran past the limit of {} s while {}", limit_s, during)),
      during_(during),
      limit_s_(limit_s) {}

Deadline Deadline::after(double seconds) {
  // A week at most: far past any request, and still far from overflowing the clock.
  if (!std::isfinite(seconds) || seconds <= 0 || seconds > 7 * 86400.0)
    throw InputError(fmt::format("deadline: must be in (0, 604800] s, got {}", seconds));
  Deadline d;
  d.at = Clock::now() +
         std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  d.limit_s = seconds;
  return d;
}

}  // namespace cofs
