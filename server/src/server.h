// volseg-server assembled: store (in memory or Redis), worker pool, intake
// executor, janitor (retention, store health), the gRPC service with health and reflection, and, with
// http_listen, the REST face with /metrics and health (http_service.h) on the
// same store. main.cpp and the in-process tests both build one of these.
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "job_api.h"
#include "job_runner.h"
#include "metrics.h"
#include "service.h"

namespace grpc {
class Server;
}

namespace volseg::server {

enum class ShutdownMode {
  kFinish,  // running jobs finish; queued jobs are cancelled
  kCancel,  // running and queued jobs are cancelled
};

struct ServerConfig {
  std::string listen = "127.0.0.1:50051";  // HOST:PORT; port 0 picks a free port
  unsigned workers = 0;                    // 0: one per core (in-memory store), none (Redis store: a front end)
  StoreOptions store;                      // queue size, retention
  std::string store_url;                   // "": in memory; redis://HOST:PORT[/DB]: RedisJobStore
  RedisStoreOptions redis;                 // visibility timeout, heartbeat ... (address and store set from the above)
  ServiceLimits limits;                    // upload, faces, tets, streams
  std::string auth_token;                  // empty: no authentication
  std::string tls_cert_pem, tls_key_pem;   // both set: TLS; both empty: plaintext
  ShutdownMode shutdown_mode = ShutdownMode::kFinish;
  double shutdown_grace_s = 5;             // open streams may finish this long after the jobs ended
  unsigned intake_threads = 2;             // decode + check uploads (both faces)
  std::string http_listen;                 // HOST:PORT of the REST face; empty: none
  unsigned http_threads = 16;              // REST connections served at once
  std::string http_cors_origin;            // --cors-origin: "*" or an origin; empty: no CORS headers
  JobRunner runner = run_segmentation_job;
};

class VolsegServer {
 public:
  // Binds and starts serving. kInvalidOption for a bad config, kIoError when
  // the address cannot be bound.
  static Result<std::unique_ptr<VolsegServer>> start(ServerConfig config);
  ~VolsegServer();  // shutdown()

  int port() const { return port_; }
  std::string address() const;  // HOST:PORT with the bound port
  unsigned workers() const;
  JobStore& store() { return *store_; }
  JobApi& api() { return *api_; }
  SegmentationService& service() { return *service_; }
  Metrics& metrics() { return *metrics_; }
  // The REST face's bound port and HOST:PORT; 0 and "" without http_listen.
  int http_port() const;
  std::string http_address() const;
  // The gauges /metrics reports now.
  MetricsSample sample();

  // Stop accepting jobs, then finish or cancel them per the mode, then stop
  // the gRPC server. Blocks until done; later calls return at once.
  void shutdown();
  // During shutdown(): cancel the running jobs too (a second SIGTERM).
  void escalate();

 private:
  explicit VolsegServer(ServerConfig config);
  Status listen_grpc();  // binds config_.listen, health service serving
  Status listen_http();  // the REST face, when config_.http_listen is set
  void janitor();

  ServerConfig config_;
  std::unique_ptr<Metrics> metrics_;
  std::unique_ptr<JobStore> store_;
  std::unique_ptr<Executor> intake_;
  std::unique_ptr<JobApi> api_;
  std::unique_ptr<SegmentationService> service_;
  std::unique_ptr<class WorkerPool> pool_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<class HttpService> http_;
  int port_ = 0;
  std::thread janitor_;
  std::mutex mutex_;
  std::condition_variable janitor_cv_;
  bool stopping_ = false, stopped_ = false, draining_ = false;
  std::once_flag shutdown_once_;
};

}  // namespace volseg::server
