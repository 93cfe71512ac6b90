// Tet-mesh editing layer: the cut of a tet mesh along the zero set of a
// per-vertex field, linear along each edge (marching tetrahedra through
// conforming edge splits). Every edge whose ends have strictly opposite signs
// is split at its zero, with every tet around it (edge_bisection.h), until no
// edge of the cut tets crosses: each tet then lies on one side (all its
// values >= 0 or all <= 0), and the faces with three zero corners tile the
// piecewise-linear zero set. Tets stay positive (a corner moves to a point
// strictly inside its edge) and conforming; the outer surface stays exactly
// the input surface (a boundary face is only split on its own plane). The
// rounds share one EdgeSplitter, and each round's edges are those the last
// one skipped: a round costs the tets it splits, not a pass over the mesh.
//
// Minimum feature size (feature_size.h): a zero within ε of an edge end is
// taken at that end instead (its value set to 0; no vertex moves), unless the
// end is locked (then the edge is cut exactly, unless the end's value is zero
// up to rounding: 1e-12 of the edge's value range).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "tet_edit/edge_bisection.h"
#include "tet_edit/feature_size.h"
#include "volseg/context.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

struct LevelSetCutOptions {
  FeatureSize feature{0, 0.05, 1e-3};  // snap a zero within 5 % of its edge (or 1 µm) of an end
  uint32_t max_rounds = 400;           // rounds of split_edges (each splits edges whose tets no other split touched)
};

struct LevelSetCutStats {
  uint64_t edges_cut = 0;  // new vertices
  uint64_t snapped = 0;    // ends whose value was set to 0 instead of cutting near them
  uint32_t rounds = 0;
};

// field: #V values; new vertices get 0, snapped ends 0. tet_tag: #T, grows
// with the mesh (children take the parent's tag); only edges of tets with
// active(tag) are cut (the other tets around such an edge are split too).
// locked: vertices that must keep their value (e.g. on the outer surface),
// indexed by vertex, at most #V entries (vertices past its end are free). on_new_vertex(p, q, t, v) is called for every new
// vertex v = p + t (q - p), in order, so callers can carry other per-vertex
// data. Fails with kInternal after max_rounds, kCancelled/kDeadlineExceeded.
Result<LevelSetCutStats> cut_level_set(TetMesh& mesh, std::vector<double>& field, std::vector<uint32_t>& tet_tag,
                                       const std::function<bool(uint32_t)>& active,
                                       const std::vector<uint8_t>& locked,
                                       const std::function<void(uint32_t, uint32_t, double, uint32_t)>& on_new_vertex,
                                       const LevelSetCutOptions& options, Context& ctx);

// The crossing edges (ends of strictly opposite signs) of the active tets,
// each once with p < q and its zero t, in the order a pass over the tets
// meets them first (by tet, then local edge). cut_level_set lists its first
// round so; every later round's list is what this would give on the mesh
// then (tested), without the pass.
void crossing_edges(const TetMesh& mesh, const std::vector<double>& field, const std::vector<uint32_t>& tet_tag,
                    const std::function<bool(uint32_t)>& active, std::vector<EdgeCut>& out);

// The side of tet t after the cut: +1 if a corner is > 0, -1 if one is < 0,
// 0 if all four are 0 (a crossing tet has both: the cut was not finished).
int tet_side(const TetMesh& mesh, const std::vector<double>& field, uint32_t t);

}  // namespace volseg::tet_edit
