// The reference client library of volseg.v1.Segmentation (synchronous gRPC):
// upload in ≤ 1 MiB chunks, watch, and fetch parts with resume and SHA-256
// checks. The `volseg submit` and `volseg jobs` commands are built on it.
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "volseg/v1/service.grpc.pb.h"

namespace volseg::client {

struct ConnectOptions {
  std::string server = "127.0.0.1:50051";  // HOST:PORT
  std::string token;                       // bearer token; "" sends none
  bool tls = false;                        // TLS (system roots unless tls_ca_pem)
  std::string tls_ca_pem;                  // trust these roots (e.g. the server's self-signed certificate)
  std::string tls_server_name;             // name to check in the certificate instead of HOST
};

// A channel to options.server: TLS as the options say (system roots or
// tls_ca_pem, tls_server_name), else plaintext; args carry any channel tuning.
std::shared_ptr<grpc::Channel> make_channel(const ConnectOptions& options,
                                            grpc::ChannelArguments args = {});

class ServiceClient {
 public:
  explicit ServiceClient(const ConnectOptions& options);

  // Header, then the Draco bytes in chunks of at most 1 MiB. on_progress(sent, total) after each.
  grpc::Status submit(v1::JobHeader header, std::string_view draco, v1::Job* job,
                      const std::function<void(uint64_t, uint64_t)>& on_progress = {});
  grpc::Status get(const std::string& id, v1::Job* job);
  grpc::Status list(const v1::ListJobsRequest& request, v1::ListJobsResponse* response);
  grpc::Status cancel(const std::string& id, v1::Job* job);

  // Events until the job's final one (OK), or until on_event returns false
  // (CANCELLED), a deadline (timeout_s > 0) or interrupt().
  grpc::Status watch(const std::string& id, const std::function<bool(const v1::JobEvent&)>& on_event,
                     double timeout_s = 0);
  // Every part of a SUCCEEDED job's result, in index order, each checked
  // against its size and SHA-256. A broken stream is resumed from the last
  // byte received, up to `retries` times; a part whose checksum fails is
  // fetched once more from its start, then DATA_LOSS.
  grpc::Status fetch_parts(const std::string& id, const v1::JobResult& result,
                           std::vector<std::string>* parts, int retries = 3,
                           const std::function<void(uint64_t, uint64_t)>& on_progress = {});

  // Cancels the call in flight (from another thread, e.g. on SIGINT).
  void interrupt();

 private:
  void prepare(grpc::ClientContext& ctx);
  void track(grpc::ClientContext* ctx);

  std::unique_ptr<v1::Segmentation::Stub> stub_;
  std::string token_;
  std::mutex mutex_;
  grpc::ClientContext* active_ = nullptr;
  bool interrupted_ = false;
};

// "INVALID_ARGUMENT: OPEN_BOUNDARY: ..." for messages.
std::string describe(const grpc::Status& s);
const char* status_code_name(grpc::StatusCode code);

}  // namespace volseg::client
