#include "service.h"

#include <grpcpp/grpcpp.h>

#include <mutex>

#include "convert.h"
#include "log.h"

namespace volseg::server {
namespace {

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
      : svc_(svc), api_(svc.api()), ctx_(ctx), response_(response), caller_{"grpc", ctx->peer()} {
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
      if (received_ + c.size() > api_.limits().max_upload_bytes) return refuse(upload_too_large(received_ + c.size()));
      bytes_.append(c);
      received_ += c.size();
    } else {
      return refuse(service_error(ServiceCode::kBadRequest, "a message with neither header nor chunk"));
    }
    request_.Clear();
    StartRead(&request_);
  }

  void OnCancel() override { admission_ctx_->cancel(); }

  void OnDone() override { delete this; }

 private:
  ServiceError upload_too_large(uint64_t bytes) const {
    return api_.upload_too_large("the upload has " + std::to_string(bytes) + " bytes or more");
  }

  std::optional<ServiceError> take_header() {
    have_header_ = true;
    const v1::JobHeader& h = request_.header();
    header_ = {h.idempotency_key(), h.client_label(), h.input_name()};
    total_bytes_ = h.total_bytes();
    if (auto e = api_.check_header(header_)) return e;
    if (h.input_format() != v1::INPUT_FORMAT_DRACO && h.input_format() != v1::INPUT_FORMAT_PLY)
      return service_error(ServiceCode::kBadRequest, "input_format " + std::to_string(h.input_format()) + " is unknown");
    format_ = h.input_format() == v1::INPUT_FORMAT_PLY ? MeshFormat::kPly : MeshFormat::kDraco;
    auto options = api_.prepare_options(h.options());
    if (!options) return options.error();
    options_ = std::move(options.value());
    if (total_bytes_ > api_.limits().max_upload_bytes) return upload_too_large(total_bytes_);
    auto existing = api_.resubmitted(caller_, header_, options_);
    if (!existing) return existing.error();
    if (existing.value()) {
      to_proto(**existing, false, response_);
      finish(grpc::Status::OK);
      return std::nullopt;
    }
    if (total_bytes_ > 0) bytes_.reserve(total_bytes_);
    return std::nullopt;
  }

  void refuse(const ServiceError& e, bool log_it = true) {
    if (log_it) JobApi::log_refused(caller_, header_.client_label, e);
    finish(svc_.reject(e));
  }

  void end_of_upload() {
    if (!have_header_) return refuse(service_error(ServiceCode::kBadRequest, "the stream ended without a header"));
    if (received_ == 0) return refuse(service_error(ServiceCode::kBadRequest, "the stream ended without Draco bytes"));
    if (total_bytes_ > 0 && received_ != total_bytes_)
      return refuse(service_error(ServiceCode::kBadRequest, "the upload ended after " + std::to_string(received_) +
                                                                " of the " + std::to_string(total_bytes_) +
                                                                " bytes the header announced"));
    Submission s{caller_, header_, std::move(options_), std::move(bytes_), format_, admission_ctx_,
                 [ctx = ctx_] { return ctx->IsCancelled(); }};
    // The API answers on an intake thread (or here, when the server stops); the call ends either way.
    api_.submit(std::move(s), [this](Expected<JobSnapshot> snap) {
      if (!snap) return finish(svc_.reject(snap.error()));
      to_proto(*snap, false, response_);
      finish(grpc::Status::OK);
    });
  }

  // The stream slot is free once the answer is decided, not only at OnDone.
  void finish(grpc::Status s) {
    done_ = true;
    svc_.release_stream();
    Finish(std::move(s));
  }

  SegmentationService& svc_;
  JobApi& api_;
  grpc::CallbackServerContext* ctx_;
  v1::Job* response_;
  const Caller caller_;
  v1::SubmitJobRequest request_;
  SubmitHeader header_;
  SubmitOptions options_;
  MeshFormat format_ = MeshFormat::kDraco;
  std::string bytes_;
  uint64_t received_ = 0, total_bytes_ = 0;
  bool have_header_ = false, done_ = false;
  std::shared_ptr<Context> admission_ctx_ = std::make_shared<Context>();  // cancelled when the client goes away
};

// ---- WatchJob ----------------------------------------------------------------

class WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  WatchReactor(SegmentationService& svc, std::string id) : svc_(svc), id_(std::move(id)) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto snap = svc_.api().get(id_);
    if (!snap) {
      finish_locked(svc_.reject(snap.error()));
      return;
    }
    cursor_.emplace(*snap);
    token_ = svc_.api().subscribe(id_, [this] {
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
    if (token_) svc_.api().unsubscribe(token_);  // waits for a running callback
    { std::lock_guard<std::mutex> lock(mutex_); }
    delete this;
  }

 private:
  void pump_locked() {
    if (writing_ || finished_) return;
    if (cancelled_) return finish_locked(grpc::Status(grpc::StatusCode::CANCELLED, "the watch was cancelled"));
    if (cursor_->final_sent()) return finish_locked(grpc::Status::OK);
    auto snap = svc_.api().get(id_);
    if (!snap) return finish_locked(svc_.reject(snap.error()));
    const auto ev = cursor_->next(*snap);
    if (!ev) return;  // nothing new: wait for the store's next change
    event_.Clear();
    to_event(*snap, ev->transition, /*with_result=*/ev->transition != nullptr, &event_);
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
  const std::string id_;
  std::mutex mutex_;
  uint64_t token_ = 0;
  std::optional<WatchCursor> cursor_;
  v1::JobEvent event_;
  bool writing_ = false, finished_ = false, cancelled_ = false;
};

// ---- FetchParts --------------------------------------------------------------

class FetchReactor final : public grpc::ServerWriteReactor<v1::PartChunk> {
 public:
  FetchReactor(SegmentationService& svc, const v1::FetchPartsRequest& req) : svc_(svc) {
    auto reader = svc_.api().fetch({req.job_id(), req.start_part(), req.start_offset(), req.max_chunk_bytes()});
    if (!reader) {
      finish(svc_.reject(reader.error()));
      return;
    }
    reader_ = std::move(reader.value());
    next();
  }

  void OnWriteDone(bool ok) override {
    if (!ok) return finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
    next();
  }

  void OnDone() override { delete this; }

 private:
  void finish(grpc::Status s) {
    svc_.release_stream();
    Finish(std::move(s));
  }

  void next() {
    const auto c = reader_.next();
    if (!c) return finish(grpc::Status::OK);
    chunk_.Clear();
    to_chunk(*c->part, c->offset, c->size, &chunk_);
    if (svc_.metrics()) svc_.metrics()->bytes_sent("grpc", c->size);
    StartWrite(&chunk_);
  }

  SegmentationService& svc_;
  PartReader reader_;
  v1::PartChunk chunk_;
};

}  // namespace

SegmentationService::SegmentationService(JobApi& api, AuthCheck auth, ServiceLimits limits)
    : api_(api), auth_(std::move(auth)), limits_(limits) {}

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
    JobApi::log_refused({"grpc", ctx->peer()}, "", *e);
    return new RefusedReactor<grpc::ServerReadReactor<v1::SubmitJobRequest>>(reject(*e));
  }
  return new SubmitReactor(*this, ctx, response);
}

grpc::ServerWriteReactor<v1::JobEvent>* SegmentationService::WatchJob(
    grpc::CallbackServerContext* ctx, const v1::WatchJobRequest* req) {
  if (auto e = admit_stream(*ctx)) return new RefusedReactor<grpc::ServerWriteReactor<v1::JobEvent>>(reject(*e));
  return new WatchReactor(*this, req->job_id());
}

grpc::ServerWriteReactor<v1::PartChunk>* SegmentationService::FetchParts(
    grpc::CallbackServerContext* ctx, const v1::FetchPartsRequest* req) {
  if (auto e = admit_stream(*ctx)) return new RefusedReactor<grpc::ServerWriteReactor<v1::PartChunk>>(reject(*e));
  return new FetchReactor(*this, *req);
}

// A unary call: auth, then `call` fills the response or returns the error.
template <class F>
grpc::ServerUnaryReactor* SegmentationService::unary(grpc::CallbackServerContext* ctx, F call) {
  auto* r = ctx->DefaultReactor();
  if (auto e = auth_.check(*ctx)) {
    r->Finish(reject(*e));
    return r;
  }
  const std::optional<ServiceError> e = call();
  r->Finish(e ? reject(*e) : grpc::Status::OK);
  return r;
}

grpc::ServerUnaryReactor* SegmentationService::GetJob(grpc::CallbackServerContext* ctx,
                                                      const v1::GetJobRequest* req, v1::Job* response) {
  return unary(ctx, [&]() -> std::optional<ServiceError> {
    auto snap = api_.get(req->job_id());
    if (!snap) return snap.error();
    to_proto(*snap, true, response);
    return std::nullopt;
  });
}

grpc::ServerUnaryReactor* SegmentationService::ListJobs(grpc::CallbackServerContext* ctx,
                                                        const v1::ListJobsRequest* req,
                                                        v1::ListJobsResponse* response) {
  return unary(ctx, [&]() -> std::optional<ServiceError> {
    ListRequest q;
    for (int s : req->states()) {
      auto st = from_proto(static_cast<v1::JobState>(s));
      if (!st) return service_error(ServiceCode::kBadRequest, "states: " + std::to_string(s) + " is not a job state");
      q.states.push_back(*st);
    }
    q.page_size = req->page_size();
    q.page_token = req->page_token();
    auto page = api_.list(q);
    if (!page) return page.error();
    for (const auto& s : page->jobs) to_proto(s, false, response->add_jobs());
    response->set_next_page_token(page->next_page_token);
    return std::nullopt;
  });
}

grpc::ServerUnaryReactor* SegmentationService::CancelJob(grpc::CallbackServerContext* ctx,
                                                         const v1::CancelJobRequest* req,
                                                         v1::Job* response) {
  return unary(ctx, [&]() -> std::optional<ServiceError> {
    auto snap = api_.cancel({"grpc", ctx->peer()}, req->job_id());
    if (!snap) return snap.error();
    to_proto(*snap, true, response);
    return std::nullopt;
  });
}

}  // namespace volseg::server
