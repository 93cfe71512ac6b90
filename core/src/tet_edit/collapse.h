// The editing layer's collapse step (issue 21): edges shorter than the
// minimum feature size that the cuts still left are collapsed, one vertex
// onto the other (the survivor does not move).
//
// A collapse of a onto b is made only when
//   - topology stays: the link condition Lk(a) ∩ Lk(b) = Lk(ab), the outer
//     surface closed by a vertex at infinity (Dey et al. 1999);
//   - the regions stay: the regions around a are those around the edge
//     (an interior vertex of one region goes anywhere in it, a vertex of an
//     interface stays on it, one of an interface curve on that curve);
//   - the outer surface stays exactly the input surface: a vertex on it moves
//     only along an outer edge to another outer vertex, inside one input
//     triangle (all its outer faces on one), or along the edge between two
//     input triangles (its outer faces on exactly those two, the edge between
//     them); a vertex of three or more input triangles never moves. A vertex
//     whose input triangles are of one label and exactly coplanar (a flat
//     patch the input triangulated finely) moves anywhere in that plane
//     along an outer edge, each input triangle keeping an outer face
//     (collapse_planes.cpp). The outer faces keep their input triangle and
//     label, and their planes;
//   - every tet left is positive (exact orientation predicate);
//   - the caller accepts every interface face it changes (InterfaceFaceCheck),
//     except a face whose plane is that of an interface face between the same
//     regions at a before (within 1e-9 rad): a collapse inside a flat
//     interface changes no normal there. (A trim's cut along a wall a part
//     slides on, d in it, has clearance 0, which the plan's rule -d·n_out >= ε
//     refused: the DIP switch's trims kept 1,084 faces below 1° that way.)
// Part faces (outer, interface) whose corners are collinear once rounded to
// float32 -- a corner within a float step of the others' line, such as a
// TetGen Steiner point that double keeps just off an input edge -- are
// collapsed too, whatever their edge lengths, under the same rules: their
// widest corner onto the nearer other corner first. A file would deliver them
// as zero-area faces (delivery.h).
// Last, part faces with an angle below min_angle_deg (caps: a corner nearly
// on the opposite edge; needles: an edge short against the others) are
// removed, each by the first of these local edits that passes every rule
// above and leaves fewer such faces (or part edges below min_edge_mm) among
// the faces at the vertices it touches, else by none (collapse_angles.cpp):
//   - a cap's long edge split at the foot of the corner, then the new vertex
//     collapsed onto the corner: the edge's tets are re-cut through the corner
//     (an edge flip; on the outer surface only inside one input triangle);
//   - a collapse of one of the face's edges, shortest first, either way;
//   - off the outer surface, the face's shortest edge contracted onto its
//     midpoint (split there, both ends collapsed onto the new vertex): each
//     end moves half as far, and the faces around tilt half as much, where
//     the caller's check refused either end onto the other.
// (Each collapse here, the cap's too, is tried after flips when only the
// positive-and-not-flat rule refuses it, below.)
// A collapse that only the positive-and-not-flat rule refuses, because up
// to four tets at a would turn over or flatten, is tried again after flips
// inside one region (tet_edit/flips.h) at those tets: the 2-3 flip of the
// face opposite a, the removal of that face's edges or of a's edges to it,
// each kept only when fewer tets block; the collapse is then made under
// every rule above, or all of it undone (collapse_unblock.cpp). A flip keeps
// every part face, so the rules hold for the flips too.
// An edge still below min_edge_mm after all this goes with one of its ends
// collapsed onto another neighbour instead, nearest first, under every rule
// above, flips included (collapse_ends.cpp).
// Tets with both ends go; the others have a replaced by b. Positions are not
// compacted (a removed vertex stays, unused); tets, tet_region, tet_labels
// and the boundary records are, and the neighbours updated where tets changed
// (collapse_finish.cpp; rebuilt when the mesh came without them).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "volseg/context.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

struct CollapseOptions {
  double min_edge_mm = 2e-3;  // edges shorter than this are collapsed (0: none by length)
  double min_edge_rel = 0;    // nor shorter than this × the longest edge of a tet at them
  double min_angle_deg = 1;   // part faces with a smaller angle are edited away where allowed (0: none)
  // A collapse refused because it would turn over (or flatten) a few tets is
  // tried again after flips inside one region remove them (2-3 face flips,
  // n-to-2n-4 edge removal; tet_edit/flips.h), all undone unless it is made.
  bool flips = true;
  // Last, an edge still below min_edge_mm goes with one of its ends
  // collapsed onto another neighbour (nearest first), under the same rules
  // (collapse_ends.cpp).
  bool ends_elsewhere = true;
};

struct CollapseResult {
  size_t short_edges = 0;  // edges below the threshold found (first pass and after collapses)
  size_t collapsed = 0;    // collapses made
  size_t refused = 0;      // short edges left at the end (no collapse of them was allowed)
  size_t removed_tets = 0;
  size_t small_angle_faces = 0;  // part faces below min_angle_deg found before their pass
  size_t small_angle_left = 0;   // ... and left after it
  size_t angle_edits = 0;        // edits made for them (each also counted in collapsed)
  size_t unblocked = 0;          // collapses made after flips (each also counted in collapsed)
  size_t flips = 0;              // flips kept for them
  size_t collapsed_away = 0;     // short edges left that went with an end collapsed onto another neighbour
};

// A caller's say on the interface faces a collapse changes: a face between
// regions `inside` and `outside`, n_out its unit normal out of `inside`.
// False refuses the collapse (stage 4 keeps the plan's clearances this way).
using InterfaceFaceCheck = std::function<bool(uint32_t inside, uint32_t outside, const Vec3& n_out)>;

// Collapses the short edges of `mesh` (any region). tet_region is compacted with the tets.
Result<CollapseResult> collapse_short_edges(TetMesh& mesh, std::vector<uint32_t>& tet_region,
                                            const CollapseOptions& options, Context& ctx,
                                            const InterfaceFaceCheck& interface_ok = nullptr);

}  // namespace volseg::tet_edit
