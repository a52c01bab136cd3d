#include "core/error.h"

namespace cofs {

void throw_input_error(const std::string& where, const std::string& what) {
  throw InputError(where.empty() ? what : where + ": " + what);
}

void rethrow_with_context(const std::string& where, const InputError& e) {
  throw InputError(where + ": " + e.what());
}

}  // namespace cofs
