// The job API under both transports (service.cpp: gRPC; http_*.cpp: REST):
// submit with its limits, idempotency and admission; list with paging; get,
// cancel, watch, fetch. Plain requests in, plain results or a ServiceError out
// (code + message; errors.h's one table maps it to a gRPC status, or to an
// HTTP status with problem+json). The transports only translate, check their
// own framing (gRPC chunks, HTTP bodies), authenticate and count streams. The
// store behind it (in memory or Redis) is chosen by open_job_store().
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "admission.h"
#include "convert.h"
#include "executor.h"
#include "job_store.h"
#include "memory_job_store.h"
#include "metrics.h"
#include "redis_job_store.h"

namespace volseg::server {

inline constexpr size_t kMaxKeyBytes = 128;    // idempotency key
inline constexpr size_t kMaxLabelBytes = 256;  // client label
inline constexpr size_t kMaxNameBytes = 1024;  // input name
inline constexpr uint64_t kMaxChunkBytes = uint64_t{1} << 20;  // SubmitJob and FetchParts chunks
inline constexpr uint32_t kDefaultPageSize = 50, kMaxPageSize = 500;

// Who calls, for the logs and metrics.
struct Caller {
  std::string api;   // "grpc" or "http"
  std::string peer;  // the client's address
};

// What a submit says about its job besides the mesh and the options.
struct SubmitHeader {
  std::string idempotency_key;  // "" when none
  std::string client_label;
  std::string input_name;
};

// A submit's options, checked and converted once.
struct SubmitOptions {
  CoreOptions core;
  std::string wire;  // the v1::SegmentOptions serialized: stored, echoed, compared for idempotency
};

// A whole upload, ready for admission.
struct Submission {
  Caller caller;
  SubmitHeader header;
  SubmitOptions options;
  std::string bytes;                       // the mesh file
  MeshFormat format = MeshFormat::kDraco;  // known by now (not kUnknown)
  std::shared_ptr<Context> context;        // cancel() stops the admission (the client went away); may be null
  std::function<bool()> client_gone;       // asked once admission passed: a client gone by then leaves no job
};

struct ListRequest {
  std::vector<JobState> states;  // empty: every state
  uint32_t page_size = 0;        // 0: 50; over 500: 500
  std::string page_token;        // "" (first page) or a next_page_token this API returned
};

struct JobList {
  std::vector<JobSnapshot> jobs;  // creation order, without results
  std::string next_page_token;    // "" on the last page
};

// The page token after creation number seq ("s<seq>"), and back: kBadRequest
// for a token this API did not issue.
std::string encode_page_token(uint64_t after_seq);
Expected<uint64_t> parse_page_token(const std::string& token);

// FetchParts' request: where to start and how large the chunks may be.
struct FetchRequest {
  std::string job_id;
  uint64_t start_part = 0, start_offset = 0;
  uint64_t max_chunk_bytes = 0;  // 0: kMaxChunkBytes
};

// A succeeded job's parts, chunk after chunk, from a start position.
class PartReader {
 public:
  struct Chunk {
    const PartData* part = nullptr;  // valid while the reader lives
    uint64_t offset = 0, size = 0;   // bytes [offset, offset + size) of part->draco
  };
  // nullopt once every part was given.
  std::optional<Chunk> next();

 private:
  friend class JobApi;
  std::shared_ptr<const JobResult> result_;  // keeps the bytes alive even if the job is evicted meanwhile
  size_t part_ = 0;
  uint64_t offset_ = 0, chunk_bytes_ = kMaxChunkBytes;
};

// What a watcher of one job has not been given yet: every state change, then
// the progress when it moved. Fed the job's snapshots as the store changes.
class WatchCursor {
 public:
  // From the job's latest state change: "the current state first".
  explicit WatchCursor(const JobSnapshot& snap);
  // A reconnect (Last-Event-ID): only what came after version v.
  void resume_after(uint64_t version, const JobSnapshot& snap);

  struct Event {
    const Transition* transition = nullptr;  // a state change of snap; nullptr: progress (snap's stage, fraction)
    uint64_t id = 0;                         // the job's version after it: the same on every front end
  };
  // The next event of snap not given yet; nullopt: wait for the store's next change.
  std::optional<Event> next(const JobSnapshot& snap);
  // The final state was given: the watch is over.
  bool final_sent() const { return final_sent_; }

 private:
  size_t next_transition_ = 0;
  uint64_t sent_version_ = 0;
  bool final_sent_ = false;
};

class JobApi {
 public:
  // metrics may be null (tests).
  JobApi(JobStore& store, Executor& intake, AdmissionLimits limits, Metrics* metrics = nullptr);

  const AdmissionLimits& limits() const { return limits_; }

  // ---- submit, in the order a transport meets the steps -----------------------
  // The header's lengths; key_name is how the transport names the key ("Idempotency-Key").
  std::optional<ServiceError> check_header(const SubmitHeader& header,
                                           std::string_view key_name = "idempotency_key") const;
  // kInvalidOption for an option out of range (convert.h).
  Expected<SubmitOptions> prepare_options(const v1::SegmentOptions& options) const;
  // kUploadTooLarge: `what` ("the upload has 300000000 bytes or more"), then the limit and its flag.
  ServiceError upload_too_large(const std::string& what) const;
  // The retained job of the header's idempotency key with these options (logged
  // as job.resubmitted); nullopt without a key or job; kAlreadyExists when its options differ.
  Expected<std::optional<JobSnapshot>> resubmitted(const Caller& caller, const SubmitHeader& header,
                                                   const SubmitOptions& options);
  // Admission (decode under the limits, cheap validation) on the intake
  // threads, then the job in the store (logged job.accepted, counted). `done`
  // runs once: on an intake thread, or here with kShuttingDown when the intake
  // takes no more work. Refusals are logged (submit.refused) before `done`.
  void submit(Submission submission, std::function<void(Expected<JobSnapshot>)> done);
  // The one submit.refused line, for the refusals a transport makes itself.
  static void log_refused(const Caller& caller, const std::string& client_label, const ServiceError& e);

  // ---- the other calls --------------------------------------------------------
  Expected<JobSnapshot> get(const std::string& id);  // kNotFound, kEvicted
  Expected<JobList> list(const ListRequest& request);
  Expected<JobSnapshot> cancel(const Caller& caller, const std::string& id);  // logged job.cancel_requested
  // The job, when it SUCCEEDED (kNotReady otherwise): its report and parts.
  Expected<JobSnapshot> succeeded(const std::string& id);
  // FetchParts: the reader at the start position (kBadRequest past the parts).
  Expected<PartReader> fetch(const FetchRequest& request);
  // Watching: on_change runs after every change of the job (JobStore::subscribe).
  uint64_t subscribe(const std::string& id, std::function<void()> on_change);
  void unsubscribe(uint64_t token);
  // Why the store cannot serve now (/readyz), or nullopt.
  std::optional<ServiceError> unavailable();

 private:
  JobStore& store_;
  Executor& intake_;
  AdmissionLimits limits_;
  Metrics* metrics_;
};

// The store behind the API: in memory for url "", else RedisJobStore on
// redis://HOST:PORT[/DB] (redis.store is set from `store`). kInvalidOption for a bad URL.
Result<std::unique_ptr<JobStore>> open_job_store(const std::string& url, const StoreOptions& store,
                                                 RedisStoreOptions redis);

}  // namespace volseg::server
