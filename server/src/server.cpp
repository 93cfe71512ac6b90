#include "server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include "http_service.h"
#include "log.h"
#include "worker_pool.h"

namespace volseg::server {

VolsegServer::VolsegServer(ServerConfig config) : config_(std::move(config)) {}

VolsegServer::~VolsegServer() { shutdown(); }

namespace {

// What start() refuses before it binds anything; fills in the worker count.
Status check_config(ServerConfig& config) {
  if (config.tls_cert_pem.empty() != config.tls_key_pem.empty())
    return make_error(ErrorCode::kInvalidOption, "TLS needs both a certificate and a key");
  if (config.store.queue_size == 0)
    return make_error(ErrorCode::kInvalidOption, "the queue size must be at least 1");
  if (config.limits.max_streams == 0)
    return make_error(ErrorCode::kInvalidOption, "the stream limit must be at least 1");
  if (config.workers == 0 && config.store_url.empty())
    config.workers = std::max(1u, std::thread::hardware_concurrency());
  return {};
}

std::shared_ptr<grpc::ServerCredentials> credentials(const ServerConfig& c) {
  if (c.tls_cert_pem.empty()) return grpc::InsecureServerCredentials();
  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({c.tls_key_pem, c.tls_cert_pem});
  return grpc::SslServerCredentials(ssl);
}

// The runner, timed for the metrics: job durations by outcome, stage durations from the report.
JobRunner timed_runner(JobRunner runner, Metrics* m) {
  return [runner = std::move(runner), m](const JobSpec& spec, Context& ctx) {
    const auto start = std::chrono::steady_clock::now();
    JobOutcome out = runner(spec, ctx);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (out.result) {
      m->job_finished("succeeded", seconds);
      m->stage_seconds_from_report(out.result->report_json);
    } else {
      m->job_finished(out.error && out.error->code == ErrorCode::kCancelled ? "cancelled" : "failed", seconds);
    }
    return out;
  };
}

}  // namespace

Result<std::unique_ptr<VolsegServer>> VolsegServer::start(ServerConfig config) {
  if (auto ok = check_config(config); !ok) return ok.error();
  std::unique_ptr<VolsegServer> s(new VolsegServer(std::move(config)));
  const ServerConfig& c = s->config_;
  s->metrics_ = std::make_unique<Metrics>();
  auto store = open_job_store(c.store_url, c.store, c.redis);
  if (!store) return store.error();
  s->store_ = std::move(store.value());
  s->intake_ = std::make_unique<Executor>(c.intake_threads);
  s->api_ = std::make_unique<JobApi>(*s->store_, *s->intake_, c.limits.admission, s->metrics_.get());
  s->service_ = std::make_unique<SegmentationService>(*s->api_, AuthCheck(c.auth_token), c.limits);
  s->service_->set_metrics(s->metrics_.get());
  if (auto ok = s->listen_grpc(); !ok) return ok.error();
  s->pool_ = std::make_unique<WorkerPool>(*s->store_, c.workers, timed_runner(c.runner, s->metrics_.get()));
  s->janitor_ = std::thread([p = s.get()] { p->janitor(); });
  // Last, so that /metrics never sees a half-built server.
  if (auto ok = s->listen_http(); !ok) {
    s->shutdown();  // the gRPC side is up already: stop it the normal way
    return ok.error();
  }
  log::info("server.started", {{"address", s->address()}, {"workers", uint64_t{c.workers}},
                               {"store", c.store_url.empty() ? std::string("memory") : c.store_url},
                               {"queue_size", uint64_t{c.store.queue_size}},
                               {"tls", !c.tls_cert_pem.empty()}, {"auth", !c.auth_token.empty()},
                               {"http_address", s->http_address()}});
  return s;
}

Status VolsegServer::listen_grpc() {
  const ServerConfig& c = config_;
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  // Without this Linux lets a second server bind the same port silently.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.AddListeningPort(c.listen, credentials(c), &port_);
  builder.RegisterService(service_.get());
  server_ = builder.BuildAndStart();
  if (!server_ || port_ == 0) {
    server_.reset();
    return make_error(ErrorCode::kIoError, "cannot listen on " + c.listen +
                                               " (address in use, or not HOST:PORT)");
  }
  if (auto* health = server_->GetHealthCheckService()) {
    health->SetServingStatus(true);
    health->SetServingStatus("volseg.v1.Segmentation", true);
  }
  return {};
}

Status VolsegServer::listen_http() {
  const ServerConfig& c = config_;
  if (c.http_listen.empty()) return {};
  HttpConfig hc;
  hc.listen = c.http_listen;
  hc.threads = c.http_threads;
  hc.cors_origin = c.http_cors_origin;
  hc.tls_cert_pem = c.tls_cert_pem;
  hc.tls_key_pem = c.tls_key_pem;
  auto http = HttpService::start(std::move(hc), HttpDeps{*api_, AuthCheck(c.auth_token), *metrics_,
                                                         [this] { return sample(); }});
  if (!http) return http.error();
  http_ = std::move(http.value());
  return {};
}

int VolsegServer::http_port() const { return http_ ? http_->port() : 0; }

std::string VolsegServer::http_address() const { return http_ ? http_->address() : std::string(); }

MetricsSample VolsegServer::sample() {
  MetricsSample m;
  const StoreStats st = store_->stats();
  m.retained_bytes = st.retained_bytes;
  m.evicted_total = st.evicted;
  m.queue_capacity = config_.store.queue_size;
  m.workers = pool_ ? pool_->size() : 0;
  m.workers_busy = pool_ ? pool_->busy() : 0;
  m.grpc_streams = service_->open_streams();
  m.jobs_by_state = st.by_state;  // counted by the store: no snapshot of every retained job per scrape
  m.ready = (http_ ? http_->ready() : true) && !store_->unavailable();
  return m;
}

std::string VolsegServer::address() const {
  const std::string& l = config_.listen;
  const auto colon = l.rfind(':');
  return (colon == std::string::npos ? l : l.substr(0, colon)) + ":" + std::to_string(port_);
}

unsigned VolsegServer::workers() const { return pool_ ? pool_->size() : 0; }

void VolsegServer::janitor() {
  // Eviction a few times per retention period, at most once a second.
  const double period = std::clamp(config_.store.retention_s / 4, 0.01, 1.0);
  std::unique_lock<std::mutex> lock(mutex_);
  bool serving = true;
  while (!stopping_) {
    janitor_cv_.wait_for(lock, std::chrono::duration<double>(period));
    lock.unlock();
    store_->evict(Clock::now());
    const bool up = !store_->unavailable();
    lock.lock();
    // gRPC health follows the store: NOT_SERVING while Redis is unreachable.
    if (up != serving && !draining_)
      if (auto* health = server_->GetHealthCheckService()) {
        health->SetServingStatus(up);
        health->SetServingStatus("volseg.v1.Segmentation", up);
      }
    serving = up;
  }
}

void VolsegServer::escalate() {
  log::warn("server.cancelling_running_jobs", {});
  store_->cancel_all("cancelled: the server is shutting down", /*running=*/true);
}

void VolsegServer::shutdown() {
  std::call_once(shutdown_once_, [this] {
    if (!server_) return;
    const bool cancel = config_.shutdown_mode == ShutdownMode::kCancel;
    const StoreStats before = store_->stats();
    log::info("server.stopping", {{"mode", std::string(cancel ? "cancel" : "finish")},
                                  {"running", uint64_t{before.running}}, {"queued", uint64_t{before.queued}}});
    {
      std::lock_guard<std::mutex> lock(mutex_);  // the janitor sets health too
      draining_ = true;
      if (auto* health = server_->GetHealthCheckService()) {
        health->SetServingStatus(false);
        health->SetServingStatus("volseg.v1.Segmentation", false);
      }
    }
    store_->close_intake();
    if (http_) http_->set_ready(false);  // after: a probe that sees 503 also sees submits refused
    store_->cancel_all(cancel ? "cancelled: the server is shutting down (--shutdown-mode cancel)"
                              : "cancelled: the server is shutting down before the job started",
                       cancel);
    store_->close_workers();
    pool_->join();  // running jobs finish (or stop, when cancelled)
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    janitor_cv_.notify_all();
    janitor_.join();
    // Every job is final now: event streams send their last event and end.
    if (http_) {
      if (const uint32_t left = http_->end_streams(config_.shutdown_grace_s))
        log::warn("server.http_streams_cut", {{"open", uint64_t{left}}, {"grace_s", config_.shutdown_grace_s}});
      http_->stop();
    }
    // Watchers have their final events queued; give open streams a moment.
    server_->Shutdown(std::chrono::system_clock::now() +
                      std::chrono::milliseconds(static_cast<int64_t>(config_.shutdown_grace_s * 1000)));
    intake_->stop();
    server_->Wait();
    log::info("server.stopped", {});
  });
}

}  // namespace volseg::server
