// The REST/JSON face (docs/service.md, "REST"): a thin transport over the job
// API (job_api.h) that the gRPC service uses too, with the same auth and error
// table, on cpp-httplib. Routes are kHttpRoutes (http_routes.h); /metrics,
// /healthz and /readyz too. Its parts: http_service_impl.h.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "auth.h"
#include "job_api.h"
#include "metrics.h"

namespace volseg::server {

struct HttpConfig {
  std::string listen;                      // HOST:PORT; port 0 picks a free port
  unsigned threads = 16;                   // connections served at once (event streams hold one each)
  std::string tls_cert_pem, tls_key_pem;   // both set: HTTPS (the gRPC face's certificate)
  double sse_heartbeat_s = 2;              // comment line on idle event streams; finds gone clients
  std::string cors_origin;                 // Access-Control-Allow-Origin ("*" or an origin); empty: no CORS
};

struct HttpDeps {
  JobApi& api;
  AuthCheck auth;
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
  // Event streams send what is pending (the final event, during shutdown) and
  // end; waits up to grace_s for every open stream to close, because stop()
  // makes the HTTP library drop a stream between two writes, final event unsent.
  // Returns the streams still open when it gave up.
  uint32_t end_streams(double grace_s = 0);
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
