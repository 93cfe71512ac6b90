#include "service_client.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "part_checksum.h"

namespace volseg::client {
namespace {

constexpr size_t kChunk = size_t{1} << 20;

}  // namespace

const char* status_code_name(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::UNKNOWN: return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS: return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: return "UNKNOWN";
  }
}

std::string describe(const grpc::Status& s) {
  return std::string(status_code_name(s.error_code())) + ": " + s.error_message();
}

std::shared_ptr<grpc::Channel> make_channel(const ConnectOptions& o, grpc::ChannelArguments args) {
  std::shared_ptr<grpc::ChannelCredentials> creds;
  if (o.tls || !o.tls_ca_pem.empty()) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = o.tls_ca_pem;
    creds = grpc::SslCredentials(ssl);
    if (!o.tls_server_name.empty()) args.SetSslTargetNameOverride(o.tls_server_name);
  } else {
    creds = grpc::InsecureChannelCredentials();
  }
  return grpc::CreateCustomChannel(o.server, creds, args);
}

ServiceClient::ServiceClient(const ConnectOptions& o) : token_(o.token) {
  grpc::ChannelArguments args;
  // A job's report grows with its parts and interfaces; gRPC's 4 MiB default is too tight.
  args.SetMaxReceiveMessageSize(64 << 20);
  stub_ = v1::Segmentation::NewStub(make_channel(o, args));
}

void ServiceClient::prepare(grpc::ClientContext& ctx) {
  if (!token_.empty()) ctx.AddMetadata("authorization", "Bearer " + token_);
}

void ServiceClient::track(grpc::ClientContext* ctx) {
  std::lock_guard<std::mutex> lock(mutex_);
  active_ = ctx;
  if (ctx && interrupted_) ctx->TryCancel();
}

void ServiceClient::interrupt() {
  std::lock_guard<std::mutex> lock(mutex_);
  interrupted_ = true;
  if (active_) active_->TryCancel();
}

grpc::Status ServiceClient::submit(v1::JobHeader header, std::string_view draco, v1::Job* job,
                                   const std::function<void(uint64_t, uint64_t)>& on_progress) {
  grpc::ClientContext ctx;
  prepare(ctx);
  track(&ctx);
  header.set_total_bytes(draco.size());
  auto writer = stub_->SubmitJob(&ctx, job);
  v1::SubmitJobRequest req;
  *req.mutable_header() = std::move(header);
  bool ok = writer->Write(req);
  for (size_t off = 0; ok && off < draco.size(); off += kChunk) {
    req.Clear();
    req.set_chunk(draco.data() + off, std::min(kChunk, draco.size() - off));
    ok = writer->Write(req);
    if (on_progress) on_progress(std::min(draco.size(), off + kChunk), draco.size());
  }
  // A false Write means the server answered early (an error, or the job of an
  // idempotency key): Finish() returns that answer.
  if (ok) writer->WritesDone();
  grpc::Status s = writer->Finish();
  track(nullptr);
  return s;
}

grpc::Status ServiceClient::get(const std::string& id, v1::Job* job) {
  grpc::ClientContext ctx;
  prepare(ctx);
  v1::GetJobRequest req;
  req.set_job_id(id);
  return stub_->GetJob(&ctx, req, job);
}

grpc::Status ServiceClient::list(const v1::ListJobsRequest& request, v1::ListJobsResponse* response) {
  grpc::ClientContext ctx;
  prepare(ctx);
  return stub_->ListJobs(&ctx, request, response);
}

grpc::Status ServiceClient::cancel(const std::string& id, v1::Job* job) {
  grpc::ClientContext ctx;
  prepare(ctx);
  v1::CancelJobRequest req;
  req.set_job_id(id);
  return stub_->CancelJob(&ctx, req, job);
}

grpc::Status ServiceClient::watch(const std::string& id,
                                  const std::function<bool(const v1::JobEvent&)>& on_event,
                                  double timeout_s) {
  grpc::ClientContext ctx;
  prepare(ctx);
  if (timeout_s > 0)
    ctx.set_deadline(std::chrono::system_clock::now() +
                     std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000)));
  track(&ctx);
  v1::WatchJobRequest req;
  req.set_job_id(id);
  auto reader = stub_->WatchJob(&ctx, req);
  v1::JobEvent ev;
  bool stopped = false;
  while (reader->Read(&ev)) {
    if (!on_event(ev)) {
      stopped = true;
      ctx.TryCancel();
      break;
    }
  }
  grpc::Status s = reader->Finish();
  track(nullptr);
  if (stopped) return grpc::Status(grpc::StatusCode::CANCELLED, "stopped by the caller");
  return s;
}

grpc::Status ServiceClient::fetch_parts(const std::string& id, const v1::JobResult& result,
                                        std::vector<std::string>* parts, int retries,
                                        const std::function<void(uint64_t, uint64_t)>& on_progress) {
  const size_t n = static_cast<size_t>(result.parts_size());
  parts->assign(n, std::string());
  uint64_t total = 0, done = 0;
  for (const auto& p : result.parts()) total += p.draco_bytes();
  std::vector<int> refetched(n, 0);
  uint32_t part = 0;
  uint64_t offset = 0;
  int attempts = 0;
  while (part < n) {
    grpc::ClientContext ctx;
    prepare(ctx);
    track(&ctx);
    v1::FetchPartsRequest req;
    req.set_job_id(id);
    req.set_start_part(part);
    req.set_start_offset(offset);
    auto reader = stub_->FetchParts(&ctx, req);
    v1::PartChunk c;
    grpc::Status bad;
    while (bad.ok() && reader->Read(&c)) {
      if (c.part_index() != part || c.offset() != offset || c.part_index() >= n) {
        bad = grpc::Status(grpc::StatusCode::DATA_LOSS,
                           "expected part " + std::to_string(part) + " at byte " + std::to_string(offset) +
                               ", got part " + std::to_string(c.part_index()) + " at byte " +
                               std::to_string(c.offset()));
        break;
      }
      const v1::PartInfo& info = result.parts(static_cast<int>(part));
      std::string& buf = (*parts)[part];
      buf.append(c.data());
      offset += c.data().size();
      done += c.data().size();
      if (on_progress) on_progress(done, total);
      if (!c.last()) continue;
      // A whole part: check it against what the job result announced.
      const auto digest = proto::sha256(buf);
      if (buf.size() != info.draco_bytes() || proto::as_bytes(digest) != info.sha256()) {
        if (refetched[part]++ > 0) {
          bad = grpc::Status(grpc::StatusCode::DATA_LOSS,
                             "part " + std::to_string(part) + " failed its SHA-256 check twice");
          break;
        }
        done -= buf.size();
        buf.clear();
        offset = 0;
        ctx.TryCancel();  // fetch it again from its start
        break;
      }
      part++;
      offset = 0;
    }
    if (!bad.ok()) {
      ctx.TryCancel();
      reader->Finish();
      track(nullptr);
      return bad;
    }
    grpc::Status s = reader->Finish();
    track(nullptr);
    if (part >= n) return grpc::Status::OK;
    const bool retry_checksum = offset == 0 && refetched[part] == 1 && (*parts)[part].empty();
    if (s.ok() && !retry_checksum)
      return grpc::Status(grpc::StatusCode::DATA_LOSS, "the stream ended before part " + std::to_string(part) +
                                                           " was complete");
    if (!s.ok() && !retry_checksum) {
      const bool transient = s.error_code() == grpc::StatusCode::UNAVAILABLE ||
                             s.error_code() == grpc::StatusCode::INTERNAL ||
                             s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED;
      if (!transient || ++attempts > retries) return s;
      std::this_thread::sleep_for(std::chrono::milliseconds(200 * attempts));
    }
    // Resume at (part, offset).
  }
  return grpc::Status::OK;
}

}  // namespace volseg::client
