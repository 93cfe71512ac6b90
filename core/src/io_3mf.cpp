// 3MF reading. Slicer projects (paint, extruders) go to io_3mf_slicer.cpp;
// other files through lib3mf 1.8.1's C interface (NMR::lib3mf_*). Writing is
// io_3mf_write.cpp.
//
// Reading with lib3mf: every build item (its transform applied; components objects are
// followed with their transforms), coordinates converted to mm. Each
// triangle's property decides its label: a basematerial (group, index), a
// colorgroup colour (the first corner's), else the object's default property,
// else "default". Labels: basematerials first, label = offset of the group
// (referenced groups in resource-id order) + material index, so a file we
// wrote from a palette 0..n-1 reads back with the same labels; then colours
// in order of first use; then "default".
#include <Model/COM/NMR_DLLInterfaces.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <tuple>

#include "detail/affine3.h"
#include "detail/io_3mf_slicer.h"
#include "detail/io_formats.h"
#include "detail/zip_archive.h"

namespace volseg::detail {
namespace {

using Handle = NMR::PLib3MFBase*;

// Releases a lib3mf object when it goes out of scope.
struct Ref {
  Handle p = nullptr;
  Ref() = default;
  Ref(const Ref&) = delete;
  Ref& operator=(const Ref&) = delete;
  ~Ref() {
    if (p) NMR::lib3mf_release(p);
  }
  Handle* out() { return &p; }
};

std::string last_error(Handle h, HRESULT r) {
  DWORD code = 0;
  LPCSTR msg = nullptr;
  std::string s;
  if (h && NMR::lib3mf_getlasterror(h, &code, &msg) == LIB3MF_OK && msg) s = msg;
  char buf[32];
  std::snprintf(buf, sizeof buf, "0x%08x", static_cast<unsigned>(code ? code : static_cast<DWORD>(r)));
  return (s.empty() ? std::string("lib3mf error") : s) + " (" + buf + ")";
}

Affine from_lib3mf(const NMR::MODELTRANSFORM& t) {
  Affine a;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) a[r][c] = t.m_fFields[r][c];
  return a;
}

std::string object_name(Handle obj) {
  ULONG needed = 0;
  if (NMR::lib3mf_object_getnameutf8(obj, nullptr, 0, &needed) != LIB3MF_OK || needed == 0) return {};
  std::string s(needed + 1, '\0');
  if (NMR::lib3mf_object_getnameutf8(obj, s.data(), needed + 1, &needed) != LIB3MF_OK) return {};
  s.resize(std::strlen(s.c_str()));
  return s;
}

// What decides a triangle's label.
struct Key {
  enum Kind { kMaterial, kColor, kDefault } kind = kDefault;
  DWORD group = 0, index = 0;
  Rgba color;
  bool operator<(const Key& o) const {
    auto t = [](const Key& k) {
      return std::make_tuple(int(k.kind), k.group, k.index, k.color.r, k.color.g, k.color.b, k.color.a);
    };
    return t(*this) < t(o);
  }
};

Rgba to_rgba(const NMR::MODELMESHCOLOR_SRGB& c) { return {c.m_Red, c.m_Green, c.m_Blue, c.m_Alpha}; }

struct Part {
  std::string name;
  TriMesh mesh;
  std::vector<Key> keys;  // per triangle
};

class Reader {
 public:
  Reader(const ReadInput& in, const ReadOptions& options, Handle model, double scale)
      : in_(in), options_(options), model_(model), scale_(scale) {}

  Status add_object(DWORD id, const Affine& transform, int depth) {
    if (depth > 32)
      return io_error(ErrorCode::kParseError, in_.source,
                      "components nested deeper than 32 levels (a cycle?) at object " + std::to_string(id));
    Ref mesh;
    if (NMR::lib3mf_model_getmeshobjectbyid(model_, id, mesh.out()) == LIB3MF_OK && mesh.p)
      return add_mesh(mesh.p, id, transform);
    Ref comp;
    if (NMR::lib3mf_model_getcomponentsobjectbyid(model_, id, comp.out()) != LIB3MF_OK || !comp.p)
      return io_error(ErrorCode::kParseError, in_.source,
                      "build refers to object " + std::to_string(id) + ", which is neither a mesh nor components");
    DWORD n = 0;
    if (HRESULT r = NMR::lib3mf_componentsobject_getcomponentcount(comp.p, &n); r != LIB3MF_OK)
      return io_error(ErrorCode::kParseError, in_.source, last_error(comp.p, r));
    for (DWORD i = 0; i < n; ++i) {
      Ref c;
      DWORD child = 0;
      BOOL has = false;
      NMR::MODELTRANSFORM t;
      if (HRESULT r = NMR::lib3mf_componentsobject_getcomponent(comp.p, i, c.out()); r != LIB3MF_OK)
        return io_error(ErrorCode::kParseError, in_.source, last_error(comp.p, r));
      if (HRESULT r = NMR::lib3mf_component_getobjectresourceid(c.p, &child); r != LIB3MF_OK)
        return io_error(ErrorCode::kParseError, in_.source, last_error(c.p, r));
      Affine local = identity_affine();
      if (NMR::lib3mf_component_hastransform(c.p, &has) == LIB3MF_OK && has &&
          NMR::lib3mf_component_gettransform(c.p, &t) == LIB3MF_OK)
        local = from_lib3mf(t);
      if (Status s = add_object(child, compose(transform, local), depth + 1); !s) return s;
    }
    return Status::Ok();
  }

  std::vector<Part>& parts() { return parts_; }

  Status material_info(DWORD group, DWORD index, std::string& name, Rgba& color) {
    Ref bm;
    if (HRESULT r = NMR::lib3mf_model_getbasematerialbyid(model_, group, bm.out()); r != LIB3MF_OK || !bm.p)
      return io_error(ErrorCode::kParseError, in_.source,
                      "a triangle refers to basematerials group " + std::to_string(group) + ", which does not exist");
    ULONG needed = 0;
    name.clear();
    if (NMR::lib3mf_basematerial_getnameutf8(bm.p, index, nullptr, 0, &needed) == LIB3MF_OK && needed > 0) {
      std::string s(needed + 1, '\0');
      if (NMR::lib3mf_basematerial_getnameutf8(bm.p, index, s.data(), needed + 1, &needed) == LIB3MF_OK)
        name = s.c_str();
    }
    BYTE r = 0, g = 0, b = 0, a = 255;
    if (HRESULT h = NMR::lib3mf_basematerial_getdisplaycolor(bm.p, index, &r, &g, &b, &a); h != LIB3MF_OK)
      return io_error(ErrorCode::kParseError, in_.source,
                      "basematerials group " + std::to_string(group) + " has no material " +
                          std::to_string(index) + ": " + last_error(bm.p, h));
    color = {r, g, b, a};
    return Status::Ok();
  }

  DWORD group_size(DWORD group) {
    Ref bm;
    DWORD n = 0;
    if (NMR::lib3mf_model_getbasematerialbyid(model_, group, bm.out()) == LIB3MF_OK && bm.p)
      NMR::lib3mf_basematerial_getcount(bm.p, &n);
    return n;
  }

 private:
  Status add_mesh(Handle mesh, DWORD id, const Affine& transform) {
    DWORD nv = 0, nt = 0;
    if (HRESULT r = NMR::lib3mf_meshobject_getvertexcount(mesh, &nv); r != LIB3MF_OK)
      return io_error(ErrorCode::kParseError, in_.source, last_error(mesh, r));
    if (HRESULT r = NMR::lib3mf_meshobject_gettrianglecount(mesh, &nt); r != LIB3MF_OK)
      return io_error(ErrorCode::kParseError, in_.source, last_error(mesh, r));
    total_vertices_ += nv;
    total_faces_ += nt;
    if (total_faces_ > options_.max_faces)
      return io_error(ErrorCode::kTooLarge, in_.source,
                      "the build holds more than " + std::to_string(options_.max_faces) + " triangles");
    if (total_vertices_ > options_.max_vertices)
      return io_error(ErrorCode::kTooLarge, in_.source,
                      "the build holds more than " + std::to_string(options_.max_vertices) + " vertices");
    std::vector<NMR::MODELMESHVERTEX> verts(nv);
    std::vector<NMR::MODELMESHTRIANGLE> tris(nt);
    DWORD got = 0;
    if (nv > 0)
      if (HRESULT r = NMR::lib3mf_meshobject_getvertices(mesh, verts.data(), nv, &got); r != LIB3MF_OK)
        return io_error(ErrorCode::kParseError, in_.source, last_error(mesh, r));
    if (nt > 0)
      if (HRESULT r = NMR::lib3mf_meshobject_gettriangleindices(mesh, tris.data(), nt, &got); r != LIB3MF_OK)
        return io_error(ErrorCode::kParseError, in_.source, last_error(mesh, r));

    Part part;
    part.name = object_name(mesh);
    if (part.name.empty()) part.name = "object " + std::to_string(id);
    part.mesh.positions.resize(nv);
    for (DWORD i = 0; i < nv; ++i) {
      const float* p = verts[i].m_fPosition;
      for (int r = 0; r < 3; ++r)
        part.mesh.positions[i][r] =
            scale_ * (transform[r][0] * p[0] + transform[r][1] * p[1] + transform[r][2] * p[2] +
                      transform[r][3]);
    }
    const bool mirror = determinant(transform) < 0;  // keep the winding outward
    part.mesh.triangles.resize(nt);
    for (DWORD i = 0; i < nt; ++i) {
      for (int k = 0; k < 3; ++k) {
        const DWORD v = tris[i].m_nIndices[k];
        if (v >= nv)
          return io_error(ErrorCode::kIndexOutOfRange, in_.source,
                          "object '" + part.name + "' triangle " + std::to_string(i) +
                              " refers to vertex " + std::to_string(v) + " but it has " +
                              std::to_string(nv) + " vertices");
        part.mesh.triangles[i][k] = v;
      }
      if (mirror) std::swap(part.mesh.triangles[i][1], part.mesh.triangles[i][2]);
    }

    // The object's default property, used by triangles without their own.
    Key fallback;
    {
      Ref dph;
      NMR::eModelPropertyType type = NMR::MODELPROPERTYTYPE_NONE;
      if (NMR::lib3mf_object_createdefaultpropertyhandler(mesh, dph.out()) == LIB3MF_OK && dph.p &&
          NMR::lib3mf_defaultpropertyhandler_getpropertytype(dph.p, &type) == LIB3MF_OK) {
        if (type == NMR::MODELPROPERTYTYPE_BASEMATERIALS) {
          DWORD g = 0, idx = 0;
          if (NMR::lib3mf_defaultpropertyhandler_getbasematerial(dph.p, &g, &idx) == LIB3MF_OK && g != 0)
            fallback = {Key::kMaterial, g, idx, {}};
        } else if (type == NMR::MODELPROPERTYTYPE_COLOR) {
          NMR::MODELMESHCOLOR_SRGB c{};
          if (NMR::lib3mf_defaultpropertyhandler_getcolor(dph.p, 0, &c) == LIB3MF_OK)
            fallback = {Key::kColor, 0, 0, to_rgba(c)};
        }
      }
    }
    part.keys.assign(nt, fallback);
    Ref ph;
    if (nt > 0 && NMR::lib3mf_meshobject_createpropertyhandler(mesh, ph.out()) == LIB3MF_OK && ph.p) {
      for (DWORD i = 0; i < nt; ++i) {
        NMR::eModelPropertyType type = NMR::MODELPROPERTYTYPE_NONE;
        if (NMR::lib3mf_propertyhandler_getpropertytype(ph.p, i, &type) != LIB3MF_OK) continue;
        if (type == NMR::MODELPROPERTYTYPE_BASEMATERIALS) {
          DWORD g = 0, idx = 0;
          if (NMR::lib3mf_propertyhandler_getbasematerial(ph.p, i, &g, &idx) == LIB3MF_OK && g != 0)
            part.keys[i] = {Key::kMaterial, g, idx, {}};
        } else if (type == NMR::MODELPROPERTYTYPE_COLOR) {
          NMR::MODELMESH_TRIANGLECOLOR_SRGB c{};
          if (NMR::lib3mf_propertyhandler_getcolor(ph.p, i, &c) == LIB3MF_OK)
            part.keys[i] = {Key::kColor, 0, 0, to_rgba(c.m_Colors[0])};
        }
      }
    }
    parts_.push_back(std::move(part));
    return Status::Ok();
  }

  const ReadInput& in_;
  const ReadOptions& options_;
  Handle model_;
  double scale_;
  uint64_t total_vertices_ = 0, total_faces_ = 0;
  std::vector<Part> parts_;
};

double unit_scale(DWORD unit) {
  switch (unit) {
    case NMR::MODELUNIT_MICROMETER: return 0.001;
    case NMR::MODELUNIT_MILLIMETER: return 1.0;
    case NMR::MODELUNIT_CENTIMETER: return 10.0;
    case NMR::MODELUNIT_INCH: return 25.4;
    case NMR::MODELUNIT_FOOT: return 304.8;
    case NMR::MODELUNIT_METER: return 1000.0;
    default: return 0;
  }
}

// Reads the package into `model`; returns its unit in millimetres.
Result<double> open_model(const ReadInput& in, Ref& model) {
  Ref reader;
  if (HRESULT r = NMR::lib3mf_createmodel(model.out()); r != LIB3MF_OK)
    return io_error(ErrorCode::kInternal, in.source, "lib3mf: cannot create a model");
  if (HRESULT r = NMR::lib3mf_model_queryreader(model.p, "3mf", reader.out()); r != LIB3MF_OK)
    return io_error(ErrorCode::kInternal, in.source, "lib3mf: " + last_error(model.p, r));
  NMR::lib3mf_reader_setstrictmodeactive(reader.p, false);
  // lib3mf takes a non-const pointer but only reads the buffer.
  auto* data = reinterpret_cast<BYTE*>(const_cast<char*>(in.bytes.data()));
  if (HRESULT r = NMR::lib3mf_reader_readfrombuffer(reader.p, data, in.bytes.size()); r != LIB3MF_OK)
    return io_error(ErrorCode::kParseError, in.source, "3MF: " + last_error(reader.p, r));
  DWORD unit = NMR::MODELUNIT_MILLIMETER;
  NMR::lib3mf_model_getunit(model.p, &unit);
  const double scale = unit_scale(unit);
  if (scale == 0)
    return io_error(ErrorCode::kParseError, in.source, "unknown 3MF unit " + std::to_string(unit));
  return scale;
}

// Every build item's object, with the item's transform, into `rd`.
Status read_build_items(const ReadInput& in, Handle model, Reader& rd) {
  Ref items;
  if (HRESULT r = NMR::lib3mf_model_getbuilditems(model, items.out()); r != LIB3MF_OK)
    return io_error(ErrorCode::kParseError, in.source, "3MF: " + last_error(model, r));
  BOOL has_next = false;
  while (NMR::lib3mf_builditemiterator_movenext(items.p, &has_next) == LIB3MF_OK && has_next) {
    Ref item;
    if (HRESULT r = NMR::lib3mf_builditemiterator_getcurrent(items.p, item.out()); r != LIB3MF_OK)
      return io_error(ErrorCode::kParseError, in.source, "3MF: " + last_error(items.p, r));
    DWORD id = 0;
    if (HRESULT r = NMR::lib3mf_builditem_getobjectresourceid(item.p, &id); r != LIB3MF_OK)
      return io_error(ErrorCode::kParseError, in.source, "3MF: " + last_error(item.p, r));
    Affine t = identity_affine();
    BOOL has_t = false;
    NMR::MODELTRANSFORM mt;
    if (NMR::lib3mf_builditem_hasobjecttransform(item.p, &has_t) == LIB3MF_OK && has_t &&
        NMR::lib3mf_builditem_getobjecttransform(item.p, &mt) == LIB3MF_OK)
      t = from_lib3mf(mt);
    if (Status s = rd.add_object(id, t, 0); !s) return s;
  }
  return Status::Ok();
}

// Labels (see the top of this file): materials at their group's offset plus
// their index, then colours and "default" in order of first use. Fills every
// part's face labels; returns the palette in label order.
Result<Palette> assign_labels(const ReadInput& in, Reader& rd) {
  std::map<DWORD, DWORD> group_offset;
  for (const auto& p : rd.parts())
    for (const auto& k : p.keys)
      if (k.kind == Key::kMaterial) group_offset.emplace(k.group, 0);
  uint64_t offset = 0;
  for (auto& [g, off] : group_offset) {
    off = static_cast<DWORD>(offset);
    offset += rd.group_size(g);
  }
  std::map<Key, uint32_t> label_of;
  Palette palette;
  uint64_t next = offset;
  for (auto& p : rd.parts()) {
    p.mesh.face_labels.resize(p.keys.size());
    for (size_t f = 0; f < p.keys.size(); ++f) {
      const Key& k = p.keys[f];
      auto it = label_of.find(k);
      if (it == label_of.end()) {
        PaletteEntry e;
        if (k.kind == Key::kMaterial) {
          if (Status s = rd.material_info(k.group, k.index, e.name, e.color); !s) return s.error();
          e.label = group_offset[k.group] + k.index;
          if (e.name.empty()) e.name = "material " + std::to_string(e.label);
        } else {
          if (next > UINT32_MAX) return io_error(ErrorCode::kTooLarge, in.source, "too many labels");
          e.label = static_cast<uint32_t>(next++);
          e.name = k.kind == Key::kColor ? to_hex(k.color) : "default";
          e.color = k.kind == Key::kColor ? k.color : default_color(e.label);
        }
        palette.entries.push_back(e);
        it = label_of.emplace(k, e.label).first;
      }
      p.mesh.face_labels[f] = it->second;
    }
  }
  std::sort(palette.entries.begin(), palette.entries.end(),
            [](const PaletteEntry& a, const PaletteEntry& b) { return a.label < b.label; });
  return palette;
}

Result<std::vector<NamedMesh>> read_model(const ReadInput& in, const ReadOptions& options) {
  Ref model;
  auto scale = open_model(in, model);
  if (!scale) return scale.error();
  Reader rd(in, options, model.p, *scale);
  if (Status s = read_build_items(in, model.p, rd); !s) return s.error();
  auto palette = assign_labels(in, rd);
  if (!palette) return palette.error();
  std::vector<NamedMesh> out;
  for (auto& p : rd.parts()) {
    NamedMesh nm{p.name, {std::move(p.mesh), *palette}};
    finish_palette(nm.mesh);  // this object's labels only
    out.push_back(std::move(nm));
  }
  return out;
}

}  // namespace

Result<std::vector<NamedMesh>> read_3mf(const ReadInput& in, const ReadOptions& options) {
  if (in.bytes.size() < 4 || in.bytes.substr(0, 4) != std::string_view("PK\x03\x04", 4))
    return io_error(ErrorCode::kParseError, in.source, "byte 0: not a 3MF file (no zip 'PK' magic)");
  try {
    // Sizes first: the central directory's unpacked sizes against the limit,
    // then every entry inflated (bounded by its declared size) once.
    auto zip = ZipReader::open(in.bytes, in.source, options.max_unpacked_bytes);
    if (!zip) return zip.error();
    auto slicer = is_slicer_3mf(*zip);
    if (!slicer) return slicer.error();
    if (*slicer) return read_slicer_3mf(*zip, in, options);
    return read_model(in, options);
  } catch (const std::bad_alloc&) {
    return io_error(ErrorCode::kTooLarge, in.source, "3MF: out of memory");
  } catch (const std::exception& e) {
    return io_error(ErrorCode::kParseError, in.source, std::string("3MF: ") + e.what());
  } catch (...) {
    return io_error(ErrorCode::kParseError, in.source, "3MF: lib3mf failed");
  }
}

}  // namespace volseg::detail
