// STL ascii and binary: one label, the triangle soup welded with weld_exact.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "detail/io_formats.h"

namespace volseg::detail {
namespace {

uint32_t le32(const char* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

float lef32(const char* p) {
  uint32_t bits = le32(p);
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  return true;
}

bool begins_with_solid(std::string_view b) {
  size_t i = b.find_first_not_of(" \t\r\n");
  return i != std::string_view::npos && b.size() - i >= 5 && iequals(b.substr(i, 5), "solid") &&
         (b.size() - i == 5 || std::isspace(static_cast<unsigned char>(b[i + 5])));
}

class Tokens {
 public:
  explicit Tokens(std::string_view b) : b_(b) {}
  bool next(std::string_view& t) {
    while (pos_ < b_.size() && std::isspace(static_cast<unsigned char>(b_[pos_]))) {
      if (b_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= b_.size()) return false;
    size_t e = pos_;
    while (e < b_.size() && !std::isspace(static_cast<unsigned char>(b_[e]))) ++e;
    t = b_.substr(pos_, e - pos_);
    pos_ = e;
    return true;
  }
  // The rest of the current line (the solid's name).
  std::string_view rest_of_line() {
    size_t e = b_.find('\n', pos_);
    if (e == std::string_view::npos) e = b_.size();
    std::string_view r = b_.substr(pos_, e - pos_);
    pos_ = e;
    size_t s = r.find_first_not_of(" \t");
    if (s == std::string_view::npos) return {};
    r.remove_prefix(s);
    while (!r.empty() && std::isspace(static_cast<unsigned char>(r.back()))) r.remove_suffix(1);
    return r;
  }
  size_t line() const { return line_; }

 private:
  std::string_view b_;
  size_t pos_ = 0;
  size_t line_ = 1;
};

Result<AttributedMesh> read_binary(const ReadInput& in, const ReadOptions& options) {
  std::string_view b = in.bytes;
  const uint64_t n = le32(b.data() + 80);
  // The size rule first: a count the file cannot hold is malformed, whatever the limit.
  if (84 + 50 * n != b.size())
    return io_error(ErrorCode::kParseError, in.source,
                    "binary STL header (byte 80) declares " + std::to_string(n) +
                        " triangles, which needs 84 + 50·" + std::to_string(n) + " = " +
                        std::to_string(84 + 50 * n) + " bytes, but the file has " +
                        std::to_string(b.size()) + (84 + 50 * n > b.size() ? " (truncated)" : ""));
  if (n > options.max_faces)
    return io_error(ErrorCode::kTooLarge, in.source,
                    "binary STL header declares " + std::to_string(n) +
                        " triangles, more than the limit " + std::to_string(options.max_faces));
  AttributedMesh out;
  TriMesh& mesh = out.mesh;
  mesh.positions.reserve(3 * n);
  mesh.triangles.reserve(n);
  for (uint64_t i = 0; i < n; ++i) {
    const char* p = b.data() + 84 + 50 * i + 12;  // skip the normal
    for (int k = 0; k < 3; ++k)
      mesh.positions.push_back({lef32(p + 12 * k), lef32(p + 12 * k + 4), lef32(p + 12 * k + 8)});
    const uint32_t v = static_cast<uint32_t>(3 * i);
    mesh.triangles.push_back({v, v + 1, v + 2});
  }
  mesh.face_labels.assign(n, 0);
  out.palette.entries.push_back({0, "default", default_color(0)});
  return out;
}

// An ASCII STL file, token by token; every error names the line.
class AsciiStl {
 public:
  AsciiStl(const ReadInput& in, const ReadOptions& options) : in_(in), options_(options), tk_(in.bytes) {}

  Result<AttributedMesh> read() {
    AttributedMesh out;
    if (Status s = expect("solid"); !s) return s.error();
    const std::string name(tk_.rest_of_line());
    bool ended = false;
    while (!ended && tk_.next(t_)) {
      Status s = iequals(t_, "endsolid") ? end_solid(ended) : facet(out.mesh);
      if (!s) return s.error();
    }
    if (!ended)
      return fail(ErrorCode::kParseError, "unexpected end of file after facet " +
                                              std::to_string(out.mesh.triangles.size()) + " (no 'endsolid')");
    out.mesh.face_labels.assign(out.mesh.triangles.size(), 0);
    out.palette.entries.push_back({0, name.empty() ? "default" : name, default_color(0)});
    return out;
  }

 private:
  Error fail(ErrorCode code, const std::string& what) const {
    return io_error(code, in_.source, "line " + std::to_string(tk_.line()) + ": " + what);
  }
  std::string found() const { return "found '" + std::string(t_.substr(0, 32)) + "'"; }

  Status expect(std::string_view word) {
    if (!tk_.next(t_)) return fail(ErrorCode::kParseError, "unexpected end of file, expected '" + std::string(word) + "'");
    if (!iequals(t_, word)) return fail(ErrorCode::kParseError, "expected '" + std::string(word) + "', " + found());
    return Status::Ok();
  }

  Status number(double& v) {
    if (!tk_.next(t_)) return fail(ErrorCode::kParseError, "unexpected end of file in a number");
    const char* first = t_.data();
    if (*first == '+') ++first;
    auto r = std::from_chars(first, t_.data() + t_.size(), v);
    const bool whole = r.ptr == t_.data() + t_.size();
    if (r.ec != std::errc() || !whole)
      return fail(ErrorCode::kParseError,
                  "'" + std::string(t_.substr(0, 40)) + "' is " +
                      (whole && r.ec == std::errc::result_out_of_range ? "out of range" : "not a number"));
    return Status::Ok();
  }

  // After 'endsolid': the end of the file, or another solid.
  Status end_solid(bool& ended) {
    tk_.rest_of_line();
    if (!tk_.next(t_)) {
      ended = true;
      return Status::Ok();
    }
    if (!iequals(t_, "solid")) return fail(ErrorCode::kParseError, "expected 'solid' or the end of the file, " + found());
    tk_.rest_of_line();
    return Status::Ok();
  }

  // One facet, its first word read: the normal (ignored), the loop's
  // vertices (a polygon is triangulated), 'endfacet'.
  Status facet(TriMesh& mesh) {
    if (!iequals(t_, "facet"))
      return fail(ErrorCode::kParseError, "facet " + std::to_string(mesh.triangles.size()) +
                                              ": expected 'facet' or 'endsolid', " + found());
    double ignored;
    if (Status s = expect("normal"); !s) return s;
    for (int k = 0; k < 3; ++k)
      if (Status s = number(ignored); !s) return s;
    if (Status s = expect("outer"); !s) return s;
    if (Status s = expect("loop"); !s) return s;
    poly_.clear();
    while (true) {
      if (!tk_.next(t_)) return fail(ErrorCode::kParseError, "unexpected end of file in a facet");
      if (iequals(t_, "endloop")) break;
      if (!iequals(t_, "vertex")) return fail(ErrorCode::kParseError, "expected 'vertex' or 'endloop', " + found());
      Vec3 p;
      for (double& d : p)
        if (Status s = number(d); !s) return s;
      if (mesh.positions.size() >= UINT32_MAX)
        return io_error(ErrorCode::kTooLarge, in_.source, "more than 2^32 vertices");
      poly_.push_back(static_cast<uint32_t>(mesh.positions.size()));
      mesh.positions.push_back(p);
    }
    if (poly_.size() < 3)
      return fail(ErrorCode::kParseError, "facet " + std::to_string(mesh.triangles.size()) + " has " +
                                              std::to_string(poly_.size()) + " vertices (needs 3)");
    triangulate_polygon(mesh.positions, poly_, mesh.triangles);
    if (mesh.triangles.size() > options_.max_faces)
      return io_error(ErrorCode::kTooLarge, in_.source,
                      "more than " + std::to_string(options_.max_faces) + " facets");
    return expect("endfacet");
  }

  const ReadInput& in_;
  const ReadOptions& options_;
  Tokens tk_;
  std::string_view t_;
  std::vector<uint32_t> poly_;
};

Result<AttributedMesh> read_ascii(const ReadInput& in, const ReadOptions& options) {
  return AsciiStl(in, options).read();
}

}  // namespace

Result<AttributedMesh> read_stl(const ReadInput& in, const ReadOptions& options) {
  std::string_view b = in.bytes;
  // The 84 + 50·n size rule decides first: binary files may begin with "solid".
  const bool size_rule = b.size() >= 84 && 84 + 50 * uint64_t{le32(b.data() + 80)} == b.size();
  // A binary file that fails the size rule (truncated) but begins with "solid"
  // still has NUL bytes early on (the count, the floats); ascii has none.
  const bool text = b.substr(0, 1024).find('\0') == std::string_view::npos;
  Result<AttributedMesh> r = make_error(ErrorCode::kInternal, "unreachable");
  if (size_rule) r = read_binary(in, options);
  else if (begins_with_solid(b) && text) r = read_ascii(in, options);
  else if (b.size() >= 84) r = read_binary(in, options);  // reports the size mismatch
  else
    return io_error(ErrorCode::kParseError, in.source,
                    std::to_string(b.size()) +
                        " bytes: neither ascii STL ('solid' ...) nor binary STL (84-byte header)");
  if (!r) return r;
  weld_exact(r->mesh);
  if (r->mesh.positions.size() > options.max_vertices)
    return io_error(ErrorCode::kTooLarge, in.source,
                    std::to_string(r->mesh.positions.size()) + " vertices after welding, more than the limit " +
                        std::to_string(options.max_vertices));
  return r;
}

namespace {

void put_f32(std::string& s, double d) {
  float f = static_cast<float>(d);
  uint32_t bits;
  std::memcpy(&bits, &f, 4);
  for (int k = 0; k < 4; ++k) s.push_back(static_cast<char>((bits >> (8 * k)) & 0xff));
}

Vec3 unit_normal(const TriMesh& m, const Tri& t) {
  const Vec3 &a = m.positions[t[0]], &b = m.positions[t[1]], &c = m.positions[t[2]];
  Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(len > 0)) return {0, 0, 0};
  return {n[0] / len, n[1] / len, n[2] / len};
}

}  // namespace

std::string write_stl(const AttributedMesh& m, const WriteOptions& options) {
  const TriMesh& mesh = m.mesh;
  std::string s;
  if (options.binary) {
    // The header must not begin with "solid", or readers take the file for ascii.
    std::string header = "binary STL written by volseg, units mm";
    header.resize(80, ' ');
    s = header;
    const uint32_t n = static_cast<uint32_t>(mesh.triangles.size());
    for (int k = 0; k < 4; ++k) s.push_back(static_cast<char>((n >> (8 * k)) & 0xff));
    s.reserve(84 + 50 * size_t{n});
    for (const auto& t : mesh.triangles) {
      for (double d : unit_normal(mesh, t)) put_f32(s, d);
      for (uint32_t v : t)
        for (double d : mesh.positions[v]) put_f32(s, d);
      s.push_back(0);
      s.push_back(0);
    }
    return s;
  }
  std::string name = m.palette.entries.size() == 1 ? m.palette.entries[0].name : "volseg";
  for (char& c : name)
    if (c == '\n' || c == '\r') c = ' ';
  s = "solid " + name + "\n";
  char buf[200];
  for (const auto& t : mesh.triangles) {
    Vec3 n = unit_normal(mesh, t);
    std::snprintf(buf, sizeof buf, "  facet normal %.9g %.9g %.9g\n    outer loop\n", n[0], n[1], n[2]);
    s += buf;
    for (uint32_t v : t) {
      const Vec3& p = mesh.positions[v];
      std::snprintf(buf, sizeof buf, "      vertex %.17g %.17g %.17g\n", p[0], p[1], p[2]);
      s += buf;
    }
    s += "    endloop\n  endfacet\n";
  }
  s += "endsolid " + name + "\n";
  return s;
}

}  // namespace volseg::detail
