// One context object per job: cancellation, deadline, progress and warnings.
//
// Every long stage takes a Context& and calls check() in its loops, so a
// cancel from another thread (a gRPC CancelJob, a dropped client, SIGINT)
// reaches the running stage promptly. Progress is reported as (stage, 0..1).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "volseg/result.h"

namespace volseg {

class Context {
 public:
  using Clock = std::chrono::steady_clock;
  // Called from the thread running the stage; must be cheap and thread-safe.
  using ProgressFn = std::function<void(std::string_view stage, double fraction)>;

  Context() = default;
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  // Thread-safe; may be called from any thread at any time.
  void cancel() { cancelled_.store(true, std::memory_order_relaxed); }
  bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }

  void set_deadline(Clock::time_point deadline) { deadline_ = deadline; has_deadline_ = true; }

  // Ok, or kCancelled / kDeadlineExceeded. Cheap enough for inner loops.
  Status check() const;

  void set_progress_callback(ProgressFn fn) { progress_ = std::move(fn); }
  // fraction is clamped to [0, 1].
  void progress(std::string_view stage, double fraction) const;

  // Non-fatal notes for the user (e.g. "input was inward-oriented: flipped").
  void warn(std::string message);
  std::vector<std::string> warnings() const;

 private:
  std::atomic<bool> cancelled_{false};
  bool has_deadline_ = false;
  Clock::time_point deadline_{};
  ProgressFn progress_;
  mutable std::mutex mutex_;
  std::vector<std::string> warnings_;
};

}  // namespace volseg
