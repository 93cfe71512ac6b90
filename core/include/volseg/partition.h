// Stage 2 (paper §3.2): the initial volume partition. Every tet of the
// stage-1 mesh gets the id of one surface region (regions.h); the tets of a
// region form its solid part. Tets with a boundary face keep their face's
// region (attribute conformance), the rest follow a proposal that spans each
// boundary loop with a low-curvature interface, and a cleanup makes every part
// one face-connected solid whose boundary is a closed 2-manifold.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/regions.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg {

enum class ProposalMethod {
  kHarmonic,  // one harmonic field per region, tet to the largest (random walker, Grady 2006)
  kRbf,       // the paper's literal RBF implicit surface per region, Eqs. (2)-(7)
};

enum class HarmonicWeights {
  kUniform,              // w = 1 per tet-mesh edge
  kInverseSquaredLength  // w = 1 / |edge|²
};

enum class InterfaceMethod {
  kStaircase,  // whole tets to the largest mean field: interfaces are tet faces
  kLevelSet,   // the mesh cut along the fields' level sets (marching tets; kHarmonic only)
};

struct PartitionOptions {
  ProposalMethod method = ProposalMethod::kHarmonic;  // proposal for the interior tets
  InterfaceMethod interface = InterfaceMethod::kStaircase;  // how the harmonic fields become parts
  double level_set_snap_rel = 0.15;  // kLevelSet: a cut within this fraction of its edge of an end ...
  double level_set_snap_mm = 1e-3;   // ... or within this distance (mm) goes through that end
  double level_set_data_mm = 0;      // kLevelSet: > 0: smooth Dirichlet data, a soft-max of signed
                                     // geodesic distances to the loops at this scale (soft_dirichlet.h)
  uint32_t level_set_rim_levels = 1;  // kLevelSet: times the interface edges from the outer surface are
                                      // bisected after cleanup (partition/rim_refinement.h; 0: never)

  // kHarmonic
  HarmonicWeights weights = HarmonicWeights::kUniform;  // positive: the maximum principle holds
  double solver_tolerance = 1e-5;     // CG stops at |r| <= tolerance * |b| (relative residual)
  uint32_t solver_max_iterations = 5000;  // per field; not converging is an error
  bool warm_start = true;             // start CG from the nearest surface vertex's labels

  // kRbf
  uint32_t rbf_max_control_points = 400;  // boundary points per region, sampled evenly along loops
  double rbf_offset_rel = 0.02;  // Eq. (6) off-surface offset as a fraction of the bbox diagonal
  double rbf_offset_mm = 0;      // > 0: the offset in mm instead (the paper's Eq. (6) uses 1 unit)
  double rbf_max_condition = 1e8;  // Eq. (5) 3x3 system above this: centroid fallback (paper)

  // Thickness step (partition/thin_walls.h), after the cleanup: from region r's painted faces at least
  // this far from r's loops, rays along the inward normal of this length; the tets of other parts they
  // enter (not forced, not needed by their own part's rays) go to r, and the cleanup runs again.
  // 0: off. segment() replaces a positive value by smooth.min_thickness_mm.
  double min_thickness_mm = 1.0;
  // Small patches bounded to their hulls (partition/patch_hulls.h): a patch whose hull (moved
  // min_thickness_mm under its paint) holds at most this share of the mesh's volume keeps its region,
  // thickness-step growth included, inside that hull, and owns the hull. 0: off (the default: on the
  // DIP socket, 0.05 freed its contacts but not its legs, docs/method-partition.md).
  double small_patch_volume = 0;

  // Cleanup
  uint32_t max_cleanup_rounds = 30;  // rounds of (connectivity, manifold) repair per attempt
  uint32_t max_refine_rounds = 8;    // attempts that split boundary tets for room before failing

  // The caller knows that every tet neighbour names the tet back (discretize() checked
  // TetGen's, tet_edit keeps them so): the first topology build checks indices only.
  bool neighbors_mutual = false;
};

struct RegionProposalStats {
  uint32_t region = 0;
  uint32_t control_points = 0;     // kRbf: loop samples used (the system has twice as many)
  double eq5_condition = 0;        // kRbf: condition number of the Eq. (5) 3x3 system (inf: singular)
  bool eq5_fallback = false;       // kRbf: c is the centroid of the region's surface points
  Vec3 fixed_point{0, 0, 0};       // kRbf: the point c of Eq. (5)/(6)
  double rbf_residual = 0;         // kRbf: max |f - d| / offset at the interpolation points
  bool chose_inner = false;        // kRbf: the inner side (f < 0) had the smaller interface
  double inner_interface_mm2 = 0;  // kRbf: interface area of the inner side
  double outer_interface_mm2 = 0;  // kRbf: interface area of the outer side
  uint64_t claimed_tets = 0;       // kRbf: non-boundary tets the region claimed
  uint32_t solver_iterations = 0;  // kHarmonic: CG iterations of this region's field (0: derived)
};

struct PartitionStats {
  ProposalMethod method = ProposalMethod::kHarmonic;
  uint64_t tets = 0;
  uint64_t fixed_tets = 0;   // tets with a boundary face (keep their face's region)
  uint64_t forced_tets = 0;  // tets whose region the surface dictates (boundary face, or a vertex or
                             // edge inside a patch): only the rest is up to the proposal
  uint64_t bisected_edges = 0;  // edges split because a tet touched the inside of two patches
  InterfaceMethod interface = InterfaceMethod::kStaircase;
  uint64_t level_set_cut_edges = 0;   // kLevelSet: edges split at the level sets (new vertices)
  uint64_t level_set_snapped = 0;     // kLevelSet: edge ends taken as on the level set instead
  uint32_t level_set_rounds = 0;      // kLevelSet: rounds of edge splits, over all regions' cuts
  uint64_t level_set_forced_tets = 0; // kLevelSet: tets whose side the surface overruled
  double level_set_seconds = 0;       // kLevelSet: the cut and the labels
  uint64_t level_set_rim_edges = 0;   // kLevelSet: interface edges bisected next to the outer surface

  // Timings, wall seconds.
  double setup_seconds = 0;     // topology, fixed regions
  double proposal_seconds = 0;  // fields or RBF fits and classification, of which:
  double build_seconds = 0;     //   kHarmonic: Laplacian system; kRbf: Eq. (5) and the dense fits
  double solve_seconds = 0;     //   kHarmonic: CG solves; kRbf: evaluation and side choice
  double assign_seconds = 0;    //   kHarmonic: argmax per tet; kRbf: Eq. (7) for conflicts/unclaimed
  double cleanup_seconds = 0;
  double total_seconds = 0;

  // kHarmonic
  uint64_t solver_unknowns = 0;    // interior vertices
  uint64_t solver_nonzeros = 0;    // of the reduced Laplacian
  uint64_t solver_iterations = 0;  // summed over fields
  double solver_max_residual = 0;  // relative, worst field

  // kRbf: Eq. (7) resolution.
  uint64_t conflict_tets = 0;   // claimed by several regions
  uint64_t unclaimed_tets = 0;  // claimed by none

  // Cleanup: tets reassigned by each step, and how often it acted.
  uint64_t island_tets = 0;     // in components without boundary tets, moved to a neighbour
  uint64_t islands = 0;
  uint64_t join_tets = 0;       // flipped to join a region's split boundary tets
  uint64_t joins = 0;
  uint64_t manifold_tets = 0;   // flipped to make part boundaries manifold at vertices
  uint64_t manifold_fixes = 0;  // vertex repairs
  uint64_t initial_nonmanifold_vertices = 0;  // before the first manifold repair
  uint32_t cleanup_rounds = 0;
  uint64_t refined_tets = 0;   // boundary tets split at their centroid to give the cleanup room
  uint64_t split_stars = 0;       // stuck vertices whose star was split off the surface
  uint64_t star_split_edges = 0;  // edges bisected for those splits
  uint32_t refine_rounds = 0;     // attempts that needed such refinements

  // Thickness step (PartitionOptions::min_thickness_mm).
  uint64_t thin_wall_tets = 0;            // tets moved to the region whose paint they were too close to
  uint64_t thin_wall_ray_tets = 0;        // tets its rays entered, counted per ray
  uint64_t thin_wall_cleanup_tets = 0;    // tets the cleanup after the step reassigned
  double thin_wall_seconds = 0;           // the step itself (the cleanup after it is in cleanup_seconds)

  std::vector<RegionProposalStats> regions;  // one per region
};

struct Partition {
  std::vector<uint32_t> tet_region;  // #T region id (Regions::regions index) per tet
  PartitionStats stats;
};

// tets: the stage-1 mesh (discretize()); surface: the validated input it was
// built from; regions: find_regions(surface.mesh). Fails with kInternal when
// the three do not fit together, kPartitionFailed (naming the vertex or region)
// when the cleanup cannot make every part valid, kCancelled/kDeadlineExceeded.
//
// Some meshes admit no valid partition: boundary tets of other regions can
// wall a region's boundary tets apart, or fix a vertex's star so that two
// parts cannot both be manifold there (common at sharp label edges). Then the
// tets involved are split in place at their centroids (sub-tet k keeps face
// k; new vertices and tets are appended, the input's vertices stay first,
// boundary faces and labels follow) and the cleanup runs again. tet_region
// indexes the mesh as it is on return.
Result<Partition> partition(TetMesh& tets, const AttributedMesh& surface, const Regions& regions,
                            const PartitionOptions& options, Context& ctx);

// What partition() guarantees, checked independently of how it got there.
struct PartitionCheck {
  uint64_t unassigned_tets = 0;       // region id out of range
  uint64_t nonconforming_tets = 0;    // tets with a boundary face not in that face's region
  uint64_t extra_components = 0;      // face-connected components beyond one per region
  uint64_t nonmanifold_vertices = 0;  // vertices where some part's boundary is not a disk
  std::string first_problem;          // where the first problem is, empty when ok()

  bool ok() const {
    return unassigned_tets == 0 && nonconforming_tets == 0 && extra_components == 0 &&
           nonmanifold_vertices == 0;
  }
};
Result<PartitionCheck> check_partition(const TetMesh& tets, const Regions& regions,
                                       const std::vector<uint32_t>& tet_region);

}  // namespace volseg
