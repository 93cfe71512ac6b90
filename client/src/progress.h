// Progress on stderr: a redrawn bar on a terminal, plain lines otherwise.
#pragma once

#include <chrono>
#include <mutex>
#include <string>
#include <string_view>

namespace volseg::cli {

class ProgressPrinter {
 public:
  explicit ProgressPrinter(bool quiet);
  ~ProgressPrinter();
  void update(std::string_view stage, double fraction);
  void finish();

 private:
  bool quiet_, tty_;
  std::mutex mutex_;
  std::string stage_;
  int last_percent_ = -1;
  bool line_open_ = false;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace volseg::cli
