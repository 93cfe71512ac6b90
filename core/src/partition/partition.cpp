#include "volseg/partition.h"

#include <algorithm>
#include <chrono>
#include <string>

#include "partition/cleanup.h"
#include "partition/conflict_rounds.h"
#include "partition/harmonic_proposal.h"
#include "partition/hull_refinement.h"
#include <cmath>

#include "partition/level_set_labels.h"
#include "partition/patch_hulls.h"
#include "partition/rim_refinement.h"
#include "partition/rbf_proposal.h"
#include "partition/thin_walls.h"
#include "partition/vertex_star.h"
#include "tet_edit/centroid_split.h"
#include "tet_edit/edge_bisection.h"

namespace volseg {
namespace {

using Clock = std::chrono::steady_clock;
// Passes of the hull refinement: each halves how far a forced tet reaches past its hull.
constexpr uint32_t kHullRefineRounds = 3;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

Status check_options(const PartitionOptions& o) {
  auto bad = [](const std::string& s) { return make_error(ErrorCode::kInvalidOption, "partition: " + s); };
  if (!(o.solver_tolerance > 0 && o.solver_tolerance < 1)) return bad("solver_tolerance must be in (0, 1)");
  if (o.solver_max_iterations == 0) return bad("solver_max_iterations must be positive");
  if (o.rbf_max_control_points < 3) return bad("rbf_max_control_points must be at least 3");
  if (!(o.rbf_offset_rel > 0) && !(o.rbf_offset_mm > 0)) return bad("the RBF offset must be positive");
  if (!(o.rbf_max_condition >= 1)) return bad("rbf_max_condition must be at least 1");
  if (o.max_cleanup_rounds == 0) return bad("max_cleanup_rounds must be positive");
  if (o.max_refine_rounds > 64) return bad("max_refine_rounds must be at most 64");
  if (!(o.level_set_snap_rel >= 0 && o.level_set_snap_rel < 0.5)) return bad("level_set_snap_rel must be in [0, 0.5)");
  if (!(o.level_set_snap_mm >= 0)) return bad("level_set_snap_mm must be non-negative");
  if (!(o.level_set_data_mm >= 0) || !std::isfinite(o.level_set_data_mm))
    return bad("level_set_data_mm must be finite and non-negative");
  if (!(o.min_thickness_mm >= 0) || !std::isfinite(o.min_thickness_mm))
    return bad("min_thickness_mm must be finite and non-negative");
  if (!(o.small_patch_volume >= 0 && o.small_patch_volume <= 1)) return bad("small_patch_volume must be in [0, 1]");
  if (o.level_set_rim_levels > 8) return bad("level_set_rim_levels must be at most 8");
  if (o.interface == InterfaceMethod::kLevelSet && o.method != ProposalMethod::kHarmonic)
    return bad("the level-set interface needs the harmonic proposal");
  return Status::Ok();
}

void count_forced(const TetMesh& tets, const detail::TetTopology& topo, PartitionStats& st) {
  st.tets = tets.num_tets();
  st.fixed_tets = st.forced_tets = 0;
  for (uint32_t r : topo.boundary_region) st.fixed_tets += r != detail::kNoRegion;
  for (uint32_t r : topo.fixed) st.forced_tets += r != detail::kNoRegion;
}

// The level-set interface: cut the mesh along the fields' level sets, label
// the tets by side, then let the surface's forced regions overrule (a tet with
// a boundary face whose corners all lie on loops may fall on the wrong side).
Status cut_at_level_sets(TetMesh& tets, const AttributedMesh& surface, const Regions& regions,
                         const PartitionOptions& options, std::vector<std::vector<double>>& fields,
                         Result<detail::TetTopology>& topo, Partition& out, Context& ctx) {
  const auto t0 = Clock::now();
  tet_edit::LevelSetCutOptions cut;
  cut.feature = tet_edit::FeatureSize(0, options.level_set_snap_rel, options.level_set_snap_mm);
  detail::LevelSetStats ls;
  if (Status s = detail::level_set_labels(tets, *topo, fields, cut, out.tet_region, ls, ctx); !s) return s;
  topo = detail::build_tet_topology(tets, surface.mesh.num_faces(), regions, detail::AdjacencyCheck::kIndices);
  if (!topo.ok()) return topo.error();
  if (!topo->conflicts.empty()) return make_error(ErrorCode::kInternal, "partition: the level-set cut made a conflict");
  PartitionStats& st = out.stats;
  for (uint32_t t = 0; t < tets.num_tets(); ++t) {
    const uint32_t f = topo->fixed[t];
    if (f != detail::kNoRegion && out.tet_region[t] != f) out.tet_region[t] = f, ++st.level_set_forced_tets;
  }
  st.level_set_cut_edges = ls.edges_cut;
  st.level_set_snapped = ls.snapped;
  st.level_set_rounds = ls.rounds;
  count_forced(tets, *topo, st);
  st.level_set_seconds = seconds_since(t0);
  return Status::Ok();
}

// The cleanup until the parts are valid, with refinement where no
// reassignment can work (at most options.max_refine_rounds attempts).
Status settle(TetMesh& tets, const AttributedMesh& surface, const Regions& regions, const PartitionOptions& options,
              Result<detail::TetTopology>& topo, Partition& out, detail::CleanupStats& cs, Context& ctx) {
  PartitionStats& st = out.stats;
  detail::Stuck stuck;
  std::vector<std::pair<uint32_t, uint32_t>> split;
  for (uint32_t attempt = 0;; ++attempt) {
    Status s = detail::cleanup_partition(tets, *topo, options.max_cleanup_rounds, out.tet_region, cs, stuck, ctx);
    if (s) break;
    auto give_up = [&] {
      Error e = s.error();
      if (attempt > 0)
        e.message += " (after " + std::to_string(attempt) + " refinement rounds: " + std::to_string(st.split_stars) +
                     " stars split, " + std::to_string(st.refined_tets) + " tets split at centroids)";
      return e;
    };
    if (attempt >= options.max_refine_rounds) return give_up();
    // No reassignment can fix it. At a vertex, forced tets of other regions
    // block every way through its star: split the star so that it touches
    // the surface only where the vertex does. Elsewhere (or if the star is
    // already split), give the cleanup free tets by centroid splits.
    split.clear();
    std::sort(stuck.vertices.begin(), stuck.vertices.end());
    stuck.vertices.erase(std::unique(stuck.vertices.begin(), stuck.vertices.end()), stuck.vertices.end());
    for (uint32_t v : stuck.vertices) detail::star_split_edges(tets, *topo, v, split);
    const size_t bisected = split.empty() ? 0 : tet_edit::bisect_all(tets, split, &out.tet_region);
    if (bisected > 0) {
      st.split_stars += stuck.vertices.size();
      st.star_split_edges += bisected;
    } else {
      if (stuck.tets.empty()) return give_up();
      st.refined_tets += tet_edit::split_at_centroids(tets, stuck.tets, out.tet_region);
    }
    ++st.refine_rounds;
    topo = detail::build_tet_topology(tets, surface.mesh.num_faces(), regions, detail::AdjacencyCheck::kIndices);
    if (!topo.ok()) return topo.error();
    // Interior edges were split: no tet can have gained a second region's contact.
    if (!topo->conflicts.empty()) return make_error(ErrorCode::kInternal, "partition: refinement made a conflict");
  }
  return Status::Ok();
}

}  // namespace

Result<Partition> partition(TetMesh& tets, const AttributedMesh& surface, const Regions& regions,
                            const PartitionOptions& options, Context& ctx) {
  const auto t_start = Clock::now();
  if (Status s = check_options(options); !s) return s.error();
  if (Status s = ctx.check(); !s) return s.error();
  ctx.progress("partition", 0);
  auto topo = detail::build_tet_topology(
      tets, surface.mesh.num_faces(), regions,
      options.neighbors_mutual ? detail::AdjacencyCheck::kIndices : detail::AdjacencyCheck::kMutual);
  if (!topo.ok()) return topo.error();
  Partition out;
  // Tets forced into two regions: their edges between the two contacts
  // bisected (conflict_rounds.h), then the topology of the refined mesh.
  if (!topo->conflicts.empty()) {
    auto bisected = detail::bisect_conflicts(tets, regions, std::move(topo->conflicts),
                                             4 * options.max_refine_rounds + 8, ctx);
    if (!bisected.ok()) return bisected.error();
    out.stats.bisected_edges += *bisected;
    topo = detail::build_tet_topology(tets, surface.mesh.num_faces(), regions, detail::AdjacencyCheck::kIndices);
    if (!topo.ok()) return topo.error();
    if (!topo->conflicts.empty()) return make_error(ErrorCode::kInternal, "partition: the bisection rounds left a conflict");
  }

  // The small patches' hulls (patch_hulls.h), as deep as the thickness step
  // grows; the tets across a plane parting two of them cut along it, and
  // their forced tets refined towards them (hull_refinement.h).
  const std::vector<detail::PatchHull> hulls =
      detail::small_patch_hulls(tets, *topo, options.min_thickness_mm, options.small_patch_volume);
  const bool bounded = std::any_of(hulls.begin(), hulls.end(), [](const detail::PatchHull& h) { return h.bounded; });
  const std::vector<detail::PatchHull>* bounds = bounded ? &hulls : nullptr;
  if (bounded) {
    auto cut = detail::cut_at_separators(tets, hulls, ctx);
    if (!cut.ok()) return cut.error();
    if (*cut > 0) {
      topo = detail::build_tet_topology(tets, surface.mesh.num_faces(), regions, detail::AdjacencyCheck::kIndices);
      if (!topo.ok()) return topo.error();
      if (!topo->conflicts.empty()) return make_error(ErrorCode::kInternal, "partition: the separator cut made a conflict");
    }
  }
  for (uint32_t round = 0; bounded && round < kHullRefineRounds; ++round) {
    if (Status s = ctx.check(); !s) return s.error();
    const size_t n = detail::refine_forced_to_hulls(tets, *topo, hulls);
    if (n == 0) break;
    out.stats.bisected_edges += n;
    topo = detail::build_tet_topology(tets, surface.mesh.num_faces(), regions, detail::AdjacencyCheck::kIndices);
    if (!topo.ok()) return topo.error();
    if (!topo->conflicts.empty()) return make_error(ErrorCode::kInternal, "partition: the hull refinement made a conflict");
  }

  PartitionStats& st = out.stats;
  st.method = options.method;
  st.interface = options.interface;
  count_forced(tets, *topo, st);
  st.setup_seconds = seconds_since(t_start);

  auto t0 = Clock::now();
  if (options.method == ProposalMethod::kHarmonic) {
    detail::HarmonicStats hs;
    const bool level_set = options.interface == InterfaceMethod::kLevelSet && topo->num_regions > 1;
    std::vector<std::vector<double>> fields;
    if (Status s = detail::harmonic_proposal(tets, *topo, options, out.tet_region, hs, ctx, level_set ? &fields : nullptr, bounds);
        !s)
      return s.error();
    if (level_set) {
      if (Status s = cut_at_level_sets(tets, surface, regions, options, fields, topo, out, ctx); !s) return s.error();
    }
    st.solver_unknowns = hs.unknowns;
    st.solver_nonzeros = hs.nonzeros;
    st.solver_iterations = hs.iterations;
    st.solver_max_residual = hs.max_residual;
    st.build_seconds = hs.build_seconds;
    st.solve_seconds = hs.solve_seconds;
    st.assign_seconds = hs.assign_seconds;
    st.regions.resize(topo->num_regions);
    for (uint32_t r = 0; r < topo->num_regions; ++r) {
      st.regions[r].region = r;
      st.regions[r].solver_iterations = hs.region_iterations[r];
    }
  } else {
    detail::RbfStats rs;
    if (Status s = detail::rbf_proposal(tets, *topo, surface.mesh, regions, options, out.tet_region, rs,
                                        st.regions, ctx);
        !s)
      return s.error();
    st.conflict_tets = rs.conflict_tets;
    st.build_seconds = rs.fit_seconds;
    st.solve_seconds = rs.classify_seconds;
    st.assign_seconds = rs.resolve_seconds;
    st.unclaimed_tets = rs.unclaimed_tets;
  }
  st.proposal_seconds = seconds_since(t0);
  ctx.progress("partition", 0.9);

  t0 = Clock::now();
  detail::CleanupStats cs;
  if (Status s = settle(tets, surface, regions, options, topo, out, cs, ctx); !s) return s.error();
  if (options.min_thickness_mm > 0 && topo->num_regions > 1) {
    // The thickness step, then the cleanup again: the moves may leave a
    // donor disconnected or a vertex non-manifold.
    const auto t1 = Clock::now();
    detail::ThinWallStats ts;
    if (Status s = detail::thicken_thin_walls(tets, *topo, regions, options.min_thickness_mm, out.tet_region, ts, ctx, bounds);
        !s)
      return s.error();
    st.thin_wall_tets = ts.moved_tets;
    st.thin_wall_ray_tets = ts.ray_tets;
    st.thin_wall_seconds = seconds_since(t1);
    if (ts.moved_tets > 0) {
      const uint64_t before = cs.island_tets + cs.join_tets + cs.manifold_tets;
      if (Status s = settle(tets, surface, regions, options, topo, out, cs, ctx); !s) return s.error();
      st.thin_wall_cleanup_tets = cs.island_tets + cs.join_tets + cs.manifold_tets - before;
    }
  }
  st.tets = tets.num_tets();
  st.island_tets = cs.island_tets;
  st.islands = cs.islands;
  st.join_tets = cs.join_tets;
  st.joins = cs.joins;
  st.manifold_tets = cs.manifold_tets;
  st.manifold_fixes = cs.manifold_fixes;
  st.initial_nonmanifold_vertices = cs.initial_nonmanifold_vertices;
  st.cleanup_rounds = cs.rounds;
  st.cleanup_seconds = seconds_since(t0) - st.thin_wall_seconds;
  bool settled = true;  // tet_region as the cleanup's last round checked it
  if (options.interface == InterfaceMethod::kLevelSet && options.level_set_rim_levels > 0 &&
      topo->num_regions > 1) {
    settled = false;
    st.level_set_rim_edges =
        detail::refine_interface_rims(tets, *topo, out.tet_region, options.level_set_rim_levels);
    topo = detail::build_tet_topology(tets, surface.mesh.num_faces(), regions, detail::AdjacencyCheck::kIndices);
    if (!topo.ok()) return topo.error();
    st.tets = tets.num_tets();
  }

  // The guarantees, verified once more: in full after the rim refinement;
  // otherwise the cleanup's last round has just found one component per
  // region and every vertex manifold (a second pass over the mesh's
  // components and stars would only repeat it).
  detail::Defects d = detail::find_defects(tets, *topo, out.tet_region, settled);
  if (d.unassigned || d.nonconforming || d.extra_components || d.nonmanifold_vertices) {
    return make_error(ErrorCode::kInternal, "partition: cleanup finished but " + d.first);
  }
  st.total_seconds = seconds_since(t_start);
  ctx.progress("partition", 1);
  return out;
}

Result<PartitionCheck> check_partition(const TetMesh& tets, const Regions& regions,
                                       const std::vector<uint32_t>& tet_region) {
  if (tet_region.size() != tets.num_tets()) {
    return make_error(ErrorCode::kInvalidOption, "check_partition: " + std::to_string(tet_region.size()) +
                                                     " regions for " + std::to_string(tets.num_tets()) + " tets");
  }
  auto topo = detail::build_tet_topology(tets, regions.face_region.size(), regions);
  if (!topo.ok()) return topo.error();
  detail::Defects d = detail::find_defects(tets, *topo, tet_region);
  PartitionCheck c;
  c.unassigned_tets = d.unassigned;
  c.nonconforming_tets = d.nonconforming;
  c.extra_components = d.extra_components;
  c.nonmanifold_vertices = d.nonmanifold_vertices;
  c.first_problem = d.first;
  return c;
}

}  // namespace volseg
