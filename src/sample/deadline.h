// A deadline on long model work: the server's request timeout (`cofs serve
// --request-timeout`). Work that honours one calls check() between its steps -- the
// sampler before every token step (so also between objects and between the guard's
// retries), the heatmap between its batches, the server's model lock while it waits --
// and check() throws DeadlineExceeded once the time is up. It is cooperative: the step
// in flight (one network pass, milliseconds) finishes first and nothing is killed, so
// the work stops within one step of the deadline, every lock is released by unwinding,
// and the model is left as it was (sampling never writes to it).
//
// Not a scheduler and not a clock of its own: a plain time point on steady_clock plus
// the limit it came from, for the message. A default Deadline never expires (the CLI).
#pragma once

#include <chrono>
#include <stdexcept>
#include <string>

namespace cofs {

// The work ran past its deadline. Not an InputError (the request was fine, the server
// was busy or the work too long): the server answers 503.
class DeadlineExceeded : public std::runtime_error {
 public:
  DeadlineExceeded(const std::string& during, double limit_s);
  const std::string& during() const {
    return during_;
  }  // "sampling", "waiting for the bedroom model", ...
  double limit_s() const { return limit_s_; }

 private:
  std::string during_;
  double limit_s_;
};

struct Deadline {
  using Clock = std::chrono::steady_clock;
  Clock::time_point at = Clock::time_point::max();  // max = none
  double limit_s = 0;                               // the limit it was set from (seconds)

  // now + seconds; InputError naming the value unless it is finite and > 0.
  static Deadline after(double seconds);
  bool is_set() const { return at != Clock::time_point::max(); }
  bool expired() const { return is_set() && Clock::now() >= at; }
  // Throws DeadlineExceeded(during, limit_s) once expired.
  void check(const char* during) const {
    if (expired()) throw DeadlineExceeded(during, limit_s);
  }
};

}  // namespace cofs
