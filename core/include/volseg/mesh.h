// The attributed surface mesh: plain arrays, millimetres, one label per face.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace volseg {

using Vec3 = std::array<double, 3>;
using Tri = std::array<uint32_t, 3>;

struct Rgba {
  uint8_t r = 200, g = 200, b = 200, a = 255;
  bool operator==(const Rgba&) const = default;
};

// "#rrggbbaa" (lower case).
std::string to_hex(Rgba c);

struct PaletteEntry {
  uint32_t label = 0;  // the value stored in TriMesh::face_labels
  std::string name;    // material / colour name ("red", "PLA white", "#ff0000ff")
  Rgba color;
};

struct Palette {
  std::vector<PaletteEntry> entries;  // at most one entry per label value

  const PaletteEntry* find(uint32_t label) const;
  // Adds an entry named "label N" with a generated colour if absent.
  PaletteEntry& ensure(uint32_t label);
};

// A closed triangle mesh whose faces carry labels.
//   positions    #V vertex positions in millimetres
//   triangles    #F vertex indices, counter-clockwise seen from outside
//   face_labels  #F labels, each with an entry in the owning palette
struct TriMesh {
  std::vector<Vec3> positions;
  std::vector<Tri> triangles;
  std::vector<uint32_t> face_labels;

  size_t num_vertices() const { return positions.size(); }
  size_t num_faces() const { return triangles.size(); }
};

struct AttributedMesh {
  TriMesh mesh;
  Palette palette;
};

struct BoundingBox {
  Vec3 min{0, 0, 0}, max{0, 0, 0};
  double diagonal() const;
};

BoundingBox bounding_box(const std::vector<Vec3>& positions);
// Moves the box's min corner to the origin and scales uniformly so the
// longest side is size_mm (libcgal-demo's meshes are about 1 mm across).
void scale_to_longest_side(std::vector<Vec3>& positions, double size_mm);
// Divergence theorem; positive for a closed outward-oriented mesh.
double signed_volume(const TriMesh& mesh);
double surface_area(const TriMesh& mesh);
double triangle_area(const TriMesh& mesh, size_t face);
// Distinct labels used by faces, ascending.
std::vector<uint32_t> used_labels(const TriMesh& mesh);
// Merges vertices with bit-identical coordinates (triangle soups such as STL,
// or Draco output split by per-face attributes); drops unused vertices.
void weld_exact(TriMesh& mesh);
// Adds palette entries for labels that have none.
void complete_palette(const TriMesh& mesh, Palette& palette);

// Deterministic distinct colour for label index i.
Rgba default_color(uint32_t i);

}  // namespace volseg
