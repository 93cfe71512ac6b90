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
#include <tuple>
#include <unordered_map>

#include "detail/io_formats.h"

namespace volseg::detail {
namespace {

// Lines with '#' comments removed, blank lines skipped; keeps line numbers.
class Lines {
 public:
  explicit Lines(std::string_view b) : b_(b) {}

  // The next line with a token on it (comment removed); false at the end.
  bool next(std::string_view& out) {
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
      for (char ch : line)
        if (!std::isspace(static_cast<unsigned char>(ch))) {
          out = line;
          return true;
        }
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

// The tokens of one line, one at a time: a line of a million tokens costs nothing.
class Tokens {
 public:
  explicit Tokens(std::string_view line) : line_(line) {}
  bool next(std::string_view& t) {
    while (i_ < line_.size() && std::isspace(static_cast<unsigned char>(line_[i_]))) ++i_;
    if (i_ >= line_.size()) return false;
    size_t j = i_;
    while (j < line_.size() && !std::isspace(static_cast<unsigned char>(line_[j]))) ++j;
    t = line_.substr(i_, j - i_);
    i_ = j;
    return true;
  }
  // How many tokens are left (consumes them).
  size_t count_rest() {
    size_t n = 0;
    std::string_view t;
    while (next(t)) ++n;
    return n;
  }

 private:
  std::string_view line_;
  size_t i_ = 0;
};

// Parses a whole token as a number; the empty string, or why not (the token
// quoted, and "out of range" when it is a number too large for T).
template <class T>
std::string parse_num(std::string_view s, T& out) {
  const char* first = s.data();
  const char* last = s.data() + s.size();
  if (first != last && *first == '+') ++first;
  auto r = std::from_chars(first, last, out);
  const std::string quoted = "'" + std::string(s.substr(0, 40)) + "'";
  if (r.ptr == last && r.ec == std::errc::result_out_of_range) return quoted + " is out of range";
  if (r.ec != std::errc() || r.ptr != last) return quoted + " is not a number";
  return {};
}

bool is_float_token(std::string_view s) {
  return s.find_first_of(".eE") != std::string_view::npos;
}

struct Counts {
  bool homogeneous = false;  // 4OFF: x y z w
  uint64_t vertices = 0, faces = 0;
};

// The keyword and the counts (on the keyword's line or the next).
Result<Counts> read_counts(const ReadInput& in, Lines& lines) {
  auto at = [&] { return "line " + std::to_string(lines.line()) + ": "; };
  std::string_view line, keyword;
  if (!lines.next(line))
    return io_error(ErrorCode::kParseError, in.source, "empty file (no OFF keyword)");
  Tokens tk(line);
  tk.next(keyword);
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
  Counts c;
  c.homogeneous = keyword.find('4') != std::string_view::npos;
  std::string_view t;
  bool more = tk.next(t);
  if (more && t == "BINARY")
    return io_error(ErrorCode::kParseError, in.source, at() + "binary OFF is not supported");
  if (!more) {
    if (!lines.next(line))
      return io_error(ErrorCode::kParseError, in.source, "missing the vertex and face counts");
    tk = Tokens(line);
    more = tk.next(t);
  }
  std::string_view t2;
  if (!more || !tk.next(t2))
    return io_error(ErrorCode::kParseError, in.source, at() + "expected '<vertices> <faces> <edges>'");
  for (auto [tok, out, what] : {std::tuple{t, &c.vertices, "vertex"}, std::tuple{t2, &c.faces, "face"}})
    if (std::string why = parse_num(tok, *out); !why.empty())
      return io_error(ErrorCode::kParseError, in.source,
                      at() + "the " + what + " count " + why + " (expected '<vertices> <faces> <edges>')");
  return c;
}

Status read_vertices(const ReadInput& in, Lines& lines, const Counts& c, std::vector<Vec3>& out) {
  out.reserve(c.vertices);
  std::string_view line, t;
  for (uint64_t i = 0; i < c.vertices; ++i) {
    if (!lines.next(line))
      return io_error(ErrorCode::kParseError, in.source,
                      "unexpected end of file at vertex " + std::to_string(i) + " of " +
                          std::to_string(c.vertices));
    const std::string at = "line " + std::to_string(lines.line()) + ": vertex " + std::to_string(i) + ": ";
    Tokens tk(line);
    double v[4] = {0, 0, 0, 1};
    for (int k = 0; k < (c.homogeneous ? 4 : 3); ++k) {
      if (!tk.next(t))
        return io_error(ErrorCode::kParseError, in.source,
                        at + "expected " + std::to_string(c.homogeneous ? 4 : 3) + " numbers");
      if (std::string why = parse_num(t, v[k]); !why.empty())
        return io_error(ErrorCode::kParseError, in.source, at + why);
    }
    if (v[3] == 0) return io_error(ErrorCode::kParseError, in.source, at + "homogeneous w is 0");
    out.push_back({v[0] / v[3], v[1] / v[3], v[2] / v[3]});
  }
  return Status::Ok();
}

// A face's colour (after its indices): none, a colour-map index, or RGB[A] as
// 0-255 integers or 0-1 floats. Sets `label` (-1: no colour).
Status read_face_colour(const ReadInput& in, const std::string& at, Tokens tk, ColorLabeler& labeler,
                        int64_t& label) {
  std::string_view v[4];
  size_t nc = 0;
  while (nc < 4 && tk.next(v[nc])) ++nc;
  if (const size_t more = tk.count_rest(); more > 0 || nc == 2)
    return io_error(ErrorCode::kParseError, in.source,
                    at + std::to_string(nc + more) +
                        " values after the indices (expected 0, 1, 3 or 4 colour values)");
  label = -1;
  if (nc == 1) {
    uint32_t idx = 0;
    if (std::string why = parse_num(v[0], idx); !why.empty())
      return io_error(ErrorCode::kParseError, in.source, at + "colour-map index " + why);
    std::string key = "colormap " + std::to_string(idx);
    label = labeler.label_for_key(key, key, default_color(idx));
  } else if (nc >= 3) {
    bool floats = false;
    for (size_t k = 0; k < nc; ++k) floats |= is_float_token(v[k]);
    uint8_t ch[4] = {0, 0, 0, 255};
    for (size_t k = 0; k < nc; ++k) {
      double x = 0;
      if (std::string why = parse_num(v[k], x); !why.empty())
        return io_error(ErrorCode::kParseError, in.source, at + "colour value " + why);
      if (!(x >= 0 && x <= (floats ? 1 : 255)))
        return io_error(ErrorCode::kParseError, in.source,
                        at + "colour value " + exact_number(x) + " is not in " +
                            (floats ? "0..1" : "0..255"));
      ch[k] = static_cast<uint8_t>(std::lround(floats ? x * 255.0 : x));
    }
    label = labeler.label_for({ch[0], ch[1], ch[2], ch[3]});
  }
  return Status::Ok();
}

// The faces, triangulated, into mesh.triangles; their labels into
// mesh.face_labels (uncoloured faces marked in `uncoloured`).
Status read_faces(const ReadInput& in, Lines& lines, const Counts& c, const ReadOptions& options,
                  ColorLabeler& labeler, TriMesh& mesh, std::vector<bool>& uncoloured) {
  std::vector<uint32_t> poly;
  std::string_view line, t;
  mesh.triangles.reserve(c.faces);
  mesh.face_labels.reserve(c.faces);
  for (uint64_t i = 0; i < c.faces; ++i) {
    if (!lines.next(line))
      return io_error(ErrorCode::kParseError, in.source,
                      "unexpected end of file at face " + std::to_string(i) + " of " +
                          std::to_string(c.faces));
    const std::string at = "line " + std::to_string(lines.line()) + ": face " + std::to_string(i) + ": ";
    Tokens tk(line);
    tk.next(t);
    uint64_t n = 0;
    if (std::string why = parse_num(t, n); !why.empty())
      return io_error(ErrorCode::kParseError, in.source, at + "vertex count " + why);
    if (n < 3)
      return io_error(ErrorCode::kParseError, in.source,
                      at + std::to_string(n) + " vertices (needs at least 3)");
    if (n > line.size() / 2)  // each index is at least " 0"
      return io_error(ErrorCode::kParseError, in.source,
                      at + std::to_string(n) + " vertices do not fit in its line of " +
                          std::to_string(line.size()) + " bytes");
    poly.clear();
    for (uint64_t k = 0; k < n; ++k) {
      int64_t v = 0;
      if (!tk.next(t))
        return io_error(ErrorCode::kParseError, in.source,
                        at + "expected " + std::to_string(n) + " vertex indices, found " + std::to_string(k));
      if (std::string why = parse_num(t, v); !why.empty())
        return io_error(ErrorCode::kParseError, in.source, at + "vertex index " + why);
      if (v < 0 || static_cast<uint64_t>(v) >= c.vertices)
        return io_error(ErrorCode::kIndexOutOfRange, in.source,
                        at + "refers to vertex " + std::to_string(v) + " but there are " +
                            std::to_string(c.vertices) + " vertices");
      poly.push_back(static_cast<uint32_t>(v));
    }
    int64_t label = -1;
    if (Status s = read_face_colour(in, at, tk, labeler, label); !s) return s;
    if (mesh.triangles.size() + (n - 2) > options.max_faces)
      return io_error(ErrorCode::kTooLarge, in.source,
                      "more than " + std::to_string(options.max_faces) +
                          " triangles after triangulating polygons");
    triangulate_polygon(mesh.positions, poly, mesh.triangles);
    mesh.face_labels.resize(mesh.triangles.size(), label < 0 ? 0 : static_cast<uint32_t>(label));
    uncoloured.resize(mesh.triangles.size(), label < 0);
  }
  return Status::Ok();
}

}  // namespace

Result<AttributedMesh> read_off(const ReadInput& in, const ReadOptions& options) {
  Lines lines(in.bytes);
  std::vector<PaletteEntry> comments;
  lines.on_comment = [&](std::string_view c) {
    PaletteEntry e;
    if (parse_palette_comment(c, e)) comments.push_back(e);
  };
  auto counts = read_counts(in, lines);
  if (!counts) return counts.error();
  // Each vertex line holds at least "0 0 0\n", each face "3 0 0 0\n".
  if (Status s = check_count(in.source, "vertices", counts->vertices, options.max_vertices,
                             lines.remaining(), 6);
      !s)
    return s.error();
  if (Status s = check_count(in.source, "faces", counts->faces, options.max_faces,
                             lines.remaining() - 6 * counts->vertices, 8);
      !s)
    return s.error();
  AttributedMesh out;
  if (Status s = read_vertices(in, lines, *counts, out.mesh.positions); !s) return s.error();
  ColorLabeler labeler(comments);
  std::vector<bool> uncoloured;
  if (Status s = read_faces(in, lines, *counts, options, labeler, out.mesh, uncoloured); !s)
    return s.error();
  if (std::find(uncoloured.begin(), uncoloured.end(), false) == uncoloured.end()) {
    out.palette.entries.push_back({0, "default", default_color(0)});  // no face has a colour
  } else {
    for (size_t f = 0; f < uncoloured.size(); ++f)
      if (uncoloured[f])
        out.mesh.face_labels[f] = labeler.label_for_key("\1default", "default", default_color(0));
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
