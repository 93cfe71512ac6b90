// OBJ + MTL: vertices and materials through tinyobjloader, faces parsed here.
//
// tinyobjloader resolves `usemtl` names only against materials loaded from an
// `mtllib`, and a name it cannot resolve gets material -1, so two unknown
// materials would merge. We therefore pre-scan the text for `mtllib` files and
// `usemtl` names and hand tinyobjloader, through a MaterialReader called from a
// synthetic first `mtllib` line, every MTL material; a name no MTL defines gets
// an index of its own past them. The pre-scan also bounds the work: line
// length, polygon size and the vertex and triangle counts are checked before
// anything is parsed, and every `v` statement is checked to hold three numbers
// (tinyobjloader reads a word that is none as 0). tinyobjloader sees only the
// `v` statements, through its callback API, so that the coordinates are its own
// parse (bit for bit what LoadObj gave before) and go straight into the
// reserved positions: no arrays of its own (4.26x a file of short `v` lines).
// Faces (tinyobjloader reads indices with atoi, which wraps) and `usemtl` are
// parsed, range-checked as written and triangulated here.
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <istream>
#include <optional>
#include <streambuf>
#include <map>
#include <set>
#include <unordered_map>

#include "detail/io_formats.h"

namespace volseg::detail {
namespace {

constexpr const char* kSyntheticMtl = "__volseg_usemtl_names__";
// No OBJ statement volseg reads needs more: 255 vertices of "v/vt/vn" with
// ten-digit indices are about 8.5 KB. A longer line is refused before
// anything is parsed (a 100 MB one-line face would otherwise cost gigabytes).
constexpr size_t kMaxLineBytes = 64 * 1024;
constexpr size_t kMaxPolygonVertices = 255;

struct Prescan {
  std::vector<std::string> mtllibs;  // in order of appearance, deduplicated
  // `usemtl` names, sorted and unique: views into the text (16 bytes a
  // statement at most, which is at least 7 bytes long: no copies, no nodes).
  std::vector<std::string_view> usemtl;
  uint64_t vertices = 0, triangles = 0;  // `v` statements; triangles the `f` statements make
};

// Splits a text into lines the way tinyobjloader's safeGetline does
// (\n, \r\n or \r), each cut at its first NUL as c_str() would.
template <class Fn>
void for_each_line(std::string_view text, Fn fn) {
  size_t pos = 0, line_no = 0;
  while (pos < text.size()) {
    size_t end = text.find_first_of("\r\n", pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    if (size_t z = line.find('\0'); z != std::string_view::npos) line = line.substr(0, z);
    ++line_no;
    if (!fn(line, line_no, end - pos)) return;
    pos = end + 1;
    if (end < text.size() && text[end] == '\r' && end + 1 < text.size() && text[end + 1] == '\n') ++pos;
  }
}

std::string_view skip_space(std::string_view s) {
  size_t b = s.find_first_not_of(" \t");
  return b == std::string_view::npos ? std::string_view{} : s.substr(b);
}

// `line` (leading space skipped) is the statement `word` followed by a space or
// tab, as tinyobjloader tests it.
bool is_statement(std::string_view line, std::string_view word) {
  return line.size() > word.size() && line.substr(0, word.size()) == word &&
         (line[word.size()] == ' ' || line[word.size()] == '\t');
}

// The whitespace-separated words of a face statement after its `f`.
template <class Fn>
void for_each_word(std::string_view rest, Fn fn) {
  size_t pos = 0;
  while (pos < rest.size()) {
    const size_t b = rest.find_first_not_of(" \t\r", pos);
    if (b == std::string_view::npos) return;
    const size_t e = std::min(rest.find_first_of(" \t\r", b), rest.size());
    fn(rest.substr(b, e - b));
    pos = e;
  }
}

// The name of a `usemtl` statement: tinyobjloader's, the first word after it.
std::string_view usemtl_name(std::string_view line) {
  const std::string_view rest = skip_space(line.substr(6));
  return rest.substr(0, std::min(rest.find_first_of(" \t\r"), rest.size()));
}

// A decimal number as tinyobjloader's parser reads one whole:
// [+-] (digits [. digits] | . digits) [(e|E) [+-] digits].
bool is_obj_number(std::string_view w) {
  size_t i = 0;
  auto digits = [&] {
    const size_t b = i;
    while (i < w.size() && std::isdigit(static_cast<unsigned char>(w[i]))) ++i;
    return i > b;
  };
  if (i < w.size() && (w[i] == '+' || w[i] == '-')) ++i;
  const bool whole = digits();
  bool fraction = false;
  if (i < w.size() && w[i] == '.') {
    ++i;
    fraction = digits();
  }
  if (!whole && !fraction) return false;
  if (i < w.size() && (w[i] == 'e' || w[i] == 'E')) {
    ++i;
    if (i < w.size() && (w[i] == '+' || w[i] == '-')) ++i;
    if (!digits()) return false;
  }
  return i == w.size();
}

// A number (is_obj_number) too large for a double. Only a word with an
// exponent or of 300 characters or more can be: the others are not parsed twice.
bool past_double(std::string_view w) {
  if (w.size() < 300 && w.find_first_of("eE") == std::string_view::npos) return false;
  const std::string copy(w);
  return std::isinf(std::strtod(copy.c_str(), nullptr));
}

// A `v` statement's first three words (after the `v`) must be numbers; more
// words (w, or a vertex colour) are tinyobjloader's and ignored.
std::optional<Error> vertex_words_error(std::string_view rest, size_t line_no, const ReadInput& in) {
  size_t n = 0;
  std::optional<Error> error;
  for_each_word(rest, [&](std::string_view word) {
    if (error || n++ >= 3) return;
    const char* wrong = !is_obj_number(word) ? "is not a number"
                        : past_double(word)  ? "is past the range of double"
                                             : nullptr;
    if (wrong)
      error = io_error(ErrorCode::kParseError, in.source,
                       "line " + std::to_string(line_no) + ": vertex coordinate " + std::to_string(n) + " '" +
                           std::string(word.substr(0, 32)) + "' " + wrong);
  });
  if (!error && n < 3)
    error = io_error(ErrorCode::kParseError, in.source,
                     "line " + std::to_string(line_no) + ": a vertex with " + std::to_string(n) +
                         " coordinates (x y z needed)");
  return error;
}

// One pass before anything is parsed: line lengths, polygon sizes and the
// vertex and triangle counts against the limits, plus the MTL names.
Result<Prescan> prescan(const ReadInput& in, const ReadOptions& options) {
  Prescan p;
  std::optional<Error> error;
  std::set<std::string> seen_libs;
  for_each_line(in.bytes, [&](std::string_view line, size_t no, size_t raw_length) {
    if (raw_length > kMaxLineBytes) {
      error = io_error(ErrorCode::kTooLarge, in.source,
                       "line " + std::to_string(no) + " has " + std::to_string(raw_length) +
                           " bytes, more than the " + std::to_string(kMaxLineBytes) +
                           " an OBJ line may have");
      return false;
    }
    line = skip_space(line);
    if (is_statement(line, "v")) {
      ++p.vertices;
      if (auto bad = vertex_words_error(line.substr(2), no, in)) {
        error = std::move(bad);
        return false;
      }
    } else if (is_statement(line, "f")) {
      size_t n = 0;
      for_each_word(line.substr(2), [&](std::string_view) { ++n; });
      if (n > kMaxPolygonVertices)
        error = io_error(ErrorCode::kTooLarge, in.source,
                         "line " + std::to_string(no) + ": a face with " + std::to_string(n) +
                             " vertices, more than the " + std::to_string(kMaxPolygonVertices) +
                             " a polygon may have");
      else if (n < 3)
        error = io_error(ErrorCode::kParseError, in.source,
                         "line " + std::to_string(no) + ": a face with " + std::to_string(n) +
                             " vertices (at least 3)");
      if (error) return false;
      p.triangles += n - 2;
    } else if (line.substr(0, 6) == "usemtl") {  // tinyobjloader: name = first word after it
      const std::string_view name = usemtl_name(line);
      if (p.usemtl.empty() || p.usemtl.back() != name) p.usemtl.push_back(name);
    } else if (line.size() > 6 && line.substr(0, 6) == "mtllib" && (line[6] == ' ' || line[6] == '\t')) {
      // tinyobjloader: file names split at spaces, '\' escapes a space
      std::string cur;
      std::string_view rest = line.substr(7);
      for (size_t i = 0; i <= rest.size(); ++i) {
        if (i == rest.size() || rest[i] == ' ') {
          if (!cur.empty() && seen_libs.insert(cur).second) p.mtllibs.push_back(cur);
          cur.clear();
        } else if (rest[i] == '\\' && i + 1 < rest.size() && rest[i + 1] == ' ') {
          cur += ' ';
          ++i;
        } else {
          cur += rest[i];
        }
      }
    }
    return true;
  });
  if (error) return *error;
  std::sort(p.usemtl.begin(), p.usemtl.end());
  p.usemtl.erase(std::unique(p.usemtl.begin(), p.usemtl.end()), p.usemtl.end());
  p.usemtl.shrink_to_fit();
  if (p.vertices > options.max_vertices)
    return io_error(ErrorCode::kTooLarge, in.source,
                    std::to_string(p.vertices) + " vertices, more than the limit " +
                        std::to_string(options.max_vertices));
  if (p.triangles > options.max_faces)
    return io_error(ErrorCode::kTooLarge, in.source,
                    "the faces make " + std::to_string(p.triangles) + " triangles, more than the limit " +
                        std::to_string(options.max_faces));
  return p;
}

// What tinyobjloader reads: a first line, then the text's `v` statements, every
// other statement blanked (volseg parses `f`, `usemtl` and `mtllib` itself and
// ignores the rest), line ends kept so that line numbers stay right. No copy of
// the text.
class StatementFilter : public std::streambuf {
 public:
  StatementFilter(std::string_view first_line, std::string_view text) : first_(first_line), text_(text) {}

 protected:
  int_type underflow() override {
    if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
    if (!first_served_) {
      first_served_ = true;
      return serve(first_.data(), first_.size());
    }
    while (pos_ < text_.size()) {
      const size_t start = pos_;
      size_t end = text_.find_first_of("\r\n", start);
      if (end == std::string_view::npos) end = text_.size();
      pos_ = end == text_.size() ? end : end + 1;
      if (end < text_.size() && text_[end] == '\r' && pos_ < text_.size() && text_[pos_] == '\n') ++pos_;
      std::string_view line = text_.substr(start, end - start);
      if (size_t z = line.find('\0'); z != std::string_view::npos) line = line.substr(0, z);
      line = skip_space(line);
      const size_t from = is_statement(line, "v") ? start : end;
      if (pos_ > from) return serve(text_.data() + from, pos_ - from);
    }
    return traits_type::eof();
  }

 private:
  int_type serve(const char* p, size_t n) {
    char* b = const_cast<char*>(p);  // a get area only: never written
    setg(b, b, b + n);
    return n ? traits_type::to_int_type(*b) : underflow();
  }

  std::string_view first_, text_;
  size_t pos_ = 0;
  bool first_served_ = false;
};

// The vertex index of one face word ("7", "-2", "7/1/3", "7//3") as written,
// resolved against `before` (vertices above this line, for relative indices)
// and `total`. No wrap-around, no saturation: a value outside the vertices is
// refused as written.
Result<uint32_t> face_index(std::string_view word, uint64_t before, uint64_t total, const ReadInput& in,
                            size_t line_no, size_t face) {
  const std::string_view written = word.substr(0, std::min(word.find('/'), word.size()));
  const std::string where = "line " + std::to_string(line_no) + ": face " + std::to_string(face);
  std::string_view digits = written;
  const bool relative = !digits.empty() && digits[0] == '-';
  if (!digits.empty() && (digits[0] == '-' || digits[0] == '+')) digits.remove_prefix(1);
  if (digits.empty() || digits.find_first_not_of("0123456789") != std::string_view::npos)
    return io_error(ErrorCode::kParseError, in.source,
                    where + ": '" + std::string(word) + "' is not a vertex index");
  uint64_t v = 0;
  bool huge = false;
  for (char c : digits) {
    if (v > (UINT64_MAX - 9) / 10) huge = true;
    else v = v * 10 + static_cast<uint64_t>(c - '0');
  }
  if (!huge && v == 0)
    return io_error(ErrorCode::kParseError, in.source,
                    where + ": vertex index " + std::string(written) +
                        "; OBJ indices start at 1 (negative ones count back from the last vertex)");
  if (relative) {
    if (huge || v > before)
      return io_error(ErrorCode::kIndexOutOfRange, in.source,
                      where + " refers to vertex " + std::string(written) + " (relative) but " +
                          std::to_string(before) + " vertices precede it");
    return static_cast<uint32_t>(before - v);
  }
  if (huge || v > total)
    return io_error(ErrorCode::kIndexOutOfRange, in.source,
                    where + " refers to vertex " + std::string(written) + " (1-based) but there are " +
                        std::to_string(total) + " vertices");
  return static_cast<uint32_t>(v - 1);
}

// The `f` statements into triangles, each with the material of the last
// `usemtl` before it (-1: none, or a name with no material).
template <class MaterialId>
Status read_faces(const ReadInput& in, const MaterialId& material_id, TriMesh& mesh,
                  std::vector<int>& face_material) {
  const uint64_t total = mesh.positions.size();
  uint64_t before = 0;
  size_t face = 0;
  int material = -1;
  std::optional<Error> error;
  std::vector<uint32_t> poly;
  for_each_line(in.bytes, [&](std::string_view line, size_t no, size_t) {
    line = skip_space(line);
    if (is_statement(line, "v")) {
      ++before;
    } else if (line.substr(0, 6) == "usemtl") {
      material = material_id(usemtl_name(line));
    } else if (is_statement(line, "f")) {
      poly.clear();
      for_each_word(line.substr(2), [&](std::string_view word) {
        if (error) return;
        auto v = face_index(word, before, total, in, no, face);
        if (!v) error = v.error();
        else poly.push_back(*v);
      });
      if (error) return false;
      triangulate_polygon(mesh.positions, poly, mesh.triangles);
      face_material.resize(mesh.triangles.size(), material);
      ++face;
    }
    return true;
  });
  if (error) return *error;
  return {};
}

// tinyobjloader counts our synthetic first line; its messages say "line N".
std::string shift_line_numbers(const std::string& msg, int by) {
  std::string out;
  size_t i = 0;
  while (i < msg.size()) {
    size_t p = msg.find("line", i);
    if (p == std::string::npos) break;
    size_t q = p + 4;
    while (q < msg.size() && (msg[q] == ' ' || msg[q] == ':')) ++q;
    size_t d = q;
    while (d < msg.size() && std::isdigit(static_cast<unsigned char>(msg[d]))) ++d;
    out.append(msg, i, q - i);
    if (d > q) out += std::to_string(std::stoll(msg.substr(q, d - q)) - by);
    i = d;
  }
  out.append(msg, i, std::string::npos);
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  for (char& c : out)
    if (c == '\n') c = ' ';
  return out;
}

class Materials : public tinyobj::MaterialReader {
 public:
  Materials(Prescan& scan, std::filesystem::path dir, uint64_t max_bytes)
      : scan_(scan), dir_(std::move(dir)), max_bytes_(max_bytes) {}

  // Called for each `mtllib` name; the synthetic first one loads everything.
  bool operator()(const std::string& mat_id, std::vector<tinyobj::material_t>* materials,
                  std::map<std::string, int>* map, std::string* warn, std::string*) override {
    if (mat_id != kSyntheticMtl) return true;  // loaded already
    if (!dir_.empty()) {
      for (const auto& lib : scan_.mtllibs) load(dir_ / lib, materials, map, warn);
    }
    // A name no MTL defines gets an index past the materials, its place in
    // the sorted names, and no material_t (1.8 KB each: a file of distinct
    // `usemtl` lines would cost 100x its size) nor a map node.
    mtl_ids_.insert(map->begin(), map->end());
    placeholders_ = std::move(scan_.usemtl);
    std::erase_if(placeholders_, [&](std::string_view n) { return mtl_ids_.count(n) != 0; });
    placeholders_.shrink_to_fit();
    first_placeholder_ = materials->size();
    materials_ = std::move(*materials);  // tinyobjloader's copy is not read again (no mtllib_cb)
    materials->clear();
    return true;
  }

  // The MTL materials, by index.
  const std::vector<tinyobj::material_t>& materials() const { return materials_; }

  // usemtl name -> material index (-1: none), every name of the text included.
  int id(std::string_view name) const {
    if (auto it = mtl_ids_.find(name); it != mtl_ids_.end()) return it->second;
    auto it = std::lower_bound(placeholders_.begin(), placeholders_.end(), name);
    if (it == placeholders_.end() || *it != name) return -1;
    return static_cast<int>(first_placeholder_ + static_cast<size_t>(it - placeholders_.begin()));
  }
  // The number of material indices: loaded materials, then the names no MTL defines.
  size_t num_ids() const { return first_placeholder_ + placeholders_.size(); }

  // The name of a material index past the loaded materials, else nullptr.
  const std::string_view* placeholder(int id) const {
    if (id < 0 || static_cast<size_t>(id) < first_placeholder_) return nullptr;
    const size_t i = static_cast<size_t>(id) - first_placeholder_;
    return i < placeholders_.size() ? &placeholders_[i] : nullptr;
  }
  const std::vector<std::string>& missing() const { return missing_; }

 private:
  void load(const std::filesystem::path& path, std::vector<tinyobj::material_t>* materials,
            std::map<std::string, int>* map, std::string* warn) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec) ||
        std::filesystem::file_size(path, ec) > max_bytes_) {
      missing_.push_back(path.string());
      return;
    }
    std::ifstream f(path, std::ios::binary);
    if (!f) {
      missing_.push_back(path.string());
      return;
    }
    std::vector<tinyobj::material_t> loaded;
    std::map<std::string, int> loaded_map;
    std::string w, e;
    tinyobj::LoadMtl(&loaded_map, &loaded, &f, &w, &e);
    if (warn) *warn += w;
    for (auto& m : loaded) {
      if (m.name.empty() || map->count(m.name)) continue;  // first definition wins
      map->emplace(m.name, static_cast<int>(materials->size()));
      materials->push_back(m);
    }
  }

  Prescan& scan_;
  std::filesystem::path dir_;
  uint64_t max_bytes_;
  std::vector<tinyobj::material_t> materials_;
  std::vector<std::string_view> placeholders_;  // names no MTL defines, sorted, by index - first_placeholder_
  size_t first_placeholder_ = 0;
  std::map<std::string, int, std::less<>> mtl_ids_;  // the MTL materials' names
  std::vector<std::string> missing_;
};

uint8_t channel(double v) {
  if (std::isnan(v)) return 0;
  return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

bool parse_u32(const std::string& s, uint32_t& out) {
  char* end = nullptr;
  errno = 0;
  unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  while (end && (*end == ' ' || *end == '\t' || *end == '\r')) ++end;
  if (errno || end == s.c_str() || (end && *end) || v > UINT32_MAX || s.find('-') != std::string::npos)
    return false;
  out = static_cast<uint32_t>(v);
  return true;
}

// The vertices, through tinyobjloader's callback reader (the materials
// through `reader`; the faces are read apart, read_faces).
Status read_vertices(const ReadInput& in, const Prescan& scan, Materials& reader, TriMesh& mesh) {
  const std::string first_line = std::string("mtllib ") + kSyntheticMtl + "\n";
  StatementFilter filter(first_line, in.bytes);
  std::istream stream(&filter);
  tinyobj::callback_t callback;
  callback.vertex_cb = [](void* positions, tinyobj::real_t x, tinyobj::real_t y, tinyobj::real_t z,
                          tinyobj::real_t) { static_cast<std::vector<Vec3>*>(positions)->push_back({x, y, z}); };
  std::string warn, err;
  bool ok = false;
  try {
    mesh.positions.reserve(scan.vertices);
    ok = tinyobj::LoadObjWithCallback(stream, callback, &mesh.positions, &reader, &warn, &err);
  } catch (const std::bad_alloc&) {
    return io_error(ErrorCode::kTooLarge, in.source, "out of memory while reading the vertices");
  } catch (const std::exception& e) {
    return io_error(ErrorCode::kParseError, in.source, std::string("tinyobjloader: ") + e.what());
  }
  if (!ok || !err.empty())
    return io_error(ErrorCode::kParseError, in.source, shift_line_numbers(err.empty() ? warn : err, 1));
  return Status::Ok();
}

// Labels: a material's `volseg_label` when it has one (our own MTL), else
// the smallest free value in order of first use; no material -> "default".
// Per material index + 1 (0: no material), 5 bytes each, no nodes. `order`:
// the materials used, in order of first use.
std::vector<uint32_t> material_labels(const std::vector<int>& order, const Materials& reader) {
  const std::vector<tinyobj::material_t>& materials = reader.materials();
  std::vector<uint32_t> label_of(reader.num_ids() + 1);
  std::vector<char> has_label(reader.num_ids() + 1, 0);
  std::set<uint32_t> taken;  // `volseg_label` values of the MTL materials used
  for (int id : order) {
    if (id < 0 || id >= static_cast<int>(materials.size())) continue;
    auto it = materials[id].unknown_parameter.find("volseg_label");
    uint32_t l;
    if (it != materials[id].unknown_parameter.end() && parse_u32(it->second, l) && taken.insert(l).second) {
      label_of[static_cast<size_t>(id + 1)] = l;
      has_label[static_cast<size_t>(id + 1)] = 1;
    }
  }
  uint32_t next = 0;
  for (int id : order) {
    if (has_label[static_cast<size_t>(id + 1)]) continue;
    while (taken.count(next)) ++next;
    label_of[static_cast<size_t>(id + 1)] = next++;
  }
  return label_of;
}

// Material `id`'s palette entry under label l: a placeholder's name, the
// MTL's name (or `volseg_name`) and diffuse colour, or "default".
PaletteEntry palette_entry(int id, uint32_t l, const Materials& reader) {
  if (const std::string_view* name = reader.placeholder(id)) return {l, std::string(*name), default_color(l)};
  const std::vector<tinyobj::material_t>& materials = reader.materials();
  if (id < 0 || id >= static_cast<int>(materials.size())) return {l, "default", default_color(l)};
  const auto& mat = materials[id];
  std::string name = mat.name;
  if (auto it = mat.unknown_parameter.find("volseg_name"); it != mat.unknown_parameter.end()) {
    name = it->second;
    while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
  }
  const Rgba c = {channel(mat.diffuse[0]), channel(mat.diffuse[1]), channel(mat.diffuse[2]),
                  channel(mat.dissolve)};
  return {l, name, c};
}

}  // namespace

Result<AttributedMesh> read_obj(const ReadInput& in, const ReadOptions& options) {
  auto scanned = prescan(in, options);
  if (!scanned) return scanned.error();
  Prescan& scan = scanned.value();
  Materials reader(scan, in.dir, options.max_bytes);
  AttributedMesh out;
  TriMesh& mesh = out.mesh;
  if (Status st = read_vertices(in, scan, reader, mesh); !st) return st.error();
  if (mesh.positions.empty() && scan.triangles == 0)
    return io_error(ErrorCode::kParseError, in.source, "no vertex or face statements: not an OBJ file");

  std::vector<int> face_material;  // per triangle
  mesh.triangles.reserve(scan.triangles);
  face_material.reserve(scan.triangles);
  auto material_id = [&](std::string_view name) { return reader.id(name); };
  if (Status st = read_faces(in, material_id, mesh, face_material); !st.ok()) return st.error();

  std::vector<int> order;  // the materials used, in order of first use
  std::vector<char> seen(reader.num_ids() + 1, 0);
  for (int id : face_material)
    if (!seen[static_cast<size_t>(id + 1)]++) order.push_back(id);
  const std::vector<uint32_t> label_of = material_labels(order, reader);
  for (int id : order) out.palette.entries.push_back(palette_entry(id, label_of[static_cast<size_t>(id + 1)], reader));
  mesh.face_labels.resize(face_material.size());
  for (size_t f = 0; f < face_material.size(); ++f)
    mesh.face_labels[f] = label_of[static_cast<size_t>(face_material[f] + 1)];
  finish_palette(out);
  return out;
}

namespace {

// usemtl takes one word: whitespace becomes '_', and names are made unique.
std::vector<std::string> material_names(const Palette& palette) {
  std::vector<std::string> names;
  std::set<std::string> used;
  for (const auto& e : palette.entries) {
    std::string n = e.name;
    for (char& c : n)
      if (std::isspace(static_cast<unsigned char>(c)) || c == '\0') c = '_';
    if (n.empty()) n = "label_" + std::to_string(e.label);
    if (used.count(n)) n += "_" + std::to_string(e.label);
    while (used.count(n)) n += "_";
    used.insert(n);
    names.push_back(n);
  }
  return names;
}

}  // namespace

std::string write_obj(const AttributedMesh& m, const std::string& mtl_name) {
  const TriMesh& mesh = m.mesh;
  std::string s = "# written by volseg (units mm)\n";
  if (!mtl_name.empty()) {
    std::string escaped;
    for (char c : mtl_name) {
      if (c == ' ') escaped += '\\';
      escaped += c;
    }
    s += "mtllib " + escaped + "\n";
  }
  char buf[128];
  for (const auto& p : mesh.positions) {
    std::snprintf(buf, sizeof buf, "v %.17g %.17g %.17g\n", p[0], p[1], p[2]);
    s += buf;
  }
  const auto names = material_names(m.palette);
  std::unordered_map<uint32_t, size_t> index;
  for (size_t i = 0; i < m.palette.entries.size(); ++i) index.emplace(m.palette.entries[i].label, i);
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    if (f == 0 || mesh.face_labels[f] != mesh.face_labels[f - 1])
      s += "usemtl " + names[index.at(mesh.face_labels[f])] + "\n";
    const auto& t = mesh.triangles[f];
    std::snprintf(buf, sizeof buf, "f %u %u %u\n", t[0] + 1, t[1] + 1, t[2] + 1);
    s += buf;
  }
  return s;
}

std::string write_mtl(const AttributedMesh& m) {
  std::string s = "# written by volseg; volseg_label/volseg_name keep label values and names\n";
  const auto names = material_names(m.palette);
  char buf[128];
  for (size_t i = 0; i < m.palette.entries.size(); ++i) {
    const auto& e = m.palette.entries[i];
    std::string name = e.name;
    for (char& c : name)
      if (c == '\n' || c == '\r') c = ' ';
    s += "\nnewmtl " + names[i] + "\n";
    std::snprintf(buf, sizeof buf, "Kd %.6g %.6g %.6g\nd %.6g\n", e.color.r / 255.0,
                  e.color.g / 255.0, e.color.b / 255.0, e.color.a / 255.0);
    s += buf;
    s += "volseg_label " + std::to_string(e.label) + "\n";
    s += "volseg_name " + name + "\n";
  }
  return s;
}

}  // namespace volseg::detail
