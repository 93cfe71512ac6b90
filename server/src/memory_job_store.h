// The default JobStore: everything in this process's memory. Results are lost
// when the process exits; docs/service.md says what a durable store must add.
#pragma once

#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <random>
#include <unordered_map>

#include "job_store.h"
#include "subscribers.h"

namespace volseg::server {

struct StoreOptions {
  size_t queue_size = 64;                    // jobs that may wait for a worker
  double retention_s = 3600;                 // finished jobs are kept this long
  uint64_t retention_bytes = uint64_t{1} << 30;  // and at most this much result data
  size_t max_tombstones = 100'000;           // evicted ids remembered for a clear NOT_FOUND
};

class InMemoryJobStore final : public JobStore {
 public:
  explicit InMemoryJobStore(StoreOptions options);
  ~InMemoryJobStore() override;

  Expected<JobSnapshot> submit(JobSpec spec) override;
  Expected<std::optional<JobSnapshot>> find_by_key(const std::string& key,
                                                   const std::string& options_wire) override;
  Expected<JobSnapshot> get(const std::string& id) override;
  ListPage list(const ListQuery& query) override;
  Expected<JobSnapshot> cancel(const std::string& id) override;
  uint64_t subscribe(const std::string& id, std::function<void()> on_change) override;
  void unsubscribe(uint64_t token) override;
  std::optional<ClaimedJob> claim() override;
  void progress(const std::string& id, std::string_view stage, double fraction) override;
  void finish(const std::string& id, JobOutcome outcome) override;
  void close_intake() override;
  void cancel_all(const std::string& reason, bool running) override;
  void close_workers() override;
  void evict(Clock::time_point now) override;
  StoreStats stats() override;

 private:
  struct Record {
    JobSnapshot snap;                  // spec.input stays empty here
    std::shared_ptr<const AttributedMesh> input;
    std::shared_ptr<Context> context;  // while RUNNING
    std::string cancel_reason;         // why its context was cancelled
    std::chrono::steady_clock::time_point last_notify{};
    double notified_progress = -1;
  };
  using Pending = Subscribers::Batch;

  std::string new_id(uint64_t seq);
  JobSnapshot snapshot(const Record& r) const;  // mutex_ held
  void changed(Record& r, Pending& pending);    // mutex_ held: bumps the version, collects subscribers
  void transition(Record& r, JobState state, std::string message, Pending& pending);
  void end(Record& r, JobState state, std::optional<ServiceError> error,
           std::shared_ptr<const JobResult> result, std::string message, Pending& pending);
  void evict_locked(Clock::time_point now, Pending& pending);
  void forget(const std::string& id, const std::string& why);

  const StoreOptions options_;
  std::mutex mutex_;
  std::condition_variable work_cv_;
  std::unordered_map<std::string, Record> jobs_;
  std::map<uint64_t, std::string> by_seq_;
  std::deque<std::string> queue_;
  std::unordered_map<std::string, std::string> by_key_;
  std::unordered_map<std::string, std::string> tombstones_;  // id -> why it was evicted
  std::deque<std::string> tombstone_order_;
  Subscribers subscribers_;
  uint64_t next_seq_ = 1, evicted_ = 0, retained_bytes_ = 0;
  size_t running_ = 0;
  bool intake_closed_ = false, workers_closed_ = false;
  std::mt19937_64 rng_;
};

}  // namespace volseg::server
