#include "partition/vertex_star.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdio>
#include <string>

namespace volseg::detail {
namespace {

std::string str(uint64_t v) { return std::to_string(v); }

}  // namespace

// Components of the cells in region r and of the cells not in r.
void classify(const VertexStar& s, const std::vector<uint32_t>& cr, uint32_t r, std::vector<int32_t>& comp,
              std::vector<int32_t>& stack, int& n_in, int& n_out) {
  const int32_t nc = static_cast<int32_t>(s.num_cells());
  comp.assign(nc, -1);
  n_in = n_out = 0;
  int next = 0;
  for (int32_t seed = 0; seed < nc; ++seed) {
    if (comp[seed] >= 0) continue;
    const bool in = cr[seed] == r;
    (in ? n_in : n_out)++;
    comp[seed] = next;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const int32_t i = stack.back();
      stack.pop_back();
      for_cell_neighbors(s, i, [&](int32_t j) {
        if (comp[j] < 0 && (cr[j] == r) == in) {
          comp[j] = next;
          stack.push_back(j);
        }
      });
    }
    ++next;
  }
}

void fill_cell_regions(const VertexStar& s, const std::vector<uint32_t>& reg, std::vector<uint32_t>& cr) {
  cr.resize(s.num_cells());
  for (size_t i = 0; i < s.tets.size(); ++i) cr[i] = reg[s.tets[i]];
  if (s.has_outside) cr[s.tets.size()] = kOutside;
}

uint32_t violation_in(const VertexStar& s, const std::vector<uint32_t>& cr, std::vector<int32_t>& comp,
                      std::vector<int32_t>& stack) {
  const size_t n = s.tets.size();
  bool uniform = true;
  for (size_t i = 1; i < n && uniform; ++i) uniform = cr[i] == cr[0];
  if (uniform && !s.has_outside) return kNoRegion;  // interior of one part
  std::vector<uint32_t> seen;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t r = cr[i];
    if (std::find(seen.begin(), seen.end(), r) != seen.end()) continue;
    seen.push_back(r);
    int n_in = 0, n_out = 0;
    classify(s, cr, r, comp, stack, n_in, n_out);
    if (n_in > 1 || n_out > 1) return r;
  }
  return kNoRegion;
}

void build_vertex_star(const TetMesh& m, const TetTopology& topo, uint32_t v, VertexStar& s) {
  s.tets.assign(topo.star_tets.begin() + topo.star_start[v], topo.star_tets.begin() + topo.star_start[v + 1]);
  const int32_t n = static_cast<int32_t>(s.tets.size());
  s.adj.resize(n);
  s.outside_adj.clear();
  s.has_outside = false;
  for (int32_t i = 0; i < n; ++i) {
    const uint32_t t = s.tets[i];
    int k = 0;
    for (int f = 0; f < 4; ++f) {
      if (m.tets[t][f] == v) continue;  // face f is opposite vertex f: skip the one without v
      const int32_t nb = m.neighbors[t][f];
      int32_t j = -1;
      if (nb < 0) {
        j = n;
        s.has_outside = true;
        s.outside_adj.push_back(i);
      } else {
        auto it = std::lower_bound(s.tets.begin(), s.tets.end(), static_cast<uint32_t>(nb));
        if (it != s.tets.end() && *it == static_cast<uint32_t>(nb)) j = static_cast<int32_t>(it - s.tets.begin());
      }
      if (k < 3) s.adj[i][k++] = j;
    }
    while (k < 3) s.adj[i][k++] = -1;
  }
}

uint32_t star_violation(const VertexStar& star, const std::vector<uint32_t>& tet_region,
                        std::vector<uint32_t>& cell_region) {
  std::vector<int32_t> comp, stack;
  fill_cell_regions(star, tet_region, cell_region);
  return violation_in(star, cell_region, comp, stack);
}

std::vector<uint32_t> violating_vertices(const TetMesh& m, const TetTopology& topo,
                                         const std::vector<uint32_t>& reg) {
  const uint32_t nv = static_cast<uint32_t>(m.positions.size());
  std::vector<uint8_t> bad(nv, 0);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, nv, 2048), [&](const tbb::blocked_range<uint32_t>& range) {
    VertexStar star;
    StarScratch sc;
    for (uint32_t v = range.begin(); v != range.end(); ++v) {
      if (topo.star_size(v) == 0) continue;
      // One region around v: its cells are the whole (connected) star and the
      // complement is at most the outside cell. Most vertices end here.
      const uint32_t r0 = reg[topo.star_tets[topo.star_start[v]]];
      bool uniform = true;
      for (uint32_t k = topo.star_start[v] + 1; k < topo.star_start[v + 1] && uniform; ++k)
        uniform = reg[topo.star_tets[k]] == r0;
      if (uniform) continue;
      build_vertex_star(m, topo, v, star);
      fill_cell_regions(star, reg, sc.cell_region);
      bad[v] = violation_in(star, sc.cell_region, sc.comp, sc.stack) != kNoRegion;
    }
  });
  std::vector<uint32_t> out;
  for (uint32_t v = 0; v < nv; ++v)
    if (bad[v]) out.push_back(v);
  return out;
}

// "vertex 12 at (x, y, z), interior, region 3's part; forced regions 1, 3 in its star".
std::string describe_vertex(const TetMesh& m, const TetTopology& topo, uint32_t v, uint32_t r) {
  char pos[96];
  const Vec3& p = m.positions[v];
  std::snprintf(pos, sizeof pos, " at (%.6g, %.6g, %.6g)", p[0], p[1], p[2]);
  std::vector<uint32_t> forced;
  for (uint32_t k = topo.star_start[v]; k < topo.star_start[v + 1]; ++k)
    if (topo.fixed[topo.star_tets[k]] != kNoRegion) forced.push_back(topo.fixed[topo.star_tets[k]]);
  std::sort(forced.begin(), forced.end());
  forced.erase(std::unique(forced.begin(), forced.end()), forced.end());
  const uint32_t vr = topo.vertex_region[v];
  std::string s = "vertex " + str(v) + pos + ", " +
                  (vr == kNoRegion ? "interior" : vr == kLoop ? "on a loop" : "inside region " + str(vr) + "'s patch") +
                  ", region " + str(r) + "'s part; forced regions";
  for (size_t i = 0; i < forced.size(); ++i) s += (i ? ", " : " ") + str(forced[i]);
  if (forced.empty()) s += " none";
  return s + " in its star";
}

void star_split_edges(const TetMesh& m, const TetTopology& topo, uint32_t v,
                      std::vector<std::pair<uint32_t, uint32_t>>& out) {
  const bool surface = topo.on_surface(v);
  for (uint32_t k = topo.star_start[v]; k < topo.star_start[v + 1]; ++k) {
    const auto& t = m.tets[topo.star_tets[k]];
    for (uint32_t s : t) {
      if (s == v || !topo.on_surface(s)) continue;
      if (!surface || !topo.is_surface_edge(v, s)) out.push_back({v, s});
      if (!surface) continue;
      for (uint32_t w : t)
        if (w != v && !topo.on_surface(w)) out.push_back({w, s});
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
}

}  // namespace volseg::detail
