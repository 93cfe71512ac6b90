#include "http_service.h"

#include <google/protobuf/util/json_util.h>
#include <httplib.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>

#include <cerrno>
#include <filesystem>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <future>
#include <mutex>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <thread>
#include <utility>

#include "admission.h"
#include "convert.h"
#include "http_request.h"
#include "http_routes.h"
#include "log.h"
#include "part_checksum.h"

namespace volseg::server {

using nlohmann::json;
namespace pbu = google::protobuf::util;

namespace {

constexpr size_t kMaxKeyBytes = 128, kMaxLabelBytes = 256, kMaxNameBytes = 1024;
constexpr uint64_t kWriteSlice = uint64_t{1} << 20;  // part bytes per write
constexpr uint64_t kMaxIgnoredBody = 64 * 1024;     // a body sent to a route that takes none
// Set by an answer given before the request's body was read, on the
// connection's thread, for the logger (after the answer is written) to linger().
thread_local bool t_linger_after_answer = false;

std::string to_json(const google::protobuf::Message& m) {
  pbu::JsonPrintOptions o;
  o.preserve_proto_field_names = true;     // snake_case, as the query parameters and the docs
  o.always_print_primitive_fields = true;  // state QUEUED, progress 0: present, not implied
  std::string out;
  if (!pbu::MessageToJsonString(m, &out, o).ok()) return "{}";
  return out;
}

std::string hex(const std::array<uint8_t, 32>& d) {
  static const char* digits = "0123456789abcdef";
  std::string s;
  for (uint8_t b : d) {
    s.push_back(digits[b >> 4]);
    s.push_back(digits[b & 15]);
  }
  return s;
}

}  // namespace

// One open event stream: woken by the store's subscription.
struct SseStream {
  std::mutex mutex;
  std::condition_variable cv;
  bool dirty = true, stopping = false, final_sent = false;
  size_t next_transition = 0;
  uint64_t sent_version = 0, token = 0;
  std::string id;
};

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

  // ---- responses -----------------------------------------------------------

  void problem(const httplib::Request& req, httplib::Response& res, const ServiceError& e) {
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

  void job_response(httplib::Response& res, const JobSnapshot& s, bool with_result, int status = 200) {
    v1::Job job;
    to_proto(s, with_result, &job);
    res.status = status;
    res.set_content(to_json(job), "application/json");
  }

  // ---- routes --------------------------------------------------------------

  // ---- uploads -------------------------------------------------------------

  // The body of POST /v1/jobs as it arrives: the mesh (the whole body, or the
  // multipart part "mesh") and the multipart part "options".
  struct Upload {
    std::string mesh, options_json, file_name, content_type;
    uint64_t received = 0;  // every body byte, other multipart parts included
  };

  ServiceError upload_too_large(uint64_t bytes, bool announced) const {
    const uint64_t limit = deps.limits.admission.max_upload_bytes;
    return service_error(ServiceCode::kUploadTooLarge,
                         std::string(announced ? "Content-Length announces " : "the body has ") +
                             std::to_string(bytes) + (announced ? " bytes" : " bytes or more") +
                             ", over this server's limit of " + std::to_string(limit) + " bytes (--max-upload-mb " +
                             std::to_string(limit >> 20) + ")");
  }

  // Streams the body into `up`, never holding more than --max-upload-mb:
  // chunked bodies are counted as they arrive, a Content-Length over the limit
  // is refused before a byte is read.
  std::optional<ServiceError> read_upload(const httplib::Request& req, const httplib::ContentReader& reader,
                                          Upload& up) {
    const uint64_t limit = deps.limits.admission.max_upload_bytes;
    if (req.has_header("Content-Length")) {
      const uint64_t announced = req.get_header_value<uint64_t>("Content-Length");
      if (announced > limit) return upload_too_large(announced, true);
      if (announced == 0) return std::nullopt;
      if (!req.is_multipart_form_data()) up.mesh.reserve(announced);  // pages are touched only as bytes arrive
    } else if (req.get_header_value("Transfer-Encoding").find("chunked") == std::string::npos) {
      return std::nullopt;  // no body
    }
    uint64_t over = 0;  // the byte count that went past the limit
    std::string* into = &up.mesh;
    auto append = [&](const char* data, size_t n) {
      if (up.received + n > limit) {
        over = up.received + n;
        return false;
      }
      up.received += n;
      if (!into) return true;
      if (into->size() + n > into->capacity())  // grow, but never past the limit
        into->reserve(std::min<uint64_t>(limit, std::max<uint64_t>(2 * into->capacity(), into->size() + n)));
      into->append(data, n);
      return true;
    };
    bool ok = false;
    if (req.is_multipart_form_data()) {
      ok = reader(
          [&](const httplib::MultipartFormData& part) {
            into = part.name == "mesh" ? &up.mesh : part.name == "options" ? &up.options_json : nullptr;
            if (part.name == "mesh") {
              up.file_name = part.filename;
              up.content_type = part.content_type;
              up.mesh.clear();
            }
            return true;
          },
          append);
    } else {
      ok = reader(append);
    }
    if (over) return upload_too_large(over, false);
    if (!ok)
      return service_error(ServiceCode::kBadRequest,
                           "the body ended after " + std::to_string(up.received) +
                               " bytes: the client went away, or a chunked or multipart body is malformed");
    return std::nullopt;
  }

  // The mesh format: ?input_format= wins (over a form type curl sends by
  // default too), else the Content-Type (of the part "mesh" in a multipart
  // body), else its file name; kUnknown: recognise the bytes.
  Expected<MeshFormat> upload_format(const httplib::Request& req, const Upload& up, bool multipart) {
    if (const std::string f = req.get_param_value("input_format"); !f.empty() && f != "auto") {
      const MeshFormat format = parse_format(f);
      if (format == MeshFormat::kUnknown)
        return service_error(ServiceCode::kUnsupportedMedia,
                             "input_format '" + f + "' is not one of stl, ply, obj, off, 3mf, drc, auto");
      return format;
    }
    const std::string type = multipart ? up.content_type : req.get_header_value("Content-Type");
    const auto ct = format_of_content_type(type);
    if (!ct)
      return service_error(ServiceCode::kUnsupportedMedia,
                           "Content-Type '" + type +
                               "' is not a mesh type this server reads (model/stl, model/3mf, model/obj, "
                               "application/x-ply, model/x-off, application/x-draco, application/octet-stream); "
                               "or name the format with ?input_format=");
    if (*ct == MeshFormat::kUnknown && !up.file_name.empty()) return format_from_path(up.file_name);
    return *ct;
  }

  // The options of a submit: JSON (query "options" or the multipart part
  // "options"), then one query parameter per field ("discretize.target_tets=3000").
  Expected<v1::SegmentOptions> upload_options(const httplib::Request& req, const std::string& options_json) {
    v1::SegmentOptions options;
    if (!options_json.empty()) {
      const auto st = pbu::JsonStringToMessage(options_json, &options);
      if (!st.ok()) return service_error(ServiceCode::kBadRequest, "options: " + std::string(st.message()));
    }
    static const std::set<std::string> kMeta = {"options", "client_label", "input_name", "input_format",
                                                "idempotency_key"};
    for (const auto& [k, v] : req.params) {
      if (kMeta.count(k)) continue;
      if (auto err = set_option(options, k, v)) return service_error(ServiceCode::kBadRequest, *err);
    }
    return options;
  }

  // Decode and check on the intake threads, as for gRPC (they bound the
  // decoding work of both faces); cancelled when the client goes away.
  Expected<AdmittedInput> admit(const httplib::Request& req, const std::string& body, MeshFormat format,
                                const SegmentOptions& options) {
    std::promise<Expected<AdmittedInput>> done;
    auto admitted = done.get_future();
    Context ctx;
    if (!deps.intake.post([&] { done.set_value(admit_upload(body, format, options, deps.limits.admission, ctx)); }))
      return service_error(ServiceCode::kShuttingDown, "the server is shutting down");
    const int fd = connection_fd(req.local_port, req.remote_port, req.remote_addr);
    bool gone = false;
    while (admitted.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      if (!gone && fd >= 0 && peer_closed(fd)) {
        gone = true;
        ctx.cancel();  // the task still ends (and is waited for): it holds references into this frame
      }
    }
    auto result = admitted.get();
    // Checked last: a client gone by now leaves no job behind.
    if (gone || (fd >= 0 && peer_closed(fd)))
      return service_error(ServiceCode::kClientGone, "the client went away before the job was accepted");
    return result;
  }

  void refused(const httplib::Request& req, httplib::Response& res, const ServiceError& e,
               const std::string& client_label) {
    log::info("submit.refused", {{"code", e.code_name()}, {"message", e.message}, {"peer", req.remote_addr},
                                 {"client_label", client_label}, {"api", std::string("http")}});
    problem(req, res, e);
  }

  void submit(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader) {
    const bool multipart = req.is_multipart_form_data();
    std::string client_label = req.get_param_value("client_label"), input_name = req.get_param_value("input_name");
    std::string key = req.get_header_value("Idempotency-Key");
    if (key.empty()) key = req.get_param_value("idempotency_key");
    if (key.size() > kMaxKeyBytes)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "Idempotency-Key has " + std::to_string(key.size()) + " bytes, at most 128"));
    if (client_label.size() > kMaxLabelBytes)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "client_label has " + std::to_string(client_label.size()) + " bytes, at most 256"));
    if (input_name.size() > kMaxNameBytes)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "input_name has " + std::to_string(input_name.size()) + " bytes, at most 1024"));
    Upload up;
    // Everything that does not need the body is checked before reading it.
    if (!multipart) {
      if (auto f = upload_format(req, up, false); !f) return refuse_unread(req, res, &reader, f.error());
    }
    if (auto e = read_upload(req, reader, up)) {
      refused(req, res, *e, client_label);
      return close_connection(res);
    }
    std::string options_json = req.get_param_value("options");
    if (multipart && !up.options_json.empty()) options_json = up.options_json;
    auto options = upload_options(req, options_json);
    if (!options) return problem(req, res, options.error());
    auto core = to_core(*options);
    if (!core) return problem(req, res, core.error());
    std::string options_wire;
    options->SerializeToString(&options_wire);
    if (!key.empty()) {
      auto existing = deps.store.find_by_key(key, options_wire);
      if (!existing) return problem(req, res, existing.error());
      if (existing.value()) {
        log::info("job.resubmitted", {{"job_id", existing.value()->id}, {"idempotency_key", key},
                                      {"peer", req.remote_addr}, {"api", std::string("http")}});
        res.set_header("Location", "/v1/jobs/" + existing.value()->id);
        return job_response(res, **existing, false, 200);
      }
    }
    if (multipart && up.file_name.empty() && up.content_type.empty() && up.mesh.empty())
      return problem(req, res, service_error(ServiceCode::kBadRequest, "a multipart upload needs a part named 'mesh'"));
    auto format = upload_format(req, up, multipart);
    if (!format) return problem(req, res, format.error());
    const std::string& body = up.mesh;
    if (body.empty()) return problem(req, res, service_error(ServiceCode::kBadRequest, "the request has no mesh in its body"));
    if (*format == MeshFormat::kUnknown) {
      *format = sniff_format(std::string_view(body).substr(0, 4096), body.size());
      if (*format == MeshFormat::kUnknown)
        return problem(req, res, service_error(ServiceCode::kUnsupportedMedia,
                                               "the body is not a mesh format this server recognises (" +
                                                   std::to_string(body.size()) +
                                                   " bytes); name it with Content-Type or ?input_format="));
    }
    if (input_name.empty()) input_name = up.file_name;
    if (input_name.size() > kMaxNameBytes)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "the mesh part's file name has " + std::to_string(input_name.size()) + " bytes, at most 1024"));
    if (input_name.empty()) input_name = std::string("upload.") + format_name(*format);

    auto admitted = admit(req, body, *format, core->options);
    if (!admitted) return refused(req, res, admitted.error(), client_label);
    JobSpec spec;
    spec.idempotency_key = key;
    spec.client_label = client_label;
    spec.input_name = input_name;
    spec.options_wire = options_wire;
    spec.options = core->options;
    spec.part_format = core->part_format;
    spec.input_bytes = body.size();
    spec.input_faces = admitted->faces;
    spec.input = std::move(admitted->mesh);
    auto snap = deps.store.submit(std::move(spec));
    if (!snap) return refused(req, res, snap.error(), client_label);
    deps.metrics.job_accepted("http", body.size());
    log::info("job.accepted", {{"job_id", snap->id}, {"bytes", uint64_t{body.size()}}, {"faces", snap->spec.input_faces},
                               {"client_label", snap->spec.client_label}, {"peer", req.remote_addr},
                               {"queue_position", uint64_t{snap->queue_position}}, {"api", std::string("http")}});
    res.set_header("Location", "/v1/jobs/" + snap->id);
    job_response(res, *snap, false, 202);
  }

  // An answer before the body was read. The body is read and dropped (up to
  // the upload limit; nothing is kept), so that a client still sending it
  // gets the answer and the connection stays usable; past the limit the
  // connection closes after the answer (the unread rest would be parsed as a
  // request).
  void refuse_unread(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader* reader,
                     const ServiceError& e) {
    if (!reader || drain_body(req, *reader, deps.limits.admission.max_upload_bytes)) close_connection(res);
    problem(req, res, e);
  }
  static void close_connection(httplib::Response& res) {
    res.set_header("Connection", "close");
    t_linger_after_answer = true;
  }


  void list(const httplib::Request& req, httplib::Response& res) {
    ListQuery q;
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
      if (!parsed)
        return problem(req, res, service_error(ServiceCode::kBadRequest, "page_size '" + ps + "' is not a number"));
      const uint32_t n = static_cast<uint32_t>(*parsed);
      q.page_size = n == 0 ? 50 : std::min<uint32_t>(n, 500);
    }
    if (const std::string t = req.get_param_value("page_token"); !t.empty()) {
      char* end = nullptr;
      const unsigned long long v = t.size() > 1 && t[0] == 's' ? std::strtoull(t.c_str() + 1, &end, 10) : 0;
      if (!end || *end != '\0' || v == 0)
        return problem(req, res, service_error(ServiceCode::kBadRequest, "page_token '" + t + "' is not one this server issued"));
      q.after_seq = v;
    }
    ListPage page = deps.store.list(q);
    if (page.error) return problem(req, res, *page.error);
    v1::ListJobsResponse out;
    for (const auto& s : page.jobs) to_proto(s, false, out.add_jobs());
    if (page.next_after_seq) out.set_next_page_token("s" + std::to_string(page.next_after_seq));
    res.set_content(to_json(out), "application/json");
  }

  void get(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    auto snap = deps.store.get(id);
    if (!snap) return problem(req, res, snap.error());
    job_response(res, *snap, true);
  }

  // POST …:cancel takes no body (no Content-Length either); one sent anyway
  // (a JSON "{}", at most 64 KiB) is read and ignored.
  void cancel(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader,
              const std::string& id) {
    if (auto e = drain_body(req, reader, kMaxIgnoredBody)) {
      close_connection(res);
      return problem(req, res, *e);
    }
    auto snap = deps.store.cancel(id);
    if (!snap) return problem(req, res, snap.error());
    log::info("job.cancel_requested", {{"job_id", snap->id}, {"state", std::string(job_state_name(snap->state))},
                                       {"peer", req.remote_addr}, {"api", std::string("http")}});
    job_response(res, *snap, true);
  }

  std::optional<ServiceError> drain_body(const httplib::Request& req, const httplib::ContentReader& reader,
                                         uint64_t cap) {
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

  Expected<JobSnapshot> succeeded(const std::string& id) {
    auto snap = deps.store.get(id);
    if (!snap) return snap.error();
    if (snap->state != JobState::kSucceeded || !snap->result)
      return service_error(ServiceCode::kNotReady, "job " + snap->id + " is " + job_state_name(snap->state) +
                                                       "; its report and parts exist once it SUCCEEDED");
    return snap;
  }

  void report(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    auto snap = succeeded(id);
    if (!snap) return problem(req, res, snap.error());
    res.set_content(snap->result->report_json, "application/json");
  }

  void part(const httplib::Request& req, httplib::Response& res, const std::string& id, const std::string& n_text) {
    auto snap = succeeded(id);
    if (!snap) return problem(req, res, snap.error());
    const auto& parts = snap->result->parts;
    const auto n = parse_decimal(n_text, 9);
    if (!n || *n >= parts.size())
      return problem(req, res, service_error(ServiceCode::kNoSuchPart, "job " + id + " has no part '" + n_text + "'; it has " +
                                                                         std::to_string(parts.size()) + " parts" +
                                                                         (parts.empty() ? std::string() : ", 0 … " + std::to_string(parts.size() - 1))));
    const PartData& p = parts[*n];
    std::string fmt_name = req.get_param_value("format");
    if (fmt_name.empty()) fmt_name = "drc";
    const MeshFormat fmt = parse_format(fmt_name);
    if (fmt != MeshFormat::kStl && fmt != MeshFormat::k3mf && fmt != MeshFormat::kDraco)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "format '" + fmt_name + "' is not one of stl, 3mf, drc"));

    std::shared_ptr<const std::string> bytes;
    std::string etag;
    if (fmt == MeshFormat::kDraco) {
      bytes = std::shared_ptr<const std::string>(snap->result, &p.draco);  // shares the result's lifetime
      etag = hex(p.sha256);
    } else {
      auto converted = convert(snap->id, p, fmt);
      if (!converted) return problem(req, res, converted.error());
      bytes = converted->bytes;
      etag = converted->etag;
    }
    const uint64_t size = bytes->size();
    std::string file = p.file_name;
    if (auto dot = file.rfind('.'); dot != std::string::npos) file.resize(dot);
    file += std::string(".") + format_name(fmt);
    res.set_header("Accept-Ranges", "bytes");
    res.set_header("ETag", "\"" + etag + "\"");
    res.set_header("Content-Disposition", "attachment; filename=\"" + file + "\"");
    res.set_header("X-Volseg-Part-Sha256", etag);

    uint64_t first = 0, length = size;
    const std::string range_header = req.get_header_value("Range");
    const std::string if_range = req.get_header_value("If-Range");
    const bool range_applies = !range_header.empty() && (if_range.empty() || if_range == "\"" + etag + "\"");
    if (auto r = range_applies ? parse_range(range_header, size) : std::nullopt) {
      if (!r->satisfiable) {
        res.set_header("Content-Range", "bytes */" + std::to_string(size));
        return problem(req, res, service_error(ServiceCode::kRangeNotSatisfiable,
                                               "Range '" + range_header + "' is outside the part's " +
                                                   std::to_string(size) + " bytes"));
      }
      first = r->first;
      length = r->last - r->first + 1;
      res.status = 206;
      res.set_header("Content-Range", "bytes " + std::to_string(r->first) + "-" + std::to_string(r->last) + "/" +
                                          std::to_string(size));
    } else {
      res.status = 200;
    }
    Metrics& metrics = deps.metrics;
    res.set_content_provider(
        length, content_type_of(fmt),
        [bytes, first, &metrics](size_t offset, size_t len, httplib::DataSink& sink) {
          const size_t n = std::min<size_t>(len, kWriteSlice);
          if (!sink.write(bytes->data() + first + offset, n)) return false;
          metrics.bytes_sent("http", n);
          return true;
        });
  }

  Expected<Converted> convert(const std::string& id, const PartData& p, MeshFormat fmt) {
    const std::string key = id + "/" + std::to_string(p.index) + "/" + format_name(fmt);
    {
      std::lock_guard<std::mutex> lock(cache_mutex);
      for (const auto& c : cache)
        if (c.key == key) return c;
    }
    auto mesh = read_mesh_from_memory(p.draco, MeshFormat::kDraco);
    if (!mesh) return service_error(Error{ErrorCode::kInternal, "decoding part " + std::to_string(p.index) + ": " + mesh.error().message});
    auto out = write_mesh_to_memory(mesh.value(), fmt);
    if (!out) return service_error(Error{ErrorCode::kInternal, "writing part " + std::to_string(p.index) + " as " +
                                                                   format_name(fmt) + ": " + out.error().message});
    Converted c;
    c.key = key;
    c.etag = hex(proto::sha256(out.value()));
    c.bytes = std::make_shared<const std::string>(std::move(out.value()));
    std::lock_guard<std::mutex> lock(cache_mutex);
    cache.push_front(c);
    if (cache.size() > kCacheEntries) cache.pop_back();
    return c;
  }

  // ---- server-sent events ---------------------------------------------------

  // Last-Event-ID: the job version of the last event a client saw (event ids
  // are versions, the same on every front end of a shared store); nullopt
  // when absent or not one of ours.
  static std::optional<uint64_t> last_event_id(const httplib::Request& req) {
    return parse_decimal(req.get_header_value("Last-Event-ID"));
  }
  // A reconnect (to this front end or another): only what came after version v.
  static void resume_after(uint64_t v, const JobSnapshot& snap, SseStream& st) {
    size_t i = 0;
    while (i < snap.transitions.size() && snap.transitions[i].version <= v) ++i;
    st.next_transition = i;
    st.sent_version = v;
  }

  void events(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    auto snap = deps.store.get(id);
    if (!snap) return problem(req, res, snap.error());
    // An EventSource reconnects after the stream ends, sending the last id it
    // saw; when that was the finished job's final event there is nothing more:
    // 204 tells it to stop (WHATWG HTML, server-sent events). A first request
    // (no Last-Event-ID) still gets the final event, and so does a client that
    // lost its stream before the end (on any front end).
    const std::optional<uint64_t> last = last_event_id(req);
    if (req.has_header("Last-Event-ID") && is_final(snap->state) &&
        (!last || snap->transitions.empty() || *last >= snap->transitions.back().version)) {
      res.status = 204;
      return;
    }
    const uint32_t max_streams = std::max(1u, config.threads > 2 ? config.threads - 2 : 1u);
    if (self.streams_.fetch_add(1) + 1 > max_streams) {
      self.streams_--;
      return problem(req, res, service_error(ServiceCode::kStreamLimit,
                                             std::to_string(max_streams) +
                                                 " event streams are open, the limit (--http-threads minus 2); retry later"));
    }
    auto st = std::make_shared<SseStream>();
    st->id = id;
    // Start from the latest state change: "the current state first", as WatchJob.
    st->next_transition = snap->transitions.empty() ? 0 : snap->transitions.size() - 1;
    if (last) resume_after(*last, *snap, *st);
    {
      std::lock_guard<std::mutex> lock(streams_mutex);
      st->stopping = stopping;
      std::erase_if(streams, [](const std::weak_ptr<SseStream>& w) { return w.expired(); });
      streams.push_back(st);
    }
    st->token = deps.store.subscribe(id, [w = std::weak_ptr<SseStream>(st)] {
      if (auto s = w.lock()) {
        {
          std::lock_guard<std::mutex> l(s->mutex);
          s->dirty = true;
        }
        s->cv.notify_all();
      }
    });
    res.set_header("Cache-Control", "no-cache");
    res.set_header("X-Accel-Buffering", "no");
    const auto heartbeat = std::chrono::duration<double>(config.sse_heartbeat_s);
    JobStore& store = deps.store;
    res.set_chunked_content_provider(
        "text/event-stream",
        [st, heartbeat, &store](size_t, httplib::DataSink& sink) {
          bool stopping = false;
          {
            std::unique_lock<std::mutex> lock(st->mutex);
            if (!st->cv.wait_for(lock, heartbeat, [&] { return st->dirty || st->stopping; }))
              return sink.write(": keep-alive\n\n", 14);  // false once the client is gone: the stream ends
            st->dirty = false;
            stopping = st->stopping;
          }
          auto s = store.get(st->id);
          if (!s) {  // evicted meanwhile
            sink.done();
            return true;
          }
          // Every state change not yet sent, then the progress when it moved.
          for (;;) {
            v1::JobEvent ev;
            const char* kind = "progress";
            uint64_t event_id = s->version;  // the job's version: the same on every front end
            if (st->next_transition < s->transitions.size()) {
              const Transition& t = s->transitions[st->next_transition++];
              event_id = t.version;
              to_event(*s, &t, /*with_result=*/true, &ev);
              st->final_sent = is_final(t.state);
              kind = "state";
            } else if (s->version != st->sent_version) {
              to_event(*s, nullptr, false, &ev);
            } else {
              break;
            }
            st->sent_version = s->version;
            const std::string msg = "id: " + std::to_string(event_id) + "\nevent: " + kind +
                                    "\ndata: " + to_json(ev) + "\n\n";
            if (!sink.write(msg.data(), msg.size())) return false;
            if (st->final_sent) break;
          }
          if (st->final_sent || stopping) sink.done();
          return true;
        },
        [this, st](bool) {
          deps.store.unsubscribe(st->token);
          self.streams_--;
        });
  }

  // ---- assembly ------------------------------------------------------------

  // The methods of the routes whose pattern matches `path` ("GET, POST").
  std::string methods_of(const std::string& path) const {
    std::string out;
    for (size_t i = 0; i < kHttpRoutes.size(); ++i)
      if (std::regex_match(path, route_regex[i]) && out.find(kHttpRoutes[i].method) == std::string::npos)
        out += (out.empty() ? "" : ", ") + std::string(kHttpRoutes[i].method);
    return out;
  }

  void install_cors(httplib::Server& s) {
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

  void install_errors(httplib::Server& s) {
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
          return problem(req, res, service_error(ServiceCode::kUploadTooLarge,
                                                 "the body is over this server's limit of " +
                                                     std::to_string(deps.limits.admission.max_upload_bytes) +
                                                     " bytes (--max-upload-mb " +
                                                     std::to_string(deps.limits.admission.max_upload_bytes >> 20) + ")"));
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

  void install() {
    httplib::Server& s = *server;
    const unsigned threads = std::max(2u, config.threads);
    s.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    s.set_payload_max_length(deps.limits.admission.max_upload_bytes);
    s.set_keep_alive_timeout(5);
    s.set_keep_alive_max_count(100);  // httplib's default, 5, reconnects a polling client every 5 requests
    // Headers and body go out in separate writes: with Nagle, a kept-alive
    // connection's next answer waited for the client's delayed ACK (~40 ms).
    s.set_tcp_nodelay(true);
    // An announced body over the limit is refused before the client sends it.
    s.set_expect_100_continue_handler([this](const httplib::Request& req, httplib::Response& res) {
      const uint64_t announced = req.has_header("Content-Length") ? req.get_header_value<uint64_t>("Content-Length") : 0;
      if (announced <= deps.limits.admission.max_upload_bytes) return 100;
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

  void dispatch(HttpRoute route, const httplib::Request& req, httplib::Response& res,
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
        if (auto down = deps.store.unavailable()) return problem(req, res, *down);
        return res.set_content("{\"status\":\"ready\"}", "application/json");
      case HttpRoute::kMetrics: {
        MetricsSample sample = deps.sample ? deps.sample() : MetricsSample{};
        sample.http_streams = self.open_streams();
        sample.ready = self.ready();
        return res.set_content(deps.metrics.render(sample), "text/plain; version=0.0.4; charset=utf-8");
      }
    }
  }

  void end_streams() {
    std::vector<std::shared_ptr<SseStream>> open;
    {
      std::lock_guard<std::mutex> lock(streams_mutex);
      stopping = true;
      for (auto& w : streams)
        if (auto s = w.lock()) open.push_back(std::move(s));
      streams.clear();
    }
    for (auto& s : open) {
      {
        std::lock_guard<std::mutex> l(s->mutex);
        s->stopping = true;
        s->dirty = true;
      }
      s->cv.notify_all();
    }
  }
};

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

void HttpService::end_streams() {
  if (impl_) impl_->end_streams();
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
