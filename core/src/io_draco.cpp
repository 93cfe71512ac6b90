// Draco (.drc) through libdraco.
//
// Layout (docs/formats.md, "Draco", shows how to produce it):
//   POSITION  3 × float32, millimetres, quantized (bits chosen from the bounding box)
//   GENERIC   1 × int32 per face (all three corners equal), the label as the
//             two's-complement bit pattern of the uint32; attribute metadata
//             entry "name" = "label"
//   geometry metadata "volseg_palette" = JSON array of
//             {"label": <uint>, "name": <string>, "color": "#rrggbbaa"},
//             and "units" = "mm"
// Per-face attributes split the points along label boundaries; after decoding
// the vertices are welded again with weld_exact.
#include <draco/compression/decode.h>
#include <draco/compression/encode.h>
#include <draco/core/draco_types.h>
#include <draco/mesh/triangle_soup_mesh_builder.h>
#include <draco/metadata/geometry_metadata.h>

#include <algorithm>
#include <tuple>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "detail/heap_budget.h"
#include "detail/io_formats.h"

namespace volseg::detail {
namespace {

constexpr const char* kPaletteKey = "volseg_palette";

bool parse_hex(const std::string& s, Rgba& c) {
  if (s.size() != 9 || s[0] != '#') return false;
  uint8_t v[4];
  for (int k = 0; k < 4; ++k) {
    unsigned x = 0;
    for (int j = 1; j <= 2; ++j) {
      char h = s[static_cast<size_t>(2 * k + j)];
      int d = (h >= '0' && h <= '9') ? h - '0'
              : (h >= 'a' && h <= 'f') ? h - 'a' + 10
              : (h >= 'A' && h <= 'F') ? h - 'A' + 10
                                       : -1;
      if (d < 0) return false;
      x = x * 16 + static_cast<unsigned>(d);
    }
    v[k] = static_cast<uint8_t>(x);
  }
  c = {v[0], v[1], v[2], v[3]};
  return true;
}

std::vector<PaletteEntry> parse_palette(const std::string& text) {
  std::vector<PaletteEntry> out;
  auto j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!j.is_array()) return out;
  for (const auto& e : j) {
    if (!e.is_object() || !e.contains("label") || !e["label"].is_number_unsigned()) continue;
    uint64_t l = e["label"].get<uint64_t>();
    if (l > UINT32_MAX) continue;
    PaletteEntry p{static_cast<uint32_t>(l), "label " + std::to_string(l), default_color(static_cast<uint32_t>(l))};
    if (e.contains("name") && e["name"].is_string()) p.name = e["name"].get<std::string>();
    if (e.contains("color") && e["color"].is_string()) parse_hex(e["color"].get<std::string>(), p.color);
    out.push_back(std::move(p));
  }
  return out;
}

std::string palette_json(const Palette& palette) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& e : palette.entries)
    j.push_back({{"label", e.label}, {"name", e.name}, {"color", to_hex(e.color)}});
  // Invalid UTF-8 in a name must not throw: replace it.
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

template <class T>
T read_as(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// Half an ulp of a float32 at magnitude m: the error of storing a coordinate.
double float_half_ulp(double m) {
  float f = static_cast<float>(m);
  return (std::nextafter(f, INFINITY) - f) / 2.0;
}

// The first n components of value `vi` of attribute `a`, read from its buffer
// with bounds checks. Not through libdraco's ConvertValue: that reads the
// attribute's `normalized` flag, a bool libdraco decodes from the file
// unchecked (a byte such as 32 there is undefined behaviour). Normalization is
// ignored: positions and labels are plain numbers.
bool read_values(const draco::PointAttribute& a, draco::AttributeValueIndex vi, int n, double* out) {
  const int64_t size = draco::DataTypeLength(a.data_type());
  if (size <= 0 || a.num_components() < n || !a.buffer() || vi.value() >= a.size()) return false;
  const int64_t at = a.byte_offset() + a.byte_stride() * static_cast<int64_t>(vi.value());
  if (at < 0 || at + size * n > static_cast<int64_t>(a.buffer()->data_size())) return false;
  const uint8_t* p = a.buffer()->data() + at;
  for (int k = 0; k < n; ++k, p += size) {
    switch (a.data_type()) {
      case draco::DT_INT8: out[k] = read_as<int8_t>(p); break;
      case draco::DT_UINT8: out[k] = read_as<uint8_t>(p); break;
      case draco::DT_INT16: out[k] = read_as<int16_t>(p); break;
      case draco::DT_UINT16: out[k] = read_as<uint16_t>(p); break;
      case draco::DT_INT32: out[k] = read_as<int32_t>(p); break;
      case draco::DT_UINT32: out[k] = read_as<uint32_t>(p); break;
      case draco::DT_INT64: out[k] = static_cast<double>(read_as<int64_t>(p)); break;
      case draco::DT_UINT64: out[k] = static_cast<double>(read_as<uint64_t>(p)); break;
      case draco::DT_FLOAT32: out[k] = read_as<float>(p); break;
      case draco::DT_FLOAT64: out[k] = read_as<double>(p); break;
      default: return false;  // bool, invalid
    }
  }
  return true;
}

// The counts a Draco file's connectivity header declares, read before
// libdraco decodes anything (libdraco trusts counts from the file, and some,
// such as a texture-coordinate predictor's orientation count, make it
// allocate and decode for each without checking them against the bytes).
// Bitstream 2.x (libdraco 1.x writes 2.2):
//   "DRACO" major minor type method flags:u16 [metadata] connectivity
//   metadata (flags & 0x8000): varint n, n × (varint id, table), table;
//     table: varint entries × (u8 len, name, varint len, value),
//            varint subs × (u8 len, name, table)
//   sequential (method 0): varint faces, varint points (u32 before 2.2)
//   edgebreaker (method 1): u8 traversal, [varint new vertices before 2.2],
//     varint vertices, varint faces
struct DracoCounts {
  bool known = false;       // false: a layout this parser does not follow
  uint64_t faces = 0, points = 0;
  size_t faces_at = 0, points_at = 0;  // byte offsets of the two counts
};

class DracoHeaderReader {
 public:
  explicit DracoHeaderReader(std::string_view b) : b_(b) {}
  size_t at() const { return at_; }
  bool skip(uint64_t n) {
    if (n > b_.size() - at_) return false;
    at_ += n;
    return true;
  }
  bool u8(uint64_t& v) {
    if (at_ >= b_.size()) return false;
    v = static_cast<uint8_t>(b_[at_++]);
    return true;
  }
  bool u32(uint64_t& v) {
    v = 0;
    for (int k = 0; k < 4; ++k) {
      uint64_t byte = 0;
      if (!u8(byte)) return false;
      v |= byte << (8 * k);
    }
    return true;
  }
  bool varint(uint64_t& v) {
    v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      uint64_t byte = 0;
      if (!u8(byte)) return false;
      v |= (byte & 0x7f) << shift;
      if (!(byte & 0x80)) return true;
    }
    return false;
  }
  // One metadata table; depth bounds the nesting (libdraco allows any).
  bool metadata(int depth) {
    uint64_t n = 0, len = 0;
    if (depth > 32 || !varint(n)) return false;
    for (uint64_t i = 0; i < n; ++i)
      if (!u8(len) || !skip(len) || !varint(len) || !skip(len)) return false;
    if (!varint(n)) return false;
    for (uint64_t i = 0; i < n; ++i)
      if (!u8(len) || !skip(len) || !metadata(depth + 1)) return false;
    return true;
  }

 private:
  std::string_view b_;
  size_t at_ = 0;
};

DracoCounts draco_counts(std::string_view bytes) {
  DracoCounts c;
  DracoHeaderReader r(bytes);
  uint64_t major = 0, minor = 0, type = 0, method = 0, flags = 0, n = 0, v = 0;
  if (!r.skip(5) || !r.u8(major) || !r.u8(minor) || !r.u8(type) || !r.u8(method) || !r.u8(flags) ||
      !r.u8(v))
    return c;
  flags |= v << 8;
  if (major != 2 || type != draco::TRIANGULAR_MESH) return c;
  if (flags & 0x8000) {
    if (!r.varint(n)) return c;
    for (uint64_t i = 0; i < n; ++i)
      if (!r.varint(v) || !r.metadata(0)) return c;
    if (!r.metadata(0)) return c;
  }
  const bool old = minor < 2;
  auto count = [&](uint64_t& out, size_t& at) {
    at = r.at();
    return old ? r.u32(out) : r.varint(out);
  };
  if (method == 0) {
    c.known = count(c.faces, c.faces_at) && count(c.points, c.points_at);
  } else if (method == 1) {
    if (!r.u8(v) || (old && !r.varint(v))) return c;
    c.known = count(c.points, c.points_at) && count(c.faces, c.faces_at);
  }
  return c;
}

// Draco packs no mesh tighter than about 27 faces (13 points) a byte: a
// regular 700 x 700 grid, draco_encoder -cl 10 -qp 11, 980,000 faces in
// 36.5 KB; real models 1-5 faces a byte. A header declaring more than this
// many faces or points per byte of input is out of proportion: its budget
// below would let a few hundred bytes take a gigabyte (found fuzzing).
constexpr uint64_t kMaxCountPerInputByte = 128;

// The heap libdraco may take to decode a mesh of these counts: generously
// above what it takes for real files, far below what an unchecked count in the
// file can make it take. Measured peaks of libdraco's decode (2026-12-24):
// 80-150 B a face (points included) on real models and a torus with texture
// coordinates and normals; per input byte, 2,224 B on the densest encoding
// known (a regular 700 x 700 grid, -cl 10 -qp 11, 28 faces a byte) and 3,956 B
// with constant normals and texture coordinates on it (they cost memory but
// almost no bytes), against 67-82 KB a byte for fuzzer-made files whose counts
// stay within kMaxCountPerInputByte. Hence the cap of 16 KiB an input byte.
uint64_t draco_heap_budget(const DracoCounts& c, size_t input_bytes) {
  constexpr uint64_t kFixed = 8u << 20, kPerFace = 400, kPerPoint = 200, kPerInputByte = 16;
  constexpr uint64_t kMostPerInputByte = 16 << 10;
  const uint64_t by_counts = kPerFace * c.faces + kPerPoint * c.points + kPerInputByte * input_bytes;
  return kFixed + std::min<uint64_t>(by_counts, kMostPerInputByte * input_bytes);
}

// libdraco's decode under a heap budget: a file whose inner counts would make
// libdraco take more than `budget` bytes is refused as TOO_LARGE when the
// first allocation past it is refused, before libdraco fills it.
Result<std::unique_ptr<draco::Mesh>> decode_draco_mesh(const ReadInput& in, uint64_t budget,
                                                        const DracoCounts& counts) {
  std::unique_ptr<draco::Mesh> dm;
  std::string failure;
  bool exceeded = false;
  uint64_t refused = 0;
  try {
    HeapBudget heap(budget);
    try {
      draco::DecoderBuffer buffer;
      buffer.Init(in.bytes.data(), in.bytes.size());
      auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
      if (!type.ok()) {
        failure = type.status().error_msg();
      } else if (type.value() != draco::TRIANGULAR_MESH) {
        return io_error(ErrorCode::kParseError, in.source, "the Draco file holds a point cloud, not a mesh");
      } else {
        draco::Decoder decoder;
        auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
        if (decoded.ok()) dm = std::move(decoded).value();
        else failure = decoded.status().error_msg();
      }
    } catch (const std::bad_alloc&) {
      failure = "out of memory";
    }
    exceeded = heap.exceeded();
    refused = heap.refused_bytes();
  } catch (const std::exception& e) {
    return io_error(ErrorCode::kParseError, in.source, std::string("draco: ") + e.what());
  }
  if (exceeded)
    return io_error(ErrorCode::kTooLarge, in.source,
                    "draco: decoding wanted more than " + std::to_string(budget) +
                        " bytes of memory (an allocation of " + std::to_string(refused) +
                        " bytes was refused), the bound for the " + std::to_string(counts.faces) +
                        " faces and " + std::to_string(counts.points) + " points its header declares and " +
                        std::to_string(in.bytes.size()) + " bytes of input: a count inside the file is out of proportion");
  if (!failure.empty() && failure == "out of memory")
    return io_error(ErrorCode::kTooLarge, in.source, "draco: out of memory while decoding");
  if (!failure.empty()) return io_error(ErrorCode::kParseError, in.source, "draco: " + failure);
  if (!dm) return io_error(ErrorCode::kParseError, in.source, "draco: no mesh decoded");
  return dm;
}

// The header's face and point counts against the limits and against what
// the input's size can hold, before anything is decoded; unknown counts are
// bounded by the same.
Status check_declared_counts(const ReadInput& in, const ReadOptions& options, DracoCounts& counts) {
  if (counts.known && counts.faces > options.max_faces)
    return io_error(ErrorCode::kTooLarge, in.source,
                    "byte " + std::to_string(counts.faces_at) + ": the Draco header declares " +
                        std::to_string(counts.faces) + " faces, more than the limit " +
                        std::to_string(options.max_faces));
  if (counts.known && counts.points > options.max_vertices)
    return io_error(ErrorCode::kTooLarge, in.source,
                    "byte " + std::to_string(counts.points_at) + ": the Draco header declares " +
                        std::to_string(counts.points) + " points, more than the limit " +
                        std::to_string(options.max_vertices));
  const uint64_t most = kMaxCountPerInputByte * in.bytes.size();
  for (auto [n, at, what] : {std::tuple{counts.faces, counts.faces_at, "faces"},
                             std::tuple{counts.points, counts.points_at, "points"}})
    if (counts.known && n > most)
      return io_error(ErrorCode::kTooLarge, in.source,
                      "byte " + std::to_string(at) + ": the Draco header declares " + std::to_string(n) + " " +
                          what + " in " + std::to_string(in.bytes.size()) + " bytes, more than the " +
                          std::to_string(kMaxCountPerInputByte) +
                          " a byte that any Draco encoding holds (at most about 27 faces a byte)");
  if (!counts.known)
    counts.faces = std::min<uint64_t>(options.max_faces, most),
    counts.points = std::min<uint64_t>(options.max_vertices, most);
  return Status::Ok();
}

// The label attribute: by metadata name, else the first one-component
// GENERIC; nullptr without one. The palette from the metadata, if any.
Result<const draco::PointAttribute*> find_label_attribute(const ReadInput& in, const draco::Mesh& dm,
                                                          std::vector<PaletteEntry>& palette) {
  const draco::PointAttribute* lab = nullptr;
  if (const draco::GeometryMetadata* md = dm.GetMetadata()) {
    if (const auto* am = md->GetAttributeMetadataByStringEntry("name", "label"))
      lab = dm.GetAttributeByUniqueId(am->att_unique_id());
    std::string text;
    if (md->GetEntryString(kPaletteKey, &text)) palette = parse_palette(text);
  }
  for (int i = 0; !lab && i < dm.num_attributes(); ++i) {
    const auto* a = dm.attribute(i);
    if (a->attribute_type() == draco::GeometryAttribute::GENERIC && a->num_components() == 1) lab = a;
  }
  if (lab && lab->num_components() != 1)
    return io_error(ErrorCode::kParseError, in.source, "the 'label' attribute has " +
                                                           std::to_string(lab->num_components()) +
                                                           " components (expected 1)");
  return lab;
}

// Face f's label from its first corner (per face by construction; for
// foreign files the first corner decides).
Status read_face_label(const ReadInput& in, const draco::PointAttribute& lab, const draco::Mesh::Face& face,
                       uint32_t f, uint32_t& label) {
  double l = 0;
  if (!read_values(lab, lab.mapped_index(face[0]), 1, &l))
    return io_error(ErrorCode::kParseError, in.source, "face " + std::to_string(f) + " has no valid label value");
  // A 32-bit integer, signed (the uint32's bit pattern, as we write it) or not.
  if (!(l == std::floor(l) && l >= INT32_MIN && l <= UINT32_MAX))
    return io_error(ErrorCode::kParseError, in.source,
                    "face " + std::to_string(f) + ": label " + exact_number(l) + " is not a 32-bit integer");
  label = static_cast<uint32_t>(static_cast<int64_t>(l));
  return Status::Ok();
}

// The faces, their points' positions and (with `lab`) their labels, into mesh.
Status copy_faces(const ReadInput& in, const draco::Mesh& dm, const draco::PointAttribute& pos,
                  const draco::PointAttribute* lab, TriMesh& mesh) {
  const uint32_t nf = dm.num_faces(), np = dm.num_points();
  mesh.positions.resize(np);
  std::vector<char> have(np, 0);
  mesh.triangles.resize(nf);
  mesh.face_labels.assign(nf, 0);
  for (uint32_t f = 0; f < nf; ++f) {
    const auto& face = dm.face(draco::FaceIndex(f));
    for (int k = 0; k < 3; ++k) {
      const uint32_t p = face[k].value();
      if (p >= np)
        return io_error(ErrorCode::kIndexOutOfRange, in.source,
                        "face " + std::to_string(f) + " refers to point " + std::to_string(p) +
                            " but there are " + std::to_string(np));
      mesh.triangles[f][k] = p;
      if (have[p]) continue;
      double xyz[3];
      if (!read_values(pos, pos.mapped_index(draco::PointIndex(p)), 3, xyz))
        return io_error(ErrorCode::kParseError, in.source, "point " + std::to_string(p) + " has no valid position");
      mesh.positions[p] = {xyz[0], xyz[1], xyz[2]};
      have[p] = 1;
    }
    if (lab)
      if (Status s = read_face_label(in, *lab, face, f, mesh.face_labels[f]); !s) return s;
  }
  return Status::Ok();
}

}  // namespace

Result<AttributedMesh> read_draco(const ReadInput& in, const ReadOptions& options) {
  if (in.bytes.size() < 5 || in.bytes.substr(0, 5) != "DRACO")
    return io_error(ErrorCode::kParseError, in.source, "byte 0: not a Draco file (no 'DRACO' magic)");
  DracoCounts counts = draco_counts(in.bytes);
  if (Status s = check_declared_counts(in, options, counts); !s) return s.error();
  auto decoded = decode_draco_mesh(in, draco_heap_budget(counts, in.bytes.size()), counts);
  if (!decoded) return decoded.error();
  std::unique_ptr<draco::Mesh> dm = std::move(*decoded);
  const uint64_t nf = dm->num_faces(), np = dm->num_points();
  if (nf > options.max_faces)
    return io_error(ErrorCode::kTooLarge, in.source,
                    std::to_string(nf) + " faces, more than the limit " + std::to_string(options.max_faces));
  if (np > options.max_vertices)
    return io_error(ErrorCode::kTooLarge, in.source,
                    std::to_string(np) + " points, more than the limit " +
                        std::to_string(options.max_vertices));
  const draco::PointAttribute* pos = dm->GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!pos || pos->num_components() < 3)
    return io_error(ErrorCode::kParseError, in.source, "the Draco mesh has no 3D POSITION attribute");
  std::vector<PaletteEntry> palette;
  auto lab = find_label_attribute(in, *dm, palette);
  if (!lab) return lab.error();
  AttributedMesh out;
  if (Status s = copy_faces(in, *dm, *pos, *lab, out.mesh); !s) return s.error();
  out.palette.entries = std::move(palette);
  if (!*lab) out.palette.entries = {{0, "default", default_color(0)}};
  dm.reset();  // libdraco's copy of the mesh goes before welding needs memory
  weld_exact(out.mesh);
  finish_palette(out);
  return out;
}

Result<std::string> write_draco(const AttributedMesh& m, const WriteOptions& options) {
  const TriMesh& mesh = m.mesh;
  if (options.draco_position_bits < -1 || options.draco_position_bits > 30)
    return make_error(ErrorCode::kInvalidOption,
                      "draco_position_bits " + std::to_string(options.draco_position_bits) +
                          " is outside -1..30");
  if (options.draco_speed < 0 || options.draco_speed > 10)
    return make_error(ErrorCode::kInvalidOption,
                      "draco_speed " + std::to_string(options.draco_speed) + " is outside 0..10");
  int bits = options.draco_position_bits;
  if (bits == 0) {
    // Draco quantizes every axis with one step, range / (2^b − 1), over the
    // largest extent; each coordinate is off by at most half a step plus the
    // float32 rounding of the input and of the dequantized value. The target
    // bounds the distance, so the per-axis error is scaled by √3.
    BoundingBox box = bounding_box(mesh.positions);
    double range = 0, mag = 0;
    for (int k = 0; k < 3; ++k) {
      range = std::max(range, box.max[k] - box.min[k]);
      mag = std::max({mag, std::fabs(box.min[k]), std::fabs(box.max[k])});
    }
    const double per_axis = options.draco_max_error_mm / std::sqrt(3.0) - 2 * float_half_ulp(mag);
    bits = -1;  // no quantization when even 30 bits cannot meet the target
    if (per_axis > 0 && std::isfinite(range)) {
      for (int b = 1; b <= 30; ++b)
        if (range / (std::ldexp(1.0, b) - 1) / 2 <= per_axis) {
          bits = b;
          break;
        }
    }
  }
  try {
    draco::TriangleSoupMeshBuilder builder;
    builder.Start(static_cast<int>(mesh.triangles.size()));
    const int pos = builder.AddAttribute(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32);
    const int lab = builder.AddAttribute(draco::GeometryAttribute::GENERIC, 1, draco::DT_INT32);
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      float p[3][3];
      for (int k = 0; k < 3; ++k)
        for (int d = 0; d < 3; ++d) p[k][d] = static_cast<float>(mesh.positions[mesh.triangles[f][k]][d]);
      const draco::FaceIndex fi(static_cast<uint32_t>(f));
      builder.SetAttributeValuesForFace(pos, fi, p[0], p[1], p[2]);
      const int32_t label = static_cast<int32_t>(mesh.face_labels[f]);
      builder.SetPerFaceAttributeValueForFace(lab, fi, &label);
    }
    // Geometry metadata first: AddMetadata replaces what AddAttributeMetadata creates.
    auto geometry_md = std::make_unique<draco::GeometryMetadata>();
    geometry_md->AddEntryString(kPaletteKey, palette_json(m.palette));
    geometry_md->AddEntryString("units", "mm");
    builder.AddMetadata(std::move(geometry_md));
    auto label_md = std::make_unique<draco::AttributeMetadata>();
    label_md->AddEntryString("name", "label");
    builder.AddAttributeMetadata(lab, std::move(label_md));
    std::unique_ptr<draco::Mesh> dm = builder.Finalize();
    if (!dm) return make_error(ErrorCode::kInternal, "draco: building the mesh failed");

    draco::Encoder encoder;
    encoder.SetSpeedOptions(options.draco_speed, options.draco_speed);
    if (bits > 0) encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, bits);
    draco::EncoderBuffer buffer;
    const draco::Status st = encoder.EncodeMeshToBuffer(*dm, &buffer);
    if (!st.ok()) return make_error(ErrorCode::kInternal, std::string("draco: ") + st.error_msg());
    return std::string(buffer.data(), buffer.size());
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("draco: ") + e.what());
  }
}

}  // namespace volseg::detail
