#include "core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace inspire {

ProgressBar::ProgressBar(std::string label, std::size_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::tick(std::size_t n) { draw(done_ += n, false); }

void ProgressBar::set(std::size_t done) {
  done_ = done;
  draw(done, false);
}

ProgressFn ProgressBar::callback() {
  return [this](std::size_t done, std::size_t) { set(done); };
}

void ProgressBar::finish() {
  if (!finished_ && (tty_ || last_decile_ < 10)) draw(done_, true);
  std::lock_guard<std::mutex> lock(mu_);
  if (!finished_ && enabled_ && tty_) std::fputc('\n', stderr);
  finished_ = true;
}

void ProgressBar::draw(std::size_t done, bool force) {
  if (!enabled_ || total_ == 0) return;
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  const auto now = std::chrono::steady_clock::now();
  const double frac = std::min(1.0, static_cast<double>(done) / static_cast<double>(total_));
  const double secs = std::chrono::duration<double>(now - start_).count();
  if (tty_) {
    if (!force && now - last_draw_ < std::chrono::milliseconds(100) && done < total_) return;
    last_draw_ = now;
    const int width = 30, filled = static_cast<int>(frac * width);
    std::string bar(static_cast<size_t>(filled), '#');
    bar.resize(width, '-');
    const double eta = frac > 0 ? secs * (1 - frac) / frac : 0;
    std::fprintf(stderr, "\r%s [%s] %zu/%zu %3.0f%% %.1fs eta %.0fs ", label_.c_str(), bar.c_str(), done, total_,
                 100 * frac, secs, eta);
  } else {
    const int decile = static_cast<int>(frac * 10);
    if (!force && decile <= last_decile_) return;
    if (force && decile <= last_decile_ && done < total_) return;
    last_decile_ = decile;
    std::fprintf(stderr, "%s: %zu/%zu (%.0f%%) %.1fs\n", label_.c_str(), done, total_, 100 * frac, secs);
  }
  std::fflush(stderr);
}

}  // namespace inspire
