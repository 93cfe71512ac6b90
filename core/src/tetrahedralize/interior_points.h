// Points for TetGen to insert (-i) into a mesh whose boundary it keeps (-Y)
// (docs/method.md §3.1, "Size"). Keeping CAD-class surfaces, whose faces are
// much coarser than the tets, TetGen's own refinement adds almost nothing:
// every circumcentre it would insert encroaches a kept face (the KiCad LQFP:
// 6,930 tets whatever the volume bound, for 300,000 asked). Points given to
// it do go in, so these fill the solid to the size asked: a body-centred
// cubic lattice, jittered (a seeded hash of the lattice index: the same
// points every run, and no four coplanar or five cospherical by
// construction, which made TetGen abort in scoutpoint), inside the solid
// only (ray parity along lattice columns) and at least a clearance from the
// surface (CGAL's AABB tree), so the tets between them and the kept faces
// are not slivers and no point sits on a face.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg::tetra {

struct InteriorPointsOptions {
  double spacing_mm = 1;   // the lattice's cube edge h: 2 points per h^3 (> 0)
  double clearance = 0.6;  // the least distance from the surface, x the lattice's
                           // nearest-neighbour distance (sqrt(3)/2 h)
  double jitter = 0.15;    // the largest displacement along each axis, x h (< clearance / 2)
  uint64_t seed = 0x766f6c7365672d69ull;  // the jitter's hash seed
};

struct InteriorPoints {
  std::vector<double> xyz;  // x, y, z of each point
  double spacing_mm = 0;    // the lattice's cube edge that made them
  double clearance_mm = 0;  // every point is at least this far from the surface
  size_t count() const { return xyz.size() / 3; }
};

// The lattice points inside `surface` (closed, outward or inward: parity does
// not care) and at least the clearance from it. Errors: kInvalidOption for a
// spacing that is not positive and finite or gives more than max_points
// lattice sites in the bounding box; kCancelled / kDeadlineExceeded from ctx.
Result<InteriorPoints> interior_points(const TriMesh& surface, const InteriorPointsOptions& o,
                                       Context& ctx, size_t max_points = 20'000'000);

// The lattice with its spacing chosen (a few rounds of h x (got / count)^(1/3),
// starting from the solid's volume) so that about `count` points come out,
// within kCountSlack; fewer when the solid cannot hold them at any spacing
// the clearance allows. volume_mm3 > 0.
constexpr double kCountSlack = 0.05;
Result<InteriorPoints> interior_points_for_count(const TriMesh& surface, size_t count,
                                                 double volume_mm3, InteriorPointsOptions o,
                                                 Context& ctx);

}  // namespace volseg::tetra
