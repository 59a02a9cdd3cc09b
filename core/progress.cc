#include "core/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/format.h"

namespace difftop {

ProgressBar::ProgressBar(std::string label, int64_t total)
    : label_(std::move(label)), total_(total), tty_(isatty(fileno(stderr)) != 0) {
  start_ = last_draw_ = std::chrono::steady_clock::now();
}

ProgressBar::~ProgressBar() {
  if (!finished_ && tty_ && done_ > 0) std::fputc('\n', stderr);
}

double ProgressBar::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void ProgressBar::Update(int64_t done, const std::string& status) {
  done_ = done;
  status_ = status;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (std::chrono::duration<double>(now - last_draw_).count() < 0.1 && done_ < total_) return;
    last_draw_ = now;
    Draw(false);
  } else {
    const int decile = total_ > 0 ? static_cast<int>(10 * done_ / total_) : 0;
    if (decile != last_decile_ && done_ < total_) {
      last_decile_ = decile;
      Draw(false);
    }
  }
}

void ProgressBar::Finish(const std::string& status) {
  if (!status.empty()) status_ = status;
  Draw(true);
  finished_ = true;
}

void ProgressBar::Draw(bool final_line) {
  const double elapsed = elapsed_s();
  // A run may pass its total (an RL loop finishes the episode it is in): the bar is then full and no
  // ETA is shown; the count shows the true number.
  const double frac = total_ > 0 ? std::clamp(static_cast<double>(done_) / total_, 0.0, 1.0) : 1.0;
  const int width = 24;
  const int filled = static_cast<int>(std::round(frac * width));
  std::string bar(filled, '#');
  bar += std::string(width - filled, '.');
  std::string timing;
  if (final_line) {
    timing = "in " + FormatDuration(elapsed);
  } else if (done_ > 0 && done_ < total_) {
    timing = "ETA " + FormatDuration(elapsed * (total_ - done_) / done_);
  }
  std::fprintf(stderr, "%s%s [%s] %lld/%lld %s%s%s%s", tty_ ? "\r\033[K" : "", label_.c_str(), bar.c_str(),
               static_cast<long long>(done_), static_cast<long long>(total_), timing.c_str(),
               status_.empty() ? "" : "  ", status_.c_str(), (tty_ && !final_line) ? "" : "\n");
  std::fflush(stderr);
}

}  // namespace difftop
