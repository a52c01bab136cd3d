// Errors at the boundaries of cofs (files, requests, command lines).
//
// InputError: the outside world gave us something wrong (a corrupt file, an unknown
// class, a NaN); the message names the offending file/field/value. The CLI maps it to
// exit code 2 and the server to HTTP 400. Anything else (std::exception) is a bug or an
// environment failure: exit code 1 / HTTP 500. Tensor invariants use TORCH_CHECK.
#pragma once

#include <stdexcept>
#include <string>

namespace cofs {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Throws InputError("<where>: <what>").
[[noreturn]] void throw_input_error(const std::string& where, const std::string& what);

// Prefixes an InputError message with a context (typically a file path) and rethrows.
// Usage: try { ... } catch (const InputError& e) { rethrow_with_context(path, e); }
[[noreturn]] void rethrow_with_context(const std::string& where, const InputError& e);

}  // namespace cofs
