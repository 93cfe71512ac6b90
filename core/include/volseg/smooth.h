// Stage 3 (paper §3.3): smooth the interfaces between neighbouring parts
// towards minimal surfaces, keeping a minimum wall thickness to the outer
// surface (Algorithm 1, Eqs. 8-11).
//
// Only global vertex positions change; the tet mesh's connectivity, the parts'
// faces and the interfaces' triangles stay as they are. Outer-surface vertices
// never move and every move is accepted only if all tets around the moved
// vertices stay positively oriented, so the tets still tile the input solid:
// parts stay closed, manifold and free of intersections, do not overlap, and
// their volumes still add up to the input's volume. Neighbouring parts share
// their interface vertices by global index, so both sides move together.
//
// Vertex classes of an interface (the pair of parts a < b):
//   outer     on a face of the outer surface: fixed (the boundary loop)
//   junction  on two or more interfaces (three or more parts meet): fixed, or
//             smoothed along its junction curve (SmoothOptions::junctions)
//   free      the rest: one gene alpha_i of the DE each (Eq. 8)
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/parts.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg {

enum class SmoothMethod {
  kDifferentialEvolution,  // Algorithm 1: DE/rand/1/bin over per-vertex Laplacian steps
  kFairing,                // iterated Laplacian steps (Eq. 8 with alpha = fairing_step), same guards
};

enum class DeScope {
  kInterface,  // Algorithm 1 as written: one DE over all genes of an interface (the default)
  kVertex,     // a DE per free vertex over the Eq. 11 terms its gene changes, colour class after
               //   class, side by side within a class: cheaper evaluations, but it stalls at a
               //   higher mean |H| (docs/method.md §3.3)
};

enum class LaplacianWeights {
  kUniform,    // Eq. 10 with omega_ij = 1 (the paper's choice)
  kCotangent,  // omega_ij = cot a + cot b, clamped at 0: steps along the area gradient
};

enum class JunctionMode {
  kFixed,  // vertices where three or more parts meet never move
  kCurve,  // 1-D Laplacian along each junction curve, curve ends fixed
};

struct SmoothOptions {
  SmoothMethod method = SmoothMethod::kDifferentialEvolution;  // the paper's DE by default
  double min_thickness_mm = 1.0;  // Algorithm 1 F_o: no vertex may come closer to the outer surface
  bool allow_moves_away = true;   // a vertex already too close may move if it gets no closer
  double gamma = 0.1;             // Eq. 11 weight of the summed Laplacian lengths

  // DE/rand/1/bin [Storn & Price 1997] per outer iteration: one run per vertex or per interface.
  DeScope de_scope = DeScope::kInterface;
  double de_f = 0.5;          // F, differential weight (0, 2]
  LaplacianWeights de_weights = LaplacianWeights::kUniform;  // d_i of Eqs. 8-11
  // kVertex: one gene per run, populations seeded with alpha 0 (stay) and 1 (the Laplacian step).
  uint32_t vertex_population = 8;   // NP (4-64)
  uint32_t vertex_generations = 8;  // generations at most (>= 1)
  double vertex_tolerance = 1e-3;   // a run stops once its genes span at most this (>= 0)
  // kInterface: one run over all genes of an interface (G 30 until issue 25: the same area
  // and mean |H| within the seed-to-seed spread, in a third of the evaluations).
  uint32_t population = 16;   // NP, individuals (>= 4)
  double de_cr = 0.9;         // CR, crossover probability [0, 1]
  uint32_t generations = 10;  // DE generations per outer iteration (>= 1)

  // Algorithm 1 outer loop (line 8 read as: stop after T_N or once an
  // iteration improves f* by less than delta * f*).
  uint32_t outer_iterations = 30;  // T_N (>= 1)
  double delta = 1e-4;             // relative improvement below which an interface stops

  // kFairing
  double fairing_step = 0.5;     // alpha of every free vertex per sweep (0, 1]
  uint32_t fairing_sweeps = 1;   // Jacobi sweeps per outer iteration (>= 1)
  LaplacianWeights fairing_weights = LaplacianWeights::kUniform;  // d_i of the fairing steps

  JunctionMode junctions = JunctionMode::kCurve;  // how vertices of >= 3 parts are treated
  double junction_step = 0.5;    // 1-D Laplacian step along junction curves (0, 1]
  bool relax_interior = false;   // Laplacian on tet vertices off every part surface, between iterations
  double min_volume_ratio = 0.02;  // a tet may not shrink below this fraction of its initial volume
  uint32_t backtracking = 3;  // halvings of a rejected move before it is reverted (0: Algorithm 1)

  uint64_t seed = 1;      // with the interface index (and kVertex: the iteration and vertex) seeds the DE's draws
  bool parallel = true;   // TBB over interfaces, DE trials, vertices (results do not depend on it)
};

struct InterfaceSmoothStats {
  uint32_t a = 0, b = 0;            // the interface's parts
  size_t vertices = 0;              // vertices of the interface
  size_t free_vertices = 0;         // vertices with a gene
  size_t outer_vertices = 0;        // on the outer surface (fixed)
  size_t junction_vertices = 0;     // on two or more interfaces
  size_t kept_vertices = 0;         // would be free, kept: in a component with no fixed vertex
                                    //   (it would shrink to a point) or on a non-positive input tet
  double area_before_mm2 = 0, area_after_mm2 = 0;
  // surface_metrics (metrics.h): mean |H| over the interface's interior vertices.
  double mean_abs_h_before = 0, mean_abs_h_after = 0;  // 1/mm
  std::vector<double> fitness;      // Eq. 11 f* before the first and after each outer iteration
  uint32_t iterations = 0;          // outer iterations in which the interface took part
  uint64_t thickness_rejections = 0;  // free-vertex moves rejected by the thickness constraint
  uint64_t inversion_rejections = 0;  // free-vertex moves rejected to keep tets positive
  uint64_t fitness_rejections = 0;    // iterations whose proposal was undone: f* rose after the guards
  uint64_t quality_rejections = 0;    // rounds that undid moves because area or mean |H| rose (f* fell)
  size_t thin_vertices_before = 0;  // free vertices closer than min_thickness at the start
  size_t thin_vertices_after = 0;   // ... and at the end
  size_t frozen_vertices = 0;       // free vertices that never moved and hit the thickness limit
  double frozen_band_max_mm = 0;    // largest distance along the interface from its outer loop
  double frozen_band_mean_mm = 0;   //   of a frozen vertex, and the mean (0: none frozen)
  uint64_t fitness_evaluations = 0;  // kInterface: of Eq. 11 over the interface; kVertex: of one
                                     //   vertex's terms (local_energy.h), plus 2 whole per iteration
};

struct SmoothStats {
  std::vector<InterfaceSmoothStats> interfaces;  // parallel to PartSet::interfaces
  std::vector<double> fitness;  // summed f* of all interfaces, before and after each iteration
  uint32_t iterations = 0;      // outer iterations run (the longest interface)
  size_t junction_curve_vertices = 0;  // junction vertices smoothed along their curve
  size_t junction_fixed_vertices = 0;  // junction vertices kept (curve ends, branchings)
  uint64_t junction_thickness_rejections = 0, junction_inversion_rejections = 0;
  uint64_t junction_fitness_rejections = 0;  // junction moves on an interface undone: its f* rose
  size_t interior_vertices = 0;         // tet vertices relaxed between iterations
  uint64_t interior_inversion_rejections = 0;
  size_t degenerate_tets = 0;   // non-positive tets in the input: their vertices never move
  double area_before_mm2 = 0, area_after_mm2 = 0;  // all interfaces
  uint64_t fitness_evaluations = 0;
  double seconds = 0;          // wall time of smooth_interfaces
  double setup_seconds = 0;    // vertex classes, interface meshes, distance tree
  double optimize_seconds = 0; // DE / fairing proposals
  double guard_seconds = 0;    // thickness and inversion checks, interior relaxation
};

struct SmoothResult {
  std::vector<Vec3> positions;  // new global positions (PartSet::positions / TetMesh::positions)
  SmoothStats stats;
};

// tets: the stage-1 mesh the parts came from (its positions are replaced by
// parts.positions, which must have the same size); input: the outer surface
// the minimum thickness is measured to. Apply the result with
// update_positions(parts, result.positions) and copy it into the tet mesh.
// Fails with kInvalidOption for out-of-range options or inputs that do not
// fit together, kCancelled / kDeadlineExceeded from ctx, kInternal if CGAL
// fails. Deterministic for a seed: results do not depend on thread count.
Result<SmoothResult> smooth_interfaces(const TetMesh& tets, const PartSet& parts,
                                       const TriMesh& input, const SmoothOptions& options,
                                       Context& ctx);

}  // namespace volseg
