// The parts' outer surfaces re-triangulated without changing them (issue 21,
// small angles), per part, after check_partset:
//   - splits: the long edges of its outer needles that are parallel to a
//     coordinate axis get points exactly on them (split_strips below);
//   - flips: an edge whose two faces are outer faces of the part with one
//     label, its four points exactly coplanar (CGAL's exact predicate) and
//     their quad strictly convex, is flipped when that raises the pair's
//     smallest angle by more than min_improvement_deg (Lawson's flips: each
//     coplanar patch ends with the triangulation of its own vertices that
//     maximises the smallest angle).
// The new triangles cover exactly the old ones, so every part's outer
// surface is still exactly the input surface and the volumes are unchanged.
// An edge whose two part faces are outer has all its tets in that part (a
// part surface is a 2-manifold): no other part and no interface has it or
// the points put on it, so the interfaces (both sides) are unchanged and the
// parts still fit. Each face keeps its label, face_neighbor, face_input (the
// input triangle the face it replaces lay on: the new face lies in that
// triangle's plane, within the union of the coplanar same-label triangles)
// and face_tet (a tet whose face it overlaps); a split's pieces are appended.
// New vertices are appended to PartSet::positions (no tet has them) and to
// their part's global_vertex. The part meshes no longer name tet faces where
// they changed: run it after the checks that compare the two
// (check_partset). Parts whose face_neighbor does not match their faces are
// left alone.
#pragma once

#include <cstddef>

#include "volseg/parts.h"

namespace volseg {

struct OuterFlipOptions {
  double min_improvement_deg = 1e-9;  // a flip must raise the pair's least angle by more
  double small_angle_deg = 1.0;       // faces below this are counted in OuterFlipStats
  // First, per part, the long edges of its outer needles that are parallel
  // to a coordinate axis are split at points exactly on them (any double
  // between the ends in the one coordinate that varies), into pieces no
  // longer than the needle's height / tan(piece_angle_deg), at most
  // max_pieces; the part keeps the splits only when, flipped, it has fewer
  // faces below small_angle_deg than flipped without them. Only edges whose
  // two faces are outer faces of the part: no other part has them.
  bool split_strips = true;
  double piece_angle_deg = 3.0;
  int max_pieces = 64;
};

struct OuterFlipStats {
  size_t flips = 0;
  size_t split_vertices = 0;      // vertices the kept splits added (split_strips)
  size_t small_angle_before = 0;  // part faces with an angle below small_angle_deg, before
  size_t small_angle_after = 0;   // ... and after the flips
};

OuterFlipStats flip_outer_faces(PartSet& parts, const OuterFlipOptions& options = {});

}  // namespace volseg
