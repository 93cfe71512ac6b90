// The walls a plane cut leaves (issue 25 item 3): each piece of a trial cut,
// as a solid of its own, measured as the delivered parts are
// (volseg/thickness.h: contours 1..5 mm from the loops where a piece's outer
// surface meets its interfaces, rays along the inward normals). Only the
// samples whose ray ends on the cut count: the walls the cut made. Where the
// cut meets the surface at less than 45° the piece on the acute side has a
// wedge thinner than the wall 1 mm from the cut; a plane near a face
// parallel to it cuts off a slab thinner than the wall. Thin walls the part
// had before the cut (its rays end elsewhere) are no plane's doing.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "tet_edit/plane_cut.h"
#include "volseg/context.h"
#include "volseg/parts.h"
#include "volseg/result.h"

namespace volseg::extract {

struct CutWalls {
  // Per piece (part of the set): its thinnest sample ending on the cut;
  // +inf when none does.
  std::vector<double> min_mm;
  uint32_t thin = 0;  // pieces whose thinnest such sample is below the wall
  // Over all pieces: the samples whose ray hit, and those of them ending on
  // the cut below the wall (the share of the pieces' surface the cut thinned).
  size_t samples = 0, thin_samples = 0;
  double thinnest_mm = std::numeric_limits<double>::infinity();
};

// Every piece of `pieces` measured side by side; `wall` is the minimum
// printing thickness (ExtractOptions::min_piece_thickness_mm). A ray ends
// on the cut when its end lies within wall / 4 of `cut` (the cut snaps to
// vertices within the minimum feature size of it).
Result<CutWalls> measure_cut_walls(const PartSet& pieces, const tet_edit::Plane& cut, double wall,
                                   Context& ctx);

// In pieces rebuilt from a split's scratch mesh (split.cpp's TrialMesh), a
// face without a neighbouring piece has in face_input the part across it
// (kNoInputFace: the input surface). The faces shared with a part are made
// interfaces (face_neighbor >= 0), so that, as on the delivered parts, only
// the pieces' input surface is sampled.
void mark_shared_faces(PartSet& pieces);

}  // namespace volseg::extract
