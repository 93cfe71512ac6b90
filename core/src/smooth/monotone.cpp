// Algorithm 1 made monotone: the guarded state is not the one the DE
// evaluated, so the moves on an interface whose f*, area or mean |H| rose are
// dropped and the rest guarded again, until nothing rose.
#include <algorithm>
#include <utility>

#include "smooth/smoother.h"

namespace volseg::smooth {

// Eq. 11 at the current positions; cotangent weights are those of the same positions.
double Smoother::fitness_now(size_t i) {
  IfaceMesh& m = ifaces_[i];
  std::vector<Vec3> p(m.global.size());
  for (size_t v = 0; v < p.size(); ++v) p[v] = pos_[m.global[v]];
  if (weights_ == LaplacianWeights::kCotangent) set_weights(m, p, weights_);
  return fitness(m, p, o_.gamma);
}

Status Smoother::apply_monotone(std::vector<Move> moves, std::vector<double>& current) {
  // The guarded state is not the one the DE evaluated: halved and reverted
  // moves leave an interface part-way, and junction moves change interfaces
  // (stopped ones too) that nothing evaluated. So an interface's f* can rise.
  // Then: undo, drop the moves on each interface whose f* rose (its junction
  // moves first, as nothing evaluated them; else its own proposal), and guard
  // again. Each round drops at least one move, and no move at all is the
  // previous state, so this ends with no interface's f* above its last value.
  const size_t ni = ifaces_.size();
  struct Saved {
    uint32_t v;
    Vec3 pos;
    double dist;
    uint8_t exact, moved_ever, thick_hit;
  };
  auto counters = [&] {
    std::vector<uint64_t> c;
    c.reserve(2 * ni + 2);
    for (const InterfaceSmoothStats& st : stats_.interfaces)
      c.push_back(st.thickness_rejections), c.push_back(st.inversion_rejections);
    c.push_back(stats_.junction_thickness_rejections);
    c.push_back(stats_.junction_inversion_rejections);
    return c;
  };
  auto set_counters = [&](const std::vector<uint64_t>& c) {
    for (size_t i = 0; i < ni; ++i)
      stats_.interfaces[i].thickness_rejections = c[2 * i], stats_.interfaces[i].inversion_rejections = c[2 * i + 1];
    stats_.junction_thickness_rejections = c[2 * ni];
    stats_.junction_inversion_rejections = c[2 * ni + 1];
  };
  std::vector<Saved> saved;
  std::vector<uint8_t> touched(ni);
  std::vector<uint32_t> list;
  std::vector<double> next;
  std::vector<SurfaceMetrics> next_q, next_q_of;
  std::vector<std::vector<double>> h_after;
  while (true) {
    saved.clear();
    for (const Move& mv : moves) {
      const uint32_t v = mv.vertex;
      saved.push_back({v, pos_[v], dist_[v], exact_[v], moved_ever_[v], thick_hit_[v]});
    }
    const std::vector<uint64_t> c0 = counters();
    std::vector<Move> trial = moves;  // apply() halves the targets it backtracks
    if (Status s = apply(trial, true); !s.ok()) return s;
    ++stamp_;
    for (const Saved& sv : saved)
      if (pos_[sv.v] != sv.pos) vertex_stamp_[sv.v] = stamp_;
    list.clear();
    for (uint32_t i = 0; i < ni; ++i)
      for (uint32_t g : ifaces_[i].global)
        if (vertex_stamp_[g] == stamp_) {
          list.push_back(i);
          break;
        }
    next.assign(list.size(), 0);
    next_q.assign(list.size(), {});
    for_each(list.size(), [&](size_t k) {
      next[k] = fitness_now(list[k]);
      next_q[k] = surface_metrics(pos_, ps_.interfaces[list[k]].triangles);
    });
    std::fill(touched.begin(), touched.end(), 0);
    bool rose = false;
    for (size_t k = 0; k < list.size(); ++k) {
      const uint32_t i = list[k];
      if (next[k] > current[i]) {
        touched[i] = 1, rose = true;
      } else if ((next_q[k].area_mm2 > quality_[i].area_mm2 ||
                 next_q[k].mean_abs_curvature > quality_[i].mean_abs_curvature)) {
        touched[i] = 2, rose = true;
      }
    }
    if (!rose) {
      for (size_t k = 0; k < list.size(); ++k) current[list[k]] = next[k], quality_[list[k]] = next_q[k];
      return {};
    }
    if (Status s = ctx_.check(); !s.ok()) return s;
    // f* fell but area or mean |H| rose: |H| per vertex now, compared with the
    // previous state below, to drop only the moves around vertices whose |H| rose.
    h_after.assign(ni, {});
    next_q_of.assign(ni, {});
    for (size_t k = 0; k < list.size(); ++k) next_q_of[list[k]] = next_q[k];
    for (uint32_t i = 0; i < ni; ++i)
      if (touched[i] == 2) h_after[i] = vertex_abs_h(ifaces_[i], pos_);
    for (auto it = saved.rbegin(); it != saved.rend(); ++it) {
      pos_[it->v] = it->pos;
      dist_[it->v] = it->dist;
      exact_[it->v] = it->exact;
      moved_ever_[it->v] = it->moved_ever;
      thick_hit_[it->v] = it->thick_hit;
    }
    set_counters(c0);
    for (const Move& mv : moves) in_moves_[mv.vertex] = 1;
    ++stamp_;  // now marks the vertices whose moves are dropped
    for (uint32_t i = 0; i < ni; ++i) {
      if (!touched[i]) continue;
      const IfaceMesh& m = ifaces_[i];
      if (touched[i] == 2) {
        blame_quality(i, h_after[i], next_q_of[i]);
        stats_.interfaces[i].quality_rejections++;
        continue;
      }
      bool junction = false;
      for (uint32_t g : m.global)
        if (role_[g] == kJunctionCurve && in_moves_[g]) vertex_stamp_[g] = stamp_, junction = true;
      if (junction) {
        stats_.junction_fitness_rejections++;
      } else {
        for (uint32_t v : m.free) vertex_stamp_[m.global[v]] = stamp_;
        stats_.interfaces[i].fitness_rejections++;
      }
    }
    for (const Move& mv : moves) in_moves_[mv.vertex] = 0;
    std::erase_if(moves, [&](const Move& mv) { return vertex_stamp_[mv.vertex] == stamp_; });
  }
}

void Smoother::blame_quality(uint32_t i, const std::vector<double>& h_after, const SurfaceMetrics& next) {
  const IfaceMesh& m = ifaces_[i];
  // Many vertices' |H| rises in a step that lowers the mean, so only the
  // worst rises are blamed: the largest per-vertex rises that together
  // make up the net rise of the sum. Their moves and their neighbours'
  // (a move changes its neighbours' |H|) are dropped. Nothing to blame
  // (an area rise, no net rise of the sum, or no move next to it): the
  // whole proposal and the junction moves on it, as for f*.
  const std::vector<double> h0 = vertex_abs_h(m, pos_);
  const std::vector<double>& h1 = h_after;
  std::vector<std::pair<double, uint32_t>> rise;
  double net = 0;
  for (uint32_t v = 0; v < m.global.size(); ++v) {
    const double d = std::max(h1[v], 0.0) - std::max(h0[v], 0.0);
    net += d;
    if (d > 0) rise.emplace_back(d, v);
  }
  std::sort(rise.begin(), rise.end(), [](const auto& x, const auto& y) {
    return x.first != y.first ? x.first > y.first : x.second < y.second;
  });
  bool any = false;
  auto movable = [&](uint32_t g) { return in_moves_[g] && (role_[g] == kFree || role_[g] == kJunctionCurve); };
  if (next.area_mm2 <= quality_[i].area_mm2 && net > 0) {
    double blamed = 0;
    for (const auto& [d, v] : rise) {
      if (blamed >= net) break;
      blamed += d;
      auto mark = [&](uint32_t u) {
        if (movable(m.global[u])) vertex_stamp_[m.global[u]] = stamp_, any = true;
      };
      mark(v);
      for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) mark(m.adj[k]);
    }
  }
  if (!any)
    for (uint32_t g : m.global)
      if (movable(g)) vertex_stamp_[g] = stamp_;
}

}  // namespace volseg::smooth
