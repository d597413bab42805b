#include "core/progress.hpp"

#include <unistd.h>

#include <algorithm>

namespace fxr {

Progress::Progress(std::string what, size_t total, size_t already_done)
    : what_(std::move(what)),
      total_(total),
      done_(already_done),
      start_done_(already_done),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_),
      tty_(::isatty(STDERR_FILENO) == 1) {}

Progress::~Progress() = default;  // an unfinished run (an error) prints no summary

void Progress::advance(size_t n) {
  std::lock_guard lock(mutex_);
  done_ += n;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (since >= (tty_ ? 0.2 : 5.0)) {
    last_print_ = now;
    print(false);
  }
}

void Progress::finish() {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  finished_ = true;
  print(true);
}

void Progress::print(bool final) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? double(done_ - start_done_) / elapsed : 0;
  const double eta = rate > 0 ? double(total_ - std::min(total_, done_)) / rate : 0;
  const int eta_s = static_cast<int>(eta + 0.5);
  char line[256];
  if (total_ == 0) {  // an open-ended count (a live input): how many, how fast, for how long
    const int e = static_cast<int>(elapsed);
    std::snprintf(line, sizeof line, "%s%s: %zu, %.1f/s, %d:%02d%s", tty_ ? "\r" : "", what_.c_str(), done_, rate, e / 60,
                  e % 60, final || !tty_ ? "\n" : "");
  } else if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(kWidth * double(done_) / double(total_));
    std::string bar(size_t(std::clamp(filled, 0, kWidth)), '=');
    bar.resize(kWidth, ' ');
    std::snprintf(line, sizeof line, "\r%s [%s] %zu/%zu  %.1f/s  ETA %d:%02d%s", what_.c_str(), bar.c_str(), done_,
                  total_, rate, eta_s / 60, eta_s % 60, final ? "\n" : "");
  } else {
    std::snprintf(line, sizeof line, "%s: %zu/%zu (%.0f%%), %.1f/s, %s %d:%02d\n", what_.c_str(), done_, total_,
                  100.0 * double(done_) / double(total_), rate, final ? "took" : "ETA",
                  final ? static_cast<int>(elapsed) / 60 : eta_s / 60,
                  final ? static_cast<int>(elapsed) % 60 : eta_s % 60);
  }
  std::fputs(line, stderr);
  std::fflush(stderr);
}

}  // namespace fxr
