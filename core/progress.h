#pragma once
/// Progress display for long runs (demonstrations, training, evaluation, suites), on stderr.
/// On a terminal it redraws one line (at most 10 times a second); otherwise (CI logs, files) it prints
/// a line at every 10% and at the end, so logs stay short. Timing uses a steady clock and is shown to the
/// user only: no result ever depends on it.
///
///   ProgressBar bar("demos lift_cube", 100);
///   for (int i = 0; i < 100; ++i) { ...; bar.Update(i + 1, "kept 37, dropped 1"); }
///   bar.Finish("done");

#include <chrono>
#include <cstdint>
#include <string>

namespace difftop {

class ProgressBar {
 public:
  ProgressBar(std::string label, int64_t total);
  ~ProgressBar();
  /// Sets the number of finished units and an optional status text (e.g. "loss 0.031").
  void Update(int64_t done, const std::string& status = "");
  /// Prints the final line (always) with the elapsed time.
  void Finish(const std::string& status = "");
  double elapsed_s() const;

 private:
  void Draw(bool final_line);
  std::string label_;
  int64_t total_;
  int64_t done_ = 0;
  std::string status_;
  bool tty_;
  bool finished_ = false;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace difftop
