// Inside the REST face (http_service.h), shared by its source files:
// http_service.cpp (routes, problem+json, the unary calls, assembly, TLS),
// http_upload.cpp (POST /v1/jobs: the body streamed against the limit, its
// format and options), http_events.cpp (server-sent events), http_parts.cpp
// (report and parts, converted and ranged). Every call goes to the job API.
#pragma once

#include <httplib.h>

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "http_routes.h"
#include "http_service.h"
#include "job_api.h"
#include "volseg/v1/service.pb.h"

namespace volseg::server {

// One open event stream: woken by the job's subscription.
struct SseStream {
  std::mutex mutex;
  std::condition_variable cv;
  bool dirty = true, stopping = false;
  std::optional<WatchCursor> cursor;
  uint64_t token = 0;
  std::string id;
};

// A message as the REST face's JSON: proto field names, defaults printed.
std::string to_json(const google::protobuf::Message& m);

struct HttpService::Impl {
  HttpService& self;
  HttpConfig config;
  HttpDeps deps;
  std::unique_ptr<httplib::Server> server;
  std::thread thread;
  std::once_flag stop_once;

  std::mutex streams_mutex;
  std::vector<std::weak_ptr<SseStream>> streams;
  bool stopping = false;

  // Converted parts (STL, 3MF), so that ranged downloads do not convert again.
  struct Converted {
    std::string key, etag;
    std::shared_ptr<const std::string> bytes;
  };
  std::mutex cache_mutex;
  std::deque<Converted> cache;
  static constexpr size_t kCacheEntries = 8;

  std::vector<std::regex> route_regex;  // kHttpRoutes' patterns, in order

  Impl(HttpService& s, HttpConfig c, HttpDeps d) : self(s), config(std::move(c)), deps(std::move(d)) {}
  JobApi& api() { return deps.api; }
  static Caller caller(const httplib::Request& req) { return {"http", req.remote_addr}; }

  // ---- answers (http_service.cpp) ----
  void problem(const httplib::Request& req, httplib::Response& res, const ServiceError& e);
  void job_response(httplib::Response& res, const JobSnapshot& s, bool with_result, int status = 200);
  // The connection closes after this answer (unread body bytes would be parsed as a request).
  static void close_connection(httplib::Response& res);
  // Reads and drops a body a route does not take, at most cap bytes.
  std::optional<ServiceError> drain_body(const httplib::Request& req, const httplib::ContentReader& reader,
                                         uint64_t cap);
  // An answer before the body was read (http_service.cpp).
  void refuse_unread(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader* reader,
                     const ServiceError& e);

  // ---- routes ----
  void list(const httplib::Request& req, httplib::Response& res);
  void get(const httplib::Request& req, httplib::Response& res, const std::string& id);
  void cancel(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader,
              const std::string& id);
  void submit(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);  // http_upload.cpp
  void events(const httplib::Request& req, httplib::Response& res, const std::string& id);  // http_events.cpp
  void end_streams();                                                                         // http_events.cpp
  void report(const httplib::Request& req, httplib::Response& res, const std::string& id);  // http_parts.cpp
  void part(const httplib::Request& req, httplib::Response& res, const std::string& id,
            const std::string& n_text);                                                     // http_parts.cpp
  Expected<Converted> convert(const std::string& id, const PartData& p, MeshFormat fmt);    // http_parts.cpp

  // ---- uploads (http_upload.cpp) ----
  // The body of POST /v1/jobs as it arrives: the mesh (the whole body, or the
  // multipart part "mesh") and the multipart part "options".
  struct Upload {
    std::string mesh, options_json, file_name, content_type;
    uint64_t received = 0;  // every body byte, other multipart parts included
  };
  ServiceError upload_too_large(uint64_t bytes, bool announced) const;
  std::optional<ServiceError> read_upload(const httplib::Request& req, const httplib::ContentReader& reader,
                                          Upload& up);
  Expected<MeshFormat> upload_format(const httplib::Request& req, const Upload& up, bool multipart);
  Expected<v1::SegmentOptions> upload_options(const httplib::Request& req, const std::string& options_json);
  Expected<JobSnapshot> admit_and_submit(const httplib::Request& req, Submission s);

  // ---- assembly (http_service.cpp) ----
  std::string methods_of(const std::string& path) const;
  void install_cors(httplib::Server& s);
  void install_errors(httplib::Server& s);
  void install();
  void dispatch(HttpRoute route, const httplib::Request& req, httplib::Response& res,
                const httplib::ContentReader* reader);
};

}  // namespace volseg::server
