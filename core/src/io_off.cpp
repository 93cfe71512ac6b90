// OFF (Geomview ascii) with optional per-face colours, hand-written.
//
// Why not CGAL's OFF reader: it does return face colours, but as RGB only
// (alpha dropped), it resizes its arrays to the header's counts before reading
// a single vertex (a header claiming 10^12 faces allocates), and a one-value
// colour is looked up in a fixed 149-entry colour map without a bounds check.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <functional>
#include <unordered_map>

#include "detail/io_formats.h"

namespace volseg::detail {
namespace {

// Lines with '#' comments removed, blank lines skipped; keeps line numbers.
class Lines {
 public:
  explicit Lines(std::string_view b) : b_(b) {}

  // Next non-blank line split into tokens; false at the end.
  bool next(std::vector<std::string_view>& tokens) {
    while (pos_ < b_.size()) {
      size_t end = b_.find('\n', pos_);
      if (end == std::string_view::npos) end = b_.size();
      std::string_view line = b_.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++line_;
      if (size_t c = line.find('#'); c != std::string_view::npos) {
        if (on_comment) on_comment(line.substr(c + 1));
        line = line.substr(0, c);
      }
      tokens.clear();
      size_t i = 0;
      while (i < line.size()) {
        while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
        size_t j = i;
        while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
        if (j > i) tokens.push_back(line.substr(i, j - i));
        i = j;
      }
      if (!tokens.empty()) return true;
    }
    return false;
  }

  size_t line() const { return line_; }
  uint64_t remaining() const { return pos_ < b_.size() ? b_.size() - pos_ : 0; }
  std::function<void(std::string_view)> on_comment;

 private:
  std::string_view b_;
  size_t pos_ = 0;
  size_t line_ = 0;
};

template <class T>
bool parse_num(std::string_view s, T& out) {
  const char* first = s.data();
  const char* last = s.data() + s.size();
  if (first != last && *first == '+') ++first;
  auto r = std::from_chars(first, last, out);
  return r.ec == std::errc() && r.ptr == last;
}

bool is_float_token(std::string_view s) {
  return s.find_first_of(".eE") != std::string_view::npos;
}

}  // namespace

Result<AttributedMesh> read_off(const ReadInput& in, const ReadOptions& options) {
  Lines lines(in.bytes);
  std::vector<PaletteEntry> comments;
  lines.on_comment = [&](std::string_view c) {
    PaletteEntry e;
    if (parse_palette_comment(c, e)) comments.push_back(e);
  };
  std::vector<std::string_view> tok;
  auto at = [&] { return "line " + std::to_string(lines.line()) + ": "; };
  if (!lines.next(tok))
    return io_error(ErrorCode::kParseError, in.source, "empty file (no OFF keyword)");
  const std::string_view keyword = tok[0];
  const bool ok_keyword = [&] {
    if (keyword.size() < 3 || keyword.substr(keyword.size() - 3) != "OFF") return false;
    std::string_view p = keyword.substr(0, keyword.size() - 3);
    for (std::string_view q : {"ST", "C", "N", "4"})
      if (p.substr(0, q.size()) == q) p.remove_prefix(q.size());
    return p.empty() || p == "n";
  }();
  if (!ok_keyword)
    return io_error(ErrorCode::kParseError, in.source,
                    at() + "not an OFF file (first word '" +
                        std::string(keyword.substr(0, 16)) + "', expected OFF)");
  if (keyword.find('n') != std::string_view::npos)
    return io_error(ErrorCode::kParseError, in.source, at() + "nOFF (n-dimensional) is not supported");
  const bool homogeneous = keyword.find('4') != std::string_view::npos;
  tok.erase(tok.begin());
  if (!tok.empty() && tok[0] == "BINARY")
    return io_error(ErrorCode::kParseError, in.source, at() + "binary OFF is not supported");
  if (tok.empty() && !lines.next(tok))
    return io_error(ErrorCode::kParseError, in.source, "missing the vertex and face counts");
  uint64_t nv = 0, nf = 0;
  if (tok.size() < 2 || !parse_num(tok[0], nv) || !parse_num(tok[1], nf))
    return io_error(ErrorCode::kParseError, in.source,
                    at() + "expected '<vertices> <faces> <edges>'");
  // Each vertex line holds at least "0 0 0\n", each face "3 0 0 0\n".
  if (Status s = check_count(in.source, "vertices", nv, options.max_vertices, lines.remaining(), 6); !s)
    return s.error();
  if (Status s = check_count(in.source, "faces", nf, options.max_faces, lines.remaining() - 6 * nv, 8);
      !s)
    return s.error();

  AttributedMesh out;
  TriMesh& mesh = out.mesh;
  mesh.positions.reserve(nv);
  for (uint64_t i = 0; i < nv; ++i) {
    if (!lines.next(tok))
      return io_error(ErrorCode::kParseError, in.source,
                      "unexpected end of file at vertex " + std::to_string(i) + " of " +
                          std::to_string(nv));
    const size_t need = homogeneous ? 4 : 3;
    Vec3 p{};
    double w = 1;
    bool good = tok.size() >= need;
    for (size_t k = 0; k < 3 && good; ++k) good = parse_num(tok[k], p[k]);
    if (good && homogeneous) good = parse_num(tok[3], w) && w != 0;
    if (!good)
      return io_error(ErrorCode::kParseError, in.source,
                      at() + "vertex " + std::to_string(i) + ": expected " + std::to_string(need) +
                          " numbers");
    if (homogeneous)
      for (double& d : p) d /= w;
    mesh.positions.push_back(p);
  }

  ColorLabeler labeler(comments);
  bool any_color = false;
  std::vector<uint32_t> poly;
  std::vector<int64_t> face_key_label;  // per polygon: label, or -1 for "no colour"
  std::vector<uint32_t> poly_of_tri;
  mesh.triangles.reserve(nf);
  for (uint64_t i = 0; i < nf; ++i) {
    const std::string face = "face " + std::to_string(i) + ": ";
    if (!lines.next(tok))
      return io_error(ErrorCode::kParseError, in.source,
                      "unexpected end of file at face " + std::to_string(i) + " of " +
                          std::to_string(nf));
    uint64_t n = 0;
    if (!parse_num(tok[0], n))
      return io_error(ErrorCode::kParseError, in.source, at() + face + "bad vertex count '" +
                                                             std::string(tok[0].substr(0, 16)) + "'");
    if (n < 3)
      return io_error(ErrorCode::kParseError, in.source,
                      at() + face + std::to_string(n) + " vertices (needs at least 3)");
    if (tok.size() < n + 1)
      return io_error(ErrorCode::kParseError, in.source,
                      at() + face + "expected " + std::to_string(n) + " vertex indices, found " +
                          std::to_string(tok.size() - 1));
    poly.clear();
    for (uint64_t k = 1; k <= n; ++k) {
      int64_t v = 0;
      if (!parse_num(tok[k], v))
        return io_error(ErrorCode::kParseError, in.source,
                        at() + face + "bad vertex index '" + std::string(tok[k].substr(0, 16)) + "'");
      if (v < 0 || static_cast<uint64_t>(v) >= nv)
        return io_error(ErrorCode::kIndexOutOfRange, in.source,
                        at() + "face " + std::to_string(i) + " refers to vertex " +
                            std::to_string(v) + " but there are " + std::to_string(nv) +
                            " vertices");
      poly.push_back(static_cast<uint32_t>(v));
    }
    // Colour: nothing, a colour-map index, or RGB[A] as 0-255 ints or 0-1 floats.
    const size_t nc = tok.size() - 1 - n;
    int64_t label = -1;
    if (nc == 1) {
      int64_t idx = 0;
      if (!parse_num(tok[n + 1], idx) || idx < 0)
        return io_error(ErrorCode::kParseError, in.source, at() + face + "bad colour-map index");
      std::string key = "colormap " + std::to_string(idx);
      label = labeler.label_for_key(key, key, default_color(static_cast<uint32_t>(idx)));
    } else if (nc == 3 || nc == 4) {
      bool floats = false;
      for (size_t k = 0; k < nc; ++k) floats |= is_float_token(tok[n + 1 + k]);
      uint8_t ch[4] = {0, 0, 0, 255};
      for (size_t k = 0; k < nc; ++k) {
        double v = 0;
        if (!parse_num(tok[n + 1 + k], v) || std::isnan(v))
          return io_error(ErrorCode::kParseError, in.source,
                          at() + face + "bad colour value '" +
                              std::string(tok[n + 1 + k].substr(0, 16)) + "'");
        if (floats) v *= 255.0;
        ch[k] = static_cast<uint8_t>(std::lround(std::clamp(v, 0.0, 255.0)));
      }
      label = labeler.label_for({ch[0], ch[1], ch[2], ch[3]});
    } else if (nc != 0) {
      return io_error(ErrorCode::kParseError, in.source,
                      at() + face + std::to_string(nc) +
                          " values after the indices (expected 0, 1, 3 or 4 colour values)");
    }
    any_color |= label >= 0;
    const size_t before = mesh.triangles.size();
    triangulate_polygon(mesh.positions, poly, mesh.triangles);
    if (mesh.triangles.size() > options.max_faces)
      return io_error(ErrorCode::kTooLarge, in.source,
                      "more than " + std::to_string(options.max_faces) +
                          " triangles after triangulating polygons");
    for (size_t t = before; t < mesh.triangles.size(); ++t) face_key_label.push_back(label);
  }

  mesh.face_labels.resize(mesh.triangles.size());
  if (!any_color) {
    std::fill(mesh.face_labels.begin(), mesh.face_labels.end(), 0u);
    out.palette.entries.push_back({0, "default", default_color(0)});
  } else {
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      int64_t l = face_key_label[f];
      mesh.face_labels[f] = l >= 0 ? static_cast<uint32_t>(l)
                                   : labeler.label_for_key("\1default", "default", default_color(0));
    }
    out.palette = labeler.take_palette();
  }
  finish_palette(out);
  return out;
}

std::string write_off(const AttributedMesh& m) {
  const TriMesh& mesh = m.mesh;
  std::string s = "OFF\n# written by volseg\n";
  for (const auto& e : m.palette.entries) s += "# " + palette_comment(e) + "\n";
  s += std::to_string(mesh.positions.size()) + " " + std::to_string(mesh.triangles.size()) + " 0\n";
  char buf[160];
  for (const auto& p : mesh.positions) {
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g\n", p[0], p[1], p[2]);
    s += buf;
  }
  std::unordered_map<uint32_t, Rgba> color;
  for (const auto& e : m.palette.entries) color.emplace(e.label, e.color);
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const auto& t = mesh.triangles[f];
    Rgba c = color[mesh.face_labels[f]];
    std::snprintf(buf, sizeof buf, "3 %u %u %u %u %u %u %u\n", t[0], t[1], t[2], c.r, c.g, c.b, c.a);
    s += buf;
  }
  return s;
}

}  // namespace volseg::detail
