// The level-set interface (issue 21, docs/method-partition.md "Level-set
// interfaces"): instead of giving whole tets to the largest mean field (a
// staircase of tet faces), the mesh is cut along the fields' level sets
// (tet_edit/level_set_cut.h) and each tet takes the region of its side.
#pragma once

#include <cstdint>
#include <vector>

#include "partition/topology.h"
#include "tet_edit/level_set_cut.h"

namespace volseg::detail {

struct LevelSetStats {
  uint64_t edges_cut = 0, snapped = 0;
  uint32_t rounds = 0;
};

// fields: #regions x #V harmonic fields (harmonic_proposal); they grow with
// the mesh (linear along each cut edge). Regions are taken in index order:
// region r is cut off the tets not yet taken along phi_r = u_r - max u_s (s
// not yet taken, s != r) = 0 and takes the tets on the positive side; the
// last region takes the rest. Where three regions meet, the earlier region's
// sheet is the exact piecewise-linear level set and the later ones end on it.
// topo: of the mesh before the cut (its surface vertices are locked: their
// values are the Dirichlet data, and a level set through the loop passes
// through them exactly). tet_region: #T on return, for the cut mesh; the
// caller rebuilds the topology and enforces the forced regions.
Status level_set_labels(TetMesh& mesh, const TetTopology& topo, std::vector<std::vector<double>>& fields,
                        const tet_edit::LevelSetCutOptions& options, std::vector<uint32_t>& tet_region,
                        LevelSetStats& stats, Context& ctx);

}  // namespace volseg::detail
