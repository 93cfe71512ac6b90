// A JobStore in Redis (7+, one instance, AOF recommended): jobs survive the
// processes that accepted or ran them, any number of front ends and workers
// share one queue, and a job whose worker died is run again elsewhere.
//
// Layout (P = options.prefix, "volseg:" by default):
//   P job:ID      hash: the job's fields (state, spec, stage, owner, blobs ...)
//   P tr:ID       list: its state changes "state|time µs|version|message"
//   P ev:ID       stream: one entry per change; watchers block on it (XREAD)
//   P queue       stream + consumer group "workers": one message per pending run;
//                 a consumer per worker process, removed when it leaves or when
//                 it holds nothing and was idle consumer_reap_s (a crashed one)
//   P jobs / queued / running / done   sorted sets: creation order, the queue,
//                 running jobs, finished jobs by end time (retention)
//   P key:K       idempotency key -> id;  P tomb:ID  why the job was evicted (TTL)
//   P blob:N:I    chunk I of a blob (upload, result); results expire after the retention
//   P seq, P bytes, P evicted   counters
// Every change of a job is one Lua script (redis_scripts.h), so concurrent
// front ends and workers never see or make half a change.
//
// Delivery is at least once: a worker claims a message with XREADGROUP,
// renews the claim (XCLAIM JUSTID, four times per visibility_s) and acknowledges it when the
// job ends; a message idle for visibility_s (its worker died or lost Redis) is
// taken over with XAUTOCLAIM and the job runs again. Only the job's current
// owner can report progress or a result, so a late worker's result is dropped.
// The heartbeat (every heartbeat_s) reads the job's cancel flag: a CancelJob
// on any front end reaches the running worker within heartbeat_s.
//
// Differences from the in-memory store, by design: close_intake()/cancel_all()
// act on this process only. Queued jobs belong to the shared queue and are
// never cancelled by a shutting-down process; a running job that must stop for
// a shutdown is handed back (QUEUED again) instead of being cancelled.
#pragma once

#include <atomic>
#include <condition_variable>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <thread>
#include <unordered_map>

#include "job_store.h"
#include "memory_job_store.h"  // StoreOptions
#include "redis_client.h"
#include "subscribers.h"

namespace volseg::server {

struct RedisStoreOptions {
  StoreOptions store;                     // queue size, retention (as for the in-memory store)
  RedisAddress address;                   // --store redis://HOST:PORT[/DB]
  std::string prefix = "volseg:";         // every key starts with it
  double visibility_s = 10;               // a running job without a heartbeat this long runs again elsewhere
  double heartbeat_s = 0.25;              // cancel flags read this often (claims: visibility_s / 4)
  uint64_t chunk_bytes = uint64_t{4} << 20;  // blobs are stored in chunks of at most this
  double tombstone_ttl_s = 7 * 86400;     // evicted ids answer JOB_EVICTED this long
  double timeout_s = 5;                   // connect and reply timeout of one command
  std::string consumer;                   // this process' worker name; "" = HOST-PID-RANDOM
  double consumer_reap_s = 3600;          // a worker name idle this long and holding nothing leaves the group
};

class RedisJobStore final : public JobStore {
 public:
  // Never fails for an unreachable Redis (calls answer kStoreUnavailable and
  // the store reconnects); kInvalidOption for bad options.
  static Result<std::unique_ptr<RedisJobStore>> open(RedisStoreOptions options);
  ~RedisJobStore() override;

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
  std::optional<ServiceError> unavailable() override;

  const std::string& consumer() const { return options_.consumer; }
  // Removes from the queue's group every worker name that holds no message and
  // was idle for consumer_reap_s, and this process' own when `leaving` and it
  // holds none. A worker store runs it once a minute and when it is destroyed.
  // -> names removed (0 when Redis cannot be reached).
  uint64_t reap_consumers(bool leaving);

 private:
  explicit RedisJobStore(RedisStoreOptions options);

  struct Running {  // a job this process runs
    std::string msg;
    std::shared_ptr<Context> context;
    bool hand_back = false;  // cancelled for a shutdown: release, not CANCELLED
    bool lost = false;       // another worker owns it now
    std::string stage;
    std::chrono::steady_clock::time_point last_notify{};
    double notified_progress = -1;
  };

  std::string key(std::string_view what) const { return options_.prefix + std::string(what); }
  std::string blob_key(const std::string& name, uint64_t i) const;
  Expected<std::string> put_blob(const std::string& data, double ttl_s, uint64_t& chunks, std::string& name);
  Expected<std::string> get_blob(const std::string& name, uint64_t chunks);
  void delete_blob(const std::string& name, uint64_t chunks);
  Expected<JobSnapshot> parse_snapshot(const RedisReply& entry, bool with_result);
  Expected<std::shared_ptr<const JobResult>> load_result(const std::string& id,
                                                         const std::map<std::string, std::string>& h);
  Expected<JobSnapshot> get_impl(const std::string& id, bool with_result);
  std::optional<ClaimedJob> start(const std::string& id, const std::string& msg);
  bool ensure_group();
  void wait_backoff(double& backoff_s);
  void heartbeat_loop();
  void watch_loop();
  void end_run(const std::string& id, const JobOutcome& outcome, const Running& run);
  std::string random_hex(int digits);

  RedisStoreOptions options_;
  RedisPool pool_;
  std::mutex mutex_;  // running_, flags, rng_, result cache
  std::condition_variable cv_;
  std::unordered_map<std::string, Running> running_;
  std::list<std::pair<std::string, std::shared_ptr<const JobResult>>> results_;  // most recent first
  bool intake_closed_ = false, workers_closed_ = false, stopping_ = false;
  std::atomic<bool> claimed_{false};  // this process is a worker: it has a name in the group
  std::mt19937_64 rng_;
  std::thread heartbeat_;

  // Subscriptions: one thread blocks on the event streams of every watched job.
  Subscribers subs_;
  std::mutex subs_mutex_;                                     // last_event_
  std::unordered_map<std::string, std::string> last_event_;  // watched job id -> last stream id seen
  std::thread watcher_;
  std::atomic<bool> was_down_{false};
};

// parse_redis_url(url) + RedisJobStore::open(): the --store flag of both programs.
Result<std::unique_ptr<RedisJobStore>> open_redis_store(const std::string& url, RedisStoreOptions options);

}  // namespace volseg::server
