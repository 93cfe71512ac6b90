// Fit clearance: each part gives up clearance/2 across every interface, so
// printed parts fit together (docs/method.md "Fit clearance").
//
// Done on the part surfaces after the final checks (the tet mesh keeps the
// exact partition): every interface vertex that is not on the outer surface
// moves into its own part by clearance/2 (an offset of the part's interface
// faces around it, solved in the least-squares sense so a crease keeps its
// planes' distance); vertices on the outer surface (the interfaces' boundary
// loops) stay where they are, so the outer surface is unchanged bit for bit
// and the gap tapers to zero across the first ring of interface faces at the
// seam. Interface vertices become one copy per part. The shrunk parts are
// checked (closed, manifold, oriented, outward, no self-intersection, no face
// turned over, no two parts overlapping); where a move would turn a face over
// (the interface folding within a face of the seam or a crease) or make it
// meet another face of the part, the moves of its corners are halved until it
// does not, and counted) and the assembly plan is checked
// again on them with stage 4's collision test.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/extract.h"
#include "volseg/parts.h"
#include "volseg/result.h"

namespace volseg {

struct ClearanceOptions {
  double clearance_mm = 0;      // gap between neighbouring parts; 0: parts unchanged
  double max_stretch = 3;       // a vertex moves at most this × clearance/2 (sharp creases)
  bool self_intersections = true;  // CGAL face-pair test of every shrunk part and of the union
};

// Distances from the moved interface vertices of one part to the surface of
// the part across (the printed gap).
struct GapStats {
  size_t samples = 0;        // moved vertices measured
  double min_mm = 0, median_mm = 0, max_mm = 0;
  size_t interior_samples = 0;  // those with no neighbour on the outer surface
  double interior_min_mm = 0, interior_max_mm = 0;
};

struct InterfaceGap {
  uint32_t a = 0, b = 0;  // part indices; the vertices of a measured against b
  GapStats gap;
};

struct ClearanceReport {
  bool applied = false;            // clearance_mm > 0 and the parts were shrunk
  double clearance_mm = 0;
  size_t moved_vertices = 0;       // interface vertex copies moved (one per part)
  size_t fixed_vertices = 0;       // interface vertices on the outer surface, kept
  size_t stretched_vertices = 0;   // moves capped at max_stretch
  size_t shortened_vertices = 0;   // moves halved (up to 10 times) so that no face turns over
                                   // or meets another face of its part
  size_t turned_faces = 0;         // faces whose normal turned by 90° or more (must be 0)
  size_t invalid_parts = 0;        // parts failing check_part after the move (must be 0)
  size_t overlapping_pairs = 0;    // intersecting face pairs between shrunk parts (must be 0)
  size_t outer_vertices_moved = 0; // outer-face corners that moved (0 by construction; checked)
  double volume_before_mm3 = 0, volume_after_mm3 = 0;
  std::vector<InterfaceGap> gaps;  // per interface, each side
  bool plan_checked = false;       // an extraction plan was there to re-check
  bool plan_verified = false;      // every part leaves along its direction, shrunk
  std::string plan_message;        // the first failing part, else a summary
  std::string message;             // the first problem; empty when the parts are valid
};

// Shrinks `parts` in place (see above); `plan` (may be null or without an
// order) is re-checked on the result. clearance_mm = 0 changes nothing.
// Errors: kInvalidOption for a negative or non-finite clearance, and when the
// shrunk parts are not valid (the message names the part and the defect:
// the clearance is too large for the part's interface mesh there); parts are
// then left unchanged. Checks ctx for cancellation.
Result<ClearanceReport> apply_clearance(PartSet& parts, const ExtractionPlan* plan,
                                        const ClearanceOptions& options, Context& ctx);

}  // namespace volseg
