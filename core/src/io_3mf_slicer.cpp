// 3MF from PrusaSlicer, Bambu Studio and OrcaSlicer (see detail/io_3mf_slicer.h
// and docs/formats.md, "Slicer paint"). The model parts are parsed with expat
// as they inflate; painted triangles are split into their leaves
// (detail/slicer_paint.h); each face's label is its extruder.
#include "detail/io_3mf_slicer.h"

#include <expat.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <set>

#include "detail/affine3.h"
#include "detail/slicer_paint.h"

namespace volseg::detail {
namespace {

constexpr const char* kPrusaModelConfig = "Metadata/Slic3r_PE_model.config";
constexpr const char* kPrusaConfig = "Metadata/Slic3r_PE.config";
constexpr const char* kBambuModelConfig = "Metadata/model_settings.config";
constexpr const char* kBambuProjectConfig = "Metadata/project_settings.config";

std::string_view local_name(const char* name) {
  std::string_view s(name);
  const size_t colon = s.rfind(':');
  return colon == std::string_view::npos ? s : s.substr(colon + 1);
}

const char* attribute(const char** atts, std::string_view name) {
  for (int i = 0; atts[i]; i += 2)
    if (name == atts[i]) return atts[i + 1];
  return nullptr;
}

// An attribute by local name (any prefix), e.g. "path" for "p:path".
const char* attribute_local(const char** atts, std::string_view name) {
  for (int i = 0; atts[i]; i += 2)
    if (local_name(atts[i]) == name) return atts[i + 1];
  return nullptr;
}

// Coordinates are float32 (as lib3mf reads them), widened exactly.
bool parse_coordinate(const char* s, double& out) {
  if (!s) return false;
  while (*s == ' ' || *s == '\t' || *s == '+') ++s;
  const char* end = s + std::strlen(s);
  float f = 0;
  auto r = std::from_chars(s, end, f);
  out = f;
  return r.ec == std::errc() && std::isfinite(f);
}

bool parse_uint(const char* s, uint64_t& out) {
  if (!s) return false;
  while (*s == ' ') ++s;
  const char* end = s + std::strlen(s);
  auto r = std::from_chars(s, end, out);
  return r.ec == std::errc() && r.ptr != s;
}

// "m00 m01 m02 m10 m11 m12 m20 m21 m22 m30 m31 m32" (3MF row vectors:
// x' = m00 x + m10 y + m20 z + m30).
bool parse_transform(const char* s, Affine& out) {
  double m[12];
  const char* p = s;
  const char* end = s + std::strlen(s);
  for (double& v : m) {
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r' || *p == '+')) ++p;
    auto r = std::from_chars(p, end, v);
    if (r.ec != std::errc() || !std::isfinite(v)) return false;
    p = r.ptr;
  }
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out[r][c] = m[c * 3 + r];
    out[r][3] = m[9 + r];
  }
  return true;
}

double unit_scale(std::string_view unit) {
  if (unit.empty() || unit == "millimeter") return 1.0;
  if (unit == "micron") return 0.001;
  if (unit == "centimeter") return 10.0;
  if (unit == "inch") return 25.4;
  if (unit == "foot") return 304.8;
  if (unit == "meter") return 1000.0;
  return 0;
}

bool is_model_part(std::string_view name) {
  return name.size() > 6 && name.substr(name.size() - 6) == ".model";
}

std::string normalize_path(std::string_view p) {
  if (!p.empty() && p.front() == '/') p.remove_prefix(1);
  std::string s(p);
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

struct Component {
  std::string path;  // normalized; empty: the same model part
  uint64_t id = 0;
  Affine transform = identity_affine();
};

struct ModelObject {
  std::string name;
  bool has_mesh = false;
  std::vector<Vec3> vertices;
  std::vector<Tri> triangles;
  std::string paint;                // the triangles' strings, concatenated
  bool painted = false;
  std::vector<uint32_t> paint_end;  // per triangle when painted
  std::vector<Component> components;

  std::string_view paint_of(size_t f) const {
    if (!painted) return {};
    const uint32_t b = f == 0 ? 0 : paint_end[f - 1];
    return std::string_view(paint).substr(b, paint_end[f] - b);
  }
};

struct BuildItem {
  Component target;
};

struct ModelPart {
  double scale = 1.0;
  std::map<uint64_t, ModelObject> objects;
  std::vector<BuildItem> build;
};

// Running totals across all model parts, against ReadOptions.
struct Budget {
  uint64_t vertices = 0, faces = 0;
};

// expat callbacks for one model part.
class ModelParser {
 public:
  ModelParser(ModelPart& part, Budget& budget, const ReadOptions& options, std::string where)
      : part_(part), budget_(budget), options_(options), where_(std::move(where)) {}

  Status parse(const ZipReader& zip, const ZipEntry& entry) {
    std::unique_ptr<XML_ParserStruct, decltype(&XML_ParserFree)> p(XML_ParserCreate(nullptr), &XML_ParserFree);
    if (!p) return make_error(ErrorCode::kInternal, "expat: cannot create a parser");
    parser_ = p.get();
    XML_SetUserData(parser_, this);
    XML_SetElementHandler(parser_, &ModelParser::on_start, &ModelParser::on_end);
    Status s = zip.stream(entry, [&](std::string_view chunk) { return feed(chunk, false); });
    if (s) s = feed({}, true);
    return s;
  }

 private:
  Status feed(std::string_view chunk, bool last) {
    if (XML_Parse(parser_, chunk.data(), static_cast<int>(chunk.size()), last) == XML_STATUS_OK) return Status::Ok();
    if (!status_) return status_;
    return make_error(ErrorCode::kParseError, where_ + ": line " + std::to_string(XML_GetCurrentLineNumber(parser_)) +
                                                  ": " + XML_ErrorString(XML_GetErrorCode(parser_)));
  }

  void fail(ErrorCode code, const std::string& what) {
    if (status_)
      status_ = make_error(code, where_ + ": line " + std::to_string(XML_GetCurrentLineNumber(parser_)) + ": " + what);
    XML_StopParser(parser_, XML_FALSE);
  }

  static void on_start(void* self, const char* name, const char** atts) {
    static_cast<ModelParser*>(self)->start(local_name(name), atts);
  }
  static void on_end(void* self, const char* name) { static_cast<ModelParser*>(self)->end(local_name(name)); }

  void start(std::string_view name, const char** atts) {
    if (!status_) return;
    if (name == "vertex" && object_) return vertex(atts);
    if (name == "triangle" && object_) return triangle(atts);
    if (name == "model") {
      const char* unit = attribute(atts, "unit");
      part_.scale = unit_scale(unit ? unit : "");
      if (part_.scale == 0) fail(ErrorCode::kParseError, std::string("unknown unit '") + unit + "'");
    } else if (name == "object") {
      uint64_t id = 0;
      if (!parse_uint(attribute(atts, "id"), id)) return fail(ErrorCode::kParseError, "an object without a valid id");
      object_ = &part_.objects[id];
      const char* n = attribute(atts, "name");
      object_->name = n ? n : "";
    } else if (name == "mesh" && object_) {
      object_->has_mesh = true;
    } else if ((name == "component" && object_) || (name == "item" && in_build_)) {
      Component c;
      if (!parse_uint(attribute(atts, "objectid"), c.id))
        return fail(ErrorCode::kParseError, std::string(name) + " without a valid objectid");
      if (const char* t = attribute(atts, "transform"); t && !parse_transform(t, c.transform))
        return fail(ErrorCode::kParseError, std::string(name) + " has a malformed transform '" + t + "'");
      if (const char* p = attribute_local(atts, "path")) c.path = normalize_path(p);
      if (name == "component") object_->components.push_back(std::move(c));
      else part_.build.push_back({std::move(c)});
    } else if (name == "build") {
      in_build_ = true;
    }
  }

  void end(std::string_view name) {
    if (name == "object") object_ = nullptr;
    else if (name == "build") in_build_ = false;
  }

  void vertex(const char** atts) {
    if (++budget_.vertices > options_.max_vertices)
      return fail(ErrorCode::kTooLarge, "more than " + std::to_string(options_.max_vertices) + " vertices");
    Vec3 v;
    if (!parse_coordinate(attribute(atts, "x"), v[0]) || !parse_coordinate(attribute(atts, "y"), v[1]) ||
        !parse_coordinate(attribute(atts, "z"), v[2]))
      return fail(ErrorCode::kParseError, "vertex " + std::to_string(object_->vertices.size()) +
                                              " has a missing or malformed coordinate");
    object_->vertices.push_back(v);
  }

  void triangle(const char** atts) {
    if (++budget_.faces > options_.max_faces)
      return fail(ErrorCode::kTooLarge, "more than " + std::to_string(options_.max_faces) + " triangles");
    const size_t f = object_->triangles.size();
    Tri t;
    const char* names[3] = {"v1", "v2", "v3"};
    for (int k = 0; k < 3; ++k) {
      uint64_t v = 0;
      if (!parse_uint(attribute(atts, names[k]), v))
        return fail(ErrorCode::kParseError, "triangle " + std::to_string(f) + " has a missing or malformed " + names[k]);
      if (v >= object_->vertices.size())
        return fail(ErrorCode::kIndexOutOfRange, "triangle " + std::to_string(f) + " refers to vertex " +
                                                     std::to_string(v) + " but the object has " +
                                                     std::to_string(object_->vertices.size()) + " vertices");
      t[k] = static_cast<uint32_t>(v);
    }
    object_->triangles.push_back(t);
    const char* paint = attribute(atts, "slic3rpe:mmu_segmentation");
    if (!paint) paint = attribute(atts, "paint_color");
    if (paint && *paint && !object_->painted) {
      object_->painted = true;
      object_->paint_end.assign(f, 0);  // the triangles before it have no paint
    }
    if (object_->painted) {
      if (paint) object_->paint.append(paint);
      if (object_->paint.size() > UINT32_MAX) return fail(ErrorCode::kTooLarge, "paint strings over 4 GiB");
      object_->paint_end.push_back(static_cast<uint32_t>(object_->paint.size()));
    }
  }

  ModelPart& part_;
  Budget& budget_;
  const ReadOptions& options_;
  std::string where_;
  XML_Parser parser_ = nullptr;
  Status status_;
  ModelObject* object_ = nullptr;
  bool in_build_ = false;
};

// Extruders assigned in a slicer's model config.
struct ExtruderMap {
  struct Range {
    uint64_t first = 0, last = 0;
    int extruder = 0;
  };
  std::map<uint64_t, int> object;                // object id -> extruder (0: unset)
  std::map<uint64_t, std::vector<Range>> volume;  // PrusaSlicer volumes: triangle ranges
  std::map<uint64_t, int> part;                  // Bambu parts: mesh object id -> extruder

  int extruder_of(uint64_t mesh_id, uint64_t top_id, size_t tri) const {
    if (auto it = volume.find(mesh_id); it != volume.end())
      for (const auto& r : it->second)
        if (tri >= r.first && tri <= r.last && r.extruder > 0) return r.extruder;
    if (auto it = part.find(mesh_id); it != part.end() && it->second > 0) return it->second;
    if (auto it = object.find(top_id); it != object.end() && it->second > 0) return it->second;
    return 1;
  }
};

class ConfigParser {
 public:
  explicit ConfigParser(ExtruderMap& map) : map_(map) {}
  Status parse(const ZipReader& zip, const ZipEntry& entry) {
    std::unique_ptr<XML_ParserStruct, decltype(&XML_ParserFree)> p(XML_ParserCreate(nullptr), &XML_ParserFree);
    XML_Parser parser = p.get();
    XML_SetUserData(parser, this);
    XML_SetElementHandler(
        parser, [](void* self, const char* n, const char** a) { static_cast<ConfigParser*>(self)->start(n, a); },
        [](void* self, const char* n) { static_cast<ConfigParser*>(self)->end(n); });
    Status s = zip.stream(entry, [&](std::string_view c) -> Status {
      if (XML_Parse(parser, c.data(), static_cast<int>(c.size()), false) == XML_STATUS_OK) return Status::Ok();
      return make_error(ErrorCode::kParseError, "'" + entry.name + "': line " +
                                                    std::to_string(XML_GetCurrentLineNumber(parser)) + ": " +
                                                    XML_ErrorString(XML_GetErrorCode(parser)));
    });
    if (s && XML_Parse(parser, nullptr, 0, true) != XML_STATUS_OK)
      s = make_error(ErrorCode::kParseError, "'" + entry.name + "': " + XML_ErrorString(XML_GetErrorCode(parser)));
    return s;
  }

 private:
  void start(std::string_view name, const char** atts) {
    uint64_t id = 0;
    if (name == "object" && parse_uint(attribute(atts, "id"), id)) {
      object_ = id;
      in_volume_ = in_part_ = false;
    } else if (name == "volume" && object_) {
      ExtruderMap::Range r;
      in_volume_ = parse_uint(attribute(atts, "firstid"), r.first) && parse_uint(attribute(atts, "lastid"), r.last);
      if (in_volume_) map_.volume[*object_].push_back(r);
    } else if (name == "part" && parse_uint(attribute(atts, "id"), id)) {
      part_ = id;
      in_part_ = true;
    } else if (name == "metadata" && object_) {
      const char* key = attribute(atts, "key");
      uint64_t e = 0;
      if (!key || std::string_view(key) != "extruder" || !parse_uint(attribute(atts, "value"), e) || e > 255) return;
      if (in_volume_) map_.volume[*object_].back().extruder = static_cast<int>(e);
      else if (in_part_) map_.part[part_] = static_cast<int>(e);
      else map_.object[*object_] = static_cast<int>(e);
    }
  }
  void end(std::string_view name) {
    if (name == "volume") in_volume_ = false;
    else if (name == "part") in_part_ = false;
    else if (name == "object") object_.reset();
  }

  ExtruderMap& map_;
  std::optional<uint64_t> object_;
  uint64_t part_ = 0;
  bool in_volume_ = false, in_part_ = false;
};

// PrusaSlicer's string vectors: `#FF8000;#DB5182` or `"PLA";"PETG"`.
std::vector<std::string> split_config_list(std::string_view v) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (size_t i = 0; i < v.size(); ++i) {
    const char c = v[i];
    if (c == '"') quoted = !quoted;
    else if (c == '\\' && quoted && i + 1 < v.size()) out.back() += v[++i];
    else if (c == ';' && !quoted) out.emplace_back();
    else out.back() += c;
  }
  return out;
}

bool parse_hex_color(std::string_view s, Rgba& out) {
  if (s.size() != 7 && s.size() != 9) return false;
  if (s[0] != '#') return false;
  unsigned v[4] = {0, 0, 0, 255};
  for (size_t i = 0; i + 1 < s.size(); i += 2) {
    auto r = std::from_chars(s.data() + 1 + i, s.data() + 3 + i, v[i / 2], 16);
    if (r.ec != std::errc() || r.ptr != s.data() + 3 + i) return false;
  }
  out = {static_cast<uint8_t>(v[0]), static_cast<uint8_t>(v[1]), static_cast<uint8_t>(v[2]), static_cast<uint8_t>(v[3])};
  return true;
}

// Per extruder (index 0 = extruder 1): what the project's config says.
struct Filaments {
  std::vector<std::string> names, extruder_colors, filament_colors;
  std::vector<PaletteEntry> volseg;  // our own comments: extruder k+1 -> label, name, colour

  PaletteEntry entry(uint32_t extruder) const {
    const size_t i = extruder - 1;
    if (i < volseg.size()) return volseg[i];
    PaletteEntry e{extruder, "label " + std::to_string(extruder), default_color(extruder)};
    if (i < names.size() && !names[i].empty())
      e.name = std::count(names.begin(), names.end(), names[i]) == 1
                   ? names[i]
                   : names[i] + " (extruder " + std::to_string(extruder) + ")";
    Rgba c;
    if (i < filament_colors.size() && parse_hex_color(filament_colors[i], c)) e.color = c;
    if (i < extruder_colors.size() && parse_hex_color(extruder_colors[i], c)) e.color = c;
    return e;
  }
};

void read_prusa_config(std::string_view text, Filaments& f) {
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.size() < 2 || line[0] != ';') continue;
    line.remove_prefix(line[1] == ' ' ? 2 : 1);
    PaletteEntry e;
    if (parse_palette_comment(line, e)) {
      f.volseg.push_back(e);
      continue;
    }
    const size_t eq = line.find(" = ");
    if (eq == std::string_view::npos) continue;
    const std::string_view key = line.substr(0, eq), value = line.substr(eq + 3);
    if (key == "extruder_colour") f.extruder_colors = split_config_list(value);
    else if (key == "filament_colour") f.filament_colors = split_config_list(value);
    else if (key == "filament_settings_id") f.names = split_config_list(value);
  }
}

void read_bambu_config(const std::string& text, Filaments& f) {
  auto j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return;
  auto list = [&](const char* key, std::vector<std::string>& out) {
    auto it = j.find(key);
    if (it == j.end() || !it->is_array()) return;
    for (const auto& v : *it) out.push_back(v.is_string() ? v.get<std::string>() : std::string());
  };
  list("filament_colour", f.filament_colors);
  list("filament_settings_id", f.names);
}

// Our comments name one label per extruder; a label value claimed twice (parts
// with different palettes) gets the smallest free value the second time.
void dedupe_labels(std::vector<PaletteEntry>& entries) {
  std::set<uint32_t> taken;
  std::vector<size_t> again;
  for (size_t i = 0; i < entries.size(); ++i)
    if (!taken.insert(entries[i].label).second) again.push_back(i);
  uint32_t next = 0;
  for (size_t i : again) {
    while (taken.count(next)) ++next;
    entries[i].label = next;
    taken.insert(next);
  }
}

struct Instance {
  const ModelObject* object;
  uint64_t mesh_id, top_id;
  Affine transform;
  double scale;
};

class SlicerReader {
 public:
  SlicerReader(const ZipReader& zip, const ReadInput& in, const ReadOptions& options)
      : zip_(zip), in_(in), options_(options) {}

  Result<std::vector<NamedMesh>> read() {
    std::string main = "3d/3dmodel.model";
    if (!zip_.find(main))
      for (const auto& e : zip_.entries())
        if (is_model_part(e.name)) {
          main = normalize_path(e.name);
          break;
        }
    auto root = part(main);
    if (!root) return root.error();
    const ModelPart* rp = *root;
    for (const auto& item : rp->build) {
      const std::string path = item.target.path.empty() ? main : item.target.path;
      if (Status s = walk(path, item.target.id, item.target.id, item.target.transform, 0); !s) return s.error();
    }
    if (Status s = read_configs(); !s) return s.error();
    return meshes();
  }

 private:
  Result<const ModelPart*> part(const std::string& path) {
    if (auto it = parts_.find(path); it != parts_.end()) return &it->second;
    const ZipEntry* e = zip_.find(path);
    if (!e) return io_error(ErrorCode::kParseError, in_.source, "the 3MF has no model part '/" + path + "'");
    ModelPart& p = parts_[path];
    ModelParser parser(p, budget_, options_, in_.source + ": '" + e->name + "'");
    if (Status s = parser.parse(zip_, *e); !s) return s.error();
    return &p;
  }

  Status walk(const std::string& path, uint64_t id, uint64_t top, const Affine& t, int depth) {
    if (depth > 32)
      return io_error(ErrorCode::kParseError, in_.source,
                      "components nested deeper than 32 levels (a cycle?) at object " + std::to_string(id));
    auto p = part(path);
    if (!p) return p.error();
    auto it = (*p)->objects.find(id);
    if (it == (*p)->objects.end())
      return io_error(ErrorCode::kParseError, in_.source,
                      "'/" + path + "' has no object " + std::to_string(id) + " (referred to by the build)");
    const ModelObject& o = it->second;
    if (o.has_mesh) instances_.push_back({&o, id, top, t, (*p)->scale});
    for (const auto& c : o.components)
      if (Status s = walk(c.path.empty() ? path : c.path, c.id, top, compose(t, c.transform), depth + 1); !s)
        return s;
    return Status::Ok();
  }

  Status read_configs() {
    for (const char* name : {kPrusaModelConfig, kBambuModelConfig})
      if (const ZipEntry* e = zip_.find(name)) {
        ConfigParser parser(extruders_);
        if (Status s = parser.parse(zip_, *e); !s)
          return io_error(s.error().code, in_.source, s.error().message);
      }
    if (const ZipEntry* e = zip_.find(kPrusaConfig)) {
      auto text = zip_.read(*e);
      if (!text) return text.error();
      read_prusa_config(*text, filaments_);
      dedupe_labels(filaments_.volseg);
    }
    if (const ZipEntry* e = zip_.find(kBambuProjectConfig)) {
      auto text = zip_.read(*e);
      if (!text) return text.error();
      read_bambu_config(*text, filaments_);
    }
    return Status::Ok();
  }

  Result<std::vector<NamedMesh>> meshes() {
    std::map<const ModelObject*, PaintedMesh> split;  // an object placed twice is split once
    std::map<uint32_t, PaletteEntry> used;             // extruder -> entry
    std::vector<NamedMesh> out;
    for (const auto& inst : instances_) {
      const ModelObject& o = *inst.object;
      auto sit = split.find(&o);
      if (sit == split.end()) {
        auto r = split_painted(o.vertices, o.triangles, [&](size_t f) { return o.paint_of(f); }, options_.max_faces);
        if (!r) return io_error(r.error().code, in_.source, "object '" + o.name + "': " + r.error().message);
        sit = split.emplace(&o, std::move(*r)).first;
      }
      const PaintedMesh& pm = sit->second;
      NamedMesh nm;
      nm.name = !o.name.empty() ? o.name : "object " + std::to_string(inst.mesh_id);
      TriMesh& m = nm.mesh.mesh;
      m.positions.reserve(pm.positions.size());
      for (const Vec3& p : pm.positions) m.positions.push_back(apply(inst.transform, inst.scale, p));
      m.triangles = pm.triangles;
      if (determinant(inst.transform) < 0)
        for (Tri& t : m.triangles) std::swap(t[1], t[2]);
      m.face_labels.resize(m.triangles.size());
      for (size_t f = 0; f < m.triangles.size(); ++f) {
        uint32_t e = pm.states[f];
        if (e == 0) e = static_cast<uint32_t>(extruders_.extruder_of(inst.mesh_id, inst.top_id, pm.source[f]));
        auto uit = used.find(e);
        if (uit == used.end()) uit = used.emplace(e, filaments_.entry(e)).first;
        m.face_labels[f] = uit->second.label;
      }
      out.push_back(std::move(nm));
    }
    Palette palette;
    for (const auto& [e, entry] : used) palette.entries.push_back(entry);
    std::sort(palette.entries.begin(), palette.entries.end(),
              [](const PaletteEntry& a, const PaletteEntry& b) { return a.label < b.label; });
    for (auto& nm : out) {
      nm.mesh.palette = palette;
      finish_palette(nm.mesh);
    }
    return out;
  }

  const ZipReader& zip_;
  const ReadInput& in_;
  const ReadOptions& options_;
  Budget budget_;
  std::map<std::string, ModelPart> parts_;
  std::vector<Instance> instances_;
  ExtruderMap extruders_;
  Filaments filaments_;
};

bool contains_paint(std::string_view s) {
  return s.find("mmu_segmentation") != std::string_view::npos || s.find("paint_color") != std::string_view::npos;
}

}  // namespace

Result<bool> is_slicer_3mf(const ZipReader& zip) {
  bool slicer = zip.find(kPrusaModelConfig) || zip.find(kBambuModelConfig);
  for (const auto& e : zip.entries()) {
    const bool model = is_model_part(e.name);
    std::string tail;  // the end of the previous chunk, for a name split across chunks
    Status s = zip.stream(e, [&](std::string_view chunk) {
      if (model && !slicer) {
        tail.append(chunk.substr(0, std::min<size_t>(chunk.size(), 32)));
        slicer = contains_paint(tail) || contains_paint(chunk);
        tail.assign(chunk.substr(chunk.size() - std::min<size_t>(chunk.size(), 32)));
      }
      return Status::Ok();
    });
    if (!s) return s.error();
  }
  return slicer;
}

Result<std::vector<NamedMesh>> read_slicer_3mf(const ZipReader& zip, const ReadInput& in,
                                               const ReadOptions& options) {
  SlicerReader reader(zip, in, options);
  return reader.read();
}

}  // namespace volseg::detail
