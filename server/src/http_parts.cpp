// GET /v1/jobs/{id}/report and /parts/{n}: a succeeded job's report.json and
// its parts as Draco, or converted to STL or 3MF (cached), with byte ranges.
#include "http_request.h"
#include "http_service_impl.h"
#include "part_checksum.h"

namespace volseg::server {

namespace {

constexpr uint64_t kWriteSlice = uint64_t{1} << 20;  // part bytes per write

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

void HttpService::Impl::report(const httplib::Request& req, httplib::Response& res, const std::string& id) {
  auto snap = deps.api.succeeded(id);
  if (!snap) return problem(req, res, snap.error());
  res.set_content(snap->result->report_json, "application/json");
}

void HttpService::Impl::part(const httplib::Request& req, httplib::Response& res, const std::string& id,
                             const std::string& n_text) {
  auto snap = deps.api.succeeded(id);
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
        const size_t slice = std::min<size_t>(len, kWriteSlice);
        if (!sink.write(bytes->data() + first + offset, slice)) return false;
        metrics.bytes_sent("http", slice);
        return true;
      });
}

Expected<HttpService::Impl::Converted> HttpService::Impl::convert(const std::string& id, const PartData& p,
                                                                 MeshFormat fmt) {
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

}  // namespace volseg::server
