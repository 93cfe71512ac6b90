#include "volseg/context.h"

#include <algorithm>

namespace volseg {

Status Context::check() const {
  if (cancelled()) return make_error(ErrorCode::kCancelled, "the job was cancelled");
  if (has_deadline_ && Clock::now() > deadline_) {
    return make_error(ErrorCode::kDeadlineExceeded, "the job's deadline passed");
  }
  return {};
}

void Context::progress(std::string_view stage, double fraction) const {
  if (progress_) progress_(stage, std::clamp(fraction, 0.0, 1.0));
}

void Context::warn(std::string message) {
  std::lock_guard<std::mutex> lock(mutex_);
  warnings_.push_back(std::move(message));
}

std::vector<std::string> Context::warnings() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return warnings_;
}

}  // namespace volseg
