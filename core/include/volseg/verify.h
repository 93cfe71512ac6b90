// Independent checks of parts: used by the tests, by report.json and by the
// benchmark. They never fail or throw: each returns a plain report whose ok()
// says whether the property holds and whose message names the first problem.
//
// The checks recompute everything from the part meshes and global positions;
// they trust none of the fields a stage filled in (volumes, areas, lists).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/parts.h"
#include "volseg/tet_mesh.h"

namespace volseg {

struct VerifyOptions {
  bool self_intersections = true;  // CGAL exact-predicate face-pair tests (the slow part)
  double volume_rel_tol = 1e-9;    // allowed |sum of part volumes - input volume| / input volume
  double coverage_rel_tol = 1e-9;  // allowed |outer area - input area| / input area
  size_t max_listed = 3;           // offending indices named in a message
};

// Intersecting pairs of a triangle soup. Faces that share vertex indices are
// tested beyond what they share: a shared edge counts only when the two faces
// fold onto each other, a shared vertex only when they meet elsewhere too.
// Faces with a repeated index, an index out of range or collinear corners are
// counted as degenerate and not tested.
struct SoupIntersections {
  size_t pairs = 0;                                  // intersecting face pairs
  size_t degenerate = 0;                             // faces not tested
  std::vector<std::pair<uint32_t, uint32_t>> first;  // up to max_listed pairs (f < g)
  std::string error;                                 // non-empty if CGAL failed
};
SoupIntersections soup_self_intersections(const std::vector<Vec3>& positions,
                                          const std::vector<Tri>& triangles,
                                          size_t max_listed = 3);

// One part's surface, from part.mesh alone.
struct PartCheck {
  uint32_t part = 0;                // Part::index
  size_t faces = 0, vertices = 0;
  size_t invalid = 0;               // array size mismatches / indices out of range (skips the rest)
  size_t boundary_edges = 0;        // edges used by one face
  size_t nonmanifold_edges = 0;     // edges used by more than two faces
  size_t nonmanifold_vertices = 0;  // vertices whose faces form several fans
  size_t misoriented_edges = 0;     // two faces traversing an edge the same way
  size_t components = 0;            // edge-connected groups of faces
  size_t cavities = 0;              // components of negative volume (inner shells of a piece)
  size_t cavities_outside = 0;      // inner shells inside no other component
  size_t self_intersections = 0;    // intersecting face pairs (0 when not checked)
  size_t degenerate_faces = 0;      // faces the intersection test skipped
  size_t label_mismatches = 0;      // faces whose label is not the part's label
  double volume_mm3 = 0;            // signed volume of the surface

  bool closed = false;             // no boundary edge
  bool manifold_edges = false;     // no edge with more than two faces
  bool manifold_vertices = false;  // one fan of faces around every vertex
  bool oriented = false;           // neighbouring faces agree on winding
  bool outward = false;            // positive volume, every negative shell inside another
  bool connected = false;          // exactly one positive component (cavities allowed)
  bool intersection_free = false;  // no self-intersection, no degenerate face
  bool single_label = false;       // every face carries the part's label
  std::string message;             // the first problem; empty when ok()

  bool ok() const {
    return invalid == 0 && closed && manifold_edges && manifold_vertices && oriented &&
           outward && connected && intersection_free && single_label;
  }
};
PartCheck check_part(const Part& part, const VerifyOptions& options = {});

// Parts against each other after vertices moved: the volumes add up to the
// reference volume and no face of the union of the parts (each interface face
// once, global positions) intersects another except along shared vertices and
// edges. A part inside another is caught by the volume sum.
struct OverlapCheck {
  double volume_sum_mm3 = 0;        // sum of the parts' surface volumes (global positions)
  double reference_volume_mm3 = 0;  // the input's volume
  double relative_volume_error = 0;
  size_t invalid = 0;             // parts with global vertex indices out of range
  size_t union_faces = 0;         // faces tested
  size_t intersecting_pairs = 0;  // face pairs of the union that intersect
  size_t degenerate_faces = 0;    // faces of the union the test skipped
  std::pair<int32_t, int32_t> first_parts{-1, -1};  // parts owning the first pair's faces
  bool checked_intersections = false;  // false when options.self_intersections is off
  std::string message;                 // the first problem; empty when ok()
  double volume_rel_tol = 1e-9;        // the tolerance ok() applies

  bool ok() const {
    return invalid == 0 && relative_volume_error <= volume_rel_tol && intersecting_pairs == 0 &&
           degenerate_faces == 0;
  }
};
OverlapCheck check_overlap(const PartSet& set, double reference_volume_mm3,
                           const VerifyOptions& options = {});

// A whole part set against the tet mesh and the input surface it came from.
struct PartSetCheck {
  std::vector<PartCheck> parts;
  size_t failed_parts = 0;

  double volume_sum_mm3 = 0;    // sum of the parts' surface volumes
  double input_volume_mm3 = 0;  // signed volume of the input surface
  double tet_volume_mm3 = 0;    // sum of the tets' volumes
  double relative_volume_error = 0;  // |volume_sum - input_volume| / input_volume

  // Σ_i area_i · (outer area on input face i in parts of face i's label) /
  // (outer area on face i) / Σ_i area_i: exactly 1 when conforming, by
  // construction of the sums (no rounding from re-tiling the input faces).
  double conformance = 0;
  double coverage_relative_error = 0;  // |outer faces' area - input area| / input area
  size_t uncovered_input_faces = 0;    // input faces with no outer face on them
  size_t bad_face_input = 0;           // outer faces naming no input face

  size_t missing_boundary_faces = 0;  // tet-mesh boundary faces no part has as outer face
  size_t extra_outer_faces = 0;       // outer faces that are not tet-mesh boundary faces
  size_t interface_mismatches = 0;    // interface faces without a reversed twin in the neighbour
  size_t interface_list_mismatches = 0;  // PartSet::interfaces disagreeing with the parts' faces
  size_t stale_positions = 0;  // part vertices whose position differs from the global one

  OverlapCheck overlap;
  std::string message;  // the first problem; empty when ok()
  double volume_rel_tol = 1e-9, coverage_rel_tol = 1e-9;  // tolerances ok() applies

  bool ok() const {
    return failed_parts == 0 && relative_volume_error <= volume_rel_tol && conformance == 1.0 &&
           coverage_relative_error <= coverage_rel_tol && uncovered_input_faces == 0 &&
           bad_face_input == 0 && missing_boundary_faces == 0 && extra_outer_faces == 0 &&
           interface_mismatches == 0 && interface_list_mismatches == 0 && stale_positions == 0 &&
           overlap.ok();
  }
};
PartSetCheck check_partset(const PartSet& set, const TetMesh& tets, const TriMesh& input,
                           const VerifyOptions& options = {});

}  // namespace volseg
