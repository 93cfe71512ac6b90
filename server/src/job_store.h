// The job store and queue behind one interface. InMemoryJobStore
// (memory_job_store.h) is the default; RedisJobStore (redis_job_store.h) is the
// durable, shared one. Every method is thread-safe.
//
// Guarantees an implementation must keep (tests/server_test.cpp checks them
// on the in-memory store, tests/redis_store_test.cpp on RedisJobStore):
//  * an accepted job ends SUCCEEDED, FAILED or CANCELLED, and that state stays
//    readable until the retention policy evicts the job; afterwards get()
//    answers kEvicted, never a silent kNotFound;
//  * at most `queue_size` jobs wait; submit() beyond that answers kQueueFull;
//  * the same idempotency key returns the same job while it is retained.
#pragma once

#include <array>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "errors.h"
#include "job.h"
#include "volseg/context.h"

namespace volseg::server {

struct ListQuery {
  std::vector<JobState> states;  // empty: all
  uint32_t page_size = 50;
  uint64_t after_seq = 0;        // continue after this creation number (0: from the start)
};

struct ListPage {
  std::vector<JobSnapshot> jobs;  // without results
  uint64_t next_after_seq = 0;    // 0 on the last page
  std::optional<ServiceError> error;  // the store could not be read (jobs is empty then)
};

// A job handed to a worker.
struct ClaimedJob {
  std::string id;
  JobSpec spec;                      // with the decoded input
  std::shared_ptr<Context> context;  // cancel() reaches the running pipeline
};

// How a worker's run ended.
struct JobOutcome {
  std::shared_ptr<const JobResult> result;  // set on success
  std::optional<Error> error;               // set on failure (kCancelled: the job is CANCELLED)
};

struct StoreStats {
  size_t queued = 0, running = 0, retained = 0;
  uint64_t retained_bytes = 0;
  uint64_t evicted = 0;
  std::array<uint64_t, 5> by_state{};  // jobs per JobState (QUEUED ... CANCELLED), retained ones included
};

class JobStore {
 public:
  virtual ~JobStore() = default;

  // --- API side ---
  // A new QUEUED job, or the retained job with the same idempotency key.
  // kQueueFull, kShuttingDown, kAlreadyExists (same key, other options).
  virtual Expected<JobSnapshot> submit(JobSpec spec) = 0;
  // The retained job with this idempotency key, if any (kAlreadyExists when
  // its options differ). Lets SubmitJob answer before reading an upload.
  virtual Expected<std::optional<JobSnapshot>> find_by_key(const std::string& key,
                                                           const std::string& options_wire) = 0;
  virtual Expected<JobSnapshot> get(const std::string& id) = 0;  // kNotFound, kEvicted
  virtual ListPage list(const ListQuery& query) = 0;
  // QUEUED: CANCELLED now. RUNNING: context cancelled, cancel_requested set.
  virtual Expected<JobSnapshot> cancel(const std::string& id) = 0;

  // Calls on_change (outside the store's lock, from any thread) after every
  // change of the job; 0 when the job does not exist. After unsubscribe()
  // returns, on_change is not running and will not run again.
  virtual uint64_t subscribe(const std::string& id, std::function<void()> on_change) = 0;
  virtual void unsubscribe(uint64_t token) = 0;

  // --- worker side ---
  // Blocks until a job is QUEUED (it becomes RUNNING and is returned) or the
  // store is closed for workers (nullopt).
  virtual std::optional<ClaimedJob> claim() = 0;
  virtual void progress(const std::string& id, std::string_view stage, double fraction) = 0;
  virtual void finish(const std::string& id, JobOutcome outcome) = 0;

  // --- life cycle ---
  // No more submissions (kShuttingDown).
  virtual void close_intake() = 0;
  // CANCELLED with `reason`: every QUEUED job; with running too, also cancels
  // the contexts of RUNNING jobs (they end CANCELLED when their worker returns).
  virtual void cancel_all(const std::string& reason, bool running) = 0;
  // claim() returns nullopt from now on (after the queue is empty).
  virtual void close_workers() = 0;
  // Evicts finished jobs past the retention time or over the retention size.
  virtual void evict(Clock::time_point now) = 0;
  virtual StoreStats stats() = 0;
  // Why the store cannot serve now (its backend is unreachable), or nullopt;
  // /readyz and gRPC health report it. The in-memory store always serves.
  virtual std::optional<ServiceError> unavailable() { return std::nullopt; }
};

}  // namespace volseg::server
