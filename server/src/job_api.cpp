#include "job_api.h"

#include "http_request.h"  // parse_decimal
#include "log.h"

namespace volseg::server {

namespace {

std::optional<ServiceError> too_long(std::string_view field, size_t bytes, size_t limit) {
  if (bytes <= limit) return std::nullopt;
  return service_error(ServiceCode::kBadRequest, std::string(field) + " has " + std::to_string(bytes) +
                                                     " bytes, at most " + std::to_string(limit));
}

}  // namespace

// ---- paging -------------------------------------------------------------------

std::string encode_page_token(uint64_t after_seq) { return "s" + std::to_string(after_seq); }

Expected<uint64_t> parse_page_token(const std::string& token) {
  const auto seq = token.size() > 1 && token[0] == 's' ? parse_decimal(std::string_view(token).substr(1))
                                                       : std::nullopt;
  if (!seq || *seq == 0)
    return service_error(ServiceCode::kBadRequest, "page_token '" + token + "' is not one this server issued");
  return *seq;
}

// ---- readers ------------------------------------------------------------------

std::optional<PartReader::Chunk> PartReader::next() {
  const auto& parts = result_->parts;
  if (part_ < parts.size() && offset_ == parts[part_].draco.size() && offset_ > 0) {
    part_++;  // resumed exactly at a part's end
    offset_ = 0;
  }
  if (part_ >= parts.size()) return std::nullopt;
  const PartData& p = parts[part_];
  Chunk c{&p, offset_, std::min<uint64_t>(chunk_bytes_, p.draco.size() - offset_)};
  offset_ += c.size;
  if (offset_ == p.draco.size()) {
    part_++;
    offset_ = 0;
  }
  return c;
}

WatchCursor::WatchCursor(const JobSnapshot& snap)
    : next_transition_(snap.transitions.empty() ? 0 : snap.transitions.size() - 1) {}

void WatchCursor::resume_after(uint64_t version, const JobSnapshot& snap) {
  size_t i = 0;
  while (i < snap.transitions.size() && snap.transitions[i].version <= version) ++i;
  next_transition_ = i;
  sent_version_ = version;
}

std::optional<WatchCursor::Event> WatchCursor::next(const JobSnapshot& snap) {
  Event e;
  if (next_transition_ < snap.transitions.size()) {
    e.transition = &snap.transitions[next_transition_++];
    e.id = e.transition->version;
    final_sent_ = is_final(e.transition->state);
  } else if (snap.version != sent_version_) {
    e.id = snap.version;
  } else {
    return std::nullopt;
  }
  sent_version_ = snap.version;
  return e;
}

// ---- the API ------------------------------------------------------------------

JobApi::JobApi(JobStore& store, Executor& intake, AdmissionLimits limits, Metrics* metrics)
    : store_(store), intake_(intake), limits_(limits), metrics_(metrics) {}

std::optional<ServiceError> JobApi::check_header(const SubmitHeader& h, std::string_view key_name) const {
  if (auto e = too_long(key_name, h.idempotency_key.size(), kMaxKeyBytes)) return e;
  if (auto e = too_long("client_label", h.client_label.size(), kMaxLabelBytes)) return e;
  return too_long("input_name", h.input_name.size(), kMaxNameBytes);
}

Expected<SubmitOptions> JobApi::prepare_options(const v1::SegmentOptions& options) const {
  auto core = to_core(options);
  if (!core) return core.error();
  SubmitOptions out;
  out.core = std::move(core.value());
  options.SerializeToString(&out.wire);
  return out;
}

ServiceError JobApi::upload_too_large(const std::string& what) const {
  const uint64_t limit = limits_.max_upload_bytes;
  return service_error(ServiceCode::kUploadTooLarge, what + ", over this server's limit of " + std::to_string(limit) +
                                                         " bytes (--max-upload-mb " + std::to_string(limit >> 20) + ")");
}

Expected<std::optional<JobSnapshot>> JobApi::resubmitted(const Caller& caller, const SubmitHeader& header,
                                                         const SubmitOptions& options) {
  if (header.idempotency_key.empty()) return std::optional<JobSnapshot>();
  auto existing = store_.find_by_key(header.idempotency_key, options.wire);
  if (existing && existing.value())
    log::info("job.resubmitted", {{"job_id", existing.value()->id}, {"idempotency_key", header.idempotency_key},
                                  {"peer", caller.peer}, {"api", caller.api}});
  return existing;
}

void JobApi::log_refused(const Caller& caller, const std::string& client_label, const ServiceError& e) {
  log::info("submit.refused", {{"code", e.code_name()}, {"message", e.message}, {"peer", caller.peer},
                               {"client_label", client_label}, {"api", caller.api}});
}

void JobApi::submit(Submission submission, std::function<void(Expected<JobSnapshot>)> done) {
  auto s = std::make_shared<Submission>(std::move(submission));
  auto refuse = [s, done](const ServiceError& e) {
    log_refused(s->caller, s->header.client_label, e);
    done(e);
  };
  // Decoding and checking can take a while: on the intake threads, which
  // bound that work for both transports and refuse it once the server stops.
  const bool posted = intake_.post([this, s, done, refuse] {
    Context fallback;
    Context& ctx = s->context ? *s->context : fallback;
    auto admitted = admit_upload(s->bytes, s->format, s->options.core.options, limits_, ctx);
    if (!admitted) return refuse(admitted.error());
    // Checked last: a client gone by now leaves no job behind.
    if (s->client_gone && s->client_gone())
      return refuse(service_error(ServiceCode::kClientGone, "the client went away before the job was accepted"));
    JobSpec spec;
    spec.idempotency_key = s->header.idempotency_key;
    spec.client_label = s->header.client_label;
    spec.input_name = s->header.input_name;
    spec.options_wire = s->options.wire;
    spec.options = s->options.core.options;
    spec.part_format = s->options.core.part_format;
    spec.input_bytes = s->bytes.size();
    spec.input_faces = admitted->faces;
    spec.input = std::move(admitted->mesh);
    std::string().swap(s->bytes);
    auto snap = store_.submit(std::move(spec));
    if (!snap) return refuse(snap.error());
    if (metrics_) metrics_->job_accepted(s->caller.api, snap->spec.input_bytes);
    log::info("job.accepted", {{"job_id", snap->id}, {"bytes", snap->spec.input_bytes}, {"faces", snap->spec.input_faces},
                               {"client_label", snap->spec.client_label}, {"peer", s->caller.peer},
                               {"queue_position", uint64_t{snap->queue_position}}, {"api", s->caller.api}});
    done(std::move(snap));
  });
  if (!posted) refuse(service_error(ServiceCode::kShuttingDown, "the server is shutting down"));
}

Expected<JobSnapshot> JobApi::get(const std::string& id) { return store_.get(id); }

Expected<JobList> JobApi::list(const ListRequest& request) {
  ListQuery q;
  q.states = request.states;
  q.page_size = request.page_size == 0 ? kDefaultPageSize : std::min(request.page_size, kMaxPageSize);
  if (!request.page_token.empty()) {
    auto after = parse_page_token(request.page_token);
    if (!after) return after.error();
    q.after_seq = *after;
  }
  ListPage page = store_.list(q);
  if (page.error) return *page.error;
  JobList out;
  out.jobs = std::move(page.jobs);
  if (page.next_after_seq) out.next_page_token = encode_page_token(page.next_after_seq);
  return out;
}

Expected<JobSnapshot> JobApi::cancel(const Caller& caller, const std::string& id) {
  auto snap = store_.cancel(id);
  if (snap)
    log::info("job.cancel_requested", {{"job_id", snap->id}, {"state", std::string(job_state_name(snap->state))},
                                       {"peer", caller.peer}, {"api", caller.api}});
  return snap;
}

Expected<JobSnapshot> JobApi::succeeded(const std::string& id) {
  auto snap = store_.get(id);
  if (!snap) return snap.error();
  if (snap->state != JobState::kSucceeded || !snap->result)
    return service_error(ServiceCode::kNotReady, "job " + snap->id + " is " + job_state_name(snap->state) +
                                                     "; its report and parts exist once it SUCCEEDED");
  return snap;
}

Expected<PartReader> JobApi::fetch(const FetchRequest& r) {
  auto snap = succeeded(r.job_id);
  if (!snap) return snap.error();
  const auto& parts = snap->result->parts;
  if (r.start_part > parts.size() || (r.start_part == parts.size() && r.start_offset > 0))
    return service_error(ServiceCode::kBadRequest, "start_part " + std::to_string(r.start_part) + " but the job has " +
                                                       std::to_string(parts.size()) + " parts");
  if (r.start_part < parts.size() && r.start_offset > parts[r.start_part].draco.size())
    return service_error(ServiceCode::kBadRequest, "start_offset " + std::to_string(r.start_offset) +
                                                       " is past the end of part " + std::to_string(r.start_part) +
                                                       " (" + std::to_string(parts[r.start_part].draco.size()) +
                                                       " bytes)");
  if (r.max_chunk_bytes > kMaxChunkBytes)
    return service_error(ServiceCode::kBadRequest, "max_chunk_bytes is at most " + std::to_string(kMaxChunkBytes));
  PartReader reader;
  reader.result_ = snap->result;
  reader.part_ = r.start_part;
  reader.offset_ = r.start_offset;
  reader.chunk_bytes_ = r.max_chunk_bytes ? r.max_chunk_bytes : kMaxChunkBytes;
  return reader;
}

uint64_t JobApi::subscribe(const std::string& id, std::function<void()> on_change) {
  return store_.subscribe(id, std::move(on_change));
}

void JobApi::unsubscribe(uint64_t token) { store_.unsubscribe(token); }

std::optional<ServiceError> JobApi::unavailable() { return store_.unavailable(); }

Result<std::unique_ptr<JobStore>> open_job_store(const std::string& url, const StoreOptions& store,
                                                 RedisStoreOptions redis) {
  if (url.empty()) return std::unique_ptr<JobStore>(std::make_unique<InMemoryJobStore>(store));
  redis.store = store;
  auto s = open_redis_store(url, std::move(redis));
  if (!s) return s.error();
  return std::unique_ptr<JobStore>(std::move(s.value()));
}

}  // namespace volseg::server
