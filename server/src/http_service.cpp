#include "http_service.h"

#include <google/protobuf/util/json_util.h>
#include <httplib.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>

#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <future>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "admission.h"
#include "convert.h"
#include "http_routes.h"
#include "log.h"
#include "part_checksum.h"

namespace volseg::server {

using nlohmann::json;
namespace pbu = google::protobuf::util;

namespace {

constexpr size_t kMaxKeyBytes = 128, kMaxLabelBytes = 256, kMaxNameBytes = 1024;
constexpr uint64_t kWriteSlice = uint64_t{1} << 20;  // part bytes per write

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

// Content-Type (parameters dropped) -> the format it names; kUnknown: sniff the
// bytes; nullopt: a type the server does not read.
std::optional<MeshFormat> format_of_content_type(std::string type) {
  if (auto semi = type.find(';'); semi != std::string::npos) type.resize(semi);
  while (!type.empty() && type.back() == ' ') type.pop_back();
  for (auto& c : type) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (type.empty() || type == "application/octet-stream") return MeshFormat::kUnknown;
  static const std::vector<std::pair<std::string_view, MeshFormat>> kTypes = {
      {"application/x-draco", MeshFormat::kDraco}, {"model/x-draco", MeshFormat::kDraco},
      {"model/stl", MeshFormat::kStl}, {"model/x.stl-binary", MeshFormat::kStl},
      {"model/x.stl-ascii", MeshFormat::kStl}, {"application/sla", MeshFormat::kStl},
      {"model/3mf", MeshFormat::k3mf},
      {"application/vnd.ms-package.3dmanufacturing-3dmodel+xml", MeshFormat::k3mf},
      {"model/obj", MeshFormat::kObj}, {"text/plain", MeshFormat::kObj},
      {"application/x-ply", MeshFormat::kPly}, {"model/x-ply", MeshFormat::kPly},
      {"model/x-off", MeshFormat::kOff}, {"application/x-off", MeshFormat::kOff},
  };
  for (const auto& [t, f] : kTypes)
    if (type == t) return f;
  return std::nullopt;
}

const char* content_type_of(MeshFormat f) {
  switch (f) {
    case MeshFormat::kStl: return "model/stl";
    case MeshFormat::k3mf: return "model/3mf";
    case MeshFormat::kDraco: return "application/x-draco";
    default: return "application/octet-stream";
  }
}

// Sets "a.b.c" = text on the options message via reflection, so that every
// field of SegmentOptions (those added later too) is a query parameter.
std::optional<std::string> set_option(google::protobuf::Message& root, const std::string& path,
                                      const std::string& text) {
  using google::protobuf::FieldDescriptor;
  google::protobuf::Message* msg = &root;
  size_t start = 0;
  for (;;) {
    const size_t dot = path.find('.', start);
    const std::string name = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    const FieldDescriptor* f = msg->GetDescriptor()->FindFieldByName(name);
    if (!f || f->is_repeated()) return "unknown query parameter '" + path + "'";
    const auto* r = msg->GetReflection();
    if (dot != std::string::npos) {
      if (f->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) return "'" + path + "': " + name + " is not a group of options";
      msg = r->MutableMessage(msg, f);
      start = dot + 1;
      continue;
    }
    if (f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) return "'" + path + "' names a group of options, not one";
    const std::string bad = "'" + path + "': '" + text + "' is not a valid " + f->cpp_type_name();
    char* end = nullptr;
    errno = 0;
    switch (f->cpp_type()) {
      case FieldDescriptor::CPPTYPE_BOOL:
        if (text == "true" || text == "1") r->SetBool(msg, f, true);
        else if (text == "false" || text == "0") r->SetBool(msg, f, false);
        else return bad;
        return std::nullopt;
      case FieldDescriptor::CPPTYPE_UINT32:
      case FieldDescriptor::CPPTYPE_UINT64: {
        if (text.empty() || text[0] == '-') return bad;
        const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
        if (*end || errno) return bad;
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_UINT32) {
          if (v > UINT32_MAX) return bad;
          r->SetUInt32(msg, f, static_cast<uint32_t>(v));
        } else {
          r->SetUInt64(msg, f, v);
        }
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_INT32:
      case FieldDescriptor::CPPTYPE_INT64: {
        const long long v = std::strtoll(text.c_str(), &end, 10);
        if (text.empty() || *end || errno) return bad;
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_INT32) {
          if (v < INT32_MIN || v > INT32_MAX) return bad;
          r->SetInt32(msg, f, static_cast<int32_t>(v));
        } else {
          r->SetInt64(msg, f, v);
        }
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_DOUBLE:
      case FieldDescriptor::CPPTYPE_FLOAT: {
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || *end) return bad;
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE) r->SetDouble(msg, f, v);
        else r->SetFloat(msg, f, static_cast<float>(v));
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_ENUM: {
        // By name, with or without the enum's prefix, any case: PROPOSAL_RBF, rbf.
        std::string upper = text;
        for (auto& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
        const auto* e = f->enum_type();
        const auto* v = e->FindValueByName(upper);
        for (int i = 0; !v && i < e->value_count(); ++i) {
          const std::string& n = e->value(i)->name();
          if (n.size() > upper.size() && n.compare(n.size() - upper.size(), upper.size(), upper) == 0 &&
              n[n.size() - upper.size() - 1] == '_')
            v = e->value(i);
        }
        if (!v) return "'" + path + "': '" + text + "' is not one of the values of " + e->name();
        r->SetEnum(msg, f, v);
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_STRING: r->SetString(msg, f, text); return std::nullopt;
      default: return "'" + path + "' cannot be set from a query parameter";
    }
  }
}

// "bytes=a-b", "bytes=a-", "bytes=-n" against size; nullopt: serve it all (no
// Range, several ranges or a malformed one, which RFC 9110 lets a server ignore).
struct ByteRange {
  uint64_t first = 0, last = 0;
  bool satisfiable = true;
};
std::optional<ByteRange> parse_range(const std::string& header, uint64_t size) {
  constexpr std::string_view kUnit = "bytes=";
  if (header.rfind(kUnit, 0) != 0) return std::nullopt;
  const std::string spec = header.substr(kUnit.size());
  if (spec.find(',') != std::string::npos) return std::nullopt;
  const auto dash = spec.find('-');
  if (dash == std::string::npos) return std::nullopt;
  auto number = [](const std::string& s, uint64_t& out) {
    if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos || s.size() > 19) return false;
    out = std::stoull(s);
    return true;
  };
  const std::string a = spec.substr(0, dash), b = spec.substr(dash + 1);
  ByteRange r;
  uint64_t x = 0, y = 0;
  if (a.empty()) {  // the last y bytes
    if (!number(b, y)) return std::nullopt;
    if (y == 0 || size == 0) return ByteRange{0, 0, false};
    r.first = size - std::min(y, size);
    r.last = size - 1;
    return r;
  }
  if (!number(a, x)) return std::nullopt;
  if (b.empty()) y = UINT64_MAX;
  else if (!number(b, y)) return std::nullopt;
  if (y < x) return std::nullopt;
  if (x >= size) return ByteRange{0, 0, false};
  r.first = x;
  r.last = std::min(y, size - 1);
  return r;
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

  void submit(const httplib::Request& req, httplib::Response& res) {
    // Options: JSON (query "options" or the multipart part "options"), then one
    // query parameter per field ("discretize.target_tets=3000").
    v1::SegmentOptions options;
    std::string options_json = req.get_param_value("options");
    std::string body_copy;  // multipart: the mesh part
    const std::string* body = &req.body;
    std::string file_name, client_label = req.get_param_value("client_label"),
                input_name = req.get_param_value("input_name");
    std::string content_type = req.get_header_value("Content-Type");
    if (req.is_multipart_form_data()) {
      if (!req.has_file("mesh"))
        return problem(req, res, service_error(ServiceCode::kBadRequest, "a multipart upload needs a part named 'mesh'"));
      const auto mesh = req.get_file_value("mesh");
      body_copy = mesh.content;
      body = &body_copy;
      file_name = mesh.filename;
      content_type = mesh.content_type;
      if (req.has_file("options")) options_json = req.get_file_value("options").content;
    }
    // The format: ?input_format=, else the Content-Type, else the file name, else the bytes.
    MeshFormat format = MeshFormat::kUnknown;
    if (const std::string f = req.get_param_value("input_format"); !f.empty() && f != "auto") {
      format = parse_format(f);
      if (format == MeshFormat::kUnknown)
        return problem(req, res, service_error(ServiceCode::kUnsupportedMedia, "input_format '" + f +
                                                                                   "' is not one of stl, ply, obj, off, 3mf, drc, auto"));
    } else {
      const auto ct = format_of_content_type(content_type);
      if (!ct)
        return problem(req, res, service_error(ServiceCode::kUnsupportedMedia,
                                               "Content-Type '" + content_type +
                                                   "' is not a mesh type this server reads (model/stl, model/3mf, "
                                                   "model/obj, application/x-ply, model/x-off, application/x-draco, "
                                                   "application/octet-stream)"));
      format = *ct;
      if (format == MeshFormat::kUnknown && !file_name.empty()) format = format_from_path(file_name);
    }
    if (!options_json.empty()) {
      const auto st = pbu::JsonStringToMessage(options_json, &options);
      if (!st.ok())
        return problem(req, res, service_error(ServiceCode::kBadRequest, "options: " + std::string(st.message())));
    }
    static const std::set<std::string> kMeta = {"options", "client_label", "input_name", "input_format",
                                                "idempotency_key"};
    for (const auto& [k, v] : req.params) {
      if (kMeta.count(k)) continue;
      if (auto err = set_option(options, k, v)) return problem(req, res, service_error(ServiceCode::kBadRequest, *err));
    }
    std::string key = req.get_header_value("Idempotency-Key");
    if (key.empty()) key = req.get_param_value("idempotency_key");
    if (key.size() > kMaxKeyBytes)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "Idempotency-Key has " + std::to_string(key.size()) + " bytes, at most 128"));
    if (client_label.size() > kMaxLabelBytes)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "client_label has " + std::to_string(client_label.size()) + " bytes, at most 256"));
    if (input_name.empty()) input_name = file_name;
    if (input_name.size() > kMaxNameBytes)
      return problem(req, res, service_error(ServiceCode::kBadRequest, "input_name has " + std::to_string(input_name.size()) + " bytes, at most 1024"));


    auto core = to_core(options);
    if (!core) return problem(req, res, core.error());
    std::string options_wire;
    options.SerializeToString(&options_wire);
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
    if (body->empty()) return problem(req, res, service_error(ServiceCode::kBadRequest, "the request has no mesh in its body"));
    if (format == MeshFormat::kUnknown) {
      format = sniff_format(std::string_view(*body).substr(0, 4096), body->size());
      if (format == MeshFormat::kUnknown)
        return problem(req, res, service_error(ServiceCode::kUnsupportedMedia,
                                               "the body is not a mesh format this server recognises (" +
                                                   std::to_string(body->size()) +
                                                   " bytes); name it with Content-Type or ?input_format="));
    }
    if (input_name.empty()) input_name = std::string("upload.") + format_name(format);

    // Admission on the intake threads, as for gRPC: they bound the decoding work of both faces.
    std::promise<Expected<AdmittedInput>> done;
    auto admitted_future = done.get_future();
    Context admission_ctx;
    deps.intake.post([&] {
      done.set_value(admit_upload(*body, format, core->options, deps.limits.admission, admission_ctx));
    });
    auto admitted = admitted_future.get();
    if (!admitted) {
      log::info("submit.refused", {{"code", admitted.error().code_name()}, {"message", admitted.error().message},
                                   {"peer", req.remote_addr}, {"client_label", client_label}, {"api", std::string("http")}});
      return problem(req, res, admitted.error());
    }
    JobSpec spec;
    spec.idempotency_key = key;
    spec.client_label = client_label;
    spec.input_name = input_name;
    spec.options_wire = options_wire;
    spec.options = core->options;
    spec.part_format = core->part_format;
    spec.input_bytes = body->size();
    spec.input_faces = admitted->faces;
    spec.input = std::move(admitted->mesh);
    auto snap = deps.store.submit(std::move(spec));
    if (!snap) {
      log::info("submit.refused", {{"code", snap.error().code_name()}, {"message", snap.error().message},
                                   {"peer", req.remote_addr}, {"client_label", client_label}, {"api", std::string("http")}});
      return problem(req, res, snap.error());
    }
    deps.metrics.job_accepted("http", body->size());
    log::info("job.accepted", {{"job_id", snap->id}, {"bytes", uint64_t{body->size()}}, {"faces", snap->spec.input_faces},
                               {"client_label", snap->spec.client_label}, {"peer", req.remote_addr},
                               {"queue_position", uint64_t{snap->queue_position}}, {"api", std::string("http")}});
    res.set_header("Location", "/v1/jobs/" + snap->id);
    job_response(res, *snap, false, 202);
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
      if (ps.find_first_not_of("0123456789") != std::string::npos || ps.size() > 9)
        return problem(req, res, service_error(ServiceCode::kBadRequest, "page_size '" + ps + "' is not a number"));
      const uint32_t n = static_cast<uint32_t>(std::stoul(ps));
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

  void cancel(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    auto snap = deps.store.cancel(id);
    if (!snap) return problem(req, res, snap.error());
    log::info("job.cancel_requested", {{"job_id", snap->id}, {"state", std::string(job_state_name(snap->state))},
                                       {"peer", req.remote_addr}, {"api", std::string("http")}});
    job_response(res, *snap, true);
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
    if (n_text.empty() || n_text.size() > 9 || n_text.find_first_not_of("0123456789") != std::string::npos ||
        std::stoul(n_text) >= parts.size())
      return problem(req, res, service_error(ServiceCode::kNotFound, "job " + id + " has no part '" + n_text + "'; it has " +
                                                                         std::to_string(parts.size()) + " parts" +
                                                                         (parts.empty() ? std::string() : ", 0 … " + std::to_string(parts.size() - 1))));
    const PartData& p = parts[std::stoul(n_text)];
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

  // Last-Event-ID (a reconnect, to this front end or another on the same store):
  // only what came after that version; a finished job's final event again.
  static void resume_after(const std::string& last, const JobSnapshot& snap, SseStream& st) {
    if (last.empty() || last.size() > 19 || last.find_first_not_of("0123456789") != std::string::npos) return;
    const uint64_t v = std::stoull(last);
    size_t i = 0;
    while (i < snap.transitions.size() && snap.transitions[i].version <= v) ++i;
    if (i == snap.transitions.size() && is_final(snap.state)) --i;
    st.next_transition = i;
    st.sent_version = v;
  }

  void events(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    auto snap = deps.store.get(id);
    if (!snap) return problem(req, res, snap.error());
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
    resume_after(req.get_header_value("Last-Event-ID"), *snap, *st);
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

  void install() {
    httplib::Server& s = *server;
    const unsigned threads = std::max(2u, config.threads);
    s.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    s.set_payload_max_length(deps.limits.admission.max_upload_bytes);
    s.set_keep_alive_timeout(5);
    s.set_pre_routing_handler([](const httplib::Request& req, httplib::Response&) {
      // Ranges are applied by the part route alone (with 416 as problem+json);
      // httplib would otherwise slice every body, error bodies included.
      const_cast<httplib::Request&>(req).ranges.clear();
      return httplib::Server::HandlerResponse::Unhandled;
    });
    s.set_error_handler([this](const httplib::Request& req, httplib::Response& res) {
      if (!res.body.empty() || res.is_chunked_content_provider_ || res.content_length_ > 0) return;
      switch (res.status) {
        case 404:
          return problem(req, res, service_error(ServiceCode::kNoRoute, "no route " + req.method + " " + req.path));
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
    s.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
      deps.metrics.http_request(req.method, res.status);
      log::debug("http.request", {{"method", req.method}, {"path", req.path}, {"status", int64_t{res.status}},
                                  {"peer", req.remote_addr}});
    });
    for (const HttpRouteInfo& r : kHttpRoutes) {
      auto handler = [this, r](const httplib::Request& req, httplib::Response& res) {
        if (r.authenticated && deps.auth.enabled()) {
          const std::string* value = nullptr;
          std::string header;
          if (req.has_header("Authorization")) {
            header = req.get_header_value("Authorization");
            value = &header;
          }
          if (auto e = deps.auth.check_header(value)) return problem(req, res, *e);
        }
        dispatch(r.route, req, res);
      };
      const std::string pattern(r.pattern);
      if (r.method == "GET") s.Get(pattern, handler);
      else s.Post(pattern, handler);
    }
  }

  void dispatch(HttpRoute route, const httplib::Request& req, httplib::Response& res) {
    auto arg = [&](size_t i) { return i < req.matches.size() ? std::string(req.matches[i]) : std::string(); };
    switch (route) {
      case HttpRoute::kSubmit: return submit(req, res);
      case HttpRoute::kList: return list(req, res);
      case HttpRoute::kGet: return get(req, res, arg(1));
      case HttpRoute::kCancel: return cancel(req, res, arg(1));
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
  if (port_text.find_first_not_of("0123456789") != std::string::npos || port_text.size() > 5 ||
      std::stoul(port_text) > 65535)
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
