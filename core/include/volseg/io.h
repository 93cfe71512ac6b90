// Reading and writing attributed meshes (docs/formats.md has every convention).
//
//   format  read                                        write
//   OBJ     usemtl groups -> labels, MTL Kd colours      .obj + .mtl, one material per label
//   PLY     per-face `label` (any int type) or rgb[a]    `label` + rgba per face, ascii/binary
//   OFF     per-face colours (0-255 or 0-1), plain OFF   rgba per face
//   STL     ascii/binary, one label, welded              binary or ascii, labels dropped
//   3MF     slicer paint/extruders (PrusaSlicer, Bambu); one object per part: basematerials
//           else basematerials, colorgroups, defaults    + PrusaSlicer paint, one extruder per label
//   Draco   GENERIC int32 per-face attribute "label"     same; palette as JSON metadata
//
// Every reader returns millimetres, triangles (polygons are triangulated), one
// label per face and a palette with exactly one entry per used label, sorted by
// label. Label values: a PLY `label` and a Draco label attribute are kept as
// stored; files we wrote carry the values back (MTL `volseg_label`, PLY/OFF
// `volseg_label` comments, 3MF basematerial index); otherwise each distinct
// material/colour gets the smallest free value in order of first use. Readers never crash on bad bytes: they return kParseError (malformed,
// truncated, wrong magic), kTooLarge (over a ReadOptions limit, or a header
// count the file cannot hold), kIndexOutOfRange (a face names a missing
// vertex), kNoFaces (a well-formed file without triangles), kIoError or
// kUnknownFormat. Messages name the source, the line or byte offset, and the
// element index.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg {

enum class MeshFormat { kUnknown, kObj, kPly, kOff, kStl, k3mf, kDraco };

const char* format_name(MeshFormat format);  // "obj", "ply", "off", "stl", "3mf", "drc"
// From a name such as "stl", "3mf", "drc" or "draco" (case-insensitive); kUnknown otherwise.
MeshFormat parse_format(std::string_view name);
// From the file extension (case-insensitive); kUnknown otherwise.
MeshFormat format_from_path(const std::filesystem::path& path);
// From the first bytes (magic numbers: "ply", "OFF", "solid", "DRACO", "PK\3\4",
// OBJ statements). With total_size (the whole input's size) a binary STL is
// recognised by its 84 + 50·n size rule. kUnknown when not recognised.
MeshFormat sniff_format(std::string_view head, uint64_t total_size = 0);

struct ReadOptions {
  MeshFormat format = MeshFormat::kUnknown;  // kUnknown: extension, then magic
  uint64_t max_faces = 20'000'000;           // refuse larger inputs (kTooLarge)
  uint64_t max_vertices = 20'000'000;        // refuse larger inputs (kTooLarge)
  uint64_t max_bytes = uint64_t{2} << 30;    // refuse larger files / uploads (kTooLarge)
  // 3MF: refuse a zip whose entries declare more unpacked bytes in all (kTooLarge,
  // before anything is inflated; an entry inflating past its declared size too).
  uint64_t max_unpacked_bytes = uint64_t{2} << 30;
};

Result<AttributedMesh> read_mesh(const std::filesystem::path& path,
                                 const ReadOptions& options = {});
// A whole regular file's bytes (meshes, keys, certificates, tokens): kIoError
// naming the path and what failed, kTooLarge above max_bytes.
Result<std::string> read_file_bytes(const std::filesystem::path& path,
                                    uint64_t max_bytes = uint64_t{2} << 30);
// For uploads; format kUnknown sniffs the bytes. OBJ from memory has no MTL:
// usemtl names only, default colours. 3MF is read from the buffer directly.
Result<AttributedMesh> read_mesh_from_memory(std::string_view bytes, MeshFormat format,
                                             const ReadOptions& options = {});

struct WriteOptions {
  bool binary = true;  // STL and PLY: binary (little endian) or ascii
  // Draco position quantization bits: 1..30 explicit; 0 picks the fewest bits
  // whose worst-case vertex displacement (distance) on the mesh's bounding
  // box is below draco_max_error_mm (unquantized float32 positions if 30 bits
  // do not suffice); -1 never quantizes (float32 positions).
  int draco_position_bits = 0;
  double draco_max_error_mm = 0.0005;  // target of the automatic choice (0.5 µm)
  int draco_speed = 5;                 // 0 (best compression) .. 10 (fastest)
};

// OBJ also writes <stem>.mtl next to `path`. kUnknown format: from the extension.
Status write_mesh(const std::filesystem::path& path, const AttributedMesh& mesh,
                  MeshFormat format = MeshFormat::kUnknown,
                  const WriteOptions& options = {});
// OBJ in memory is the .obj text only (usemtl names, no mtllib, no colours).
Result<std::string> write_mesh_to_memory(const AttributedMesh& mesh, MeshFormat format,
                                         const WriteOptions& options = {});

// Several parts in one 3MF (units mm): one mesh object per part, named, and a
// build item for each; parts with equal palettes share one basematerials group.
struct NamedPart {
  std::string name;
  const AttributedMesh* mesh = nullptr;
};
Status write_3mf_objects(const std::filesystem::path& path, const std::vector<NamedPart>& parts);

// The mesh objects of a 3MF build one by one (build-item and component
// transforms applied, mm). Label values are shared across objects (the same
// material has the same label in every object); each palette lists the labels
// its object uses. read_mesh on a 3MF returns their union.
struct NamedMesh {
  std::string name;
  AttributedMesh mesh;
};
Result<std::vector<NamedMesh>> read_3mf_objects(const std::filesystem::path& path,
                                                const ReadOptions& options = {});

}  // namespace volseg
