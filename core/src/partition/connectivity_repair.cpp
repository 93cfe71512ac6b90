// (a) of the cleanup: islands (components without boundary tets) to the
// neighbour sharing most area, split boundary tets of a region joined by a
// cheapest path of tets.
#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <string>

#include "partition/cleanup.h"
#include "partition/components.h"

namespace volseg::detail {
namespace {

std::string str(uint64_t v) { return std::to_string(v); }

Error internal(const std::string& what) { return make_error(ErrorCode::kInternal, "partition: " + what); }

// Fixed tets sharing a vertex with tet t.
void room_around_tet(const TetMesh& m, const TetTopology& topo, uint32_t t, std::vector<uint32_t>& room) {
  for (uint32_t v : m.tets[t])
    for (uint32_t k = topo.star_start[v]; k < topo.star_start[v + 1]; ++k)
      if (topo.fixed[topo.star_tets[k]] != kNoRegion) room.push_back(topo.star_tets[k]);
}

constexpr uint8_t kMaxJoinFlips = 3;  // a tet flipped more often by joins is contested



}  // namespace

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

}  // namespace volseg::detail
