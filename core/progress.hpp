#pragma once
// Progress for long work: a bar with rate and ETA on a terminal, plain log
// lines (every few seconds) otherwise. Thread-safe.
#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>

namespace fxr {

class Progress {
 public:
  // `already_done` (a resumed run's share) counts towards the bar but not the
  // rate. Output goes to stderr.
  Progress(std::string what, size_t total, size_t already_done = 0);
  ~Progress();
  void advance(size_t n = 1);
  // Prints the final line; only on success (the destructor stays quiet).
  // Ensures: a second call prints nothing.
  void finish();

 private:
  void print(bool final);
  std::string what_;
  size_t total_, done_, start_done_;
  std::chrono::steady_clock::time_point start_, last_print_;
  bool tty_, finished_ = false;
  std::mutex mutex_;
};

}  // namespace fxr
