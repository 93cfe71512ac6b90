// Default proposal for §3.2: the multi-label random walker (Grady 2006) on
// the tet-mesh vertex graph. One harmonic field per region with the region's
// indicator as Dirichlet data on the surface; each interior tet goes to the
// region with the largest mean field over its vertices. The 1/2 level set
// between two regions leaves the surface at their common loop and, being a
// level set of a harmonic function, is smooth and spans the loop instead of
// hugging the outer surface.
#pragma once

#include <cstdint>
#include <vector>

#include "partition/patch_hulls.h"
#include "partition/topology.h"
#include "volseg/context.h"
#include "volseg/partition.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

struct HarmonicStats {
  uint64_t unknowns = 0, nonzeros = 0;
  uint32_t fields_solved = 0;                 // one region's field is 1 - the others
  uint64_t iterations = 0;                    // summed over fields
  double max_residual = 0;                    // relative, worst field
  std::vector<uint32_t> region_iterations;    // per region, 0 for the derived field
  uint64_t hull_bounded_tets = 0;             // tets a small patch's hull kept from its region
  double build_seconds = 0, solve_seconds = 0, assign_seconds = 0;
};

// Sets tet_region for every tet: fixed tets keep their region, the others take
// the region of the largest mean field among those whose hull (if given,
// patch_hulls.h) admits the tet, or of all when none does. fields, if given, receives each
// region's field at every vertex (#regions x #V; with one region, empty).
Status harmonic_proposal(const TetMesh& mesh, const TetTopology& topo, const PartitionOptions& options,
                         std::vector<uint32_t>& tet_region, HarmonicStats& stats, Context& ctx,
                         std::vector<std::vector<double>>* fields = nullptr,
                         const std::vector<PatchHull>* hulls = nullptr);

// Solvers measured for the fields (docs/method-partition.md); the proposal
// uses kPcg.
enum class FieldSolver {
  kPcg,          // Jacobi-preconditioned CG, TBB-parallel and deterministic
  kEigenCg,      // Eigen::ConjugateGradient, diagonal preconditioner
  kEigenCgIc,    // Eigen::ConjugateGradient, IncompleteCholesky preconditioner
  kEigenLdlt,    // Eigen::SimplicialLDLT: one factorisation, one solve per field
};

struct FieldResult {
  std::vector<double> values;  // #V field at every tet-mesh vertex
  uint32_t iterations = 0;     // 0 for the direct solver
  double relative_residual = 0;
  double factor_seconds = 0, solve_seconds = 0;
};

// The field of `region` at every tet-mesh vertex (for measurements and tests).
Result<FieldResult> harmonic_field(const TetMesh& mesh, const TetTopology& topo, const PartitionOptions& options,
                                   uint32_t region, FieldSolver solver, Context& ctx);

}  // namespace volseg::detail
