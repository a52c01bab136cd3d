// Progress reporting for long work (synth, train, evaluate).
//
// On a terminal (stderr is a tty) it redraws one bar line with rate and ETA; otherwise
// it prints a plain progress line at most every `plain_interval_s` seconds. Results go
// to files/stdout; progress and logs go to stderr only.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace cofs {

class Progress {
 public:
  // `start` is the count already done when this run began (a resumed training run): the
  // rate and ETA count only the units done since.
  Progress(std::string label, int64_t total, double plain_interval_s = 10.0, int64_t start = 0);
  ~Progress();

  // Advances by n units; `info` is appended (e.g. "loss 1.234").
  void update(int64_t n = 1, const std::string& info = "");
  void set(int64_t done, const std::string& info = "");
  void finish(const std::string& info = "");
  double elapsed_s() const;
  double rate() const;  // units per second since construction

  static bool stderr_is_tty();

 private:
  void draw(bool force);

  std::string label_;
  int64_t total_;
  int64_t start_count_;
  int64_t done_;
  std::string info_;
  double plain_interval_s_;
  bool tty_;
  bool finished_ = false;
  int64_t last_drawn_ = -1;  // done_ at the last plain line (no repeat on finish)
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace cofs
