// Internal: the per-triangle paint of PrusaSlicer (`slic3rpe:mmu_segmentation`)
// and Bambu Studio / OrcaSlicer (`paint_color`), as their TriangleSelector
// serializes it (docs/formats.md, "Slicer paint"), decoded into leaf triangles,
// and encoded back for whole triangles.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg::detail {

// Barycentric coordinates scaled to sum kPaintScale; a corner of the source
// triangle is kPaintScale at its index. Splits halve edges, so coordinates stay
// integers down to kMaxPaintDepth levels.
inline constexpr int kMaxPaintDepth = 30;
inline constexpr int64_t kPaintScale = int64_t{1} << kMaxPaintDepth;
using Bary = std::array<int64_t, 3>;

struct PaintLeaf {
  std::array<Bary, 3> corners;  // counter-clockwise like the source triangle
  uint32_t state = 0;           // 0 = unpainted, n = extruder n
};

// Decodes one triangle's string. Empty: one leaf, state 0. Errors (kParseError,
// message without the source): a character that is not hex, a string that ends
// inside the tree or has nibbles left over, deeper than kMaxPaintDepth.
Status decode_paint(std::string_view code, std::vector<PaintLeaf>& out);
// The string of a whole (unsplit) triangle in state `state` (0..272).
std::string encode_paint_state(uint32_t state);

// A mesh whose painted triangles are split into their leaves. Every new vertex
// is shared by all triangles that touch it: a leaf (or an unsplit neighbour)
// with a vertex of another leaf inside one of its edges is split there too
// (T-junctions resolved), so a closed conforming input stays closed and
// conforming.
struct PaintedMesh {
  std::vector<Vec3> positions;      // the input's vertices first, then new ones
  std::vector<Tri> triangles;
  std::vector<uint32_t> states;     // per triangle
  std::vector<uint32_t> source;     // per triangle: the input triangle it lies in
};

// `paint(f)` returns triangle f's string (empty if none). kTooLarge when the
// result would have more than max_faces triangles; decode errors name the
// triangle ("triangle 12: ...").
Result<PaintedMesh> split_painted(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles,
                                  const std::function<std::string_view(size_t)>& paint,
                                  uint64_t max_faces);

}  // namespace volseg::detail
