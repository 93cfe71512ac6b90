// Carving tet-scale interlocks out of a part (stage 4, before any split).
//
// A part P that must leave along d is locked where a tet S of a part still in
// place lies above some of P's material: moving P along d pushes that
// material into S. The material of P that collides with S is exactly
// P ∩ (S ⊕ K), with K the ray along -d; here K is a cone of small half-angle
// around -d, so the new faces lean away from d and clear it by a margin.
// That set is cut out exactly (plane cuts along the facets of the convex
// polyhedron S ⊕ K) and given to S's region. The idea: cones compose, so the
// material moved cannot lock P again, and every face it leaves between P
// and S's part lies on a facet of S ⊕ K, whose normal leans towards d.
// Nothing moves and no outer face changes region: a source whose carved set
// would take an outer face of P is skipped (its cuts stay, as a harmless
// refinement).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"
#include "tet_edit/plane_cut.h"

namespace volseg::extract {

using tet_edit::BoundaryIndex;
using tet_edit::CutScratch;
using tet_edit::Plane;
using tet_edit::StampSet;

struct CarveSource {
  std::array<Vec3, 4> corners{};  // the locking tet's vertices
  uint32_t region = 0;            // its region, which receives the carved material
  uint32_t tet = 0;               // a tet of the mesh inside S (S itself, or a piece of it)
};

struct CarveOptions {
  double sin_tilt = 3e-3;        // the cone's half-angle (sine): new faces clear d by about this
  int generators = 6;            // rays spanning the polyhedral cone
  double snap_tolerance = 1e-9;  // mm: vertices this close to a facet are on it
  double feature_rel = 0;        // minimum feature size of the cuts (tet_edit/feature_size.h):
  double feature_mm = 0;         // a cut point within max(rel × edge, mm) of an edge end snaps to it
  double max_volume_mm3 = 0;     // per source: larger carved sets are skipped (0: no limit)
  size_t max_new_tets = 0;       // stop taking sources once the cuts made this many tets (0: no limit)
  size_t new_tets_before = 0;    // made by earlier passes of the same carving: they count against it too
};

struct CarveResult {
  size_t sources_used = 0, sources_skipped = 0, sources_empty = 0;
  size_t moved_tets = 0;
  double moved_volume_mm3 = 0;
  size_t cuts = 0, new_tets = 0;
  std::string last_skip;  // why the last skipped source was skipped
  std::vector<uint32_t> skipped;  // indices into the sources
  bool over_budget = false;       // stopped at max_new_tets (with new_tets_before); later sources were not tried
};

// Marks and indexes sized for the mesh, reused by the carvings of a stage
// (allocating and zeroing them per carving cost as much as its cuts).
struct CarveScratch {
  CutScratch cut;
  StampSet seen;
  BoundaryIndex records;
};

// The facets of S ⊕ K as planes (outward unit normals): x is inside when
// n·(x - anchor) <= 0 for every plane. `d` is unit.
std::vector<Plane> minkowski_cone_facets(const std::array<Vec3, 4>& corners, const Vec3& d,
                                         double sin_tilt, int generators);

// Carves each source in turn out of `region` (see above). `scratch` is a
// region id not in use; it is free again afterwards.
Result<CarveResult> carve_under(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t region,
                                uint32_t scratch, const std::vector<CarveSource>& sources,
                                const Vec3& d, const CarveOptions& options, Context& ctx,
                                CarveScratch* scratch_marks = nullptr);

// How much a carving along d would clip, before any cut: the number of the
// region's tets that each source's flood reaches, summed over the sources.
// Cheap (no cut is made), and it grows with the columns the cuts must go
// through, so it ranks the directions a carving can take by their cost.
size_t carve_reach(const TetMesh& mesh, const std::vector<uint32_t>& tet_region, uint32_t region,
                   const std::vector<CarveSource>& sources, const Vec3& d, const CarveOptions& options,
                   StampSet* seen = nullptr);

}  // namespace volseg::extract
