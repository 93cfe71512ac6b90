#include "detail/partition_cleanup.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <string>

namespace volseg::detail {
namespace {

constexpr uint32_t kOutside = kNoRegion - 1;  // region of the virtual outside cell

std::string str(uint64_t v) { return std::to_string(v); }

Error internal(const std::string& what) { return make_error(ErrorCode::kInternal, "partition: " + what); }

// Face-connected components of equal-region tets.
struct Components {
  std::vector<uint32_t> of_tet;                        // #T component id
  std::vector<uint32_t> region, size, fixed_count, first_tet;
  std::vector<uint32_t> start, tets;                   // tets of each component (CSR)

  uint32_t count() const { return static_cast<uint32_t>(region.size()); }
};

void compute_components(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& reg,
                        Components& c) {
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  c.of_tet.assign(nt, kNoRegion);
  c.region.clear();
  c.size.clear();
  c.fixed_count.clear();
  c.first_tet.clear();
  std::vector<uint32_t> stack;
  for (uint32_t seed = 0; seed < nt; ++seed) {
    if (c.of_tet[seed] != kNoRegion) continue;
    const uint32_t id = c.count();
    c.region.push_back(reg[seed]);
    c.first_tet.push_back(seed);
    uint32_t size = 0, fixed = 0;
    c.of_tet[seed] = id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      ++size;
      fixed += topo.fixed[t] != kNoRegion;
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = m.neighbors[t][f];
        if (nb < 0 || c.of_tet[nb] != kNoRegion || reg[nb] != reg[seed]) continue;
        c.of_tet[nb] = id;
        stack.push_back(static_cast<uint32_t>(nb));
      }
    }
    c.size.push_back(size);
    c.fixed_count.push_back(fixed);
  }
  c.start.assign(c.count() + 1, 0);
  for (uint32_t t = 0; t < nt; ++t) ++c.start[c.of_tet[t] + 1];
  for (uint32_t i = 0; i < c.count(); ++i) c.start[i + 1] += c.start[i];
  c.tets.resize(nt);
  std::vector<uint32_t> fill(c.start.begin(), c.start.end() - 1);
  for (uint32_t t = 0; t < nt; ++t) c.tets[fill[c.of_tet[t]]++] = t;
}

// ---- star components ------------------------------------------------------

struct StarScratch {
  std::vector<uint32_t> cell_region;
  std::vector<int32_t> comp, stack, parent;
};

template <class F>
void for_cell_neighbors(const VertexStar& s, int32_t i, F&& f) {
  const int32_t n = static_cast<int32_t>(s.tets.size());
  if (i < n) {
    for (int32_t j : s.adj[i])
      if (j >= 0) f(j);
  } else {
    for (int32_t j : s.outside_adj) f(j);
  }
}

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

// ---- per-vertex repair ----------------------------------------------------

struct Flip {
  uint32_t tet, region;
};

// Plans the cheapest local change that reduces r's or its complement's
// component count at this vertex: (A) give r's loose pieces to a neighbour,
// (B) fill the complement's enclosed pieces into r, (A') join r's pieces by
// a path of complement tets, (B') join the complement's pieces by a path
// through r. Only tets without a boundary face change.
bool plan_fix(const VertexStar& s, const TetTopology& topo, const std::vector<uint32_t>& cr, uint32_t r,
              StarScratch& sc, std::vector<Flip>& best) {
  const int32_t n = static_cast<int32_t>(s.tets.size());
  const int32_t nc = static_cast<int32_t>(s.num_cells());
  int n_in = 0, n_out = 0;
  classify(s, cr, r, sc.comp, sc.stack, n_in, n_out);
  const int ncomp = n_in + n_out;
  std::vector<int> cells(ncomp, 0), anchored(ncomp, 0);
  std::vector<bool> is_in(ncomp, false);
  auto locked = [&](int32_t i) { return i >= n || topo.fixed[s.tets[i]] != kNoRegion; };
  for (int32_t i = 0; i < nc; ++i) {
    ++cells[sc.comp[i]];
    anchored[sc.comp[i]] += locked(i);
    is_in[sc.comp[i]] = cr[i] == r;
  }
  // The component to keep on one side: the only anchored one, or the largest.
  auto keeper = [&](bool in, bool& feasible) {
    int keep = -1, n_anchored = 0;
    for (int c = 0; c < ncomp; ++c) {
      if (is_in[c] != in) continue;
      if (anchored[c]) ++n_anchored;
      if (keep < 0 || (anchored[c] > 0) > (anchored[keep] > 0) ||
          ((anchored[c] > 0) == (anchored[keep] > 0) && cells[c] > cells[keep]))
        keep = c;
    }
    feasible = n_anchored <= 1;
    return keep;
  };
  best.clear();
  size_t best_cost = std::numeric_limits<size_t>::max();
  std::vector<Flip> plan;
  auto consider = [&]() {
    if (!plan.empty() && plan.size() < best_cost) {
      best_cost = plan.size();
      best = plan;
    }
  };
  // Most frequent non-r, non-outside region adjacent to cells of component c.
  auto neighbour_region = [&](int c) {
    std::map<uint32_t, int> votes;
    for (int32_t i = 0; i < n; ++i) {
      if (sc.comp[i] != c) continue;
      for_cell_neighbors(s, i, [&](int32_t j) {
        if (sc.comp[j] != c && cr[j] != r && cr[j] != kOutside) ++votes[cr[j]];
      });
    }
    uint32_t q = kNoRegion;
    int most = 0;
    for (auto [reg, k] : votes)
      if (k > most) most = k, q = reg;
    return q;
  };
  if (n_in > 1) {  // (A)
    bool ok = false;
    const int keep = keeper(true, ok);
    plan.clear();
    for (int c = 0; c < ncomp && ok; ++c) {
      if (!is_in[c] || c == keep) continue;
      const uint32_t q = neighbour_region(c);
      if (q == kNoRegion) ok = false;
      for (int32_t i = 0; i < n && ok; ++i)
        if (sc.comp[i] == c) plan.push_back({s.tets[i], q});
    }
    if (ok) consider();
  }
  if (n_out > 1) {  // (B)
    bool ok = false;
    const int keep = keeper(false, ok);
    plan.clear();
    for (int32_t i = 0; i < n && ok; ++i)
      if (!is_in[sc.comp[i]] && sc.comp[i] != keep) plan.push_back({s.tets[i], r});
    if (ok) consider();
  }
  // (A') / (B'): breadth-first path from the kept component through unlocked
  // cells of the other side to another component of the same side.
  auto join = [&](bool in) {
    bool unused = false;
    const int keep = keeper(in, unused);
    sc.parent.assign(nc, -2);
    std::deque<int32_t> queue;
    for (int32_t i = 0; i < nc; ++i)
      if (sc.comp[i] == keep) sc.parent[i] = -1, queue.push_back(i);
    int32_t hit = -1, from = -1;
    while (!queue.empty() && hit < 0) {
      const int32_t i = queue.front();
      queue.pop_front();
      for_cell_neighbors(s, i, [&](int32_t j) {
        if (hit >= 0 || sc.parent[j] != -2) return;
        if (is_in[sc.comp[j]] == in) {
          if (sc.comp[j] != keep && sc.parent[i] >= 0) hit = j, from = i;
          return;
        }
        if (locked(j)) return;
        sc.parent[j] = i;
        queue.push_back(j);
      });
    }
    plan.clear();
    if (hit < 0) return;
    uint32_t q = r;
    if (!in) {  // path cells leave r: to the region at either end of the path
      int32_t start = from;
      while (sc.parent[start] >= 0 && sc.parent[sc.parent[start]] >= 0) start = sc.parent[start];
      const int32_t a = sc.parent[start] >= 0 ? sc.parent[start] : start;
      q = cr[hit] != kOutside ? cr[hit] : cr[a] != kOutside ? cr[a] : kNoRegion;
      if (q == kNoRegion) return;
    }
    for (int32_t i = from; i >= 0 && sc.comp[i] != keep; i = sc.parent[i]) plan.push_back({s.tets[i], q});
    consider();
  };
  if (n_in > 1) join(true);
  if (n_out > 1) join(false);
  return !best.empty();
}

// Last resort at one vertex: every unlocked star tet to the region holding
// most of the star's boundary tets (or most tets).
bool plan_flood(const VertexStar& s, const TetTopology& topo, const std::vector<uint32_t>& cr,
                std::vector<Flip>& plan) {
  std::map<uint32_t, std::pair<int, int>> votes;  // region -> (fixed, all)
  for (size_t i = 0; i < s.tets.size(); ++i) {
    auto& v = votes[cr[i]];
    v.first += topo.fixed[s.tets[i]] != kNoRegion;
    v.second += 1;
  }
  uint32_t q = kNoRegion;
  std::pair<int, int> most{-1, -1};
  for (auto& [reg, v] : votes)
    if (v > most) most = v, q = reg;
  plan.clear();
  for (size_t i = 0; i < s.tets.size(); ++i)
    if (topo.fixed[s.tets[i]] == kNoRegion && cr[i] != q) plan.push_back({s.tets[i], q});
  return !plan.empty();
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

// Tets whose centroid split gives the cleanup room at a stuck vertex: the
// star's boundary tets (each leaves one boundary sub-tet and three free ones),
// or all its tets if none has a boundary face.
void room_at_vertex(const VertexStar& star, const TetTopology& topo, std::vector<uint32_t>& room) {
  const size_t before = room.size();
  for (uint32_t t : star.tets)
    if (topo.fixed[t] != kNoRegion) room.push_back(t);
  if (room.size() == before) room.insert(room.end(), star.tets.begin(), star.tets.end());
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

// (b): worklist of violating vertices until none is left. Returns whether
// anything changed. Vertices no local reassignment can fix are collected;
// their stars' tets go to `room` and the result is kPartitionFailed.
Result<bool> fix_manifold(const TetMesh& m, const TetTopology& topo, std::vector<uint32_t>& reg,
                          CleanupStats& st, bool first_round, Stuck& out, Context& ctx) {
  std::vector<uint32_t> initial = violating_vertices(m, topo, reg);
  if (first_round) st.initial_nonmanifold_vertices = initial.size();
  if (initial.empty()) return false;
  std::deque<uint32_t> queue(initial.begin(), initial.end());
  std::vector<uint8_t> queued(m.positions.size(), 0);
  std::map<uint32_t, uint32_t> attempts;
  for (uint32_t v : initial) queued[v] = 1;
  const uint64_t budget = 200 * (initial.size() + 16);
  uint64_t steps = 0;
  VertexStar star;
  StarScratch sc;
  std::vector<Flip> plan;
  std::vector<std::pair<uint32_t, uint32_t>> stuck;  // (vertex, region)
  bool changed = false;
  while (!queue.empty()) {
    if ((++steps & 255) == 0) {
      if (Status s = ctx.check(); !s) return s.error();
    }
    const uint32_t v = queue.front();
    queue.pop_front();
    queued[v] = 0;
    build_vertex_star(m, topo, v, star);
    fill_cell_regions(star, reg, sc.cell_region);
    const uint32_t r = violation_in(star, sc.cell_region, sc.comp, sc.stack);
    if (r == kNoRegion) continue;
    const uint32_t tries = ++attempts[v];
    bool planned = steps <= budget && tries <= 16 && plan_fix(star, topo, sc.cell_region, r, sc, plan);
    if (!planned && steps <= budget && tries <= 20) planned = plan_flood(star, topo, sc.cell_region, plan);
    if (!planned) {
      stuck.push_back({v, r});
      out.vertices.push_back(v);
      room_at_vertex(star, topo, out.tets);
      continue;
    }
    for (const Flip& f : plan) {
      reg[f.tet] = f.region;
      for (uint32_t w : m.tets[f.tet]) {
        if (!queued[w]) queued[w] = 1, queue.push_back(w);
      }
    }
    if (!queued[v]) queued[v] = 1, queue.push_back(v);
    st.manifold_tets += plan.size();
    ++st.manifold_fixes;
    changed = true;
  }
  if (!stuck.empty()) {
    std::sort(stuck.begin(), stuck.end());
    stuck.erase(std::unique(stuck.begin(), stuck.end()), stuck.end());
    return make_error(ErrorCode::kPartitionFailed,
                      "partition: " + str(stuck.size()) + " tet vertices where no reassignment of non-boundary tets " +
                          "makes every part's boundary a manifold; first: " +
                          describe_vertex(m, topo, stuck[0].first, stuck[0].second));
  }
  return changed;
}

// (a): islands to their neighbour, split boundary tets joined. Returns whether
// anything changed.
// Fixed tets sharing a vertex with tet t.
void room_around_tet(const TetMesh& m, const TetTopology& topo, uint32_t t, std::vector<uint32_t>& room) {
  for (uint32_t v : m.tets[t])
    for (uint32_t k = topo.star_start[v]; k < topo.star_start[v + 1]; ++k)
      if (topo.fixed[topo.star_tets[k]] != kNoRegion) room.push_back(topo.star_tets[k]);
}

constexpr uint8_t kMaxJoinFlips = 3;  // a tet flipped more often by joins is contested

Result<bool> fix_connectivity(const TetMesh& m, const TetTopology& topo, std::vector<uint32_t>& reg,
                              CleanupStats& st, std::vector<uint8_t>& join_flips, std::vector<uint32_t>& room,
                              Context& ctx) {
  Components c;
  bool changed = false;
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  std::vector<uint32_t> dist, parent;
  for (uint64_t pass = 0;; ++pass) {
    if (Status s = ctx.check(); !s) return s.error();
    if (pass > 4ull * nt + 100) return internal("connectivity repair did not terminate");
    compute_components(m, topo, reg, c);
    // Islands: components without boundary tets.
    std::vector<uint8_t> dirty(c.count(), 0);
    bool any_island = false;
    for (uint32_t i = 0; i < c.count(); ++i) {
      if (c.fixed_count[i] > 0 || dirty[i]) continue;
      any_island = true;
      std::map<uint32_t, std::pair<double, double>> area;  // region -> (to anchored comps, to any)
      for (uint32_t k = c.start[i]; k < c.start[i + 1]; ++k) {
        const uint32_t t = c.tets[k];
        for (int f = 0; f < 4; ++f) {
          const int32_t nb = m.neighbors[t][f];
          if (nb < 0 || c.of_tet[nb] == i) continue;
          const double a = tet_face_area(m, t, f);
          auto& e = area[reg[nb]];
          if (c.fixed_count[c.of_tet[nb]] > 0) e.first += a;
          e.second += a;
        }
      }
      uint32_t q = kNoRegion;
      std::pair<double, double> most{-1, -1};
      for (auto& [r, a] : area)
        if (a > most) most = a, q = r;
      if (q == kNoRegion) return internal("tet component of tet " + str(c.first_tet[i]) + " has no boundary face");
      for (uint32_t k = c.start[i]; k < c.start[i + 1]; ++k) {
        const uint32_t t = c.tets[k];
        reg[t] = q;
        for (int f = 0; f < 4; ++f)
          if (m.neighbors[t][f] >= 0) dirty[c.of_tet[m.neighbors[t][f]]] = 1;
      }
      dirty[i] = 1;
      ++st.islands;
      st.island_tets += c.size[i];
      changed = true;
    }
    if (any_island) continue;
    // Regions whose boundary tets lie in several components: join the one
    // with most boundary tets to its nearest sibling by a cheapest path of
    // non-boundary tets (0-1 BFS: own tets are free, others cost one flip).
    std::vector<uint32_t> main_comp(topo.num_regions, kNoRegion), n_comps(topo.num_regions, 0);
    for (uint32_t i = 0; i < c.count(); ++i) {
      const uint32_t r = c.region[i];
      ++n_comps[r];
      if (main_comp[r] == kNoRegion || c.fixed_count[i] > c.fixed_count[main_comp[r]]) main_comp[r] = i;
    }
    bool any_join = false;
    std::vector<uint8_t> touched(topo.num_regions, 0);
    for (uint32_t r = 0; r < topo.num_regions; ++r) {
      if (n_comps[r] <= 1 || touched[r]) continue;
      constexpr uint32_t kInf = std::numeric_limits<uint32_t>::max();
      dist.assign(nt, kInf);
      parent.assign(nt, kInf);
      std::deque<uint32_t> dq;
      const uint32_t mc = main_comp[r];
      for (uint32_t k = c.start[mc]; k < c.start[mc + 1]; ++k) dist[c.tets[k]] = 0, dq.push_back(c.tets[k]);
      uint32_t hit = kInf;
      while (!dq.empty()) {
        const uint32_t t = dq.front();
        dq.pop_front();
        if (reg[t] == r && c.of_tet[t] != mc && dist[t] != kInf) {
          hit = t;
          break;
        }
        for (int f = 0; f < 4; ++f) {
          const int32_t nb = m.neighbors[t][f];
          if (nb < 0) continue;
          const bool own = reg[nb] == r;
          if (!own && topo.fixed[nb] != kNoRegion) continue;
          const uint32_t d = dist[t] + (own ? 0 : 1);
          if (d >= dist[nb]) continue;
          dist[nb] = d;
          parent[nb] = t;
          if (own) dq.push_front(static_cast<uint32_t>(nb));
          else dq.push_back(static_cast<uint32_t>(nb));
        }
      }
      if (hit == kInf) {
        // Walled in by other regions' boundary tets: those around the
        // unreachable pieces' reach are the ones to split for room.
        std::vector<uint8_t> seen(nt, 0);
        std::vector<uint32_t> stack;
        for (uint32_t i = 0; i < c.count(); ++i) {
          if (c.region[i] != r || i == mc) continue;
          for (uint32_t k = c.start[i]; k < c.start[i + 1]; ++k) seen[c.tets[k]] = 1, stack.push_back(c.tets[k]);
        }
        while (!stack.empty()) {
          const uint32_t t = stack.back();
          stack.pop_back();
          for (int f = 0; f < 4; ++f) {
            const int32_t nb = m.neighbors[t][f];
            if (nb < 0 || seen[nb]) continue;
            seen[nb] = 1;
            if (reg[nb] != r && topo.fixed[nb] != kNoRegion) room.push_back(static_cast<uint32_t>(nb));
            else stack.push_back(static_cast<uint32_t>(nb));
          }
        }
        return make_error(ErrorCode::kPartitionFailed,
                          "partition: region " + str(r) + "'s boundary tets form " + str(n_comps[r]) +
                              " separate solids (first at tet " + str(c.first_tet[mc]) +
                              ") walled apart by other regions' boundary tets");
      }
      uint64_t flipped = 0;
      bool contested = false;
      for (uint32_t t = parent[hit]; t != kInf && c.of_tet[t] != mc; t = parent[t]) {
        if (reg[t] != r) {
          touched[reg[t]] = 1;
          reg[t] = r;
          ++flipped;
          if (++join_flips[t] > kMaxJoinFlips) {
            contested = true;
            room_around_tet(m, topo, t, room);
          }
        }
      }
      if (contested) {
        // Regions take a narrow passage from each other in turn: only more
        // free tets there can serve them all.
        return make_error(ErrorCode::kPartitionFailed,
                          "partition: region " + str(r) + " and its neighbours keep taking the same tets to join " +
                              "their boundary tets (near tet " + str(hit) + ")");
      }
      touched[r] = 1;
      ++st.joins;
      st.join_tets += flipped;
      any_join = changed = true;
    }
    if (!any_join) return changed;
  }
}

}  // namespace

double tet_face_area(const TetMesh& m, uint32_t tet, int f) {
  const auto& t = m.tets[tet];
  const Vec3& a = m.positions[t[kTetFace[f][0]]];
  const Vec3& b = m.positions[t[kTetFace[f][1]]];
  const Vec3& c = m.positions[t[kTetFace[f][2]]];
  const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  const double x = uy * vz - uz * vy, y = uz * vx - ux * vz, z = ux * vy - uy * vx;
  return 0.5 * std::sqrt(x * x + y * y + z * z);
}

size_t split_at_centroids(TetMesh& m, std::vector<uint32_t> list, std::vector<uint32_t>& reg) {
  std::sort(list.begin(), list.end());
  list.erase(std::unique(list.begin(), list.end()), list.end());
  // Boundary record of each (tet, local face).
  std::vector<int64_t> record;
  if (!list.empty()) {
    record.assign(4 * m.tets.size(), -1);
    for (size_t i = 0; i < m.boundary.size(); ++i) record[4 * m.boundary[i].tet + m.boundary[i].local] = static_cast<int64_t>(i);
  }
  const bool has_labels = m.tet_labels.size() == m.tets.size();
  for (uint32_t t : list) {
    const std::array<uint32_t, 4> parent = m.tets[t];
    const std::array<int32_t, 4> nbs = m.neighbors[t];
    Vec3 c{0, 0, 0};
    for (uint32_t v : parent)
      for (int k = 0; k < 3; ++k) c[k] += 0.25 * m.positions[v][k];
    const uint32_t cv = static_cast<uint32_t>(m.positions.size());
    m.positions.push_back(c);
    std::array<uint32_t, 4> child{t, 0, 0, 0};
    for (int k = 1; k < 4; ++k) {
      child[k] = static_cast<uint32_t>(m.tets.size());
      m.tets.push_back(parent);
      m.neighbors.push_back({-1, -1, -1, -1});
      reg.push_back(reg[t]);
      if (has_labels) m.tet_labels.push_back(kNoLabel);
      for (int f = 0; f < 4; ++f) record.push_back(-1);
    }
    for (int k = 0; k < 4; ++k) {
      const uint32_t u = child[k];
      m.tets[u] = parent;
      m.tets[u][k] = cv;
      for (int j = 0; j < 4; ++j) m.neighbors[u][j] = j == k ? nbs[k] : static_cast<int32_t>(child[j]);
      if (nbs[k] >= 0) {  // the outside neighbour now sees sub-tet k
        for (int32_t& back : m.neighbors[nbs[k]])
          if (back == static_cast<int32_t>(t)) back = static_cast<int32_t>(u);
      }
      const int64_t b = record[4 * t + k];
      if (has_labels) m.tet_labels[u] = b >= 0 ? m.boundary[b].label : kNoLabel;
      if (b >= 0) {
        m.boundary[b].tet = u;
        if (u != t) record[4 * u + k] = b, record[4 * t + k] = -1;
      }
    }
  }
  return list.size();
}

Result<TetTopology> build_tet_topology(const TetMesh& m, size_t num_input_faces, const Regions& regions) {
  const size_t nt = m.tets.size(), nv = m.positions.size();
  if (nt == 0) return internal("the tet mesh has no tets");
  if (nt >= kOutside) return internal("too many tets (" + str(nt) + ")");
  if (m.neighbors.size() != nt) {
    return internal(str(m.neighbors.size()) + " neighbour entries for " + str(nt) + " tets");
  }
  if (regions.face_region.size() != num_input_faces || regions.regions.empty()) {
    return internal("regions cover " + str(regions.face_region.size()) + " faces, the surface has " +
                    str(num_input_faces));
  }
  TetTopology topo;
  topo.num_regions = static_cast<uint32_t>(regions.regions.size());
  // Indices and adjacency, in parallel; the first bad tet is described below.
  std::atomic<size_t> open_total{0}, first_bad{nt};
  auto tet_ok = [&](size_t t, size_t& open) {
    for (int k = 0; k < 4; ++k) {
      if (m.tets[t][k] >= nv) return false;
      const int32_t nb = m.neighbors[t][k];
      if (nb < 0) {
        ++open;
        continue;
      }
      if (static_cast<size_t>(nb) >= nt) return false;
      const auto& back = m.neighbors[nb];
      if (std::find(back.begin(), back.end(), static_cast<int32_t>(t)) == back.end()) return false;
    }
    return true;
  };
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nt, 8192), [&](const tbb::blocked_range<size_t>& r) {
    size_t open = 0;
    for (size_t t = r.begin(); t != r.end(); ++t) {
      if (!tet_ok(t, open)) {
        size_t cur = first_bad.load();
        while (t < cur && !first_bad.compare_exchange_weak(cur, t)) {
        }
        break;
      }
    }
    open_total += open;
  });
  if (first_bad < nt) {
    const size_t t = first_bad;
    for (int k = 0; k < 4; ++k) {
      if (m.tets[t][k] >= nv) return internal("tet " + str(t) + " refers to vertex " + str(m.tets[t][k]));
      const int32_t nb = m.neighbors[t][k];
      if (nb >= 0 && static_cast<size_t>(nb) >= nt) return internal("tet " + str(t) + " has neighbour " + str(nb));
    }
    return internal("tet " + str(t) + " and its neighbours disagree on adjacency");
  }
  const size_t open_faces = open_total;
  if (open_faces != m.boundary.size()) {
    return internal(str(open_faces) + " open tet faces but " + str(m.boundary.size()) + " boundary faces");
  }
  topo.boundary_region.assign(nt, kNoRegion);
  std::vector<uint8_t> seen(4 * nt, 0);
  std::vector<uint32_t> face_reg(m.boundary.size());
  for (size_t i = 0; i < m.boundary.size(); ++i) {
    const BoundaryFace& b = m.boundary[i];
    if (b.tet >= nt || b.local > 3 || m.neighbors[b.tet][b.local] >= 0 || seen[4 * b.tet + b.local]++) {
      return internal("boundary face " + str(i) + " (tet " + str(b.tet) + ", face " + str(b.local) +
                      ") is not a distinct open tet face");
    }
    if (b.input_face >= num_input_faces)
      return internal("boundary face " + str(i) + " lies on input face " + str(b.input_face));
    const uint32_t r = regions.face_region[b.input_face];
    if (r >= topo.num_regions) return internal("input face " + str(b.input_face) + " has region " + str(r));
    face_reg[i] = r;
    topo.boundary_region[b.tet] = r;  // two different ones become a conflict below
  }
  topo.region_fixed_count.assign(topo.num_regions, 0);
  for (uint32_t r : topo.boundary_region)
    if (r != kNoRegion) ++topo.region_fixed_count[r];
  for (uint32_t r = 0; r < topo.num_regions; ++r) {
    if (topo.region_fixed_count[r] == 0)
      return internal("region " + str(r) + " has no tet with a boundary face on it");
  }

  // Surface vertices and edges inside one region's patch (kMixed: on a loop).
  constexpr uint32_t kMixed = kLoop;
  std::vector<uint32_t>& vreg = topo.vertex_region;
  vreg.assign(nv, kNoRegion);
  std::vector<std::pair<uint64_t, uint32_t>> edges;
  edges.reserve(3 * m.boundary.size());
  for (size_t i = 0; i < m.boundary.size(); ++i) {
    const BoundaryFace& b = m.boundary[i];
    const uint32_t r = face_reg[i];
    uint32_t fv[3];
    for (int k = 0; k < 3; ++k) fv[k] = m.tets[b.tet][kTetFace[b.local][k]];
    for (int k = 0; k < 3; ++k) {
      uint32_t& vr = vreg[fv[k]];
      vr = vr == kNoRegion || vr == r ? r : kMixed;
      const uint32_t a = std::min(fv[k], fv[(k + 1) % 3]), c = std::max(fv[k], fv[(k + 1) % 3]);
      edges.push_back({(static_cast<uint64_t>(a) << 32) | c, r});
    }
  }
  std::sort(edges.begin(), edges.end());
  std::vector<uint64_t> ekey;
  std::vector<uint32_t> ereg;
  for (size_t i = 0; i < edges.size(); ++i) {
    if (!ekey.empty() && ekey.back() == edges[i].first) {
      if (ereg.back() != edges[i].second) ereg.back() = kMixed;
    } else {
      ekey.push_back(edges[i].first);
      ereg.push_back(edges[i].second);
    }
  }
  topo.surface_edges = ekey;
  auto edge_region = [&](uint32_t a, uint32_t c) {
    const uint64_t key = (static_cast<uint64_t>(std::min(a, c)) << 32) | std::max(a, c);
    auto it = std::lower_bound(ekey.begin(), ekey.end(), key);
    return it != ekey.end() && *it == key ? ereg[it - ekey.begin()] : kNoRegion;
  };
  std::vector<std::array<int32_t, 4>> bface(nt, {-1, -1, -1, -1});
  for (size_t i = 0; i < m.boundary.size(); ++i) bface[m.boundary[i].tet][m.boundary[i].local] = static_cast<int32_t>(i);

  // Forced regions: every contact of a tet with the inside of a patch.
  topo.fixed.assign(nt, kNoRegion);
  struct Contact {
    uint32_t region;
    std::array<uint32_t, 3> v;
    int n;
  };
  // Per tet: its contacts; one region fixes it, two make a conflict.
  tbb::combinable<std::vector<Conflict>> local_conflicts;
  std::atomic<size_t> odd{nt};
  auto classify_tet = [&](uint32_t t, std::vector<Contact>& contacts, std::vector<Conflict>& found) {
    const auto& q = m.tets[t];
    int on_surface = 0;
    for (uint32_t v : q) on_surface += vreg[v] != kNoRegion;
    if (on_surface == 0) return true;
    contacts.clear();
    for (int f = 0; f < 4; ++f) {
      if (bface[t][f] < 0) continue;
      contacts.push_back({face_reg[bface[t][f]], {q[kTetFace[f][0]], q[kTetFace[f][1]], q[kTetFace[f][2]]}, 3});
    }
    for (uint32_t v : q)
      if (vreg[v] != kNoRegion && vreg[v] != kMixed) contacts.push_back({vreg[v], {v, 0, 0}, 1});
    if (on_surface >= 2) {
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j) {
          if (vreg[q[i]] == kNoRegion || vreg[q[j]] == kNoRegion) continue;
          const uint32_t r = edge_region(q[i], q[j]);
          if (r != kNoRegion && r != kMixed) contacts.push_back({r, {q[i], q[j], 0}, 2});
        }
    }
    if (contacts.empty()) return true;
    const Contact& first = contacts[0];
    const Contact* other = nullptr;
    for (const Contact& c : contacts) {
      if (c.region != first.region) {
        other = &c;
        break;
      }
    }
    if (!other) {
      topo.fixed[t] = first.region;
      return true;
    }
    // The edge to bisect: x touching only region a's contacts, y only b's.
    // Avoid surface edges (their midpoint would be a new point of the same
    // patch, and the conflict would creep along the surface), and prefer
    // endpoints inside their patch.
    std::array<uint32_t, 4> in_a{}, in_b{};
    for (const Contact& c : contacts) {
      for (int i = 0; i < c.n; ++i) {
        const int slot = static_cast<int>(std::find(q.begin(), q.end(), c.v[i]) - q.begin());
        if (c.region == first.region) in_a[slot] = 1;
        if (c.region == other->region) in_b[slot] = 1;
      }
    }
    Conflict k{t, 0, 0, first.region, other->region};
    int best = -1;
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < 4; ++j) {
        if (i == j || !in_a[i] || in_b[i] || !in_b[j] || in_a[j]) continue;
        const bool surface_edge = vreg[q[i]] != kNoRegion && vreg[q[j]] != kNoRegion &&
                                  edge_region(q[i], q[j]) != kNoRegion;
        const int penalty = 4 * surface_edge + (vreg[q[i]] != first.region) + (vreg[q[j]] != other->region);
        if (best < 0 || penalty < best) best = penalty, k.a = q[i], k.b = q[j];
      }
    }
    if (best < 0) return false;
    found.push_back(k);
    return true;
  };
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, static_cast<uint32_t>(nt), 4096),
                    [&](const tbb::blocked_range<uint32_t>& r) {
                      std::vector<Contact> contacts;
                      std::vector<Conflict>& found = local_conflicts.local();
                      for (uint32_t t = r.begin(); t != r.end(); ++t) {
                        if (!classify_tet(t, contacts, found)) {
                          size_t cur = odd.load();
                          while (t < cur && !odd.compare_exchange_weak(cur, t)) {
                          }
                        }
                      }
                    });
  if (odd < nt) return internal("tet " + str(odd) + " touches two regions at one point");
  local_conflicts.combine_each([&](const std::vector<Conflict>& v) {
    topo.conflicts.insert(topo.conflicts.end(), v.begin(), v.end());
  });
  std::sort(topo.conflicts.begin(), topo.conflicts.end(),
            [](const Conflict& a, const Conflict& b) { return a.tet < b.tet; });

  topo.star_start.assign(nv + 1, 0);
  for (const auto& t : m.tets)
    for (uint32_t v : t) ++topo.star_start[v + 1];
  for (size_t v = 0; v < nv; ++v) topo.star_start[v + 1] += topo.star_start[v];
  topo.star_tets.resize(topo.star_start.back());
  std::vector<uint32_t> fill(topo.star_start.begin(), topo.star_start.end() - 1);
  for (uint32_t t = 0; t < nt; ++t)
    for (uint32_t v : m.tets[t]) topo.star_tets[fill[v]++] = t;
  return topo;
}

size_t bisect_edges(TetMesh& m, const std::vector<std::pair<uint32_t, uint32_t>>& list, std::vector<uint32_t>* reg) {
  const size_t nt0 = m.tets.size();
  std::vector<std::array<int32_t, 4>> bface(nt0, {-1, -1, -1, -1});  // boundary record per local face
  for (size_t i = 0; i < m.boundary.size(); ++i) bface[m.boundary[i].tet][m.boundary[i].local] = static_cast<int32_t>(i);
  const std::vector<BoundaryFace> records = m.boundary;
  // Tets around each vertex as they are before this call: a tet changed by an
  // earlier bisection here matters to edge (p, q) only if it held q too.
  std::vector<uint32_t> start(m.positions.size() + 1, 0), around;
  for (const auto& t : m.tets)
    for (uint32_t v : t) ++start[v + 1];
  for (size_t v = 0; v + 1 < start.size(); ++v) start[v + 1] += start[v];
  around.resize(start.back());
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (uint32_t t = 0; t < nt0; ++t)
      for (uint32_t v : m.tets[t]) around[fill[v]++] = t;
  }
  std::vector<uint8_t> touched(nt0, 0);
  std::vector<uint32_t> original_q;  // per ring tet: whether its original held q
  std::vector<uint32_t> ring, child;
  std::vector<std::array<uint32_t, 4>> original;  // tets as they were, only for touched ones
  std::vector<int64_t> original_of(nt0, -1);
  auto had = [&](uint32_t u, uint32_t v) {
    const auto& t = original_of[u] >= 0 ? original[original_of[u]] : m.tets[u];
    return std::find(t.begin(), t.end(), v) != t.end();
  };
  size_t done = 0;
  for (auto [p, q] : list) {
    if (p == q || p + 1 >= start.size() || q + 1 >= start.size()) continue;
    ring.clear();
    bool busy = false;
    for (uint32_t k = start[p]; k < start[p + 1] && !busy; ++k) {
      const uint32_t u = around[k];
      if (!had(u, q)) continue;
      if (touched[u]) busy = true;  // its children hold (p, q) in ways `around` does not know
      ring.push_back(u);
    }
    if (busy || ring.empty()) continue;
    const Vec3& a = m.positions[p];
    const Vec3& b = m.positions[q];
    const uint32_t mid = static_cast<uint32_t>(m.positions.size());
    m.positions.push_back({0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])});
    child.assign(ring.size(), 0);
    const size_t first_child = m.tets.size();
    for (size_t i = 0; i < ring.size(); ++i) {
      const uint32_t u = ring[i];
      touched[u] = 1;
      original_of[u] = static_cast<int64_t>(original.size());
      original.push_back(m.tets[u]);
      child[i] = static_cast<uint32_t>(first_child + i);
      auto keep_p = m.tets[u];
      auto fp = bface[u];
      const int ip = static_cast<int>(std::find(keep_p.begin(), keep_p.end(), p) - keep_p.begin());
      const int iq = static_cast<int>(std::find(keep_p.begin(), keep_p.end(), q) - keep_p.begin());
      // Moving a vertex to a point of its edge keeps the orientation. The
      // child keeping q stays at u (p -> mid, keeps the face opposite p); the
      // child keeping p is appended (q -> mid, keeps the face opposite q).
      keep_p[iq] = mid;
      fp[ip] = -1;  // the new face {mid, s1, s2} between the children
      m.tets[u][ip] = mid;
      bface[u][iq] = -1;
      m.tets.push_back(keep_p);
      if (reg) reg->push_back((*reg)[u]);
      bface.push_back(fp);
      m.neighbors.push_back({-1, -1, -1, -1});
    }
    // Neighbours: across the new face the two children; the face opposite q
    // moves to the appended child; the halves of the faces through (p, q)
    // pair with the matching children of the ring tets across them.
    for (size_t i = 0; i < ring.size(); ++i) {
      const uint32_t u = ring[i], w = child[i];
      const auto nbs = m.neighbors[u];
      const auto& t = m.tets[w];
      const int ip = static_cast<int>(std::find(t.begin(), t.end(), p) - t.begin());
      const int iq = static_cast<int>(std::find(t.begin(), t.end(), mid) - t.begin());
      for (int f = 0; f < 4; ++f) {
        if (f == ip) {
          m.neighbors[w][f] = static_cast<int32_t>(u);
        } else if (f == iq) {
          m.neighbors[u][f] = static_cast<int32_t>(w);
          m.neighbors[w][f] = nbs[f];
          if (nbs[f] >= 0) {
            for (int32_t& back : m.neighbors[nbs[f]])
              if (back == static_cast<int32_t>(u)) back = static_cast<int32_t>(w);
          }
        } else if (nbs[f] >= 0) {
          const auto it = std::find(ring.begin(), ring.end(), static_cast<uint32_t>(nbs[f]));
          m.neighbors[w][f] = it == ring.end() ? -1 : static_cast<int32_t>(child[it - ring.begin()]);
        }
      }
    }
    ++done;
  }
  if (done == 0) return 0;
  m.boundary.clear();
  m.tet_labels.assign(m.tets.size(), kNoLabel);
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    for (uint8_t f = 0; f < 4; ++f) {
      if (bface[t][f] < 0) continue;
      BoundaryFace b = records[bface[t][f]];
      b.tet = t;
      b.local = f;
      m.boundary.push_back(b);
      m.tet_labels[t] = b.label;
    }
  }
  return done;
}

size_t bisect_all(TetMesh& m, const std::vector<std::pair<uint32_t, uint32_t>>& list, std::vector<uint32_t>* reg) {
  size_t total = 0;
  // Each pass splits at least one listed edge that is still there; a split
  // edge is gone, so at most list.size() passes.
  for (size_t pass = 0; pass <= list.size(); ++pass) {
    const size_t done = bisect_edges(m, list, reg);
    if (done == 0) break;
    total += done;
  }
  return total;
}

bool TetTopology::is_surface_edge(uint32_t a, uint32_t b) const {
  const uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
  return std::binary_search(surface_edges.begin(), surface_edges.end(), key);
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

Defects find_defects(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& reg) {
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
  if (d.unassigned > 0) return d;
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
