// Format dispatch, detection, size limits and the helpers the readers share.
#include "volseg/io.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <system_error>
#include <unordered_map>

#include "detail/io_formats.h"

namespace volseg {
namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool starts_with(std::string_view s, std::string_view prefix) {
  return s.size() >= prefix.size() && s.compare(0, prefix.size(), prefix) == 0;
}

// Whether `token` is an OFF keyword: [ST][C][N][4][n]OFF.
bool is_off_keyword(std::string_view token) {
  if (token.size() < 3 || token.substr(token.size() - 3) != "OFF") return false;
  std::string_view prefix = token.substr(0, token.size() - 3);
  if (starts_with(prefix, "ST")) prefix.remove_prefix(2);
  for (char c : {'C', 'N', '4', 'n'})
    if (!prefix.empty() && prefix.front() == c) prefix.remove_prefix(1);
  return prefix.empty();
}

// Whether the first statement of `head` is an OBJ statement.
bool looks_like_obj(std::string_view head) {
  static const char* kStatements[] = {"v",      "vn", "vt", "vp", "f", "l", "p", "o",
                                      "g",      "s",  "mtllib", "usemtl"};
  size_t pos = 0;
  while (pos < head.size()) {
    size_t end = head.find_first_of("\r\n", pos);
    if (end == std::string_view::npos) end = head.size();
    std::string_view line = head.substr(pos, end - pos);
    pos = end + 1;
    size_t b = line.find_first_not_of(" \t");
    if (b == std::string_view::npos) continue;
    line.remove_prefix(b);
    if (line[0] == '#') continue;
    size_t e = line.find_first_of(" \t");
    if (e == std::string_view::npos) return false;  // a statement has arguments
    std::string_view word = line.substr(0, e);
    for (const char* s : kStatements)
      if (word == s) return true;
    return false;
  }
  return false;
}

uint32_t read_le32(const char* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

Status check_writable(const AttributedMesh& m) {
  const TriMesh& t = m.mesh;
  if (t.face_labels.size() != t.triangles.size())
    return make_error(ErrorCode::kInvalidOption,
                      "mesh has " + std::to_string(t.triangles.size()) + " triangles but " +
                          std::to_string(t.face_labels.size()) + " face labels");
  if (t.positions.size() > UINT32_MAX || t.triangles.size() > UINT32_MAX)
    return make_error(ErrorCode::kTooLarge, "mesh has more than 2^32 vertices or faces");
  for (size_t f = 0; f < t.triangles.size(); ++f)
    for (uint32_t v : t.triangles[f])
      if (v >= t.positions.size())
        return make_error(ErrorCode::kIndexOutOfRange,
                          "face " + std::to_string(f) + " refers to vertex " + std::to_string(v) +
                              " but the mesh has " + std::to_string(t.positions.size()) +
                              " vertices");
  return Status::Ok();
}

// A copy whose palette has an entry for every used label, sorted by label.
AttributedMesh with_complete_palette(const AttributedMesh& m) {
  AttributedMesh out = m;
  complete_palette(out.mesh, out.palette);
  return out;
}

Status save_file(const std::filesystem::path& path, std::string_view bytes) {
  errno = 0;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out)
    return make_error(ErrorCode::kIoError, path.string() + ": cannot open for writing" +
                                               (errno ? std::string(": ") + std::strerror(errno) : std::string()));
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  // errno says why (ENOSPC: "No space left on device" when the disk is full).
  if (!out)
    return make_error(ErrorCode::kIoError, path.string() + ": write failed" +
                                               (errno ? std::string(": ") + std::strerror(errno) : std::string()));
  return Status::Ok();
}

// The union of a 3MF's objects; they already share one palette.
AttributedMesh merge(std::vector<NamedMesh>& parts) {
  AttributedMesh out;
  for (auto& p : parts) {
    const uint32_t base = static_cast<uint32_t>(out.mesh.positions.size());
    auto& src = p.mesh.mesh;
    out.mesh.positions.insert(out.mesh.positions.end(), src.positions.begin(),
                              src.positions.end());
    for (auto t : src.triangles) out.mesh.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    out.mesh.face_labels.insert(out.mesh.face_labels.end(), src.face_labels.begin(),
                                src.face_labels.end());
    out.palette.entries.insert(out.palette.entries.end(), p.mesh.palette.entries.begin(),
                               p.mesh.palette.entries.end());
  }
  detail::finish_palette(out);
  return out;
}

Result<AttributedMesh> read_bytes(const detail::ReadInput& in, MeshFormat format,
                                  const ReadOptions& options) {
  if (in.bytes.size() > options.max_bytes)
    return detail::io_error(ErrorCode::kTooLarge, in.source,
                            std::to_string(in.bytes.size()) + " bytes, more than the limit " +
                                std::to_string(options.max_bytes));
  if (format == MeshFormat::kUnknown) format = sniff_format(in.bytes, in.bytes.size());
  Result<AttributedMesh> r = make_error(ErrorCode::kInternal, "unreachable");
  switch (format) {
    case MeshFormat::kObj: r = detail::read_obj(in, options); break;
    case MeshFormat::kPly: r = detail::read_ply(in, options); break;
    case MeshFormat::kOff: r = detail::read_off(in, options); break;
    case MeshFormat::kStl: r = detail::read_stl(in, options); break;
    case MeshFormat::kDraco: r = detail::read_draco(in, options); break;
    case MeshFormat::k3mf: {
      auto parts = detail::read_3mf(in, options);
      if (!parts) return parts.error();
      r = merge(*parts);
      break;
    }
    case MeshFormat::kUnknown:
      return detail::io_error(ErrorCode::kUnknownFormat, in.source,
                              "format not recognised from the extension or the first bytes");
  }
  if (!r) return r;
  if (r->mesh.triangles.empty())
    return detail::io_error(ErrorCode::kNoFaces, in.source, "the file contains no triangles");
  return r;
}

}  // namespace

const char* format_name(MeshFormat format) {
  switch (format) {
    case MeshFormat::kObj: return "obj";
    case MeshFormat::kPly: return "ply";
    case MeshFormat::kOff: return "off";
    case MeshFormat::kStl: return "stl";
    case MeshFormat::k3mf: return "3mf";
    case MeshFormat::kDraco: return "drc";
    case MeshFormat::kUnknown: break;
  }
  return "unknown";
}

MeshFormat parse_format(std::string_view name) {
  std::string n = lower(name);
  if (n == "obj") return MeshFormat::kObj;
  if (n == "ply") return MeshFormat::kPly;
  if (n == "off") return MeshFormat::kOff;
  if (n == "stl") return MeshFormat::kStl;
  if (n == "3mf") return MeshFormat::k3mf;
  if (n == "drc" || n == "draco") return MeshFormat::kDraco;
  return MeshFormat::kUnknown;
}

MeshFormat format_from_path(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  if (ext.size() < 2) return MeshFormat::kUnknown;
  return parse_format(std::string_view(ext).substr(1));
}

MeshFormat sniff_format(std::string_view head, uint64_t total_size) {
  if (starts_with(head, "DRACO")) return MeshFormat::kDraco;
  if (starts_with(head, std::string_view("PK\x03\x04", 4))) return MeshFormat::k3mf;
  if (starts_with(head, "ply\n") || starts_with(head, "ply\r")) return MeshFormat::kPly;
  // Binary STL has no magic; its size is exactly 84 + 50·n.
  if (total_size >= 84 && head.size() >= 84 &&
      84 + 50 * static_cast<uint64_t>(read_le32(head.data() + 80)) == total_size)
    return MeshFormat::kStl;
  size_t b = head.find_first_not_of(" \t\r\n");
  if (b == std::string_view::npos) return MeshFormat::kUnknown;
  std::string_view rest = head.substr(b);
  std::string_view token = rest.substr(0, std::min(rest.find_first_of(" \t\r\n#"), rest.size()));
  if (is_off_keyword(token)) return MeshFormat::kOff;
  if (token == "solid") return MeshFormat::kStl;
  if (looks_like_obj(head)) return MeshFormat::kObj;
  return MeshFormat::kUnknown;
}

Result<AttributedMesh> read_mesh(const std::filesystem::path& path, const ReadOptions& options) {
  auto bytes = read_file_bytes(path, options.max_bytes);
  if (!bytes) return bytes.error();
  MeshFormat format = options.format;
  if (format == MeshFormat::kUnknown) format = format_from_path(path);
  detail::ReadInput in{*bytes, path.string(), path.parent_path()};
  if (in.dir.empty()) in.dir = ".";
  return read_bytes(in, format, options);
}

Result<std::string> read_file_bytes(const std::filesystem::path& path, uint64_t max_bytes) {
  std::error_code ec;
  auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status))
    return make_error(ErrorCode::kIoError, path.string() + ": no such file");
  if (!std::filesystem::is_regular_file(status))
    return make_error(ErrorCode::kIoError, path.string() + ": not a regular file");
  uint64_t size = std::filesystem::file_size(path, ec);
  if (ec) return make_error(ErrorCode::kIoError, path.string() + ": cannot stat: " + ec.message());
  if (size > max_bytes)
    return make_error(ErrorCode::kTooLarge, path.string() + ": " + std::to_string(size) +
                                                " bytes, more than the limit " +
                                                std::to_string(max_bytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(ErrorCode::kIoError, path.string() + ": cannot open for reading");
  std::string bytes(size, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<uint64_t>(in.gcount()) != size)
    return make_error(ErrorCode::kIoError, path.string() + ": read " +
                                               std::to_string(in.gcount()) + " of " +
                                               std::to_string(size) + " bytes");
  return bytes;
}

Result<AttributedMesh> read_mesh_from_memory(std::string_view bytes, MeshFormat format,
                                             const ReadOptions& options) {
  detail::ReadInput in{bytes, "<memory>", {}};
  return read_bytes(in, format, options);
}

Result<std::vector<NamedMesh>> read_3mf_objects(const std::filesystem::path& path,
                                                const ReadOptions& options) {
  auto bytes = read_file_bytes(path, options.max_bytes);
  if (!bytes) return bytes.error();
  return detail::read_3mf(detail::ReadInput{*bytes, path.string(), path.parent_path()}, options);
}

Result<std::string> write_mesh_to_memory(const AttributedMesh& mesh, MeshFormat format,
                                         const WriteOptions& options) {
  if (Status s = check_writable(mesh); !s) return s.error();
  AttributedMesh m = with_complete_palette(mesh);
  switch (format) {
    case MeshFormat::kObj: return detail::write_obj(m, "");
    case MeshFormat::kPly: return detail::write_ply(m, options);
    case MeshFormat::kOff: return detail::write_off(m);
    case MeshFormat::kStl: return detail::write_stl(m, options);
    case MeshFormat::k3mf: return detail::write_3mf({NamedPart{"mesh", &m}});
    case MeshFormat::kDraco: return detail::write_draco(m, options);
    case MeshFormat::kUnknown: break;
  }
  return make_error(ErrorCode::kUnknownFormat, "no output format given");
}

Status write_mesh(const std::filesystem::path& path, const AttributedMesh& mesh, MeshFormat format,
                  const WriteOptions& options) {
  if (format == MeshFormat::kUnknown) format = format_from_path(path);
  if (format == MeshFormat::kUnknown)
    return make_error(ErrorCode::kUnknownFormat,
                      path.string() + ": output format not recognised from the extension");
  if (format == MeshFormat::kObj) {
    if (Status s = check_writable(mesh); !s) return s;
    AttributedMesh m = with_complete_palette(mesh);
    std::filesystem::path mtl = path;
    mtl.replace_extension(".mtl");
    if (Status s = save_file(path, detail::write_obj(m, mtl.filename().string())); !s) return s;
    return save_file(mtl, detail::write_mtl(m));
  }
  auto bytes = write_mesh_to_memory(mesh, format, options);
  if (!bytes) return bytes.error();
  return save_file(path, *bytes);
}

Status write_3mf_objects(const std::filesystem::path& path, const std::vector<NamedPart>& parts) {
  std::vector<AttributedMesh> copies;
  copies.reserve(parts.size());
  for (size_t i = 0; i < parts.size(); ++i) {
    if (!parts[i].mesh)
      return make_error(ErrorCode::kInvalidOption, "part " + std::to_string(i) + " has no mesh");
    if (Status s = check_writable(*parts[i].mesh); !s)
      return make_error(s.error().code, "part " + std::to_string(i) + " (" + parts[i].name +
                                            "): " + s.error().message);
    copies.push_back(with_complete_palette(*parts[i].mesh));
  }
  std::vector<NamedPart> named;
  for (size_t i = 0; i < parts.size(); ++i) named.push_back({parts[i].name, &copies[i]});
  auto bytes = detail::write_3mf(named);
  if (!bytes) return bytes.error();
  return save_file(path, *bytes);
}

namespace detail {

Error io_error(ErrorCode code, const std::string& source, const std::string& what) {
  return make_error(code, source + ": " + what);
}

std::string exact_number(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

Status check_count(const std::string& source, const char* what, uint64_t count, uint64_t limit,
                   uint64_t available, uint64_t min_bytes_each) {
  if (count > limit)
    return io_error(ErrorCode::kTooLarge, source,
                    "header declares " + std::to_string(count) + " " + what +
                        ", more than the limit " + std::to_string(limit));
  if (min_bytes_each > 0 && count > available / min_bytes_each)
    return io_error(ErrorCode::kParseError, source,
                    "header declares " + std::to_string(count) + " " + what + " but only " +
                        std::to_string(available) + " bytes follow (each needs at least " +
                        std::to_string(min_bytes_each) + ")");
  return Status::Ok();
}

void triangulate_polygon(const std::vector<Vec3>& positions, const std::vector<uint32_t>& poly,
                         std::vector<Tri>& out) {
  const size_t n = poly.size();
  if (n < 3) return;
  auto fan = [&](const std::vector<uint32_t>& p) {
    for (size_t i = 1; i + 1 < p.size(); ++i) out.push_back({p[0], p[i], p[i + 1]});
  };
  if (n == 3 || n > kEarClippingMaxCorners) return fan(poly);
  // Newell normal: the polygon's best-fit plane and its winding.
  Vec3 nrm{0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    const Vec3& a = positions[poly[i]];
    const Vec3& b = positions[poly[(i + 1) % n]];
    nrm[0] += (a[1] - b[1]) * (a[2] + b[2]);
    nrm[1] += (a[2] - b[2]) * (a[0] + b[0]);
    nrm[2] += (a[0] - b[0]) * (a[1] + b[1]);
  }
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (std::fabs(nrm[k]) > std::fabs(nrm[axis])) axis = k;
  if (!(std::fabs(nrm[axis]) > 0) || !std::isfinite(nrm[axis])) return fan(poly);
  // Project dropping `axis`, in the cyclic order that keeps +axis counter-clockwise.
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const double flip = nrm[axis] < 0 ? -1.0 : 1.0;
  std::vector<std::array<double, 2>> p2(n);
  for (size_t i = 0; i < n; ++i) p2[i] = {flip * positions[poly[i]][u], positions[poly[i]][v]};
  auto cross = [&](size_t a, size_t b, size_t c) {
    return (p2[b][0] - p2[a][0]) * (p2[c][1] - p2[a][1]) -
           (p2[b][1] - p2[a][1]) * (p2[c][0] - p2[a][0]);
  };
  std::vector<size_t> ring(n);
  for (size_t i = 0; i < n; ++i) ring[i] = i;
  while (ring.size() > 3) {
    bool clipped = false;
    const size_t m = ring.size();
    for (size_t i = 0; i < m; ++i) {
      size_t a = ring[(i + m - 1) % m], b = ring[i], c = ring[(i + 1) % m];
      if (cross(a, b, c) <= 0) continue;  // reflex or flat corner
      bool empty = true;
      for (size_t j = 0; j < m && empty; ++j) {
        size_t q = ring[j];
        if (q == a || q == b || q == c) continue;
        if (cross(a, b, q) >= 0 && cross(b, c, q) >= 0 && cross(c, a, q) >= 0) empty = false;
      }
      if (!empty) continue;
      out.push_back({poly[a], poly[b], poly[c]});
      ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(i));
      clipped = true;
      break;
    }
    if (!clipped) break;  // self-intersecting or degenerate: fan what is left
  }
  std::vector<uint32_t> rest;
  for (size_t i : ring) rest.push_back(poly[i]);
  fan(rest);
}

namespace {

// used_labels(mesh), without its sorted copy of every face's label when each
// label is one of `index` (sorted (label, entry) pairs): a flag an entry.
std::vector<uint32_t> labels_used(const TriMesh& mesh,
                                  const std::vector<std::pair<uint32_t, uint32_t>>& index) {
  std::vector<char> flag(index.size(), 0);
  bool have_last = false;
  uint32_t last = 0;
  for (uint32_t l : mesh.face_labels) {
    if (have_last && l == last) continue;
    auto it = std::lower_bound(index.begin(), index.end(), std::pair<uint32_t, uint32_t>{l, 0});
    if (it == index.end() || it->first != l) return used_labels(mesh);  // a label with no entry
    flag[static_cast<size_t>(it - index.begin())] = 1;
    have_last = true;
    last = l;
  }
  std::vector<uint32_t> used;
  for (size_t i = 0; i < index.size(); ++i)
    if (flag[i]) used.push_back(index[i].first);
  return used;
}

}  // namespace

void finish_palette(AttributedMesh& mesh) {
  // (label, index) sorted: the first entry of a label wins. 8 bytes an entry,
  // not a hash node: an OBJ may hold a label per face.
  auto& entries = mesh.palette.entries;
  std::vector<std::pair<uint32_t, uint32_t>> index(entries.size());
  for (size_t i = 0; i < entries.size(); ++i) index[i] = {entries[i].label, static_cast<uint32_t>(i)};
  std::sort(index.begin(), index.end());
  Palette out;
  const std::vector<uint32_t> used = labels_used(mesh.mesh, index);
  out.entries.reserve(used.size());
  auto it = index.begin();
  for (uint32_t l : used) {
    while (it != index.end() && it->first < l) ++it;
    if (it != index.end() && it->first == l) out.entries.push_back(std::move(entries[it->second]));
    else out.entries.push_back({l, "label " + std::to_string(l), default_color(l)});
  }
  mesh.palette = std::move(out);
}

std::string palette_comment(const PaletteEntry& e) {
  std::string name = e.name;
  for (char& c : name)
    if (c == '\n' || c == '\r') c = ' ';
  return "volseg_label " + std::to_string(e.label) + " " + to_hex(e.color) + " " + name;
}

bool parse_palette_comment(std::string_view text, PaletteEntry& out) {
  size_t b = text.find_first_not_of(" \t");
  if (b == std::string_view::npos) return false;
  text.remove_prefix(b);
  if (!starts_with(text, "volseg_label ")) return false;
  text.remove_prefix(13);
  unsigned long long label = 0;
  unsigned r, g, bl, a;
  int consumed = 0;
  std::string s(text);
  if (std::sscanf(s.c_str(), "%llu #%2x%2x%2x%2x%n", &label, &r, &g, &bl, &a, &consumed) != 5 ||
      label > UINT32_MAX)
    return false;
  std::string name = s.substr(static_cast<size_t>(consumed));
  if (!name.empty() && name[0] == ' ') name.erase(0, 1);
  while (!name.empty() && (name.back() == '\r' || name.back() == '\n')) name.pop_back();
  out.label = static_cast<uint32_t>(label);
  out.color = {static_cast<uint8_t>(r), static_cast<uint8_t>(g), static_cast<uint8_t>(bl),
               static_cast<uint8_t>(a)};
  out.name = name;
  return true;
}

ColorLabeler::ColorLabeler(const std::vector<PaletteEntry>& known) {
  for (const auto& e : known) {
    known_.emplace(to_hex(e.color), e);
    reserved_.insert(e.label);
  }
}

uint32_t ColorLabeler::label_for(Rgba c) {
  const uint32_t packed = (uint32_t{c.r} << 24) | (uint32_t{c.g} << 16) | (uint32_t{c.b} << 8) | c.a;
  if (auto it = by_rgba_.find(packed); it != by_rgba_.end()) return it->second;
  const std::string key = to_hex(c);
  uint32_t label;
  if (auto k = known_.find(key); k != known_.end()) {
    palette_.entries.push_back(k->second);  // finish_palette keeps the first per label
    label_of_.emplace(key, k->second.label);
    label = k->second.label;
  } else {
    label = label_for_key(key, key, c);
  }
  by_rgba_.emplace(packed, label);
  return label;
}

uint32_t ColorLabeler::label_for_key(const std::string& key, const std::string& name, Rgba c) {
  if (auto it = label_of_.find(key); it != label_of_.end()) return it->second;
  while (reserved_.count(next_)) ++next_;
  const uint32_t label = next_;
  reserved_.insert(label);
  palette_.entries.push_back({label, name, c});
  label_of_.emplace(key, label);
  return label;
}

Palette ColorLabeler::take_palette() { return std::move(palette_); }

bool host_is_little_endian() {
  const uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

}  // namespace detail
}  // namespace volseg
