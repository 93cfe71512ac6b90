// Who watches which job, for JobStore::subscribe()/unsubscribe() of both
// stores: the callbacks of a job, taken under the store's lock and run outside
// it, and the guarantee that after remove() a callback is not running and will
// not run again.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

namespace volseg::server {

class Subscribers {
 public:
  struct Entry {
    std::mutex mutex;  // held while on_change runs; remove() waits for it
    std::function<void()> on_change;
    bool active = true;
  };
  using Batch = std::vector<std::shared_ptr<Entry>>;

  uint64_t add(const std::string& job, std::function<void()> on_change) {
    auto e = std::make_shared<Entry>();
    e->on_change = std::move(on_change);
    std::lock_guard<std::mutex> lock(mutex_);
    const uint64_t token = next_++;
    entries_[token] = {job, std::move(e)};
    by_job_.emplace(job, token);
    return token;
  }
  // The job the token watched ("" for an unknown token); its callback is done for good.
  std::string remove(uint64_t token) {
    std::shared_ptr<Entry> e;
    std::string job;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = entries_.find(token);
      if (it == entries_.end()) return job;
      job = it->second.first;
      e = std::move(it->second.second);
      entries_.erase(it);
      auto range = by_job_.equal_range(job);
      for (auto j = range.first; j != range.second; ++j)
        if (j->second == token) {
          by_job_.erase(j);
          break;
        }
    }
    std::lock_guard<std::mutex> lock(e->mutex);  // waits for a running on_change
    e->active = false;
    return job;
  }
  // The job's callbacks now (add them to a batch, run it after the store's lock).
  void of(const std::string& job, Batch& out) const {
    std::lock_guard<std::mutex> lock(mutex_);
    auto range = by_job_.equal_range(job);
    for (auto j = range.first; j != range.second; ++j) out.push_back(entries_.at(j->second).second);
  }
  bool watched(const std::string& job) const {
    Batch b;
    of(job, b);
    return !b.empty();
  }
  static void run(const Batch& batch) {
    for (const auto& e : batch) {
      std::lock_guard<std::mutex> lock(e->mutex);
      if (e->active) e->on_change();
    }
  }

 private:
  mutable std::mutex mutex_;
  std::unordered_map<uint64_t, std::pair<std::string, std::shared_ptr<Entry>>> entries_;
  std::unordered_multimap<std::string, uint64_t> by_job_;
  uint64_t next_ = 1;
};

}  // namespace volseg::server
