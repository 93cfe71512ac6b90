#include "partition/cleanup.h"

#include <algorithm>
#include <string>

#include "partition/components.h"
#include "partition/vertex_star.h"

namespace volseg::detail {
namespace {

std::string str(uint64_t v) { return std::to_string(v); }

}  // namespace

Status cleanup_partition(const TetMesh& m, const TetTopology& topo, uint32_t max_rounds,
                         std::vector<uint32_t>& reg, CleanupStats& st, Stuck& stuck, Context& ctx) {
  stuck.clear();
  std::vector<uint8_t> join_flips(m.tets.size(), 0);
  for (uint32_t round = 0; round < std::max(1u, max_rounds); ++round) {
    ++st.rounds;
    auto a = fix_connectivity(m, topo, reg, st, join_flips, stuck.tets, ctx);
    if (!a.ok()) return a.error();
    auto b = fix_manifold(m, topo, reg, st, st.rounds == 1, stuck, ctx);
    if (!b.ok()) return b.error();
    ctx.progress("partition", 0.9 + 0.1 * (round + 1) / std::max(1u, max_rounds));
    if (!*b) return Status::Ok();  // (a) held before (b), and (b) changed nothing
  }
  // Still fighting: give room around every vertex that is still wrong.
  Defects d = find_defects(m, topo, reg);
  VertexStar star;
  for (uint32_t v : violating_vertices(m, topo, reg)) {
    build_vertex_star(m, topo, v, star);
    stuck.vertices.push_back(v);
    room_at_vertex(star, topo, stuck.tets);
  }
  return make_error(ErrorCode::kPartitionFailed,
                    "partition: connectivity and manifold repair did not settle after " + str(max_rounds) +
                        " rounds: " + str(d.extra_components) + " extra components, " +
                        str(d.nonmanifold_vertices) + " non-manifold vertices; " + d.first);
}

Defects find_defects(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& reg,
                     bool assignment_only) {
  Defects d;
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  for (uint32_t t = 0; t < nt; ++t) {
    if (reg[t] >= topo.num_regions) {
      if (d.unassigned++ == 0) d.first = "tet " + str(t) + " has no region";
    } else if (topo.boundary_region[t] != kNoRegion && topo.boundary_region[t] != reg[t]) {
      if (d.nonconforming++ == 0 && d.first.empty())
        d.first = "tet " + str(t) + " has a boundary face of region " + str(topo.boundary_region[t]) +
                  " but is in region " + str(reg[t]);
    }
  }
  if (d.unassigned > 0 || assignment_only) return d;
  Components c;
  compute_components(m, topo, reg, c);
  std::vector<uint32_t> per_region(topo.num_regions, 0);
  for (uint32_t i = 0; i < c.count(); ++i) {
    if (++per_region[c.region[i]] > 1) {
      ++d.extra_components;
      if (d.first.empty())
        d.first = "region " + str(c.region[i]) + " has a second component at tet " + str(c.first_tet[i]);
    }
  }
  const std::vector<uint32_t> bad = violating_vertices(m, topo, reg);
  d.nonmanifold_vertices = bad.size();
  if (!bad.empty() && d.first.empty()) {
    VertexStar star;
    std::vector<uint32_t> cr;
    const uint32_t r = star_violation((build_vertex_star(m, topo, bad[0], star), star), reg, cr);
    d.first = "region " + str(r) + "'s boundary is not a manifold at " + describe_vertex(m, topo, bad[0], r);
  }
  return d;
}

}  // namespace volseg::detail
