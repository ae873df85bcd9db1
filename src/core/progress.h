// Progress reporting for long work: a callback type the engine calls, and a terminal
// progress bar that implements it.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <functional>
#include <mutex>
#include <string>

namespace inspire {

// Called with (done, total) as work completes; may be called from several threads at once.
using ProgressFn = std::function<void(std::size_t done, std::size_t total)>;

// A progress bar on stderr: redrawn in place on a terminal, a line every 10% otherwise.
// Owns nothing but its counters; tick() is thread-safe.
class ProgressBar {
 public:
  ProgressBar(std::string label, std::size_t total, bool enabled = true);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void tick(std::size_t n = 1);  // n more items done
  void set(std::size_t done);    // absolute position
  void finish();                 // draws the final state once and ends the line
  ProgressFn callback();         // a ProgressFn that forwards to set()

 private:
  void draw(std::size_t done, bool force);
  std::string label_;
  std::size_t total_;
  bool enabled_, tty_;
  std::atomic<std::size_t> done_{0};
  std::mutex mu_;
  int last_decile_ = -1;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace inspire
