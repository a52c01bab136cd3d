#include "core/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace cofs {

namespace {

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const long t = static_cast<long>(s + 0.5);
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%02ld:%02ld", t / 60, t % 60);
  }
  return buf;
}

}  // namespace

Progress::Progress(std::string label, int64_t total, double plain_interval_s, int64_t start)
    : label_(std::move(label)),
      total_(total),
      start_count_(start),
      done_(start),
      plain_interval_s_(plain_interval_s),
      tty_(stderr_is_tty()),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

Progress::~Progress() {
  if (!finished_ && tty_ && done_ > start_count_) std::fputc('\n', stderr);
}

bool Progress::stderr_is_tty() {
  return ::isatty(STDERR_FILENO) == 1;
}

double Progress::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

double Progress::rate() const {
  const double e = elapsed_s();
  return e > 0 ? static_cast<double>(done_ - start_count_) / e : 0.0;
}

void Progress::update(int64_t n, const std::string& info) {
  set(done_ + n, info);
}

void Progress::set(int64_t done, const std::string& info) {
  done_ = done;
  if (!info.empty()) info_ = info;
  draw(false);
}

void Progress::finish(const std::string& info) {
  if (finished_) return;
  if (!info.empty()) info_ = info;
  if (tty_ || last_drawn_ != done_ || !info.empty()) draw(true);
  if (tty_) std::fputc('\n', stderr);
  finished_ = true;
}

void Progress::draw(bool force) {
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  const double min_interval = tty_ ? 0.1 : plain_interval_s_;
  if (!force && since < min_interval && done_ < total_) return;
  last_draw_ = now;
  last_drawn_ = done_;
  const double r = rate();
  const double eta = (r > 0 && total_ > 0) ? static_cast<double>(total_ - done_) / r : NAN;
  const double frac = total_ > 0 ? std::min(1.0, static_cast<double>(done_) / total_) : 0.0;
  if (tty_) {
    const int width = 30;
    const int filled = static_cast<int>(frac * width);
    std::string bar(static_cast<size_t>(filled), '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s [%s] %lld/%lld %.1f/s ETA %s %s\x1b[K", label_.c_str(), bar.c_str(),
                 static_cast<long long>(done_), static_cast<long long>(total_), r,
                 format_duration(eta).c_str(), info_.c_str());
  } else {
    std::fprintf(stderr, "%s: %lld/%lld (%.0f%%) %.1f/s elapsed %s ETA %s %s\n", label_.c_str(),
                 static_cast<long long>(done_), static_cast<long long>(total_), frac * 100.0, r,
                 format_duration(elapsed_s()).c_str(), format_duration(eta).c_str(), info_.c_str());
  }
  std::fflush(stderr);
}

}  // namespace cofs
