// The geometric checks of validate() that need CGAL: self-intersections and
// nesting of closed components. Plain types only; CGAL stays in the .cpp.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg::detail {

// A closed, edge-manifold, vertex-manifold, consistently oriented triangle
// mesh with its edges already paired (validate() has checked all of that).
struct ClosedSurface {
  const TriMesh* mesh = nullptr;
  // #3F: edge id of corner c's edge (t[c] -> t[c+1]) for corner 3f+c; each id
  // in 0..num_edges-1 occurs exactly twice, once in each direction.
  const std::vector<uint32_t>* corner_edge = nullptr;
  uint32_t num_edges = 0;
  // #F: component of each face, 0..num_components-1, numbered by lowest face.
  const std::vector<uint32_t>* face_component = nullptr;
  uint32_t num_components = 0;
};

struct GeometryFindings {
  bool intersections_checked = false;
  uint64_t intersecting_pairs = 0;                            // pairs (f, g), f < g
  std::vector<std::pair<uint32_t, uint32_t>> first_pairs;     // lowest pairs, sorted
  std::vector<uint32_t> collinear_faces;                      // exact test: zero area
  bool nesting_checked = false;
  uint64_t nested = 0;                                        // (inner, outer) pairs
  std::vector<std::pair<uint32_t, uint32_t>> first_nested;    // sorted by inner
};

// Self-intersections (when check_intersections), then, if none and there are
// several components, whether a component lies inside another. Errors:
// kCancelled / kDeadlineExceeded from ctx, kInternal when CGAL throws.
Result<GeometryFindings> check_geometry(const ClosedSurface& surface, bool check_intersections,
                                        bool parallel, size_t max_listed, Context& ctx);

}  // namespace volseg::detail
