// Shared by every test area: checks that do not depend on an area's fixtures.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "core/error.h"

namespace cofs {
namespace test {

// f() throws an InputError whose message contains `needle` (a non-fatal failure if it
// throws none, or one without it).
template <typename F>
void expect_input_error(F&& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no InputError (expected one mentioning '" << needle << "')";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
  }
}

}  // namespace test
}  // namespace cofs
