// Smooth Dirichlet data for the level-set interface (issue 21, docs/method.md
// "Smooth interfaces"). The harmonic extension of a region's indicator has a
// level set that leaves the surface at right angles to it and bulges between
// (3.9 mm on the cap): the smoother then has to pull a tet-scale bulge flat by
// local Laplacian steps, which converge slowly. With data that vary smoothly
// across the loop (a soft-max of signed geodesic distances to each region's
// loops), the level set still passes through the loop exactly but starts much
// closer to the spanning surface (the harmonic extension of a linear function
// is that function: a planar loop on a sphere gets a nearly flat level set).
#pragma once

#include <vector>

#include "partition/topology.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

// #regions x #V data, meaningful at surface vertices (0 elsewhere):
// g_r(s) = exp(d_r(s) / tau) / sum_k exp(d_k(s) / tau), d_r the signed
// distance along surface edges (Dijkstra) from s to the loops of region r,
// positive inside r's patch. They sum to 1 at every surface vertex; on a loop
// between regions r and s, g_r = g_s exactly (both distances are 0), and
// inside r's patch g_r is the largest, so every level set between two regions
// still passes through their loop and nowhere else on the surface. A region
// without loops (the whole surface) gets its indicator.
std::vector<std::vector<double>> soft_region_data(const TetMesh& mesh, const TetTopology& topo, double tau_mm);

}  // namespace volseg::detail
