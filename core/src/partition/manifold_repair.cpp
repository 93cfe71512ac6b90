// (b) of the cleanup: per-vertex repair of parts whose boundary is not a
// disk at a vertex, by reassigning non-boundary tets of the vertex's star.
#include <algorithm>
#include <deque>
#include <map>
#include <string>

#include "partition/cleanup.h"
#include "partition/vertex_star.h"

namespace volseg::detail {
namespace {

std::string str(uint64_t v) { return std::to_string(v); }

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

}  // namespace

void room_at_vertex(const VertexStar& star, const TetTopology& topo, std::vector<uint32_t>& room) {
  const size_t before = room.size();
  for (uint32_t t : star.tets)
    if (topo.fixed[t] != kNoRegion) room.push_back(t);
  if (room.size() == before) room.insert(room.end(), star.tets.begin(), star.tets.end());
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

}  // namespace volseg::detail
