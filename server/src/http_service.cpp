// The REST face's routes and assembly: problem+json, the unary calls (list,
// get, cancel), the route table's handlers, CORS, errors, TLS, start and stop.
// Uploads, event streams and parts have their own files (http_service_impl.h).
#include "http_service.h"

#include <google/protobuf/util/json_util.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>
#include <utility>

#include "http_request.h"
#include "http_service_impl.h"
#include "log.h"

namespace volseg::server {

using nlohmann::json;
namespace pbu = google::protobuf::util;

namespace {

constexpr uint64_t kMaxIgnoredBody = 64 * 1024;  // a body sent to a route that takes none
// Set by an answer given before the request's body was read, on the
// connection's thread, for the logger (after the answer is written) to linger().
thread_local bool t_linger_after_answer = false;

}  // namespace

std::string to_json(const google::protobuf::Message& m) {
  pbu::JsonPrintOptions o;
  o.preserve_proto_field_names = true;     // snake_case, as the query parameters and the docs
  o.always_print_primitive_fields = true;  // state QUEUED, progress 0: present, not implied
  std::string out;
  if (!pbu::MessageToJsonString(m, &out, o).ok()) return "{}";
  return out;
}

// ---- answers ---------------------------------------------------------------------

void HttpService::Impl::problem(const httplib::Request& req, httplib::Response& res, const ServiceError& e) {
  const ErrorMapping m = error_mapping(e);
  const std::string code = e.code_name();
  json j = {{"type", "urn:volseg:problem:" + code}, {"title", m.title}, {"status", m.http_status},
            {"detail", e.message}, {"code", code}, {"instance", req.path}};
  res.status = m.http_status;
  res.set_content(j.dump(), "application/problem+json");
  if (m.http_status == 401) res.set_header("WWW-Authenticate", "Bearer realm=\"volseg\"");
  if (m.http_status == 503) res.set_header("Retry-After", "1");
  deps.metrics.request_rejected("http", code);
}

void HttpService::Impl::job_response(httplib::Response& res, const JobSnapshot& s, bool with_result, int status) {
  v1::Job job;
  to_proto(s, with_result, &job);
  res.status = status;
  res.set_content(to_json(job), "application/json");
}

// An answer before the body was read. The body is read and dropped (up to
// the upload limit; nothing is kept), so that a client still sending it
// gets the answer and the connection stays usable; past the limit the
// connection closes after the answer (the unread rest would be parsed as a
// request).
void HttpService::Impl::refuse_unread(const httplib::Request& req, httplib::Response& res,
                                      const httplib::ContentReader* reader, const ServiceError& e) {
  if (!reader || drain_body(req, *reader, deps.api.limits().max_upload_bytes)) close_connection(res);
  problem(req, res, e);
}

void HttpService::Impl::close_connection(httplib::Response& res) {
  res.set_header("Connection", "close");
  t_linger_after_answer = true;
}

std::optional<ServiceError> HttpService::Impl::drain_body(const httplib::Request& req,
                                                          const httplib::ContentReader& reader, uint64_t cap) {
  const bool chunked = req.get_header_value("Transfer-Encoding").find("chunked") != std::string::npos;
  const uint64_t announced = req.has_header("Content-Length") ? req.get_header_value<uint64_t>("Content-Length") : 0;
  const auto too_large = service_error(ServiceCode::kUploadTooLarge, "this route takes no body; at most " +
                                                                         std::to_string(cap) + " bytes are ignored");
  if (announced > cap) return too_large;
  if (announced == 0 && !chunked) return std::nullopt;
  uint64_t n = 0;
  const bool ok = reader([&](const char*, size_t len) { return (n += len) <= cap; });
  if (n > cap) return too_large;
  if (!ok) return service_error(ServiceCode::kBadRequest, "the body could not be read");
  return std::nullopt;
}

// ---- the unary routes --------------------------------------------------------------

void HttpService::Impl::list(const httplib::Request& req, httplib::Response& res) {
  ListRequest q;
  const size_t states = req.get_param_value_count("state");
  for (size_t i = 0; i < states; ++i) {
    std::string s = req.get_param_value("state", i);
    for (auto& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    v1::JobState st;
    std::optional<JobState> js;
    if (v1::JobState_Parse(s, &st)) js = from_proto(st);
    if (!js)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "state '" + req.get_param_value("state", i) +
                                                                           "' is not one of QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED"));
    q.states.push_back(*js);
  }
  if (const std::string ps = req.get_param_value("page_size"); !ps.empty()) {
    const auto parsed = parse_decimal(ps, 9);
    if (!parsed) return problem(req, res, service_error(ServiceCode::kBadRequest, "page_size '" + ps + "' is not a number"));
    q.page_size = static_cast<uint32_t>(*parsed);
  }
  q.page_token = req.get_param_value("page_token");
  auto page = deps.api.list(q);
  if (!page) return problem(req, res, page.error());
  v1::ListJobsResponse out;
  for (const auto& s : page->jobs) to_proto(s, false, out.add_jobs());
  out.set_next_page_token(page->next_page_token);
  res.set_content(to_json(out), "application/json");
}

void HttpService::Impl::get(const httplib::Request& req, httplib::Response& res, const std::string& id) {
  auto snap = deps.api.get(id);
  if (!snap) return problem(req, res, snap.error());
  job_response(res, *snap, true);
}

// POST …:cancel takes no body (no Content-Length either); one sent anyway
// (a JSON "{}", at most 64 KiB) is read and ignored.
void HttpService::Impl::cancel(const httplib::Request& req, httplib::Response& res,
                               const httplib::ContentReader& reader, const std::string& id) {
  if (auto e = drain_body(req, reader, kMaxIgnoredBody)) {
    close_connection(res);
    return problem(req, res, *e);
  }
  auto snap = deps.api.cancel(caller(req), id);
  if (!snap) return problem(req, res, snap.error());
  job_response(res, *snap, true);
}

// ---- assembly ------------------------------------------------------------------

// The methods of the routes whose pattern matches `path` ("GET, POST").
std::string HttpService::Impl::methods_of(const std::string& path) const {
  std::string out;
  for (size_t i = 0; i < kHttpRoutes.size(); ++i)
    if (std::regex_match(path, route_regex[i]) && out.find(kHttpRoutes[i].method) == std::string::npos)
      out += (out.empty() ? "" : ", ") + std::string(kHttpRoutes[i].method);
  return out;
}

void HttpService::Impl::install_cors(httplib::Server& s) {
  if (config.cors_origin.empty()) return;  // off by default: same-origin only
  httplib::Headers h = {
      {"Access-Control-Allow-Origin", config.cors_origin},
      {"Access-Control-Expose-Headers",
       "Location, ETag, Content-Range, Content-Disposition, Retry-After, X-Volseg-Part-Sha256"},
  };
  if (config.cors_origin != "*") h.emplace("Vary", "Origin");
  s.set_default_headers(h);
  s.Options(R"(/.*)", [this](const httplib::Request& req, httplib::Response& res) {
    const std::string methods = methods_of(req.path);
    if (methods.empty())
      return problem(req, res, service_error(ServiceCode::kNoRoute, "no route OPTIONS " + req.path));
    res.status = 204;
    res.set_header("Allow", methods + ", OPTIONS");
    res.set_header("Access-Control-Allow-Methods", methods + ", OPTIONS");
    res.set_header("Access-Control-Allow-Headers",
                   "Authorization, Content-Type, Idempotency-Key, Range, If-Range, Last-Event-ID");
    res.set_header("Access-Control-Max-Age", "600");
  });
}

void HttpService::Impl::install_errors(httplib::Server& s) {
  s.set_error_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty() || res.is_chunked_content_provider_ || res.content_length_ > 0 || res.status == 204) return;
    switch (res.status) {
      case 404: {
        // A path that exists with other methods: 405 and the ones it has.
        if (const std::string methods = methods_of(req.path); !methods.empty()) {
          res.set_header("Allow", methods);
          return problem(req, res, service_error(ServiceCode::kMethodNotAllowed,
                                                 req.method + " " + req.path + ": the route takes " + methods));
        }
        return problem(req, res, service_error(ServiceCode::kNoRoute, "no route " + req.method + " " + req.path));
      }
      case 413:
        return problem(req, res, deps.api.upload_too_large("the body is too large"));
      default: {
        const int status = res.status;
        problem(req, res, service_error(ServiceCode::kBadRequest, "the HTTP request was refused (" +
                                                                       std::to_string(status) + ")"));
        res.status = status;
      }
    }
  });
  s.set_exception_handler([this](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "unknown exception";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    log::error("http.exception", {{"path", req.path}, {"message", what}});
    problem(req, res, service_error(Error{ErrorCode::kInternal, "unexpected exception: " + what}));
  });
}

void HttpService::Impl::install() {
  httplib::Server& s = *server;
  const unsigned threads = std::max(2u, config.threads);
  s.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  s.set_payload_max_length(deps.api.limits().max_upload_bytes);
  s.set_keep_alive_timeout(5);
  s.set_keep_alive_max_count(100);  // httplib's default, 5, reconnects a polling client every 5 requests
  // Headers and body go out in separate writes: with Nagle, a kept-alive
  // connection's next answer waited for the client's delayed ACK (~40 ms).
  s.set_tcp_nodelay(true);
  // An announced body over the limit is refused before the client sends it.
  s.set_expect_100_continue_handler([this](const httplib::Request& req, httplib::Response& res) {
    const uint64_t announced = req.has_header("Content-Length") ? req.get_header_value<uint64_t>("Content-Length") : 0;
    if (announced <= deps.api.limits().max_upload_bytes) return 100;
    problem(req, res, upload_too_large(announced, true));
    close_connection(res);
    return res.status;
  });
  s.set_pre_routing_handler([](const httplib::Request& req, httplib::Response&) {
    // Ranges are applied by the part route alone (with 416 as problem+json);
    // httplib would otherwise slice every body, error bodies included.
    const_cast<httplib::Request&>(req).ranges.clear();
    return httplib::Server::HandlerResponse::Unhandled;
  });
  install_errors(s);
  install_cors(s);
  s.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
    // Called after the answer was written, before httplib closes the socket.
    if (std::exchange(t_linger_after_answer, false))
      if (const int fd = connection_fd(req.local_port, req.remote_port, req.remote_addr); fd >= 0) linger(fd);
    deps.metrics.http_request(req.method, res.status);
    log::debug("http.request", {{"method", req.method}, {"path", req.path}, {"status", int64_t{res.status}},
                                {"peer", req.remote_addr}});
  });
  for (const HttpRouteInfo& r : kHttpRoutes) {
    route_regex.emplace_back(std::string(r.pattern));
    auto handler = [this, r](const httplib::Request& req, httplib::Response& res,
                             const httplib::ContentReader* reader) {
      if (r.authenticated && deps.auth.enabled()) {
        const std::string* value = nullptr;
        std::string header;
        if (req.has_header("Authorization")) {
          header = req.get_header_value("Authorization");
          value = &header;
        }
        if (auto e = deps.auth.check_header(value)) return reader ? refuse_unread(req, res, reader, *e) : problem(req, res, *e);
      }
      dispatch(r.route, req, res, reader);
    };
    const std::string pattern(r.pattern);
    // POST routes read their bodies themselves (streamed, against the limit).
    if (r.method == "GET")
      s.Get(pattern, [handler](const httplib::Request& req, httplib::Response& res) { handler(req, res, nullptr); });
    else
      s.Post(pattern, [handler](const httplib::Request& req, httplib::Response& res,
                                const httplib::ContentReader& reader) { handler(req, res, &reader); });
  }
}

void HttpService::Impl::dispatch(HttpRoute route, const httplib::Request& req, httplib::Response& res,
                                 const httplib::ContentReader* reader) {
  auto arg = [&](size_t i) { return i < req.matches.size() ? std::string(req.matches[i]) : std::string(); };
  switch (route) {
    case HttpRoute::kSubmit: return submit(req, res, *reader);
    case HttpRoute::kList: return list(req, res);
    case HttpRoute::kGet: return get(req, res, arg(1));
    case HttpRoute::kCancel: return cancel(req, res, *reader, arg(1));
    case HttpRoute::kEvents: return events(req, res, arg(1));
    case HttpRoute::kReport: return report(req, res, arg(1));
    case HttpRoute::kPart: return part(req, res, arg(1), arg(2));
    case HttpRoute::kHealthLive: return res.set_content("{\"status\":\"ok\"}", "application/json");
    case HttpRoute::kHealthReady:
      if (!self.ready())
        return problem(req, res, service_error(ServiceCode::kShuttingDown, "the server is shutting down"));
      if (auto down = deps.api.unavailable()) return problem(req, res, *down);
      return res.set_content("{\"status\":\"ready\"}", "application/json");
    case HttpRoute::kMetrics: {
      MetricsSample sample = deps.sample ? deps.sample() : MetricsSample{};
      sample.http_streams = self.open_streams();
      sample.ready = self.ready();
      return res.set_content(deps.metrics.render(sample), "text/plain; version=0.0.4; charset=utf-8");
    }
  }
}

namespace {

// The certificate chain and key from PEM text into the TLS context.
bool load_pem(SSL_CTX& ctx, const std::string& cert_pem, const std::string& key_pem) {
  BIO* cb = BIO_new_mem_buf(cert_pem.data(), static_cast<int>(cert_pem.size()));
  if (!cb) return false;
  bool ok = false;
  if (X509* leaf = PEM_read_bio_X509(cb, nullptr, nullptr, nullptr)) {
    ok = SSL_CTX_use_certificate(&ctx, leaf) == 1;
    X509_free(leaf);
    while (ok) {
      X509* extra = PEM_read_bio_X509(cb, nullptr, nullptr, nullptr);
      if (!extra) break;
      if (SSL_CTX_add_extra_chain_cert(&ctx, extra) != 1) {  // takes ownership on success
        X509_free(extra);
        ok = false;
      }
    }
  }
  BIO_free(cb);
  if (!ok) return false;
  BIO* kb = BIO_new_mem_buf(key_pem.data(), static_cast<int>(key_pem.size()));
  if (!kb) return false;
  EVP_PKEY* key = PEM_read_bio_PrivateKey(kb, nullptr, nullptr, nullptr);
  BIO_free(kb);
  if (!key) return false;
  ok = SSL_CTX_use_PrivateKey(&ctx, key) == 1 && SSL_CTX_check_private_key(&ctx) == 1;
  EVP_PKEY_free(key);
  return ok;
}

}  // namespace

Result<std::unique_ptr<HttpService>> HttpService::start(HttpConfig config, HttpDeps deps) {
  const auto colon = config.listen.rfind(':');
  if (colon == std::string::npos || colon + 1 == config.listen.size())
    return make_error(ErrorCode::kInvalidOption, "--http-listen '" + config.listen + "' is not HOST:PORT");
  std::string host = config.listen.substr(0, colon);
  const std::string port_text = config.listen.substr(colon + 1);
  if (const auto port = parse_decimal(port_text, 5); !port || *port > 65535)
    return make_error(ErrorCode::kInvalidOption, "--http-listen '" + config.listen + "': the port is not 0 … 65535");
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const int port = static_cast<int>(std::stoul(port_text));

  std::unique_ptr<HttpService> svc(new HttpService());
  svc->host_ = config.listen.substr(0, colon);
  const bool tls = !config.tls_cert_pem.empty();
  svc->impl_ = std::make_unique<Impl>(*svc, std::move(config), std::move(deps));
  Impl& impl = *svc->impl_;
  if (tls) {
    const std::string cert = impl.config.tls_cert_pem, key = impl.config.tls_key_pem;
    impl.server = std::make_unique<httplib::SSLServer>(
        [cert, key](SSL_CTX& ctx) { return load_pem(ctx, cert, key); });
    if (!impl.server->is_valid())
      return make_error(ErrorCode::kInvalidOption, "the HTTP face cannot use the TLS certificate or key");
  } else {
    impl.server = std::make_unique<httplib::Server>();
  }
  impl.install();
  if (port == 0) {
    svc->port_ = impl.server->bind_to_any_port(host);
    if (svc->port_ <= 0) svc->port_ = 0;
  } else if (impl.server->bind_to_port(host, port)) {
    svc->port_ = port;
  }
  if (svc->port_ == 0)
    return make_error(ErrorCode::kIoError, "cannot listen on " + impl.config.listen + " (address in use, or not HOST:PORT)");
  impl.thread = std::thread([&impl] { impl.server->listen_after_bind(); });
  // stop() only reaches a server that runs: wait for it (a few ms).
  for (int i = 0; i < 5000 && !impl.server->is_running(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return svc;
}

HttpService::~HttpService() { stop(); }

std::string HttpService::address() const { return host_ + ":" + std::to_string(port_); }

uint32_t HttpService::end_streams(double grace_s) {
  if (!impl_) return 0;
  impl_->end_streams();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  while (streams_.load() > 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  return streams_.load();
}

void HttpService::stop() {
  if (!impl_) return;
  std::call_once(impl_->stop_once, [this] {
    impl_->end_streams();
    impl_->server->stop();
    if (impl_->thread.joinable()) impl_->thread.join();
  });
}

}  // namespace volseg::server
