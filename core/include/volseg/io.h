// Reading and writing attributed meshes.
//
// Supported: OBJ+MTL (usemtl groups), PLY ascii/binary (per-face rgb[a] or an
// integer `label`), OFF with per-face colours, 3MF (basematerials, colorgroup),
// Draco (.drc, GENERIC int32 per-face attribute named "label"), STL ascii and
// binary (one label). See docs/formats.md for each format's label convention.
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

const char* format_name(MeshFormat format);  // "obj", "ply", ...
// From a name such as "stl" or "3mf" (case-insensitive); kUnknown otherwise.
MeshFormat parse_format(std::string_view name);
// From the file extension; kUnknown otherwise.
MeshFormat format_from_path(const std::filesystem::path& path);
// From the first bytes (magic numbers); kUnknown when not recognised.
MeshFormat sniff_format(std::string_view head);

struct ReadOptions {
  MeshFormat format = MeshFormat::kUnknown;  // kUnknown: extension, then magic
  uint64_t max_faces = 20'000'000;           // refuse larger inputs (kTooLarge)
  uint64_t max_vertices = 20'000'000;        // refuse larger inputs (kTooLarge)
};

Result<AttributedMesh> read_mesh(const std::filesystem::path& path,
                                 const ReadOptions& options = {});
// For uploads. OBJ from memory has no MTL: usemtl names only, default colours.
Result<AttributedMesh> read_mesh_from_memory(std::string_view bytes, MeshFormat format,
                                             const ReadOptions& options = {});

struct WriteOptions {
  bool binary = true;  // STL and PLY: binary (true) or ascii
  // Draco position quantization bits; 0 picks the bits so that the round-trip
  // error is below 0.5 µm on the mesh's bounding box (at most 30).
  int draco_position_bits = 0;
  int draco_speed = 5;  // 0 (best compression) .. 10 (fastest)
};

Status write_mesh(const std::filesystem::path& path, const AttributedMesh& mesh,
                  MeshFormat format = MeshFormat::kUnknown,  // kUnknown: extension
                  const WriteOptions& options = {});
Result<std::string> write_mesh_to_memory(const AttributedMesh& mesh, MeshFormat format,
                                         const WriteOptions& options = {});

// Several parts in one 3MF: one mesh object per part, named, each with its
// palette's materials as basematerials.
struct NamedPart {
  std::string name;
  const AttributedMesh* mesh = nullptr;
};
Status write_3mf_objects(const std::filesystem::path& path, const std::vector<NamedPart>& parts);

}  // namespace volseg
