// The interior-design rules of the synthetic generator, as a checker of any layout:
// which rules a layout breaks (`cofs check`, and a plausibility metric in evaluation).
#pragma once

#include <string>
#include <vector>

#include "layout/layout.h"

namespace cofs {

struct RuleViolation {
  std::string rule;          // stable id, e.g. "overlap", "outside_floor", "bed_against_wall"
  std::vector<int> objects;  // indices of the objects involved
  std::string message;       // human-readable
};

struct RuleReport {
  std::vector<RuleViolation> violations;
  int rules_checked = 0;  // number of (rule, object) checks evaluated
  bool ok() const { return violations.empty(); }
  // Share of checks that passed, in [0, 1].
  double score() const;
};

RuleReport check_layout(const Layout& layout);

// The ids and one-line descriptions of every rule, for documentation and --help.
std::vector<std::pair<std::string, std::string>> rule_descriptions();

}  // namespace cofs
