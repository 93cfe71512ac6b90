// OBJ + MTL through tinyobjloader: `usemtl` groups become labels.
//
// tinyobjloader resolves `usemtl` names only against materials loaded from an
// `mtllib`, and a name it cannot resolve gets material -1, so two unknown
// materials would merge. We therefore pre-scan the text for `mtllib` files and
// `usemtl` names and hand tinyobjloader, through a MaterialReader called from a
// synthetic first `mtllib` line, every MTL material plus a placeholder for each
// name no MTL defines. Polygons are triangulated here (not by tinyobjloader,
// which skips quads with bad indices silently) after every index is checked.
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

#include "detail/io_formats.h"

namespace volseg::detail {
namespace {

constexpr const char* kSyntheticMtl = "__volseg_usemtl_names__";

struct Prescan {
  std::vector<std::string> mtllibs;  // in order of appearance, deduplicated
  std::vector<std::string> usemtl;   // names, in order of first appearance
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
    if (!fn(line, line_no)) return;
    pos = end + 1;
    if (end < text.size() && text[end] == '\r' && end + 1 < text.size() && text[end + 1] == '\n') ++pos;
  }
}

std::string_view skip_space(std::string_view s) {
  size_t b = s.find_first_not_of(" \t");
  return b == std::string_view::npos ? std::string_view{} : s.substr(b);
}

Prescan prescan(std::string_view text) {
  Prescan p;
  std::set<std::string> seen_names, seen_libs;
  for_each_line(text, [&](std::string_view line, size_t) {
    line = skip_space(line);
    if (line.substr(0, 6) == "usemtl") {  // tinyobjloader: name = first word after it
      std::string_view rest = skip_space(line.substr(6));
      std::string name(rest.substr(0, std::min(rest.find_first_of(" \t\r"), rest.size())));
      if (seen_names.insert(name).second) p.usemtl.push_back(name);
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
  return p;
}

// Line number of the k-th `f` statement (for messages about face k).
size_t face_line(std::string_view text, size_t k) {
  size_t found = 0, result = 0;
  for_each_line(text, [&](std::string_view line, size_t no) {
    line = skip_space(line);
    if (line.size() >= 2 && line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      if (found++ == k) {
        result = no;
        return false;
      }
    }
    return true;
  });
  return result;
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
  Materials(const Prescan& scan, std::filesystem::path dir, uint64_t max_bytes)
      : scan_(scan), dir_(std::move(dir)), max_bytes_(max_bytes) {}

  // Called for each `mtllib` name; the synthetic first one loads everything.
  bool operator()(const std::string& mat_id, std::vector<tinyobj::material_t>* materials,
                  std::map<std::string, int>* map, std::string* warn, std::string*) override {
    if (mat_id != kSyntheticMtl) return true;  // loaded already
    if (!dir_.empty()) {
      for (const auto& lib : scan_.mtllibs) load(dir_ / lib, materials, map, warn);
    }
    for (const auto& name : scan_.usemtl) {
      if (map->count(name)) continue;
      tinyobj::material_t m{};
      m.name = name;
      m.dissolve = 1;
      map->emplace(name, static_cast<int>(materials->size()));
      materials->push_back(m);
      placeholders_.insert(name);
    }
    return true;
  }

  bool is_placeholder(const std::string& name) const { return placeholders_.count(name) > 0; }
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

  const Prescan& scan_;
  std::filesystem::path dir_;
  uint64_t max_bytes_;
  std::set<std::string> placeholders_;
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

}  // namespace

Result<AttributedMesh> read_obj(const ReadInput& in, const ReadOptions& options) {
  const Prescan scan = prescan(in.bytes);
  std::string text = std::string("mtllib ") + kSyntheticMtl + "\n";
  text.append(in.bytes.data(), in.bytes.size());
  std::istringstream stream(std::move(text));
  Materials reader(scan, in.dir, options.max_bytes);
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  bool ok = false;
  try {
    ok = tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &stream, &reader,
                          /*triangulate=*/false, /*default_vcols_fallback=*/false);
  } catch (const std::exception& e) {
    return io_error(ErrorCode::kParseError, in.source, std::string("tinyobjloader: ") + e.what());
  }
  if (!ok || !err.empty())
    return io_error(ErrorCode::kParseError, in.source, shift_line_numbers(err.empty() ? warn : err, 1));
  if (warn.find("Degenerated face") != std::string::npos)
    return io_error(ErrorCode::kParseError, in.source, "a face has fewer than 3 vertices");

  const uint64_t nv = attrib.vertices.size() / 3;
  if (nv > options.max_vertices)
    return io_error(ErrorCode::kTooLarge, in.source,
                    std::to_string(nv) + " vertices, more than the limit " +
                        std::to_string(options.max_vertices));
  size_t polygons = 0;
  for (const auto& s : shapes) polygons += s.mesh.num_face_vertices.size();
  if (nv == 0 && polygons == 0)
    return io_error(ErrorCode::kParseError, in.source, "no vertex or face statements: not an OBJ file");

  AttributedMesh out;
  TriMesh& mesh = out.mesh;
  mesh.positions.resize(nv);
  for (size_t i = 0; i < nv; ++i)
    mesh.positions[i] = {attrib.vertices[3 * i], attrib.vertices[3 * i + 1], attrib.vertices[3 * i + 2]};

  std::vector<int> face_material;  // per triangle
  std::vector<uint32_t> poly;
  size_t face = 0;
  for (const auto& s : shapes) {
    const auto& m = s.mesh;
    size_t total = 0;
    for (unsigned char n : m.num_face_vertices) total += n;
    if (total != m.indices.size() || m.material_ids.size() != m.num_face_vertices.size())
      return io_error(ErrorCode::kParseError, in.source,
                      "shape '" + s.name + "' has a polygon with more than 255 vertices "
                      "(tinyobjloader's limit)");
    size_t offset = 0;
    for (size_t f = 0; f < m.num_face_vertices.size(); ++f, ++face) {
      poly.clear();
      for (size_t k = 0; k < m.num_face_vertices[f]; ++k) {
        int v = m.indices[offset + k].vertex_index;
        if (v < 0 || static_cast<uint64_t>(v) >= nv)
          return io_error(ErrorCode::kIndexOutOfRange, in.source,
                          "line " + std::to_string(face_line(in.bytes, face)) + ": face " +
                              std::to_string(face) + " refers to vertex " +
                              std::to_string(static_cast<int64_t>(v) + 1) +
                              " (1-based) but there are " + std::to_string(nv) + " vertices");
        poly.push_back(static_cast<uint32_t>(v));
      }
      offset += m.num_face_vertices[f];
      triangulate_polygon(mesh.positions, poly, mesh.triangles);
      if (mesh.triangles.size() > options.max_faces)
        return io_error(ErrorCode::kTooLarge, in.source,
                        "more than " + std::to_string(options.max_faces) + " triangles");
      face_material.resize(mesh.triangles.size(), m.material_ids[f]);
    }
  }

  // Labels: a material's `volseg_label` when it has one (our own MTL), else
  // the smallest free value in order of first use; no material -> "default".
  std::vector<int> order;
  std::set<int> seen;
  for (int id : face_material)
    if (seen.insert(id).second) order.push_back(id);
  std::map<int, uint32_t> label_of;
  std::set<uint32_t> taken;
  for (int id : order) {
    if (id < 0 || id >= static_cast<int>(materials.size())) continue;
    auto it = materials[id].unknown_parameter.find("volseg_label");
    uint32_t l;
    if (it != materials[id].unknown_parameter.end() && parse_u32(it->second, l) && taken.insert(l).second)
      label_of[id] = l;
  }
  uint32_t next = 0;
  for (int id : order) {
    if (label_of.count(id)) continue;
    while (taken.count(next)) ++next;
    label_of[id] = next;
    taken.insert(next);
  }
  for (int id : order) {
    const uint32_t l = label_of[id];
    if (id < 0 || id >= static_cast<int>(materials.size())) {
      out.palette.entries.push_back({l, "default", default_color(l)});
      continue;
    }
    const auto& mat = materials[id];
    std::string name = mat.name;
    if (auto it = mat.unknown_parameter.find("volseg_name"); it != mat.unknown_parameter.end()) {
      name = it->second;
      while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
    }
    Rgba c = default_color(l);
    if (!reader.is_placeholder(mat.name))
      c = {channel(mat.diffuse[0]), channel(mat.diffuse[1]), channel(mat.diffuse[2]),
           channel(mat.dissolve)};
    out.palette.entries.push_back({l, name, c});
  }
  mesh.face_labels.resize(face_material.size());
  for (size_t f = 0; f < face_material.size(); ++f) mesh.face_labels[f] = label_of[face_material[f]];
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
