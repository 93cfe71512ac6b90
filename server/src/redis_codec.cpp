#include "redis_codec.h"

#include <cstring>
#include <type_traits>

namespace volseg::server {
namespace {

constexpr uint32_t kMeshMagic = 0x31534d56;    // "VMS1"
constexpr uint32_t kResultMagic = 0x31535256;  // "VRS1"

class Writer {
 public:
  template <class T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void str(std::string_view s) {
    pod<uint64_t>(s.size());
    out.append(s);
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    pod<uint64_t>(v.size());
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  std::string out;
};

class Reader {
 public:
  explicit Reader(std::string_view b) : bytes(b) {}
  template <class T>
  bool pod(T& v, const char* what) {
    if (!take(sizeof v, what)) return false;
    std::memcpy(&v, bytes.data() + at - sizeof v, sizeof v);
    return true;
  }
  bool str(std::string& s, const char* what) {
    uint64_t n = 0;
    if (!pod(n, what) || !take(n, what)) return false;
    s.assign(bytes.data() + at - n, n);
    return true;
  }
  template <class T>
  bool vec(std::vector<T>& v, const char* what) {
    uint64_t n = 0;
    if (!pod(n, what) || n > bytes.size() / sizeof(T) || !take(n * sizeof(T), what)) return fail(what);
    v.resize(n);
    std::memcpy(v.data(), bytes.data() + at - n * sizeof(T), n * sizeof(T));
    return true;
  }
  bool take(uint64_t n, const char* what) {
    if (n > bytes.size() - at) return fail(what);
    at += n;
    return true;
  }
  bool fail(const char* what) {
    if (failed.empty()) failed = what;
    return false;
  }
  ServiceError error(const char* blob) const {
    return service_error(Error{ErrorCode::kInternal, std::string("the stored ") + blob + " is damaged at '" +
                                                         failed + "' (byte " + std::to_string(at) + " of " +
                                                         std::to_string(bytes.size()) + ")"});
  }
  std::string_view bytes;
  uint64_t at = 0;
  std::string failed;
};

}  // namespace

std::string encode_mesh(const AttributedMesh& m) {
  Writer w;
  w.pod(kMeshMagic);
  w.vec(m.mesh.positions);
  w.vec(m.mesh.triangles);
  w.vec(m.mesh.face_labels);
  w.pod<uint64_t>(m.palette.entries.size());
  for (const auto& e : m.palette.entries) {
    w.pod(e.label);
    w.str(e.name);
    w.pod(e.color);
  }
  return std::move(w.out);
}

Expected<AttributedMesh> decode_mesh(std::string_view bytes) {
  Reader r(bytes);
  AttributedMesh m;
  uint32_t magic = 0;
  uint64_t n = 0;
  if (!r.pod(magic, "magic") || magic != kMeshMagic) return r.fail("magic"), r.error("upload");
  if (!r.vec(m.mesh.positions, "positions") || !r.vec(m.mesh.triangles, "triangles") ||
      !r.vec(m.mesh.face_labels, "face labels") || !r.pod(n, "palette"))
    return r.error("upload");
  for (uint64_t i = 0; i < n; ++i) {
    PaletteEntry e;
    if (!r.pod(e.label, "palette label") || !r.str(e.name, "palette name") || !r.pod(e.color, "palette colour"))
      return r.error("upload");
    m.palette.entries.push_back(std::move(e));
  }
  return m;
}

std::string encode_result(const JobResult& res) {
  Writer w;
  w.pod(kResultMagic);
  w.str(res.report_json);
  w.pod(res.tets);
  w.pod<uint8_t>(res.verified ? 1 : 0);
  w.str(res.verify_message);
  w.pod(res.pipeline_seconds);
  w.pod<uint64_t>(res.warnings.size());
  for (const auto& s : res.warnings) w.str(s);
  w.pod<uint64_t>(res.parts.size());
  for (const auto& p : res.parts) {
    w.pod(p.index);
    w.pod(p.label);
    w.str(p.label_name);
    w.str(p.color);
    w.str(p.file_name);
    w.pod(p.vertices);
    w.pod(p.faces);
    w.pod(p.volume_mm3);
    w.str(p.draco);
    w.pod(p.sha256);
  }
  return std::move(w.out);
}

Expected<JobResult> decode_result(std::string_view bytes) {
  Reader r(bytes);
  JobResult res;
  uint32_t magic = 0;
  uint8_t verified = 0;
  uint64_t n = 0;
  if (!r.pod(magic, "magic") || magic != kResultMagic) return r.fail("magic"), r.error("result");
  if (!r.str(res.report_json, "report") || !r.pod(res.tets, "tets") || !r.pod(verified, "verified") ||
      !r.str(res.verify_message, "verify message") || !r.pod(res.pipeline_seconds, "seconds") ||
      !r.pod(n, "warnings"))
    return r.error("result");
  res.verified = verified != 0;
  for (uint64_t i = 0; i < n; ++i) {
    std::string s;
    if (!r.str(s, "warning")) return r.error("result");
    res.warnings.push_back(std::move(s));
  }
  if (!r.pod(n, "parts")) return r.error("result");
  for (uint64_t i = 0; i < n; ++i) {
    PartData p;
    if (!r.pod(p.index, "part index") || !r.pod(p.label, "part label") || !r.str(p.label_name, "label name") ||
        !r.str(p.color, "colour") || !r.str(p.file_name, "file name") || !r.pod(p.vertices, "vertices") ||
        !r.pod(p.faces, "faces") || !r.pod(p.volume_mm3, "volume") || !r.str(p.draco, "draco") ||
        !r.pod(p.sha256, "sha256"))
      return r.error("result");
    res.parts.push_back(std::move(p));
  }
  if (r.at != bytes.size()) return r.fail("trailing bytes"), r.error("result");
  return res;
}

}  // namespace volseg::server
