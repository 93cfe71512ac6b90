// volseg-server: the segmentation service (docs/service.md).
// Exit codes: 0 after a graceful shutdown, 2 bad flags, 1 cannot start.
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <optional>
#include <string>
#include <thread>

#include "auth.h"
#include "log.h"
#include "program.h"
#include "server.h"
#include "volseg/io.h"

namespace {

using namespace volseg::server;

// The PEM file's bytes into out, or false after saying why on stderr.
bool read_pem(const std::string& path, std::string& out) {
  auto bytes = volseg::read_file_bytes(path);
  if (!bytes) {
    std::fprintf(stderr, "volseg-server: error: %s\n", bytes.error().to_string().c_str());
    return false;
  }
  out = std::move(*bytes);
  return true;
}

// The flags, and what they set beyond ServerConfig.
struct Flags {
  ServerConfig cfg;
  uint64_t max_upload_mb = cfg.limits.admission.max_upload_bytes >> 20;
  uint64_t retention_mb = cfg.store.retention_bytes >> 20;
  std::string token_file, cert_file, key_file, shutdown_mode = "finish", log_level = "info";
  bool log_json = false;
};

// Where it listens, with how many threads and workers, on which store.
void add_listen_flags(CLI::App& app, Flags& f) {
  app.add_option("--listen", f.cfg.listen, "HOST:PORT to listen on; port 0 picks a free port (printed)")
      ->capture_default_str();
  app.add_option("--http-listen", f.cfg.http_listen,
                 "HOST:PORT of the REST face, /metrics, /healthz and /readyz (off unless given); port 0 "
                 "picks a free port (printed); TLS and the token as for gRPC");
  app.add_option("--http-threads", f.cfg.http_threads,
                 "REST connections served at once; event streams hold one each, at most this minus 2")
      ->check(CLI::Range(4u, 1024u))
      ->capture_default_str();
  app.add_option("--cors-origin", f.cfg.http_cors_origin,
                 "Let browser pages from this origin (e.g. https://farm.example, or *) use the REST face: "
                 "CORS headers and OPTIONS preflight (off unless given)");
  app.add_option("--workers", f.cfg.workers,
                 "Jobs run at once (0: one per core; with --store redis://...: none, a front end only)")
      ->capture_default_str();
  app.add_option("--store", f.cfg.store_url,
                 "Job store: in this process' memory (default), or redis://HOST:PORT[/DB], shared with other "
                 "volseg-server and volseg-worker processes; jobs survive restarts");
  app.add_option("--visibility-s", f.cfg.redis.visibility_s,
                 "With --store redis: a running job whose worker sent no heartbeat this long runs again elsewhere")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

// The queue's, the uploads' and the results' limits.
void add_limit_flags(CLI::App& app, Flags& f) {
  app.add_option("--queue-size", f.cfg.store.queue_size,
                 "Jobs that may wait for a worker; more get RESOURCE_EXHAUSTED (HTTP 503)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-upload-mb", f.max_upload_mb, "Largest upload in MiB (INVALID_ARGUMENT, HTTP 413 above)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-faces", f.cfg.limits.admission.max_faces, "Largest input in triangles (INVALID_ARGUMENT, HTTP 413 above)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-tets", f.cfg.limits.admission.max_tets,
                 "Largest target_tets, or tets estimated from max_edge_mm (INVALID_ARGUMENT above)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-streams", f.cfg.limits.max_streams,
                 "Open SubmitJob/WatchJob/FetchParts calls at once; more get RESOURCE_EXHAUSTED")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--retention-s", f.cfg.store.retention_s, "Seconds a finished job and its parts are kept")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--retention-mb", f.retention_mb,
                 "MiB of finished results kept; the oldest are evicted first")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

// The token, TLS and what a shutdown does.
void add_security_flags(CLI::App& app, Flags& f) {
  app.add_option("--auth-token-file", f.token_file,
                 "File holding a bearer token; every volseg.v1 call and /v1 request must then send "
                 "'authorization: Bearer <token>' (health, /metrics stay open)")
      ->check(CLI::ExistingFile);
  auto* cert = app.add_option("--tls-cert", f.cert_file, "PEM certificate chain: serve TLS (gRPC and HTTPS)")->check(CLI::ExistingFile);
  auto* key = app.add_option("--tls-key", f.key_file, "PEM private key of --tls-cert")->check(CLI::ExistingFile);
  cert->needs(key);
  key->needs(cert);
  app.add_option("--shutdown-mode", f.shutdown_mode,
                 "On SIGTERM/SIGINT: finish running jobs, or cancel them (queued jobs are cancelled "
                 "either way; a second signal cancels running jobs). With --store redis nothing is "
                 "cancelled: queued jobs stay queued, running ones finish or go back to the queue")
      ->check(CLI::IsMember({"finish", "cancel"}))
      ->capture_default_str();
}

// The flags into cfg: sizes in bytes, the token and the PEM files read.
// Returns an exit code when that fails.
std::optional<int> finish_config(Flags& f) {
  ServerConfig& cfg = f.cfg;
  cfg.limits.admission.max_upload_bytes = f.max_upload_mb << 20;
  cfg.store.retention_bytes = f.retention_mb << 20;
  cfg.shutdown_mode = f.shutdown_mode == "cancel" ? ShutdownMode::kCancel : ShutdownMode::kFinish;
  if (!f.token_file.empty()) {
    auto t = read_token_file(f.token_file);
    if (!t) {
      std::fprintf(stderr, "volseg-server: error: %s\n", t.error().message.c_str());
      return 2;
    }
    cfg.auth_token = t.value();
  }
  if (!f.cert_file.empty() && (!read_pem(f.cert_file, cfg.tls_cert_pem) || !read_pem(f.key_file, cfg.tls_key_pem)))
    return 2;
  return std::nullopt;
}

// Serves until a signal, then shuts down as the flags say.
int serve(const ServerConfig& cfg) {
  // Signals go to the sigwait below, not to whichever thread gRPC runs.
  ShutdownSignals signals;

  auto server = VolsegServer::start(cfg);
  if (!server) {
    std::fprintf(stderr, "volseg-server: error: %s\n", server.error().to_string().c_str());
    return 1;
  }
  // Tests and scripts read this line to learn the port.
  std::printf("volseg-server listening on %s\n", server.value()->address().c_str());
  if (!cfg.http_listen.empty())
    std::printf("volseg-server http listening on %s\n", server.value()->http_address().c_str());
  std::fflush(stdout);

  signals.wait("server");
  VolsegServer* s = server.value().get();
  signals.on_second([s] { s->escalate(); });  // a second signal: stop waiting for running jobs
  s->shutdown();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"volseg-server: the volseg segmentation service over gRPC (volseg.v1.Segmentation, "
               "grpc.health.v1, reflection) and, with --http-listen, REST/JSON with Prometheus /metrics "
               "and /healthz, /readyz on the same job queue. With --store redis://... several servers "
               "and volseg-worker processes share one durable queue. See docs/service.md."};
  app.set_version_flag("--version", "volseg-server 0.1.0");
  Flags f;
  add_listen_flags(app, f);
  add_limit_flags(app, f);
  add_security_flags(app, f);
  add_log_flags(app, f.log_level, f.log_json);

  if (auto rc = parse_flags(app, argc, argv, f.log_level, f.log_json)) return *rc;
  if (auto rc = finish_config(f)) return *rc;
  return serve(f.cfg);
}
