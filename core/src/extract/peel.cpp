#include "extract/internal.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "detail/rebuild_parts.h"

namespace volseg::extract {

// ---------------------------------------------------------------- peeling
//
// Interfaces from the partition are made of tet faces: a staircase whose
// faces point every way, so neighbouring parts interlock at the scale of a
// tet even where the interface as a whole would let them part. Cutting such
// a part by planes cannot help (every piece keeps the staircase). Instead,
// interior tets (no outer face, so the parts stay conforming) are moved
// across the faces that block the chosen direction, one move per face,
// the move that removes the most blocking faces first. Every round is
// validated (each touched part closed, manifold, connected) and undone if it
// breaks a part.

PeelTarget peel_target(const PartSet& set, uint32_t part, const std::vector<char>& in_r,
                       const std::vector<Vec3>& sphere, const ExtractOptions& opt) {
  PeelTarget out;
  const SharedNormals sn = shared_normals(set, part, in_r);
  if (sn.n2.empty()) return out;
  const double area = sn.area;
  Candidates cand;
  cand.add_dir(scale(sn.total, -1));
  for (const Vec3& d : sphere) cand.add_dir(d);
  double best = -1;
  // Each candidate against every shared face: in parallel, then read in order.
  std::vector<double> ok_of(cand.dirs.size());
  tbb::parallel_for(size_t{0}, cand.dirs.size(), [&](size_t i) {
    ok_of[i] = sn.passing_area(cand.dirs[i], opt.min_clearance);
  });
  std::vector<std::pair<double, uint32_t>> passing;  // (-area passing, candidate)
  for (uint32_t i = 0; i < cand.dirs.size(); ++i) {
    const Vec3& d = cand.dirs[i];
    const double ok = ok_of[i];
    passing.emplace_back(-ok, i);
    if (ok > best + 1e-12 * area) best = ok, out.direction = d;
  }
  out.blocking_fraction = 1 - best / area;
  std::stable_sort(passing.begin(), passing.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  const double apart = std::cos(15.0 * 3.14159265358979323846 / 180);
  for (const auto& [neg, i] : passing) {
    if (out.runners_up.size() >= static_cast<size_t>(opt.straighten_directions) - 1) break;
    const Vec3& d = cand.dirs[i];
    bool far = dot(d, out.direction) < apart;
    for (const Vec3& e : out.runners_up) far = far && dot(d, e) < apart;
    if (far && 1 + neg / area <= opt.straighten_max_blocking) out.runners_up.push_back(d);
  }
  return out;
}

Result<PeelResult> peel_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                             const std::vector<uint32_t>& region_label, PartSet& set,
                             uint32_t part, const std::vector<char>& in_r_part, const Vec3& d,
                             const ExtractOptions& opt, Context& ctx) {
  PeelResult out;
  const uint32_t rp = set.parts[part].region;
  std::vector<char> in_r(region_label.size(), 0);  // by region
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index]) in_r[q.region] = 1;
  const size_t nt = tets.tets.size();
  std::vector<char> forced(nt, 0);
  for (const BoundaryFace& bf : tets.boundary) forced[bf.tet] = 1;
  size_t part_tets = 0;
  for (uint32_t r : tet_region) part_tets += r == rp ? 1 : 0;
  const size_t budget = std::max<size_t>(16, static_cast<size_t>(opt.peel_max_tets * static_cast<double>(part_tets)));
  std::vector<uint8_t> moved(nt, 0);  // moves per tet, bounded so peeling cannot cycle
  constexpr uint8_t kMaxMovesPerTet = 4;

  auto clearance_of = [&](uint32_t t, int f) { return tet_face_clearance(tets, t, f, d, 1.0); };
  // Does the face between tets t and u (face f of t) block, given regions?
  auto blocks = [&](uint32_t t, int f, uint32_t u) {
    if (tet_region[t] == rp && in_r[tet_region[u]]) return clearance_of(t, f) < opt.min_clearance;
    if (tet_region[u] == rp && in_r[tet_region[t]]) return clearance_of(t, f) > -opt.min_clearance;
    return false;
  };
  // Blocking faces among the faces of the tets in `set` (each face once).
  auto blocking_in = [&](const std::vector<uint32_t>& cluster) {
    int count = 0;
    for (uint32_t t : cluster)
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets.neighbors[t][f];
        if (nb < 0) continue;
        const auto u = static_cast<uint32_t>(nb);
        // A face between two tets of the set is seen twice: count it from the lower one.
        if (u < t && std::find(cluster.begin(), cluster.end(), u) != cluster.end()) continue;
        count += blocks(t, f, u) ? 1 : 0;
      }
    return count;
  };
  // A move of a small cluster: the seed tet to region `to`, grown along the
  // blocking faces the move itself would create (a tooth two or three tets
  // deep moves as a whole). Returns the cluster and the change in blocking faces.
  struct Cluster {
    std::vector<uint32_t> tets;
    int delta = 1;
  };
  auto grow = [&](uint32_t seed, uint32_t to, size_t max_size) {
    Cluster best;
    std::vector<uint32_t> grown{seed};
    if (forced[seed] || moved[seed] >= kMaxMovesPerTet) return best;
    for (;;) {
      const int before = blocking_in(grown);
      std::vector<uint32_t> saved;
      for (uint32_t t : grown) saved.push_back(tet_region[t]), tet_region[t] = to;
      const int after = blocking_in(grown);
      // Tets across the faces this move makes blocking: a tet of any part in
      // place when the cluster joins the part (a tooth can reach into a third
      // part where three meet), a tet of the part when it leaves it. All of
      // them join the cluster at once (breadth first).
      std::vector<uint32_t> next;
      for (uint32_t t : grown) {
        for (int f = 0; f < 4; ++f) {
          const int32_t nb = tets.neighbors[t][f];
          if (nb < 0) continue;
          const auto u = static_cast<uint32_t>(nb);
          const bool candidate = to == rp ? in_r[tet_region[u]] != 0 : tet_region[u] == rp;
          if (candidate && blocks(t, f, u) && std::find(next.begin(), next.end(), u) == next.end())
            next.push_back(u);
        }
      }
      for (size_t i = 0; i < grown.size(); ++i) tet_region[grown[i]] = saved[i];
      if (after - before < best.delta) best.delta = after - before, best.tets = grown;
      if (next.empty() || best.delta < 0 || grown.size() + next.size() > max_size) break;
      bool stuck = false;
      for (uint32_t u : next) {
        if (forced[u] || moved[u] >= kMaxMovesPerTet) stuck = true;
        grown.push_back(u);
      }
      if (stuck) break;
    }
    return best;
  };
  // Local validity after a move, at every vertex and edge of the moved tets:
  // around each, the tets of every region involved must form one fan, and so
  // must the rest (with the outside, at the surface), which is what makes a
  // part's boundary a disk there. A region that lost tets must still connect
  // the neighbours of the moved tets (searched within a bound, else refused).
  std::vector<uint32_t> region_tets(region_label.size(), 0);
  for (uint32_t r : tet_region) ++region_tets[r];
  auto contains_all = [&](uint32_t t, const uint32_t* key, int nk) {
    for (int i = 0; i < nk; ++i)
      if (std::find(tets.tets[t].begin(), tets.tets[t].end(), key[i]) == tets.tets[t].end())
        return false;
    return true;
  };
  // The tets around a vertex (nk = 1) or an edge (nk = 2), found from tet `seed`,
  // and whether each region in `regions` forms one fan there.
  std::vector<uint32_t> fan, fan_parent;
  auto fans_ok = [&](uint32_t seed, const uint32_t* key, int nk, const std::vector<uint32_t>& regions) {
    fan.assign(1, seed);
    for (size_t i = 0; i < fan.size(); ++i)
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets.neighbors[fan[i]][f];
        if (nb < 0) continue;
        const auto u = static_cast<uint32_t>(nb);
        // Only across faces that contain the key (the face opposite vertex f).
        bool through = true;
        for (int k = 0; k < nk; ++k) through = through && tets.tets[fan[i]][f] != key[k];
        if (through && contains_all(u, key, nk) && std::find(fan.begin(), fan.end(), u) == fan.end())
          fan.push_back(u);
      }
    const auto n = static_cast<uint32_t>(fan.size());  // node n: the outside
    auto find = [&](uint32_t x) {
      while (fan_parent[x] != x) x = fan_parent[x] = fan_parent[fan_parent[x]];
      return x;
    };
    for (uint32_t x : regions) {
      fan_parent.resize(n + 1);
      for (uint32_t i = 0; i <= n; ++i) fan_parent[i] = i;
      bool outside_used = false;
      for (uint32_t i = 0; i < n; ++i)
        for (int f = 0; f < 4; ++f) {
          bool through = true;
          for (int k = 0; k < nk; ++k) through = through && tets.tets[fan[i]][f] != key[k];
          if (!through) continue;
          const int32_t nb = tets.neighbors[fan[i]][f];
          const bool in_x = tet_region[fan[i]] == x;
          uint32_t j = n;  // across a surface face: the outside, never in x
          if (nb >= 0) {
            const auto it = std::find(fan.begin(), fan.end(), static_cast<uint32_t>(nb));
            j = static_cast<uint32_t>(it - fan.begin());
            if (j == n) continue;
          }
          const bool j_in_x = j < n && tet_region[fan[j]] == x;
          if (j == n) outside_used = true;
          if (in_x == j_in_x) fan_parent[find(i)] = find(j);
        }
      std::vector<uint32_t> roots_x, roots_other;
      for (uint32_t i = 0; i < n; ++i) {
        auto& roots = tet_region[fan[i]] == x ? roots_x : roots_other;
        const uint32_t r = find(i);
        if (std::find(roots.begin(), roots.end(), r) == roots.end()) roots.push_back(r);
      }
      if (outside_used) {
        const uint32_t r = find(n);
        if (std::find(roots_other.begin(), roots_other.end(), r) == roots_other.end())
          roots_other.push_back(r);
      }
      if (roots_x.size() > 1 || roots_other.size() > 1) return false;
    }
    return true;
  };
  std::vector<uint32_t> seen_stamp(nt, 0);
  uint32_t stamp = 0;
  auto still_connected = [&](const std::vector<uint32_t>& cluster, uint32_t region) {
    // The region's tets next to the cluster, joined through the region.
    std::vector<uint32_t> ends;
    for (uint32_t t : cluster)
      for (int32_t nb : tets.neighbors[t])
        if (nb >= 0 && tet_region[static_cast<size_t>(nb)] == region) ends.push_back(static_cast<uint32_t>(nb));
    if (ends.size() < 2) return true;
    // Breadth first from the first end, within a bound; done as soon as the
    // last end is reached (the search visits what it did when it ran to the
    // bound, in the same order, up to that point).
    const uint32_t first = ends[0];
    std::sort(ends.begin(), ends.end());
    ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
    size_t unreached = ends.size() - 1;
    if (unreached == 0) return true;
    ++stamp;
    std::vector<uint32_t> queue{first};
    seen_stamp[first] = stamp;
    for (size_t i = 0; i < queue.size() && queue.size() < 4000; ++i)
      for (int32_t nb : tets.neighbors[queue[i]]) {
        if (nb < 0 || tet_region[static_cast<size_t>(nb)] != region) continue;
        const auto u = static_cast<uint32_t>(nb);
        if (seen_stamp[u] == stamp) continue;
        seen_stamp[u] = stamp;
        queue.push_back(u);
        if (std::binary_search(ends.begin(), ends.end(), u) && --unreached == 0) return true;
      }
    return false;  // an end not reached, or beyond the search bound
  };
  auto move_is_valid = [&](const std::vector<uint32_t>& cluster, const std::vector<uint32_t>& from,
                           uint32_t to) {
    std::vector<uint32_t> regions{to};
    for (uint32_t r : from)
      if (std::find(regions.begin(), regions.end(), r) == regions.end()) regions.push_back(r);
    for (uint32_t r : from)
      if (region_tets[r] == 0) return false;  // a part would vanish
    for (uint32_t t : cluster) {
      const auto& tt = tets.tets[t];
      for (int k = 0; k < 4; ++k)
        if (!fans_ok(t, &tt[k], 1, regions)) return false;
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j) {
          const uint32_t key[2] = {tt[i], tt[j]};
          if (!fans_ok(t, key, 2, regions)) return false;
        }
    }
    for (uint32_t r : from)
      if (r != to && !still_connected(cluster, r)) return false;
    return true;
  };

  // The tets where a face between the part and a part in place can be: those
  // of the part's shared faces now, and every moved tet with its neighbours
  // (a face changes sides only when a tet next to it moves). Kept sorted, so
  // the faces come in the order of a pass over all tets.
  std::vector<uint32_t> frontier;
  for (const auto& tf : shared_tet_faces(tets, set, part, in_r_part)) frontier.push_back(tf.first);
  frontier.erase(std::unique(frontier.begin(), frontier.end()), frontier.end());
  auto widen = [&](const std::vector<uint32_t>& cluster) {
    for (uint32_t t : cluster) {
      frontier.push_back(t);
      for (int32_t nb : tets.neighbors[t])
        if (nb >= 0) frontier.push_back(static_cast<uint32_t>(nb));
    }
  };
  auto settle = [&] {
    std::sort(frontier.begin(), frontier.end());
    frontier.erase(std::unique(frontier.begin(), frontier.end()), frontier.end());
  };

  for (int round = 0; round < opt.peel_max_rounds; ++round) {
    if (Status s = ctx.check(); !s) return s.error();
    // Blocking faces, from the part's tets.
    struct Face {
      uint32_t a, b;
    };
    std::vector<Face> blocking;
    for (uint32_t t : frontier) {
      if (tet_region[t] != rp) continue;
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets.neighbors[t][f];
        if (nb >= 0 && in_r[tet_region[static_cast<size_t>(nb)]] && clearance_of(t, f) < opt.min_clearance)
          blocking.push_back({t, static_cast<uint32_t>(nb)});
      }
    }
    out.blocking_left = blocking.size();
    if (blocking.empty() || out.moved >= budget) break;
    size_t moved_this_round = 0;
    for (const Face& fc : blocking) {
      if (out.moved >= budget) break;
      if (tet_region[fc.a] != rp || !in_r[tet_region[fc.b]]) continue;  // changed this round
      const uint32_t rq = tet_region[fc.b];
      // Either the neighbour's tets join the part or the part's tets join the
      // neighbour; only moves that remove blocking faces (so no cycling).
      Cluster into_part = grow(fc.b, rp, 12);
      Cluster into_neighbor = grow(fc.a, rq, 12);
      for (int attempt = 0; attempt < 2; ++attempt) {
        const bool first = (into_part.delta < into_neighbor.delta ||
                            (into_part.delta == into_neighbor.delta &&
                             into_part.tets.size() <= into_neighbor.tets.size())) == (attempt == 0);
        const Cluster& c = first ? into_part : into_neighbor;
        if (c.delta >= 0 || c.tets.empty()) continue;
        const uint32_t to = first ? rp : rq;
        std::vector<uint32_t> from;
        for (uint32_t t : c.tets) {
          from.push_back(tet_region[t]);
          --region_tets[tet_region[t]];
          tet_region[t] = to;
          ++region_tets[to];
        }
        if (move_is_valid(c.tets, from, to)) {
          for (uint32_t t : c.tets) ++moved[t];
          widen(c.tets);
          out.moved += c.tets.size();
          moved_this_round += c.tets.size();
          break;
        }
        for (size_t i = 0; i < c.tets.size(); ++i) {
          --region_tets[to];
          tet_region[c.tets[i]] = from[i];
          ++region_tets[from[i]];
        }
      }
    }
    if (moved_this_round == 0) break;
    settle();
  }
  if (out.moved == 0) return out;
  settle();
  out.blocking_left = 0;
  for (uint32_t t : frontier) {
    if (tet_region[t] != rp) continue;
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = tets.neighbors[t][f];
      if (nb >= 0 && in_r[tet_region[static_cast<size_t>(nb)]] && clearance_of(t, f) < opt.min_clearance)
        ++out.blocking_left;
    }
  }
  // Faces still block d: the direction search would fail on them, so the
  // parts are not rebuilt for it (the caller restores the partition).
  if (out.blocking_left > 0) return out;
  // The local checks should have kept every part valid; confirm once.
  std::vector<uint32_t> touched;
  for (uint32_t t = 0; t < nt; ++t)
    if (moved[t]) touched.push_back(tet_region[t]);
  touched.push_back(rp);
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index]) touched.push_back(q.region);
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  bool ok = fresh->parts.size() == set.parts.size();
  VerifyOptions vo;
  vo.self_intersections = false;
  for (const Part& q : fresh->parts) {
    if (!ok) break;
    if (!std::binary_search(touched.begin(), touched.end(), q.region)) continue;
    ok = valid_solid(check_part(q, vo));
  }
  if (!ok) {
    out.moved = 0;
    out.rejected = true;
    return out;  // the caller restores the partition
  }
  set = std::move(*fresh);
  out.rebuilt = true;
  return out;
}

}  // namespace volseg::extract
