// PLY (ascii, binary little and big endian), hand-written.
//
// Why not CGAL's PLY reader: it builds a Surface_mesh, so a non-manifold input
// is rejected as a whole; it maps face colours only when they are uchar, has no
// alpha, and indexes its vertex table with the file's indices unchecked. The
// labels must survive on any input, so this parser keeps every face property
// it needs, checks every count against the bytes left before allocating, and
// range-checks every index.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <unordered_map>

#include "detail/io_formats.h"

namespace volseg::detail {
namespace {

enum class PType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<PType> parse_type(std::string_view s) {
  if (s == "char" || s == "int8") return PType::kInt8;
  if (s == "uchar" || s == "uint8") return PType::kUint8;
  if (s == "short" || s == "int16") return PType::kInt16;
  if (s == "ushort" || s == "uint16") return PType::kUint16;
  if (s == "int" || s == "int32") return PType::kInt32;
  if (s == "uint" || s == "uint32") return PType::kUint32;
  if (s == "float" || s == "float32") return PType::kFloat32;
  if (s == "double" || s == "float64") return PType::kFloat64;
  return std::nullopt;
}

int type_size(PType t) {
  switch (t) {
    case PType::kInt8: case PType::kUint8: return 1;
    case PType::kInt16: case PType::kUint16: return 2;
    case PType::kInt32: case PType::kUint32: case PType::kFloat32: return 4;
    case PType::kFloat64: return 8;
  }
  return 1;
}

bool is_integer(PType t) { return t != PType::kFloat32 && t != PType::kFloat64; }

const char* type_name(PType t) {
  switch (t) {
    case PType::kInt8: return "char";
    case PType::kUint8: return "uchar";
    case PType::kInt16: return "short";
    case PType::kUint16: return "ushort";
    case PType::kInt32: return "int";
    case PType::kUint32: return "uint";
    case PType::kFloat32: return "float";
    case PType::kFloat64: return "double";
  }
  return "?";
}

// The range of an integer type (an ascii value outside it is refused).
int64_t type_min(PType t) {
  switch (t) {
    case PType::kInt8: return INT8_MIN;
    case PType::kInt16: return INT16_MIN;
    case PType::kInt32: return INT32_MIN;
    default: return 0;
  }
}
int64_t type_max(PType t) {
  switch (t) {
    case PType::kInt8: return INT8_MAX;
    case PType::kUint8: return UINT8_MAX;
    case PType::kInt16: return INT16_MAX;
    case PType::kUint16: return UINT16_MAX;
    case PType::kInt32: return INT32_MAX;
    default: return UINT32_MAX;
  }
}

struct Property {
  std::string name;
  bool is_list = false;
  PType count_type = PType::kUint8;
  PType type = PType::kFloat32;
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> props;
  int find(std::string_view n) const {
    for (size_t i = 0; i < props.size(); ++i)
      if (props[i].name == n) return static_cast<int>(i);
    return -1;
  }
};

enum class Encoding { kAscii, kBinaryLE, kBinaryBE };

struct Header {
  Encoding encoding = Encoding::kAscii;
  std::vector<Element> elements;
  std::vector<PaletteEntry> comments;  // volseg palette comments
  size_t body = 0;                     // byte offset of the first element item
  size_t body_line = 0;                // its line number (ascii)
};

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

// Element and property lines a header may have (real files have a dozen):
// each costs more memory than its line.
constexpr size_t kMaxDeclarations = 4096;

using Tokens = std::vector<std::string_view>;

// "format <encoding> 1.0"; `where` names the line in errors.
Status parse_format(const ReadInput& in, const Tokens& tok, const std::string& where, Header& h) {
  if (tok.size() != 3) return io_error(ErrorCode::kParseError, in.source, where + "malformed 'format' line");
  if (tok[1] == "ascii") h.encoding = Encoding::kAscii;
  else if (tok[1] == "binary_little_endian") h.encoding = Encoding::kBinaryLE;
  else if (tok[1] == "binary_big_endian") h.encoding = Encoding::kBinaryBE;
  else return io_error(ErrorCode::kParseError, in.source, where + "unknown encoding '" + std::string(tok[1]) + "'");
  if (tok[2] != "1.0")
    return io_error(ErrorCode::kParseError, in.source,
                    where + "unsupported PLY version '" + std::string(tok[2]) + "'");
  return Status::Ok();
}

// "element <name> <count>".
Status parse_element(const ReadInput& in, const Tokens& tok, const std::string& where, Header& h) {
  Element e;
  std::from_chars_result r{};
  if (tok.size() == 3) r = std::from_chars(tok[2].data(), tok[2].data() + tok[2].size(), e.count);
  if (tok.size() != 3 || r.ec != std::errc() || r.ptr != tok[2].data() + tok[2].size())
    return io_error(ErrorCode::kParseError, in.source,
                    where + "malformed 'element' line (expected: element <name> <count>)");
  e.name = std::string(tok[1]);
  h.elements.push_back(std::move(e));
  return Status::Ok();
}

// "property <type> <name>" or "property list <count type> <item type> <name>",
// of the last element.
Status parse_property(const ReadInput& in, const Tokens& tok, const std::string& where, Header& h) {
  if (h.elements.empty())
    return io_error(ErrorCode::kParseError, in.source, where + "'property' before any 'element'");
  Property p;
  if (tok.size() == 5 && tok[1] == "list") {
    auto ct = parse_type(tok[2]), it = parse_type(tok[3]);
    if (!ct || !it || !is_integer(*ct))
      return io_error(ErrorCode::kParseError, in.source,
                      where + "bad list types '" + std::string(tok[2]) + " " + std::string(tok[3]) + "'");
    p.is_list = true;
    p.count_type = *ct;
    p.type = *it;
    p.name = std::string(tok[4]);
  } else if (tok.size() == 3) {
    auto t = parse_type(tok[1]);
    if (!t)
      return io_error(ErrorCode::kParseError, in.source,
                      where + "unknown property type '" + std::string(tok[1]) + "'");
    p.type = *t;
    p.name = std::string(tok[2]);
  } else {
    return io_error(ErrorCode::kParseError, in.source, where + "malformed 'property' line");
  }
  h.elements.back().props.push_back(std::move(p));
  return Status::Ok();
}

// One header line after the magic; `done` at 'end_header'.
Status parse_header_line(const ReadInput& in, std::string_view line, const std::string& where,
                         size_t& declared, bool& have_format, bool& done, Header& h) {
  const Tokens tok = split(line);
  if (tok.empty()) return Status::Ok();
  if (tok[0] == "comment" || tok[0] == "obj_info") {
    PaletteEntry e;
    if (tok[0] == "comment" && parse_palette_comment(line.substr(line.find("comment") + 7), e))
      h.comments.push_back(e);
    return Status::Ok();
  }
  if (tok[0] == "format") {
    have_format = true;
    return parse_format(in, tok, where, h);
  }
  if ((tok[0] == "element" || tok[0] == "property") && ++declared > kMaxDeclarations)
    return io_error(ErrorCode::kTooLarge, in.source,
                    where + "more than " + std::to_string(kMaxDeclarations) + " element and property lines");
  if (tok[0] == "element") return parse_element(in, tok, where, h);
  if (tok[0] == "property") return parse_property(in, tok, where, h);
  if (tok[0] == "end_header") {
    done = true;
    return Status::Ok();
  }
  return io_error(ErrorCode::kParseError, in.source,
                  where + "unexpected header keyword '" + std::string(tok[0]) + "'");
}

Result<Header> parse_header(const ReadInput& in) {
  std::string_view b = in.bytes;
  if (b.size() < 4 || b.substr(0, 3) != "ply" || (b[3] != '\n' && b[3] != '\r'))
    return io_error(ErrorCode::kParseError, in.source, "byte 0: not a PLY file (no 'ply' magic)");
  Header h;
  size_t pos = 0, line_no = 0, declared = 0;
  bool have_format = false, done = false;
  while (!done) {
    if (pos >= b.size())
      return io_error(ErrorCode::kParseError, in.source,
                      "line " + std::to_string(line_no) + ": header has no 'end_header'");
    size_t end = b.find('\n', pos);
    if (end == std::string_view::npos) end = b.size();
    std::string_view line = b.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = end + 1;
    ++line_no;
    if (line_no == 1) continue;  // "ply"
    const std::string where = "line " + std::to_string(line_no) + ": ";
    if (Status s = parse_header_line(in, line, where, declared, have_format, done, h); !s) return s.error();
  }
  if (!have_format)
    return io_error(ErrorCode::kParseError, in.source, "header has no 'format' line");
  h.body = std::min(pos, b.size());  // "end_header" may end the file without a newline
  h.body_line = line_no + 1;
  return h;
}

// Reads element values one at a time from either encoding; every read is
// bounds-checked and failures carry the line (ascii) or byte offset (binary).
class Body {
 public:
  Body(const ReadInput& in, const Header& h)
      : b_(in.bytes), pos_(h.body), line_(h.body_line), enc_(h.encoding) {}

  uint64_t remaining() const { return pos_ <= b_.size() ? b_.size() - pos_ : 0; }
  bool ascii() const { return enc_ == Encoding::kAscii; }
  std::string where() const {
    return ascii() ? "line " + std::to_string(line_) : "byte " + std::to_string(pos_);
  }

  // A value of type `t`; false (with error_) at the end of the data or on a
  // malformed token.
  bool read(PType t, double& out) {
    if (ascii()) return read_ascii(t, out);
    const int n = type_size(t);
    if (remaining() < static_cast<uint64_t>(n)) return fail("unexpected end of data");
    unsigned char buf[8];
    std::memcpy(buf, b_.data() + pos_, static_cast<size_t>(n));
    if ((enc_ == Encoding::kBinaryLE) != host_is_little_endian()) std::reverse(buf, buf + n);
    pos_ += static_cast<size_t>(n);
    switch (t) {
      case PType::kInt8: { int8_t v; std::memcpy(&v, buf, 1); out = v; break; }
      case PType::kUint8: out = buf[0]; break;
      case PType::kInt16: { int16_t v; std::memcpy(&v, buf, 2); out = v; break; }
      case PType::kUint16: { uint16_t v; std::memcpy(&v, buf, 2); out = v; break; }
      case PType::kInt32: { int32_t v; std::memcpy(&v, buf, 4); out = v; break; }
      case PType::kUint32: { uint32_t v; std::memcpy(&v, buf, 4); out = v; break; }
      case PType::kFloat32: { float v; std::memcpy(&v, buf, 4); out = v; break; }
      case PType::kFloat64: { double v; std::memcpy(&v, buf, 8); out = v; break; }
    }
    return true;
  }

  const std::string& error() const { return error_; }

 private:
  bool fail(const std::string& what) {
    error_ = where() + ": " + what;
    return false;
  }

  bool read_ascii(PType t, double& out) {
    while (pos_ < b_.size() && std::isspace(static_cast<unsigned char>(b_[pos_]))) {
      if (b_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= b_.size()) return fail("unexpected end of data");
    size_t end = pos_;
    while (end < b_.size() && !std::isspace(static_cast<unsigned char>(b_[end]))) ++end;
    const char* first = b_.data() + pos_;
    const char* last = b_.data() + end;
    if (*first == '+') ++first;
    const std::string token(b_.substr(pos_, std::min<size_t>(end - pos_, 40)));
    std::from_chars_result r{};
    if (is_integer(t)) {
      int64_t v = 0;
      r = std::from_chars(first, last, v);
      if (r.ptr == last && (r.ec == std::errc::result_out_of_range ||
                            (r.ec == std::errc() && (v < type_min(t) || v > type_max(t)))))
        return fail("'" + token + "' is out of range for " + type_name(t) + " (" +
                    std::to_string(type_min(t)) + ".." + std::to_string(type_max(t)) + ")");
      out = static_cast<double>(v);
    } else {
      r = std::from_chars(first, last, out);
      if (r.ptr == last && (r.ec == std::errc::result_out_of_range ||
                            (t == PType::kFloat32 && std::isfinite(out) &&
                             std::fabs(out) > std::numeric_limits<float>::max())))
        return fail("'" + token + "' is out of range for " + type_name(t));
    }
    if (r.ec != std::errc() || r.ptr != last)
      return fail("'" + token + "' is not a" + (is_integer(t) ? "n integer" : " number"));
    pos_ = end;
    return true;
  }

  std::string_view b_;
  size_t pos_;
  size_t line_;
  Encoding enc_;
  std::string error_;
};

// A colour channel: 0..255 for integer types, 0..1 for float types; false
// outside that range (or NaN).
bool to_channel(double v, PType t, uint8_t& out) {
  if (!is_integer(t)) {
    if (!(v >= 0 && v <= 1)) return false;
    v = std::round(v * 255.0);
  }
  if (!(v >= 0 && v <= 255)) return false;
  out = static_cast<uint8_t>(v);
  return true;
}

// Smallest size of one item of `e` (so a count can be checked against the
// bytes left): binary bytes, or 2 bytes per ascii token; face lists hold ≥ 3.
uint64_t min_item_bytes(const Element& e, bool ascii) {
  uint64_t n = 0;
  for (const auto& p : e.props) {
    const bool face_list = e.name == "face" && (p.name == "vertex_indices" || p.name == "vertex_index");
    if (ascii) n += 2 * (p.is_list ? 1 + (face_list ? 3 : 0) : 1);
    else if (p.is_list) n += type_size(p.count_type) + (face_list ? 3 * type_size(p.type) : 0);
    else n += type_size(p.type);
  }
  return n;
}

// The elements and properties read_ply uses, found in the header.
struct Layout {
  const Element* vertex = nullptr;
  const Element* face = nullptr;
  int px = -1, py = -1, pz = -1;  // vertex x, y, z
  int pidx = -1;                  // face vertex_indices
  int plabel = -1;                // face label
  int pc[4] = {-1, -1, -1, -1};   // face red, green, blue, alpha
  bool colors = false;
};

Result<Layout> find_layout(const ReadInput& in, const Header& h) {
  Layout l;
  for (const auto& e : h.elements) {
    if (e.name == "vertex") {
      if (l.vertex) return io_error(ErrorCode::kParseError, in.source, "two 'vertex' elements");
      l.vertex = &e;
    } else if (e.name == "face") {
      if (l.face) return io_error(ErrorCode::kParseError, in.source, "two 'face' elements");
      l.face = &e;
    }
  }
  if (!l.vertex || !l.face)
    return io_error(ErrorCode::kParseError, in.source, "header lacks a 'vertex' or 'face' element");
  const auto& vp = l.vertex->props;
  l.px = l.vertex->find("x"), l.py = l.vertex->find("y"), l.pz = l.vertex->find("z");
  if (l.px < 0 || l.py < 0 || l.pz < 0 || vp[l.px].is_list || vp[l.py].is_list || vp[l.pz].is_list)
    return io_error(ErrorCode::kParseError, in.source, "vertex element lacks x, y or z");
  const auto& fp = l.face->props;
  l.pidx = l.face->find("vertex_indices");
  if (l.pidx < 0) l.pidx = l.face->find("vertex_index");
  if (l.pidx < 0 || !fp[l.pidx].is_list || !is_integer(fp[l.pidx].type))
    return io_error(ErrorCode::kParseError, in.source,
                    "face element lacks an integer list 'vertex_indices'");
  l.plabel = l.face->find("label");
  if (l.plabel >= 0 && (fp[l.plabel].is_list || !is_integer(fp[l.plabel].type)))
    return io_error(ErrorCode::kParseError, in.source,
                    "face property 'label' must be a single integer (any int type)");
  const char* channels[4] = {"red", "green", "blue", "alpha"};
  for (int k = 0; k < 4; ++k) {
    l.pc[k] = l.face->find(channels[k]);
    if (l.pc[k] >= 0 && fp[l.pc[k]].is_list)
      return io_error(ErrorCode::kParseError, in.source, "face colour properties must not be lists");
  }
  l.colors = l.pc[0] >= 0 && l.pc[1] >= 0 && l.pc[2] >= 0;
  return l;
}

// Every element's count against the limits and the bytes available, before
// anything is allocated.
Status check_counts(const ReadInput& in, const Header& h, const Layout& l,
                    const ReadOptions& options) {
  const bool ascii = h.encoding == Encoding::kAscii;
  const uint64_t available = in.bytes.size() - h.body;
  uint64_t needed = 0;
  for (const auto& e : h.elements) {
    const uint64_t limit = &e == l.vertex ? options.max_vertices
                           : &e == l.face ? options.max_faces
                                          : UINT64_MAX;
    const uint64_t each = min_item_bytes(e, ascii);
    const std::string what = "'" + e.name + "' items";
    if (Status s = check_count(in.source, what.c_str(), e.count, limit,
                               available > needed ? available - needed : 0, each);
        !s)
      return s;
    needed += e.count * each;
  }
  return Status::Ok();
}

// What the faces carry besides their triangles (which go straight into the
// mesh as fans, so that a polygon costs no more than its triangles).
struct Faces {
  std::vector<uint32_t> start;  // first triangle of each face
  std::vector<Rgba> colors;     // per face, when the faces have colours
};

// Room for `extra` more triangles (and labels): a polygon's exactly when it
// is larger than what is left, doubling otherwise.
void reserve_more(TriMesh& mesh, uint64_t extra) {
  const size_t want = mesh.triangles.size() + extra;
  if (want <= mesh.triangles.capacity()) return;
  const size_t n = std::max(want, 2 * mesh.triangles.capacity());
  mesh.triangles.reserve(n);
  mesh.face_labels.reserve(n);
}

// Reads every element's items: positions and faces into `mesh` (labels as
// read, 0 without a label property), face colours into `faces`.
class ElementReader {
 public:
  ElementReader(const ReadInput& in, const Header& h, const Layout& l, const ReadOptions& options,
                TriMesh& mesh, Faces& faces)
      : in_(in), l_(l), options_(options), mesh_(mesh), faces_(faces), body_(in, h),
        ascii_(h.encoding == Encoding::kAscii), nv_(l.vertex->count) {}

  Status read(const std::vector<Element>& elements) {
    mesh_.positions.resize(nv_);
    mesh_.triangles.reserve(l_.face->count);
    mesh_.face_labels.reserve(l_.face->count);
    faces_.start.reserve(l_.face->count);
    if (l_.colors) faces_.colors.reserve(l_.face->count);
    for (const auto& e : elements) {
      if (e.props.empty()) continue;  // nothing stored, whatever the count
      values_.assign(e.props.size(), 0.0);
      for (uint64_t i = 0; i < e.count; ++i)
        if (Status s = item(e, i); !s) return s;
    }
    return Status::Ok();
  }

 private:
  Status fail(ErrorCode code, const std::string& what) const { return io_error(code, in_.source, what); }
  static std::string where(const Element& e, uint64_t i) { return e.name + " " + std::to_string(i) + ": "; }

  // Item i of element e: its values, then the vertex or face they make.
  Status item(const Element& e, uint64_t i) {
    const size_t first_tri = mesh_.triangles.size();
    uint64_t corners = 0;
    for (size_t k = 0; k < e.props.size(); ++k) {
      const Property& p = e.props[k];
      if (p.is_list) {
        if (Status s = list(e, i, k, corners); !s) return s;
      } else if (!body_.read(p.type, values_[k])) {
        return fail(ErrorCode::kParseError, where(e, i) + body_.error());
      }
    }
    if (&e == l_.vertex) mesh_.positions[i] = {values_[l_.px], values_[l_.py], values_[l_.pz]};
    if (&e != l_.face) return Status::Ok();
    return face(e, i, first_tri, corners);
  }

  // List property k of item i; the face's vertex indices go into the mesh as
  // a fan (`corners` their count).
  Status list(const Element& e, uint64_t i, size_t k, uint64_t& corners) {
    const Property& p = e.props[k];
    double count;
    if (!body_.read(p.count_type, count)) return fail(ErrorCode::kParseError, where(e, i) + body_.error());
    const uint64_t each = ascii_ ? 2 : static_cast<uint64_t>(type_size(p.type));
    if (count < 0 || static_cast<uint64_t>(count) > body_.remaining() / each)
      return fail(ErrorCode::kParseError, where(e, i) + body_.where() + ": list of " +
                                              std::to_string(int64_t(count)) + " entries does not fit in the data left");
    const bool indices = &e == l_.face && static_cast<int>(k) == l_.pidx;
    if (indices && count > 2) {
      const uint64_t more = static_cast<uint64_t>(count) - 2;
      if (mesh_.triangles.size() + more > options_.max_faces)
        return fail(ErrorCode::kTooLarge, where(e, i) + std::to_string(int64_t(count)) + " corners make more than " +
                                              std::to_string(options_.max_faces) + " triangles");
      reserve_more(mesh_, more);
    }
    uint32_t fan[2] = {0, 0};
    for (uint64_t j = 0; j < static_cast<uint64_t>(count); ++j) {
      double v;
      if (!body_.read(p.type, v)) return fail(ErrorCode::kParseError, where(e, i) + body_.error());
      if (!indices) continue;
      if (!(v >= 0 && v < static_cast<double>(nv_)))
        return fail(ErrorCode::kIndexOutOfRange, "face " + std::to_string(i) + " refers to vertex " +
                                                     std::to_string(static_cast<int64_t>(v)) + " but there are " +
                                                     std::to_string(nv_) + " vertices");
      const auto vi = static_cast<uint32_t>(v);
      if (j >= 2) mesh_.triangles.push_back({fan[0], fan[1], vi});
      fan[j == 0 ? 0 : 1] = vi;
    }
    if (indices) corners = static_cast<uint64_t>(count);
    return Status::Ok();
  }

  // Face i read: its corner count, label and colour.
  Status face(const Element& e, uint64_t i, size_t first_tri, uint64_t corners) {
    if (corners < 3)
      return fail(ErrorCode::kParseError, "face " + std::to_string(i) + " has " + std::to_string(corners) +
                                              " vertices (needs at least 3)");
    faces_.start.push_back(static_cast<uint32_t>(first_tri));
    uint32_t label = 0;
    if (l_.plabel >= 0) {
      const double lv = values_[l_.plabel];
      if (lv < 0 || lv > UINT32_MAX)
        return fail(ErrorCode::kParseError, "face " + std::to_string(i) + ": label " +
                                                std::to_string(static_cast<int64_t>(lv)) + " is not in 0..4294967295");
      label = static_cast<uint32_t>(lv);
    }
    mesh_.face_labels.resize(mesh_.triangles.size(), label);
    if (!l_.colors) return Status::Ok();
    uint8_t ch[4] = {0, 0, 0, 255};
    for (int c = 0; c < 4; ++c) {
      if (l_.pc[c] < 0) continue;
      const PType t = e.props[l_.pc[c]].type;
      if (!to_channel(values_[l_.pc[c]], t, ch[c]))
        return fail(ErrorCode::kParseError, "face " + std::to_string(i) + ": " + e.props[l_.pc[c]].name + " " +
                                                exact_number(values_[l_.pc[c]]) + " is not in " +
                                                (is_integer(t) ? "0..255" : "0..1"));
    }
    faces_.colors.push_back({ch[0], ch[1], ch[2], ch[3]});
    return Status::Ok();
  }

  const ReadInput& in_;
  const Layout& l_;
  const ReadOptions& options_;
  TriMesh& mesh_;
  Faces& faces_;
  Body body_;
  const bool ascii_;
  const uint64_t nv_;
  std::vector<double> values_;
};

// Polygons were stored as fans; ear clipping now that the positions are known
// gives the same number of triangles, so each polygon is redone in place.
void triangulate_polygons(TriMesh& mesh, const std::vector<uint32_t>& start) {
  std::vector<uint32_t> poly;
  std::vector<Tri> tris;
  for (size_t f = 0; f < start.size(); ++f) {
    const size_t begin = start[f];
    const size_t end = f + 1 < start.size() ? start[f + 1] : mesh.triangles.size();
    // A triangle, or a polygon that stays a fan.
    if (end - begin < 2 || end - begin + 2 > kEarClippingMaxCorners) continue;
    poly.assign({mesh.triangles[begin][0], mesh.triangles[begin][1]});
    for (size_t t = begin; t < end; ++t) poly.push_back(mesh.triangles[t][2]);
    tris.clear();
    triangulate_polygon(mesh.positions, poly, tris);
    if (tris.size() == end - begin) std::copy(tris.begin(), tris.end(), mesh.triangles.begin() + begin);
  }
}

// Labels and palette (docs/formats.md, PLY): a label property as stored (the
// colours name the palette), else one label per distinct colour, else label 0.
void assign_labels(const Header& h, const Layout& l, const Faces& faces, AttributedMesh& out) {
  TriMesh& mesh = out.mesh;
  auto end_of = [&](size_t f) {
    return f + 1 < faces.start.size() ? faces.start[f + 1] : mesh.triangles.size();
  };
  if (l.plabel >= 0) {
    for (const auto& c : h.comments) out.palette.entries.push_back(c);
    if (l.colors) {
      std::unordered_map<uint32_t, Rgba> first;
      for (size_t f = 0; f < faces.start.size(); ++f)
        if (faces.start[f] < end_of(f)) first.emplace(mesh.face_labels[faces.start[f]], faces.colors[f]);
      for (const auto& [label, c] : first)
        out.palette.entries.push_back({label, "label " + std::to_string(label), c});
    }
  } else if (l.colors) {
    ColorLabeler labeler(h.comments);
    for (size_t f = 0; f < faces.start.size(); ++f) {
      const uint32_t label = labeler.label_for(faces.colors[f]);
      std::fill(mesh.face_labels.begin() + faces.start[f], mesh.face_labels.begin() + end_of(f), label);
    }
    out.palette = labeler.take_palette();
  } else {
    out.palette.entries.push_back({0, "default", default_color(0)});
  }
  finish_palette(out);
}

}  // namespace

Result<AttributedMesh> read_ply(const ReadInput& in, const ReadOptions& options) {
  auto header = parse_header(in);
  if (!header) return header.error();
  auto layout = find_layout(in, *header);
  if (!layout) return layout.error();
  if (Status s = check_counts(in, *header, *layout, options); !s) return s.error();
  AttributedMesh out;
  Faces faces;
  ElementReader reader(in, *header, *layout, options, out.mesh, faces);
  if (Status s = reader.read(header->elements); !s) return s.error();
  triangulate_polygons(out.mesh, faces.start);
  assign_labels(*header, *layout, faces, out);
  return out;
}

namespace {

void put(std::string& s, const void* p, size_t n) { s.append(static_cast<const char*>(p), n); }

template <class T>
void put_le(std::string& s, T v) {
  unsigned char buf[sizeof(T)];
  std::memcpy(buf, &v, sizeof(T));
  if (!host_is_little_endian()) std::reverse(buf, buf + sizeof(T));
  put(s, buf, sizeof(T));
}

}  // namespace

std::string write_ply(const AttributedMesh& m, const WriteOptions& options) {
  const TriMesh& mesh = m.mesh;
  std::string s;
  s += "ply\nformat ";
  s += options.binary ? "binary_little_endian" : "ascii";
  s += " 1.0\ncomment written by volseg\n";
  for (const auto& e : m.palette.entries) s += "comment " + palette_comment(e) + "\n";
  s += "element vertex " + std::to_string(mesh.positions.size()) + "\n";
  s += "property double x\nproperty double y\nproperty double z\n";
  s += "element face " + std::to_string(mesh.triangles.size()) + "\n";
  s += "property list uchar int vertex_indices\nproperty uint label\n";
  s += "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n";
  s += "end_header\n";
  std::unordered_map<uint32_t, Rgba> color;
  for (const auto& e : m.palette.entries) color.emplace(e.label, e.color);
  char buf[128];
  if (options.binary) {
    s.reserve(s.size() + mesh.positions.size() * 24 + mesh.triangles.size() * 21);
    for (const auto& p : mesh.positions)
      for (double d : p) put_le(s, d);
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      s.push_back(3);
      for (uint32_t v : mesh.triangles[f]) put_le(s, static_cast<int32_t>(v));
      put_le(s, mesh.face_labels[f]);
      Rgba c = color[mesh.face_labels[f]];
      const unsigned char rgba[4] = {c.r, c.g, c.b, c.a};
      put(s, rgba, 4);
    }
  } else {
    for (const auto& p : mesh.positions) {
      std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g\n", p[0], p[1], p[2]);
      s += buf;
    }
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      const auto& t = mesh.triangles[f];
      Rgba c = color[mesh.face_labels[f]];
      std::snprintf(buf, sizeof buf, "3 %u %u %u %u %u %u %u %u\n", t[0], t[1], t[2],
                    mesh.face_labels[f], c.r, c.g, c.b, c.a);
      s += buf;
    }
  }
  return s;
}

}  // namespace volseg::detail
