// The paper's literal §3.2 proposal: per region an RBF implicit surface
// f(p) = g(p) + sum λ_i |p - p_i| (Eqs. 2-4, linear kernel, linear g) through
// the region's boundary points (f = 0) and off-surface points p_i + s n_i
// (f = s) whose normals n_i point away from the fixed point c of Eq. (5)
// (Eq. 6). Tets with a vertex where f < 0 are inner; of the inner and outer
// sides reachable from the region's patch, the one with the smaller interface
// area becomes the region's claim. Conflicts and unclaimed tets go by Eq. (7).
//
// Known to fail on curved models (docs/method-partition.md): on a sphere c is
// the centre, the normals are the surface normals and f = 0 hugs the outer
// surface instead of spanning the loop. Kept as an option, measured.
#pragma once

#include <cstdint>
#include <vector>

#include "partition/topology.h"
#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/partition.h"
#include "volseg/regions.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

struct RbfFit {
  std::vector<Vec3> centers;   // normalised coordinates: loop samples, then off-surface points
  std::vector<double> lambda;  // Eq. (2) kernel weights
  double g0 = 0;               // g(p) = g0 + g1 · p (normalised coordinates)
  Vec3 g1{0, 0, 0};
  Vec3 origin{0, 0, 0};
  double scale = 1;            // normalised = (p - origin) / scale

  double operator()(const Vec3& p) const;  // sign as the paper's f; 0 on the loops
};

struct RbfRegionFit {
  RbfFit f;
  Vec3 c{0, 0, 0};            // Eq. (5) fixed point (or the centroid fallback)
  double condition = 0;       // of the Eq. (5) 3x3 system
  bool fallback = false;      // centroid used
  uint32_t samples = 0;       // loop points (the system has up to twice as many)
  double residual = 0;        // max |f(x_i) - d_i| / offset at the interpolation points
};

// Fits the region's implicit function. offset_mm: the Eq. (6) distance.
// Regions without loops have nothing to fit (kInvalidOption).
Result<RbfRegionFit> fit_region_rbf(const TriMesh& surface, const Region& region, const PartitionOptions& o,
                                    double offset_mm);

struct RbfStats {
  uint64_t conflict_tets = 0, unclaimed_tets = 0;
  double fit_seconds = 0, classify_seconds = 0, resolve_seconds = 0;
};

Status rbf_proposal(const TetMesh& mesh, const TetTopology& topo, const TriMesh& surface, const Regions& regions,
                    const PartitionOptions& options, std::vector<uint32_t>& tet_region, RbfStats& stats,
                    std::vector<RegionProposalStats>& per_region, Context& ctx);

}  // namespace volseg::detail
