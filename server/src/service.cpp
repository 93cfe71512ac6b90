#include "service.h"

#include <grpcpp/grpcpp.h>

#include <mutex>

#include "convert.h"
#include "log.h"

namespace volseg::server {
namespace {

std::string peer_of(const grpc::CallbackServerContext& ctx) { return ctx.peer(); }

// A streaming call refused before it starts (stream limit, auth).
template <class Base>
class RefusedReactor final : public Base {
 public:
  explicit RefusedReactor(grpc::Status s) { this->Finish(std::move(s)); }
  void OnDone() override { delete this; }
};

// ---- SubmitJob ---------------------------------------------------------------

class SubmitReactor final : public grpc::ServerReadReactor<v1::SubmitJobRequest> {
 public:
  SubmitReactor(SegmentationService& svc, grpc::CallbackServerContext* ctx, v1::Job* response)
      : svc_(svc), ctx_(ctx), response_(response) {
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      // The client half-closed (upload complete) or the call is gone.
      if (ctx_->IsCancelled()) return refuse(service_error(ServiceCode::kClientGone, "the client went away during the upload"), false);
      return end_of_upload();
    }
    if (request_.has_header()) {
      if (have_header_) return refuse(service_error(ServiceCode::kBadRequest, "a second header after " + std::to_string(received_) + " bytes"));
      if (auto e = take_header(); e) return refuse(*e);
      if (done_) return;  // answered from the idempotency key
    } else if (request_.payload_case() == v1::SubmitJobRequest::kChunk) {
      if (!have_header_) return refuse(service_error(ServiceCode::kBadRequest, "the first message must be the header, got a chunk"));
      const std::string& c = request_.chunk();
      if (c.empty()) return refuse(service_error(ServiceCode::kBadRequest, "empty chunk after " + std::to_string(received_) + " bytes"));
      if (c.size() > kMaxChunkBytes)
        return refuse(service_error(ServiceCode::kUploadTooLarge, "a chunk of " + std::to_string(c.size()) +
                                                                      " bytes; chunks are at most 1 MiB (1048576 bytes)"));
      if (received_ + c.size() > svc_.limits().admission.max_upload_bytes)
        return refuse(upload_too_large(received_ + c.size()));
      bytes_.append(c);
      received_ += c.size();
    } else {
      return refuse(service_error(ServiceCode::kBadRequest, "a message with neither header nor chunk"));
    }
    request_.Clear();
    StartRead(&request_);
  }

  void OnCancel() override { admission_ctx_.cancel(); }

  void OnDone() override { delete this; }

 private:
  ServiceError upload_too_large(uint64_t bytes) const {
    const uint64_t limit = svc_.limits().admission.max_upload_bytes;
    return service_error(ServiceCode::kUploadTooLarge,
                         "the upload has " + std::to_string(bytes) + " bytes or more, over this server's limit of " +
                             std::to_string(limit) + " bytes (--max-upload-mb " + std::to_string(limit >> 20) + ")");
  }

  std::optional<ServiceError> take_header() {
    have_header_ = true;
    header_ = request_.header();
    if (header_.idempotency_key().size() > 128)
      return service_error(ServiceCode::kBadRequest, "idempotency_key has " + std::to_string(header_.idempotency_key().size()) + " bytes, at most 128");
    if (header_.client_label().size() > 256)
      return service_error(ServiceCode::kBadRequest, "client_label has " + std::to_string(header_.client_label().size()) + " bytes, at most 256");
    if (header_.input_name().size() > 1024)
      return service_error(ServiceCode::kBadRequest, "input_name has " + std::to_string(header_.input_name().size()) + " bytes, at most 1024");
    if (header_.input_format() != v1::INPUT_FORMAT_DRACO && header_.input_format() != v1::INPUT_FORMAT_PLY)
      return service_error(ServiceCode::kBadRequest, "input_format " + std::to_string(header_.input_format()) + " is unknown");
    auto core = to_core(header_.options());
    if (!core) return core.error();
    core_ = std::move(core.value());
    header_.options().SerializeToString(&options_wire_);
    if (header_.total_bytes() > svc_.limits().admission.max_upload_bytes) return upload_too_large(header_.total_bytes());
    if (!header_.idempotency_key().empty()) {
      auto existing = svc_.store().find_by_key(header_.idempotency_key(), options_wire_);
      if (!existing) return existing.error();
      if (existing.value()) {
        to_proto(**existing, false, response_);
        log::info("job.resubmitted", {{"job_id", existing.value()->id}, {"idempotency_key", header_.idempotency_key()},
                                      {"peer", peer_of(*ctx_)}});
        finish(grpc::Status::OK);
        return std::nullopt;
      }
    }
    if (header_.total_bytes() > 0) bytes_.reserve(header_.total_bytes());
    return std::nullopt;
  }

  void refuse(const ServiceError& e, bool log_it = true) {
    if (log_it)
      log::info("submit.refused", {{"code", e.code_name()}, {"message", e.message}, {"peer", peer_of(*ctx_)},
                                   {"client_label", header_.client_label()}});
    finish(svc_.reject(e));
  }

  void end_of_upload() {
    if (!have_header_) return refuse(service_error(ServiceCode::kBadRequest, "the stream ended without a header"));
    if (received_ == 0) return refuse(service_error(ServiceCode::kBadRequest, "the stream ended without Draco bytes"));
    if (header_.total_bytes() > 0 && received_ != header_.total_bytes())
      return refuse(service_error(ServiceCode::kBadRequest, "the upload ended after " + std::to_string(received_) +
                                                                " of the " + std::to_string(header_.total_bytes()) +
                                                                " bytes the header announced"));
    // Decoding and checking can take a while: not on gRPC's thread. The intake
    // refuses work once the server stops; the call must still end.
    if (!svc_.intake().post([this] { admit(); }))
      refuse(service_error(ServiceCode::kShuttingDown, "the server is shutting down"));
  }

  void admit() {
    const MeshFormat format = header_.input_format() == v1::INPUT_FORMAT_PLY ? MeshFormat::kPly : MeshFormat::kDraco;
    auto admitted = admit_upload(bytes_, format, core_.options, svc_.limits().admission, admission_ctx_);
    if (!admitted) return refuse(admitted.error());
    // Checked last: a client gone by now leaves no job behind.
    if (ctx_->IsCancelled()) return refuse(service_error(ServiceCode::kClientGone, "the client went away before the job was accepted"));
    JobSpec spec;
    spec.idempotency_key = header_.idempotency_key();
    spec.client_label = header_.client_label();
    spec.input_name = header_.input_name();
    spec.options_wire = options_wire_;
    spec.options = core_.options;
    spec.part_format = core_.part_format;
    spec.input_bytes = received_;
    spec.input_faces = admitted->faces;
    spec.input = std::move(admitted->mesh);
    std::string().swap(bytes_);
    auto snap = svc_.store().submit(std::move(spec));
    if (!snap) return refuse(snap.error());
    to_proto(*snap, false, response_);
    if (svc_.metrics()) svc_.metrics()->job_accepted("grpc", received_);
    log::info("job.accepted", {{"job_id", snap->id}, {"bytes", received_}, {"faces", snap->spec.input_faces},
                               {"client_label", snap->spec.client_label}, {"peer", peer_of(*ctx_)},
                               {"queue_position", uint64_t{snap->queue_position}}});
    finish(grpc::Status::OK);
  }

  // The stream slot is free once the answer is decided, not only at OnDone.
  void finish(grpc::Status s) {
    done_ = true;
    svc_.release_stream();
    Finish(std::move(s));
  }

  SegmentationService& svc_;
  grpc::CallbackServerContext* ctx_;
  v1::Job* response_;
  v1::SubmitJobRequest request_;
  v1::JobHeader header_;
  CoreOptions core_;
  std::string options_wire_, bytes_;
  uint64_t received_ = 0;
  bool have_header_ = false, done_ = false;
  Context admission_ctx_;  // cancelled when the client goes away
};

// ---- WatchJob ----------------------------------------------------------------

class WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  WatchReactor(SegmentationService& svc, grpc::CallbackServerContext* ctx, std::string id)
      : svc_(svc), ctx_(ctx), id_(std::move(id)) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto snap = svc_.store().get(id_);
    if (!snap) {
      finish_locked(svc_.reject(snap.error()));
      return;
    }
    // Start from the latest state change: "the current state first".
    next_transition_ = snap->transitions.empty() ? 0 : snap->transitions.size() - 1;
    token_ = svc_.store().subscribe(id_, [this] {
      std::lock_guard<std::mutex> l(mutex_);
      pump_locked();
    });
    pump_locked();
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mutex_);
    writing_ = false;
    if (!ok) return finish_locked(grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away"));
    pump_locked();
  }

  void OnCancel() override {
    std::lock_guard<std::mutex> lock(mutex_);
    cancelled_ = true;
    if (!writing_) finish_locked(grpc::Status(grpc::StatusCode::CANCELLED, "the watch was cancelled"));
  }

  void OnDone() override {
    if (token_) svc_.store().unsubscribe(token_);  // waits for a running callback
    { std::lock_guard<std::mutex> lock(mutex_); }
    delete this;
  }

 private:
  void pump_locked() {
    if (writing_ || finished_) return;
    if (cancelled_) return finish_locked(grpc::Status(grpc::StatusCode::CANCELLED, "the watch was cancelled"));
    if (final_sent_) return finish_locked(grpc::Status::OK);
    auto snap = svc_.store().get(id_);
    if (!snap) return finish_locked(svc_.reject(snap.error()));
    event_.Clear();
    if (next_transition_ < snap->transitions.size()) {
      const Transition& t = snap->transitions[next_transition_++];
      to_event(*snap, &t, /*with_result=*/true, &event_);
      final_sent_ = is_final(t.state);
    } else if (snap->version != sent_version_) {
      to_event(*snap, nullptr, false, &event_);
    } else {
      return;  // nothing new: wait for the store's next change
    }
    sent_version_ = snap->version;
    writing_ = true;
    StartWrite(&event_);
  }

  void finish_locked(grpc::Status s) {
    if (finished_) return;
    finished_ = true;
    svc_.release_stream();
    Finish(std::move(s));
  }

  SegmentationService& svc_;
  grpc::CallbackServerContext* ctx_;
  const std::string id_;
  std::mutex mutex_;
  uint64_t token_ = 0, sent_version_ = 0;
  size_t next_transition_ = 0;
  v1::JobEvent event_;
  bool writing_ = false, finished_ = false, final_sent_ = false, cancelled_ = false;
};

// ---- FetchParts --------------------------------------------------------------

class FetchReactor final : public grpc::ServerWriteReactor<v1::PartChunk> {
 public:
  FetchReactor(SegmentationService& svc, const v1::FetchPartsRequest& req) : svc_(svc) {
    auto snap = svc_.store().get(req.job_id());
    if (!snap) {
      fail(snap.error());
      return;
    }
    if (snap->state != JobState::kSucceeded || !snap->result)
      {
      fail(service_error(ServiceCode::kNotReady, "job " + snap->id + " is " + job_state_name(snap->state) +
                                                            "; its parts can be fetched once it SUCCEEDED"));
      return;
    }
    result_ = snap->result;  // keeps the bytes alive even if the job is evicted meanwhile
    const auto& parts = result_->parts;
    if (req.start_part() > parts.size() ||
        (req.start_part() == parts.size() && req.start_offset() > 0))
      {
      fail(service_error(ServiceCode::kBadRequest, "start_part " + std::to_string(req.start_part()) +
                                                              " but the job has " + std::to_string(parts.size()) + " parts"));
      return;
    }
    if (req.start_part() < parts.size() && req.start_offset() > parts[req.start_part()].draco.size())
      {
      fail(service_error(ServiceCode::kBadRequest,
                                "start_offset " + std::to_string(req.start_offset()) + " is past the end of part " +
                                    std::to_string(req.start_part()) + " (" +
                                    std::to_string(parts[req.start_part()].draco.size()) + " bytes)"));
      return;
    }
    if (req.max_chunk_bytes() > kMaxChunkBytes)
      {
      fail(service_error(ServiceCode::kBadRequest, "max_chunk_bytes is at most 1048576"));
      return;
    }
    chunk_size_ = req.max_chunk_bytes() ? req.max_chunk_bytes() : kMaxChunkBytes;
    part_ = req.start_part();
    offset_ = req.start_offset();
    next();
  }

  void OnWriteDone(bool ok) override {
    if (!ok) return finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
    next();
  }

  void OnDone() override { delete this; }

 private:
  void fail(const ServiceError& e) { finish(svc_.reject(e)); }
  void finish(grpc::Status s) {
    svc_.release_stream();
    Finish(std::move(s));
  }

  void next() {
    const auto& parts = result_->parts;
    if (part_ < parts.size() && offset_ == parts[part_].draco.size() && offset_ > 0) {
      part_++;  // resumed exactly at a part's end
      offset_ = 0;
    }
    if (part_ >= parts.size()) return finish(grpc::Status::OK);
    const PartData& p = parts[part_];
    const uint64_t n = std::min<uint64_t>(chunk_size_, p.draco.size() - offset_);
    chunk_.Clear();
    to_chunk(p, offset_, n, &chunk_);
    if (svc_.metrics()) svc_.metrics()->bytes_sent("grpc", n);
    offset_ += n;
    if (offset_ == p.draco.size()) {
      part_++;
      offset_ = 0;
    }
    StartWrite(&chunk_);
  }

  SegmentationService& svc_;
  std::shared_ptr<const JobResult> result_;
  size_t part_ = 0;
  uint64_t offset_ = 0, chunk_size_ = kMaxChunkBytes;
  v1::PartChunk chunk_;
};

}  // namespace

SegmentationService::SegmentationService(JobStore& store, Executor& intake, AuthCheck auth,
                                         ServiceLimits limits)
    : store_(store), intake_(intake), auth_(std::move(auth)), limits_(limits) {}

grpc::Status SegmentationService::reject(const ServiceError& e) const {
  if (metrics_) metrics_->request_rejected("grpc", e.code_name());
  return to_grpc_status(e);
}

std::optional<ServiceError> SegmentationService::admit_stream(const grpc::CallbackServerContext& ctx) {
  if (auto e = auth_.check(ctx)) return e;
  const uint32_t open = streams_.fetch_add(1) + 1;
  if (open > limits_.max_streams) {
    streams_--;
    return service_error(ServiceCode::kStreamLimit,
                         std::to_string(limits_.max_streams) + " streaming calls are open, the limit (--max-streams); retry later");
  }
  return std::nullopt;
}

grpc::ServerReadReactor<v1::SubmitJobRequest>* SegmentationService::SubmitJob(
    grpc::CallbackServerContext* ctx, v1::Job* response) {
  if (auto e = admit_stream(*ctx)) {
    log::info("submit.refused", {{"code", e->code_name()}, {"message", e->message}, {"peer", ctx->peer()}});
    return new RefusedReactor<grpc::ServerReadReactor<v1::SubmitJobRequest>>(reject(*e));
  }
  return new SubmitReactor(*this, ctx, response);
}

grpc::ServerWriteReactor<v1::JobEvent>* SegmentationService::WatchJob(
    grpc::CallbackServerContext* ctx, const v1::WatchJobRequest* req) {
  if (auto e = admit_stream(*ctx)) return new RefusedReactor<grpc::ServerWriteReactor<v1::JobEvent>>(reject(*e));
  return new WatchReactor(*this, ctx, req->job_id());
}

grpc::ServerWriteReactor<v1::PartChunk>* SegmentationService::FetchParts(
    grpc::CallbackServerContext* ctx, const v1::FetchPartsRequest* req) {
  if (auto e = admit_stream(*ctx)) return new RefusedReactor<grpc::ServerWriteReactor<v1::PartChunk>>(reject(*e));
  return new FetchReactor(*this, *req);
}

grpc::ServerUnaryReactor* SegmentationService::GetJob(grpc::CallbackServerContext* ctx,
                                                      const v1::GetJobRequest* req, v1::Job* response) {
  auto* r = ctx->DefaultReactor();
  if (auto e = auth_.check(*ctx)) {
    r->Finish(reject(*e));
    return r;
  }
  auto snap = store_.get(req->job_id());
  if (!snap) {
    r->Finish(reject(snap.error()));
    return r;
  }
  to_proto(*snap, true, response);
  r->Finish(grpc::Status::OK);
  return r;
}

grpc::ServerUnaryReactor* SegmentationService::ListJobs(grpc::CallbackServerContext* ctx,
                                                        const v1::ListJobsRequest* req,
                                                        v1::ListJobsResponse* response) {
  auto* r = ctx->DefaultReactor();
  if (auto e = auth_.check(*ctx)) {
    r->Finish(reject(*e));
    return r;
  }
  ListQuery q;
  for (int s : req->states()) {
    auto st = from_proto(static_cast<v1::JobState>(s));
    if (!st) {
      r->Finish(reject(service_error(ServiceCode::kBadRequest, "states: " + std::to_string(s) + " is not a job state")));
      return r;
    }
    q.states.push_back(*st);
  }
  q.page_size = req->page_size() == 0 ? 50 : std::min<uint32_t>(req->page_size(), 500);
  if (!req->page_token().empty()) {
    const std::string& t = req->page_token();
    char* end = nullptr;
    const unsigned long long v = t.size() > 1 && t[0] == 's' ? std::strtoull(t.c_str() + 1, &end, 10) : 0;
    if (!end || *end != '\0' || v == 0) {
      r->Finish(reject(service_error(ServiceCode::kBadRequest, "page_token '" + t + "' is not one this server issued")));
      return r;
    }
    q.after_seq = v;
  }
  ListPage page = store_.list(q);
  if (page.error) {
    r->Finish(reject(*page.error));
    return r;
  }
  for (const auto& s : page.jobs) to_proto(s, false, response->add_jobs());
  if (page.next_after_seq) response->set_next_page_token("s" + std::to_string(page.next_after_seq));
  r->Finish(grpc::Status::OK);
  return r;
}

grpc::ServerUnaryReactor* SegmentationService::CancelJob(grpc::CallbackServerContext* ctx,
                                                         const v1::CancelJobRequest* req,
                                                         v1::Job* response) {
  auto* r = ctx->DefaultReactor();
  if (auto e = auth_.check(*ctx)) {
    r->Finish(reject(*e));
    return r;
  }
  auto snap = store_.cancel(req->job_id());
  if (!snap) {
    r->Finish(reject(snap.error()));
    return r;
  }
  log::info("job.cancel_requested", {{"job_id", snap->id}, {"state", std::string(job_state_name(snap->state))},
                                     {"peer", ctx->peer()}});
  to_proto(*snap, true, response);
  r->Finish(grpc::Status::OK);
  return r;
}

}  // namespace volseg::server
