// The REST/JSON face (docs/service.md, "REST"): the same store, intake
// threads, limits, auth and error table as the gRPC service, on cpp-httplib.
// Routes are kHttpRoutes (http_routes.h); /metrics, /healthz and /readyz too.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "auth.h"
#include "executor.h"
#include "job_store.h"
#include "metrics.h"
#include "service.h"

namespace volseg::server {

struct HttpConfig {
  std::string listen;                      // HOST:PORT; port 0 picks a free port
  unsigned threads = 16;                   // connections served at once (event streams hold one each)
  std::string tls_cert_pem, tls_key_pem;   // both set: HTTPS (the gRPC face's certificate)
  double sse_heartbeat_s = 2;              // comment line on idle event streams; finds gone clients
  std::string cors_origin;                 // Access-Control-Allow-Origin ("*" or an origin); empty: no CORS
};

struct HttpDeps {
  JobStore& store;
  Executor& intake;
  AuthCheck auth;
  ServiceLimits limits;
  Metrics& metrics;
  std::function<MetricsSample()> sample;  // gauges for /metrics
};

class HttpService {
 public:
  // Binds and serves on its own threads. kInvalidOption for a bad address or
  // certificate, kIoError when the address cannot be bound.
  static Result<std::unique_ptr<HttpService>> start(HttpConfig config, HttpDeps deps);
  ~HttpService();  // stop()

  int port() const { return port_; }
  std::string address() const;  // HOST:PORT with the bound port
  uint32_t open_streams() const { return streams_.load(); }
  // /readyz answers 503 once false (shutdown).
  void set_ready(bool ready) { ready_ = ready; }
  bool ready() const { return ready_.load(); }
  // Event streams send what is pending (the final event, during shutdown) and end.
  void end_streams();
  // Stops listening, ends the streams, joins the threads; later calls return at once.
  void stop();

  struct Impl;

 private:
  HttpService() = default;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
  std::string host_;
  std::atomic<uint32_t> streams_{0};
  std::atomic<bool> ready_{true};
};

}  // namespace volseg::server
