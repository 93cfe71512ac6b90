#include "memory_job_store.h"

#include <algorithm>
#include <cinttypes>
#include <cstdio>

namespace volseg::server {

const char* job_state_name(JobState state) {
  switch (state) {
    case JobState::kQueued: return "QUEUED";
    case JobState::kRunning: return "RUNNING";
    case JobState::kSucceeded: return "SUCCEEDED";
    case JobState::kFailed: return "FAILED";
    case JobState::kCancelled: return "CANCELLED";
  }
  return "UNKNOWN";
}

uint64_t JobResult::retained_bytes() const {
  uint64_t n = report_json.size() + sizeof(JobResult);
  for (const auto& p : parts) n += p.draco.size() + p.file_name.size() + p.label_name.size() + 128;
  return n;
}

namespace {

std::string format_time_ago(Clock::time_point t) {
  const auto s = std::chrono::duration_cast<std::chrono::seconds>(Clock::now() - t).count();
  return std::to_string(s) + " s ago";
}

}  // namespace

InMemoryJobStore::InMemoryJobStore(StoreOptions options)
    : options_(options), rng_(std::random_device{}()) {}

InMemoryJobStore::~InMemoryJobStore() = default;

std::string InMemoryJobStore::new_id(uint64_t seq) {
  // Sequence for humans, random suffix so that ids are not guessable across restarts.
  char buf[48];
  std::snprintf(buf, sizeof buf, "j-%06" PRIu64 "-%08" PRIx64, seq, rng_() & 0xffffffffu);
  return buf;
}

JobSnapshot InMemoryJobStore::snapshot(const Record& r) const {
  JobSnapshot s = r.snap;
  if (s.state == JobState::kQueued) {
    auto it = std::find(queue_.begin(), queue_.end(), s.id);
    s.queue_position = static_cast<uint32_t>(it - queue_.begin());
  }
  return s;
}

void InMemoryJobStore::changed(Record& r, Pending& pending) {
  r.snap.version++;
  r.last_notify = std::chrono::steady_clock::now();
  r.notified_progress = r.snap.progress;
  subscribers_.of(r.snap.id, pending);
}

void InMemoryJobStore::transition(Record& r, JobState state, std::string message,
                                  Pending& pending) {
  r.snap.state = state;
  r.snap.transitions.push_back({state, Clock::now(), std::move(message)});
  changed(r, pending);
  r.snap.transitions.back().version = r.snap.version;
}

void InMemoryJobStore::end(Record& r, JobState state, std::optional<ServiceError> error,
                           std::shared_ptr<const JobResult> result, std::string message,
                           Pending& pending) {
  if (r.snap.state == JobState::kRunning) running_--;
  r.snap.end_time = Clock::now();
  r.snap.error = std::move(error);
  r.snap.result = std::move(result);
  if (r.snap.result) retained_bytes_ += r.snap.result->retained_bytes();
  r.input.reset();  // the upload is not needed any more
  r.context.reset();
  transition(r, state, std::move(message), pending);
}

Expected<JobSnapshot> InMemoryJobStore::submit(JobSpec spec) {
  Pending pending;
  JobSnapshot out;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (intake_closed_)
      return service_error(ServiceCode::kShuttingDown, "the server is shutting down and accepts no new jobs");
    if (!spec.idempotency_key.empty()) {
      auto k = by_key_.find(spec.idempotency_key);
      if (k != by_key_.end()) {
        const Record& r = jobs_.at(k->second);
        if (r.snap.spec.options_wire != spec.options_wire)
          return service_error(ServiceCode::kAlreadyExists,
                               "idempotency key '" + spec.idempotency_key + "' belongs to job " +
                                   r.snap.id + ", submitted with different options");
        return snapshot(r);
      }
    }
    if (queue_.size() >= options_.queue_size)
      return service_error(ServiceCode::kQueueFull,
                           std::to_string(queue_.size()) + " jobs are waiting, the limit (--queue-size) is " +
                               std::to_string(options_.queue_size) + "; retry later");
    const uint64_t seq = next_seq_++;
    std::string id = new_id(seq);
    Record r;
    r.input = std::move(spec.input);
    r.snap.id = id;
    r.snap.seq = seq;
    r.snap.spec = std::move(spec);
    r.snap.create_time = Clock::now();
    r.snap.stage = "queued";
    auto [it, inserted] = jobs_.emplace(id, std::move(r));
    by_seq_[seq] = id;
    if (!it->second.snap.spec.idempotency_key.empty()) by_key_[it->second.snap.spec.idempotency_key] = id;
    queue_.push_back(id);
    transition(it->second, JobState::kQueued,
               "queued at position " + std::to_string(queue_.size() - 1), pending);
    out = snapshot(it->second);
  }
  work_cv_.notify_one();
  Subscribers::run(pending);
  return out;
}

Expected<std::optional<JobSnapshot>> InMemoryJobStore::find_by_key(const std::string& key,
                                                                   const std::string& options_wire) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto k = by_key_.find(key);
  if (k == by_key_.end()) return std::optional<JobSnapshot>{};
  const Record& r = jobs_.at(k->second);
  if (r.snap.spec.options_wire != options_wire)
    return service_error(ServiceCode::kAlreadyExists, "idempotency key '" + key + "' belongs to job " +
                                                          r.snap.id + ", submitted with different options");
  return std::optional<JobSnapshot>(snapshot(r));
}

Expected<JobSnapshot> InMemoryJobStore::get(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = jobs_.find(id);
  if (it != jobs_.end()) return snapshot(it->second);
  auto t = tombstones_.find(id);
  if (t != tombstones_.end())
    return service_error(ServiceCode::kEvicted, "job " + id + " was evicted: " + t->second);
  return service_error(ServiceCode::kNotFound, "no job with id '" + id + "'");
}

ListPage InMemoryJobStore::list(const ListQuery& query) {
  std::lock_guard<std::mutex> lock(mutex_);
  ListPage page;
  const uint32_t size = std::max<uint32_t>(1, query.page_size);
  for (auto it = by_seq_.upper_bound(query.after_seq); it != by_seq_.end(); ++it) {
    const Record& r = jobs_.at(it->second);
    if (!query.states.empty() &&
        std::find(query.states.begin(), query.states.end(), r.snap.state) == query.states.end())
      continue;
    if (page.jobs.size() == size) {
      page.next_after_seq = page.jobs.back().seq;
      break;
    }
    JobSnapshot s = snapshot(r);
    s.result.reset();
    page.jobs.push_back(std::move(s));
  }
  return page;
}

Expected<JobSnapshot> InMemoryJobStore::cancel(const std::string& id) {
  Pending pending;
  JobSnapshot out;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) {
      auto t = tombstones_.find(id);
      if (t != tombstones_.end())
        return service_error(ServiceCode::kEvicted, "job " + id + " was evicted: " + t->second);
      return service_error(ServiceCode::kNotFound, "no job with id '" + id + "'");
    }
    Record& r = it->second;
    if (r.snap.state == JobState::kQueued) {
      queue_.erase(std::find(queue_.begin(), queue_.end(), id));
      r.snap.cancel_requested = true;
      end(r, JobState::kCancelled,
          ServiceError{ErrorCode::kCancelled, "cancelled by CancelJob while queued"}, nullptr,
          "cancelled while queued", pending);
    } else if (r.snap.state == JobState::kRunning && !r.snap.cancel_requested) {
      r.snap.cancel_requested = true;
      r.cancel_reason = "cancelled by CancelJob while running";
      if (r.context) r.context->cancel();
      changed(r, pending);
    }
    out = snapshot(r);
  }
  Subscribers::run(pending);
  return out;
}

uint64_t InMemoryJobStore::subscribe(const std::string& id, std::function<void()> on_change) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!jobs_.count(id)) return 0;
  return subscribers_.add(id, std::move(on_change));
}

void InMemoryJobStore::unsubscribe(uint64_t token) { subscribers_.remove(token); }

std::optional<ClaimedJob> InMemoryJobStore::claim() {
  Pending pending;
  ClaimedJob job;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    work_cv_.wait(lock, [&] { return !queue_.empty() || workers_closed_; });
    if (queue_.empty()) return std::nullopt;
    job.id = queue_.front();
    queue_.pop_front();
    Record& r = jobs_.at(job.id);
    r.context = std::make_shared<Context>();
    r.snap.start_time = Clock::now();
    r.snap.stage = "starting";
    r.snap.progress = 0;
    running_++;
    job.spec = r.snap.spec;
    job.spec.input = r.input;
    job.context = r.context;
    transition(r, JobState::kRunning, "started", pending);
    // Queue positions of the others moved.
    for (const auto& q : queue_) changed(jobs_.at(q), pending);
  }
  Subscribers::run(pending);
  return job;
}

void InMemoryJobStore::progress(const std::string& id, std::string_view stage, double fraction) {
  Pending pending;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end() || it->second.snap.state != JobState::kRunning) return;
    Record& r = it->second;
    const bool new_stage = r.snap.stage != stage;
    r.snap.stage = std::string(stage);
    r.snap.progress = fraction;
    // Coalesce: a new stage, the end of one, or ≥1% after ≥100 ms.
    const auto now = std::chrono::steady_clock::now();
    if (new_stage || fraction >= 1 ||
        (fraction - r.notified_progress >= 0.01 && now - r.last_notify >= std::chrono::milliseconds(100)))
      changed(r, pending);
  }
  Subscribers::run(pending);
}

void InMemoryJobStore::finish(const std::string& id, JobOutcome outcome) {
  Pending pending;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end() || is_final(it->second.snap.state)) return;
    Record& r = it->second;
    if (outcome.result) {
      r.snap.stage = "done";
      r.snap.progress = 1;
      end(r, JobState::kSucceeded, std::nullopt, std::move(outcome.result), "succeeded", pending);
    } else {
      Error e = outcome.error.value_or(Error{ErrorCode::kInternal, "the worker returned no result"});
      if (e.code == ErrorCode::kCancelled) {
        std::string why = r.cancel_reason.empty() ? e.message : r.cancel_reason;
        end(r, JobState::kCancelled, ServiceError{e.code, why}, nullptr, why, pending);
      } else {
        std::string what = std::string(error_code_name(e.code)) + ": " + e.message;
        end(r, JobState::kFailed, ServiceError{e.code, e.message}, nullptr, what, pending);
      }
    }
    evict_locked(Clock::now(), pending);
  }
  Subscribers::run(pending);
}

void InMemoryJobStore::close_intake() {
  std::lock_guard<std::mutex> lock(mutex_);
  intake_closed_ = true;
}

void InMemoryJobStore::cancel_all(const std::string& reason, bool running) {
  Pending pending;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& id : queue_)
      end(jobs_.at(id), JobState::kCancelled, ServiceError{ErrorCode::kCancelled, reason}, nullptr,
          reason, pending);
    queue_.clear();
    if (running)
      for (auto& [id, r] : jobs_)
        if (r.snap.state == JobState::kRunning && r.context) {
          if (r.cancel_reason.empty()) r.cancel_reason = reason;
          r.context->cancel();
          changed(r, pending);
        }
  }
  Subscribers::run(pending);
}

void InMemoryJobStore::close_workers() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    workers_closed_ = true;
  }
  work_cv_.notify_all();
}

void InMemoryJobStore::forget(const std::string& id, const std::string& why) {
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return;
  if (it->second.snap.result) retained_bytes_ -= it->second.snap.result->retained_bytes();
  by_seq_.erase(it->second.snap.seq);
  const std::string& key = it->second.snap.spec.idempotency_key;
  if (!key.empty()) {
    auto k = by_key_.find(key);
    if (k != by_key_.end() && k->second == id) by_key_.erase(k);
  }
  jobs_.erase(it);
  tombstones_[id] = why;
  tombstone_order_.push_back(id);
  while (tombstone_order_.size() > options_.max_tombstones) {
    tombstones_.erase(tombstone_order_.front());
    tombstone_order_.pop_front();
  }
  evicted_++;
}

void InMemoryJobStore::evict_locked(Clock::time_point now, Pending& pending) {
  // Finished jobs, oldest end first.
  std::vector<std::pair<Clock::time_point, std::string>> done;
  for (const auto& [id, r] : jobs_)
    if (is_final(r.snap.state)) done.emplace_back(r.snap.end_time, id);
  std::sort(done.begin(), done.end());
  const auto keep = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(options_.retention_s));
  size_t i = 0;
  for (; i < done.size() && now - done[i].first > keep; ++i)
    forget(done[i].second, "finished " + format_time_ago(done[i].first) + ", kept for " +
                               std::to_string(static_cast<long long>(options_.retention_s)) +
                               " s (--retention-s)");
  // Over the size budget: the oldest go first, the newest result always stays.
  for (; retained_bytes_ > options_.retention_bytes && i + 1 < done.size(); ++i)
    forget(done[i].second, "results over the retention budget of " +
                               std::to_string(options_.retention_bytes >> 20) +
                               " MiB (--retention-mb); oldest finished jobs are evicted first");
  (void)pending;
}

void InMemoryJobStore::evict(Clock::time_point now) {
  Pending pending;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    evict_locked(now, pending);
  }
  Subscribers::run(pending);
}

StoreStats InMemoryJobStore::stats() {
  std::lock_guard<std::mutex> lock(mutex_);
  StoreStats s;
  s.queued = queue_.size();
  s.running = running_;
  s.retained = jobs_.size() - s.queued - s.running;
  s.retained_bytes = retained_bytes_;
  s.evicted = evicted_;
  for (const auto& [id, r] : jobs_) s.by_state[static_cast<size_t>(r.snap.state)]++;
  return s;
}

}  // namespace volseg::server
