// POST /v1/jobs: the body streamed against --max-upload-mb, its format and
// options from the request, then the job API's idempotency, admission, submit.
#include <google/protobuf/util/json_util.h>

#include <atomic>
#include <chrono>
#include <future>
#include <set>

#include "http_request.h"
#include "http_service_impl.h"

namespace volseg::server {

namespace pbu = google::protobuf::util;

ServiceError HttpService::Impl::upload_too_large(uint64_t bytes, bool announced) const {
  return deps.api.upload_too_large(std::string(announced ? "Content-Length announces " : "the body has ") +
                                   std::to_string(bytes) + (announced ? " bytes" : " bytes or more"));
}

// Streams the body into `up`, never holding more than --max-upload-mb:
// chunked bodies are counted as they arrive, a Content-Length over the limit
// is refused before a byte is read.
std::optional<ServiceError> HttpService::Impl::read_upload(const httplib::Request& req,
                                                           const httplib::ContentReader& reader, Upload& up) {
  const uint64_t limit = deps.api.limits().max_upload_bytes;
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
Expected<MeshFormat> HttpService::Impl::upload_format(const httplib::Request& req, const Upload& up, bool multipart) {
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
Expected<v1::SegmentOptions> HttpService::Impl::upload_options(const httplib::Request& req,
                                                               const std::string& options_json) {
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

// The job API's admission and submit, waited for here while the connection is
// watched: a client that goes away cancels the admission and leaves no job.
Expected<JobSnapshot> HttpService::Impl::admit_and_submit(const httplib::Request& req, Submission s) {
  const int fd = connection_fd(req.local_port, req.remote_port, req.remote_addr);
  auto gone = std::make_shared<std::atomic<bool>>(false);
  auto ctx = std::make_shared<Context>();
  s.context = ctx;
  // The API asks on its intake thread, while this one still waits: fd stays this connection's.
  s.client_gone = [gone, fd] { return gone->load() || (fd >= 0 && peer_closed(fd)); };
  auto done = std::make_shared<std::promise<Expected<JobSnapshot>>>();
  auto answer = done->get_future();
  deps.api.submit(std::move(s), [done](Expected<JobSnapshot> r) { done->set_value(std::move(r)); });
  while (answer.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
    if (!gone->load() && fd >= 0 && peer_closed(fd)) {
      gone->store(true);
      ctx->cancel();
    }
  }
  return answer.get();
}

void HttpService::Impl::submit(const httplib::Request& req, httplib::Response& res,
                               const httplib::ContentReader& reader) {
  const bool multipart = req.is_multipart_form_data();
  const Caller who = caller(req);
  SubmitHeader header{req.get_header_value("Idempotency-Key"), req.get_param_value("client_label"),
                      req.get_param_value("input_name")};
  if (header.idempotency_key.empty()) header.idempotency_key = req.get_param_value("idempotency_key");
  if (auto e = deps.api.check_header(header, "Idempotency-Key")) return problem(req, res, *e);
  Upload up;
  // Everything that does not need the body is checked before reading it.
  if (!multipart) {
    if (auto f = upload_format(req, up, false); !f) return refuse_unread(req, res, &reader, f.error());
  }
  if (auto e = read_upload(req, reader, up)) {
    JobApi::log_refused(who, header.client_label, *e);
    problem(req, res, *e);
    return close_connection(res);
  }
  std::string options_json = req.get_param_value("options");
  if (multipart && !up.options_json.empty()) options_json = up.options_json;
  auto proto_options = upload_options(req, options_json);
  if (!proto_options) return problem(req, res, proto_options.error());
  auto options = deps.api.prepare_options(*proto_options);
  if (!options) return problem(req, res, options.error());
  auto existing = deps.api.resubmitted(who, header, *options);
  if (!existing) return problem(req, res, existing.error());
  if (existing.value()) {
    res.set_header("Location", "/v1/jobs/" + existing.value()->id);
    return job_response(res, **existing, false, 200);
  }
  if (multipart && up.file_name.empty() && up.content_type.empty() && up.mesh.empty())
    return problem(req, res, service_error(ServiceCode::kBadRequest, "a multipart upload needs a part named 'mesh'"));
  auto format = upload_format(req, up, multipart);
  if (!format) return problem(req, res, format.error());
  if (up.mesh.empty()) return problem(req, res, service_error(ServiceCode::kBadRequest, "the request has no mesh in its body"));
  if (*format == MeshFormat::kUnknown) {
    *format = sniff_format(std::string_view(up.mesh).substr(0, 4096), up.mesh.size());
    if (*format == MeshFormat::kUnknown)
      return problem(req, res, service_error(ServiceCode::kUnsupportedMedia,
                                             "the body is not a mesh format this server recognises (" +
                                                 std::to_string(up.mesh.size()) +
                                                 " bytes); name it with Content-Type or ?input_format="));
  }
  if (header.input_name.empty()) header.input_name = up.file_name;
  if (header.input_name.size() > kMaxNameBytes)
    return problem(req, res, service_error(ServiceCode::kBadRequest, "the mesh part's file name has " +
                                                                         std::to_string(header.input_name.size()) +
                                                                         " bytes, at most " + std::to_string(kMaxNameBytes)));
  if (header.input_name.empty()) header.input_name = std::string("upload.") + format_name(*format);

  auto snap = admit_and_submit(req, {who, header, std::move(options.value()), std::move(up.mesh), *format, nullptr, nullptr});
  if (!snap) return problem(req, res, snap.error());
  res.set_header("Location", "/v1/jobs/" + snap->id);
  job_response(res, *snap, false, 202);
}

}  // namespace volseg::server
