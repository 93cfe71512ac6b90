#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace volseg::cli {

ProgressPrinter::ProgressPrinter(bool quiet) : quiet_(quiet), tty_(isatty(STDERR_FILENO) != 0) {}

ProgressPrinter::~ProgressPrinter() { finish(); }

void ProgressPrinter::update(std::string_view stage, double fraction) {
  if (quiet_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  int percent = static_cast<int>(fraction * 100 + 0.5);
  bool new_stage = stage != stage_;
  auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (!new_stage && percent == last_percent_) return;
    if (!new_stage && percent < 100 && now - last_draw_ < std::chrono::milliseconds(50)) return;
    if (new_stage && line_open_) std::fputc('\n', stderr);
    constexpr int kWidth = 30;
    int filled = percent * kWidth / 100;
    std::fprintf(stderr, "\r%-16.*s [%.*s%*s] %3d%%", static_cast<int>(stage.size()), stage.data(),
                 filled, "##############################", kWidth - filled, "", percent);
    std::fflush(stderr);
    line_open_ = true;
  } else {
    // Plain lines: each stage's start and end, and every 25%.
    if (!new_stage && percent / 25 == last_percent_ / 25 && percent != 100) return;
    if (!new_stage && percent == last_percent_) return;
    std::fprintf(stderr, "%.*s: %d%%\n", static_cast<int>(stage.size()), stage.data(), percent);
  }
  last_draw_ = now;
  stage_ = std::string(stage);
  last_percent_ = percent;
}

void ProgressPrinter::finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (tty_ && line_open_) std::fputc('\n', stderr);
  line_open_ = false;
}

}  // namespace volseg::cli
