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

namespace {

constexpr uint8_t kMaxMovesPerTet = 4;  // moves per tet, bounded so peeling cannot cycle

// A move of a small cluster of tets to one region, and the change in
// blocking faces it makes.
struct Cluster {
  std::vector<uint32_t> tets;
  int delta = 1;
};

// A face between a tet of the part (a) and a tet of a part in place (b).
struct Face {
  uint32_t a, b;
};

// Peeling of one part along d: the state of its rounds.
class Peeler {
 public:
  Peeler(TetMesh& tets, std::vector<uint32_t>& tet_region, const std::vector<uint32_t>& region_label,
         const PartSet& set, uint32_t part, const std::vector<char>& in_r_part, const Vec3& d,
         const ExtractOptions& opt);
  // Rounds of moves until no face blocks, nothing moves or the budget is spent.
  Status peel(PeelResult& out, Context& ctx);
  // Blocking faces left, from the frontier (after the last settle()).
  size_t blocking_left() const;
  // The regions whose tets moved, and the part's.
  std::vector<uint32_t> touched_regions() const;

 private:
  double clearance_of(uint32_t t, int f) const { return tet_face_clearance(tets_, t, f, d_, 1.0); }
  bool blocks(uint32_t t, int f, uint32_t u) const;
  int blocking_in(const std::vector<uint32_t>& cluster) const;
  Cluster grow(uint32_t seed, uint32_t to, size_t max_size);
  size_t move_across(const Face& fc);
  bool fans_ok(uint32_t seed, const uint32_t* key, int nk, const std::vector<uint32_t>& regions);
  bool one_fan_each(uint32_t x);
  bool still_connected(const std::vector<uint32_t>& cluster, uint32_t region);
  bool move_is_valid(const std::vector<uint32_t>& cluster, const std::vector<uint32_t>& from, uint32_t to);
  void widen(const std::vector<uint32_t>& cluster);
  void settle();

  TetMesh& tets_;
  std::vector<uint32_t>& tet_region_;
  const Vec3 d_;
  const ExtractOptions& opt_;
  uint32_t rp_;
  std::vector<char> in_r_;  // by region
  std::vector<char> forced_;
  std::vector<uint8_t> moved_;
  std::vector<uint32_t> region_tets_;
  size_t budget_ = 0;
  // The tets where a face between the part and a part in place can be: those
  // of the part's shared faces now, and every moved tet with its neighbours
  // (a face changes sides only when a tet next to it moves). Kept sorted, so
  // the faces come in the order of a pass over all tets.
  std::vector<uint32_t> frontier_;
  std::vector<uint32_t> fan_, fan_parent_;
  std::vector<uint32_t> seen_stamp_;
  uint32_t stamp_ = 0;
  const uint32_t* fan_key_ = nullptr;  // the vertex or edge of the fan found last
  int fan_nk_ = 0;
};

Peeler::Peeler(TetMesh& tets, std::vector<uint32_t>& tet_region,
               const std::vector<uint32_t>& region_label, const PartSet& set, uint32_t part,
               const std::vector<char>& in_r_part, const Vec3& d, const ExtractOptions& opt)
    : tets_(tets), tet_region_(tet_region), d_(d), opt_(opt), rp_(set.parts[part].region) {
  in_r_.assign(region_label.size(), 0);
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index]) in_r_[q.region] = 1;
  const size_t nt = tets.tets.size();
  forced_.assign(nt, 0);
  for (const BoundaryFace& bf : tets.boundary) forced_[bf.tet] = 1;
  region_tets_.assign(region_label.size(), 0);
  for (uint32_t r : tet_region) ++region_tets_[r];
  const size_t part_tets = region_tets_[rp_];
  budget_ = std::max<size_t>(16, static_cast<size_t>(opt.peel_max_tets * static_cast<double>(part_tets)));
  moved_.assign(nt, 0);
  seen_stamp_.assign(nt, 0);
  for (const auto& tf : shared_tet_faces(tets, set, part, in_r_part)) frontier_.push_back(tf.first);
  frontier_.erase(std::unique(frontier_.begin(), frontier_.end()), frontier_.end());
}

// Does the face between tets t and u (face f of t) block, given regions?
bool Peeler::blocks(uint32_t t, int f, uint32_t u) const {
  if (tet_region_[t] == rp_ && in_r_[tet_region_[u]]) return clearance_of(t, f) < opt_.min_clearance;
  if (tet_region_[u] == rp_ && in_r_[tet_region_[t]]) return clearance_of(t, f) > -opt_.min_clearance;
  return false;
}

// Blocking faces among the faces of the tets in `cluster` (each face once).
int Peeler::blocking_in(const std::vector<uint32_t>& cluster) const {
  int count = 0;
  for (uint32_t t : cluster)
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = tets_.neighbors[t][f];
      if (nb < 0) continue;
      const auto u = static_cast<uint32_t>(nb);
      // A face between two tets of the set is seen twice: count it from the lower one.
      if (u < t && std::find(cluster.begin(), cluster.end(), u) != cluster.end()) continue;
      count += blocks(t, f, u) ? 1 : 0;
    }
  return count;
}

// A move of a small cluster: the seed tet to region `to`, grown along the
// blocking faces the move itself would create (a tooth two or three tets
// deep moves as a whole). Returns the cluster and the change in blocking faces.
Cluster Peeler::grow(uint32_t seed, uint32_t to, size_t max_size) {
  Cluster best;
  std::vector<uint32_t> grown{seed};
  if (forced_[seed] || moved_[seed] >= kMaxMovesPerTet) return best;
  for (;;) {
    const int before = blocking_in(grown);
    std::vector<uint32_t> saved;
    for (uint32_t t : grown) saved.push_back(tet_region_[t]), tet_region_[t] = to;
    const int after = blocking_in(grown);
    // Tets across the faces this move makes blocking: a tet of any part in
    // place when the cluster joins the part (a tooth can reach into a third
    // part where three meet), a tet of the part when it leaves it. All of
    // them join the cluster at once (breadth first).
    std::vector<uint32_t> next;
    for (uint32_t t : grown) {
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets_.neighbors[t][f];
        if (nb < 0) continue;
        const auto u = static_cast<uint32_t>(nb);
        const bool candidate = to == rp_ ? in_r_[tet_region_[u]] != 0 : tet_region_[u] == rp_;
        if (candidate && blocks(t, f, u) && std::find(next.begin(), next.end(), u) == next.end())
          next.push_back(u);
      }
    }
    for (size_t i = 0; i < grown.size(); ++i) tet_region_[grown[i]] = saved[i];
    if (after - before < best.delta) best.delta = after - before, best.tets = grown;
    if (next.empty() || best.delta < 0 || grown.size() + next.size() > max_size) break;
    bool stuck = false;
    for (uint32_t u : next) {
      if (forced_[u] || moved_[u] >= kMaxMovesPerTet) stuck = true;
      grown.push_back(u);
    }
    if (stuck) break;
  }
  return best;
}

bool contains_all(const TetMesh& tets, uint32_t t, const uint32_t* key, int nk) {
  for (int i = 0; i < nk; ++i)
    if (std::find(tets.tets[t].begin(), tets.tets[t].end(), key[i]) == tets.tets[t].end())
      return false;
  return true;
}

// Local validity after a move, at every vertex and edge of the moved tets:
// around each, the tets of every region involved must form one fan, and so
// must the rest (with the outside, at the surface), which is what makes a
// part's boundary a disk there. The tets around a vertex (nk = 1) or an edge
// (nk = 2) are found from tet `seed`.
bool Peeler::fans_ok(uint32_t seed, const uint32_t* key, int nk, const std::vector<uint32_t>& regions) {
  fan_.assign(1, seed);
  for (size_t i = 0; i < fan_.size(); ++i)
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = tets_.neighbors[fan_[i]][f];
      if (nb < 0) continue;
      const auto u = static_cast<uint32_t>(nb);
      // Only across faces that contain the key (the face opposite vertex f).
      bool through = true;
      for (int k = 0; k < nk; ++k) through = through && tets_.tets[fan_[i]][f] != key[k];
      if (through && contains_all(tets_, u, key, nk) && std::find(fan_.begin(), fan_.end(), u) == fan_.end())
        fan_.push_back(u);
    }
  fan_key_ = key;
  fan_nk_ = nk;
  for (uint32_t x : regions)
    if (!one_fan_each(x)) return false;
  return true;
}

// Around the fan found last: the tets of region x form one component, and
// so do the others with the outside.
bool Peeler::one_fan_each(uint32_t x) {
  const auto n = static_cast<uint32_t>(fan_.size());  // node n: the outside
  auto find = [&](uint32_t y) {
    while (fan_parent_[y] != y) y = fan_parent_[y] = fan_parent_[fan_parent_[y]];
    return y;
  };
  fan_parent_.resize(n + 1);
  for (uint32_t i = 0; i <= n; ++i) fan_parent_[i] = i;
  bool outside_used = false;
  for (uint32_t i = 0; i < n; ++i)
    for (int f = 0; f < 4; ++f) {
      bool through = true;
      for (int k = 0; k < fan_nk_; ++k) through = through && tets_.tets[fan_[i]][f] != fan_key_[k];
      if (!through) continue;
      const int32_t nb = tets_.neighbors[fan_[i]][f];
      const bool in_x = tet_region_[fan_[i]] == x;
      uint32_t j = n;  // across a surface face: the outside, never in x
      if (nb >= 0) {
        const auto it = std::find(fan_.begin(), fan_.end(), static_cast<uint32_t>(nb));
        j = static_cast<uint32_t>(it - fan_.begin());
        if (j == n) continue;
      }
      const bool j_in_x = j < n && tet_region_[fan_[j]] == x;
      if (j == n) outside_used = true;
      if (in_x == j_in_x) fan_parent_[find(i)] = find(j);
    }
  std::vector<uint32_t> roots_x, roots_other;
  for (uint32_t i = 0; i < n; ++i) {
    auto& roots = tet_region_[fan_[i]] == x ? roots_x : roots_other;
    const uint32_t r = find(i);
    if (std::find(roots.begin(), roots.end(), r) == roots.end()) roots.push_back(r);
  }
  if (outside_used) {
    const uint32_t r = find(n);
    if (std::find(roots_other.begin(), roots_other.end(), r) == roots_other.end())
      roots_other.push_back(r);
  }
  return roots_x.size() <= 1 && roots_other.size() <= 1;
}

// A region that lost tets must still connect the neighbours of the moved
// tets (searched within a bound, else refused).
bool Peeler::still_connected(const std::vector<uint32_t>& cluster, uint32_t region) {
  // The region's tets next to the cluster, joined through the region.
  std::vector<uint32_t> ends;
  for (uint32_t t : cluster)
    for (int32_t nb : tets_.neighbors[t])
      if (nb >= 0 && tet_region_[static_cast<size_t>(nb)] == region) ends.push_back(static_cast<uint32_t>(nb));
  if (ends.size() < 2) return true;
  // Breadth first from the first end, within a bound; done as soon as the
  // last end is reached (the search visits what it did when it ran to the
  // bound, in the same order, up to that point).
  const uint32_t first = ends[0];
  std::sort(ends.begin(), ends.end());
  ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
  size_t unreached = ends.size() - 1;
  if (unreached == 0) return true;
  ++stamp_;
  std::vector<uint32_t> queue{first};
  seen_stamp_[first] = stamp_;
  for (size_t i = 0; i < queue.size() && queue.size() < 4000; ++i)
    for (int32_t nb : tets_.neighbors[queue[i]]) {
      if (nb < 0 || tet_region_[static_cast<size_t>(nb)] != region) continue;
      const auto u = static_cast<uint32_t>(nb);
      if (seen_stamp_[u] == stamp_) continue;
      seen_stamp_[u] = stamp_;
      queue.push_back(u);
      if (std::binary_search(ends.begin(), ends.end(), u) && --unreached == 0) return true;
    }
  return false;  // an end not reached, or beyond the search bound
}

bool Peeler::move_is_valid(const std::vector<uint32_t>& cluster, const std::vector<uint32_t>& from,
                           uint32_t to) {
  std::vector<uint32_t> regions{to};
  for (uint32_t r : from)
    if (std::find(regions.begin(), regions.end(), r) == regions.end()) regions.push_back(r);
  for (uint32_t r : from)
    if (region_tets_[r] == 0) return false;  // a part would vanish
  for (uint32_t t : cluster) {
    const auto& tt = tets_.tets[t];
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
}

void Peeler::widen(const std::vector<uint32_t>& cluster) {
  for (uint32_t t : cluster) {
    frontier_.push_back(t);
    for (int32_t nb : tets_.neighbors[t])
      if (nb >= 0) frontier_.push_back(static_cast<uint32_t>(nb));
  }
}

void Peeler::settle() {
  std::sort(frontier_.begin(), frontier_.end());
  frontier_.erase(std::unique(frontier_.begin(), frontier_.end()), frontier_.end());
}

// Either the neighbour's tets join the part or the part's tets join the
// neighbour; only moves that remove blocking faces (so no cycling). Returns
// the tets moved.
size_t Peeler::move_across(const Face& fc) {
  const uint32_t rq = tet_region_[fc.b];
  Cluster into_part = grow(fc.b, rp_, 12);
  Cluster into_neighbor = grow(fc.a, rq, 12);
  for (int attempt = 0; attempt < 2; ++attempt) {
    const bool first = (into_part.delta < into_neighbor.delta ||
                        (into_part.delta == into_neighbor.delta &&
                         into_part.tets.size() <= into_neighbor.tets.size())) == (attempt == 0);
    const Cluster& c = first ? into_part : into_neighbor;
    if (c.delta >= 0 || c.tets.empty()) continue;
    const uint32_t to = first ? rp_ : rq;
    std::vector<uint32_t> from;
    for (uint32_t t : c.tets) {
      from.push_back(tet_region_[t]);
      --region_tets_[tet_region_[t]];
      tet_region_[t] = to;
      ++region_tets_[to];
    }
    if (move_is_valid(c.tets, from, to)) {
      for (uint32_t t : c.tets) ++moved_[t];
      widen(c.tets);
      return c.tets.size();
    }
    for (size_t i = 0; i < c.tets.size(); ++i) {
      --region_tets_[to];
      tet_region_[c.tets[i]] = from[i];
      ++region_tets_[from[i]];
    }
  }
  return 0;
}

Status Peeler::peel(PeelResult& out, Context& ctx) {
  for (int round = 0; round < opt_.peel_max_rounds; ++round) {
    if (Status s = ctx.check(); !s) return s;
    // Blocking faces, from the part's tets.
    std::vector<Face> blocking;
    for (uint32_t t : frontier_) {
      if (tet_region_[t] != rp_) continue;
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets_.neighbors[t][f];
        if (nb >= 0 && in_r_[tet_region_[static_cast<size_t>(nb)]] && clearance_of(t, f) < opt_.min_clearance)
          blocking.push_back({t, static_cast<uint32_t>(nb)});
      }
    }
    out.blocking_left = blocking.size();
    if (blocking.empty() || out.moved >= budget_) break;
    size_t moved_this_round = 0;
    for (const Face& fc : blocking) {
      if (out.moved >= budget_) break;
      if (tet_region_[fc.a] != rp_ || !in_r_[tet_region_[fc.b]]) continue;  // changed this round
      const size_t n = move_across(fc);
      out.moved += n;
      moved_this_round += n;
    }
    if (moved_this_round == 0) break;
    settle();
  }
  if (out.moved > 0) settle();
  return {};
}

size_t Peeler::blocking_left() const {
  size_t left = 0;
  for (uint32_t t : frontier_) {
    if (tet_region_[t] != rp_) continue;
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = tets_.neighbors[t][f];
      if (nb >= 0 && in_r_[tet_region_[static_cast<size_t>(nb)]] && clearance_of(t, f) < opt_.min_clearance)
        ++left;
    }
  }
  return left;
}

std::vector<uint32_t> Peeler::touched_regions() const {
  std::vector<uint32_t> touched;
  for (uint32_t t = 0; t < moved_.size(); ++t)
    if (moved_[t]) touched.push_back(tet_region_[t]);
  touched.push_back(rp_);
  return touched;
}

}  // namespace

Result<PeelResult> peel_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                             const std::vector<uint32_t>& region_label, PartSet& set,
                             uint32_t part, const std::vector<char>& in_r_part, const Vec3& d,
                             const ExtractOptions& opt, Context& ctx) {
  PeelResult out;
  Peeler peeler(tets, tet_region, region_label, set, part, in_r_part, d, opt);
  if (Status s = peeler.peel(out, ctx); !s) return s.error();
  if (out.moved == 0) return out;
  // Faces still block d: the direction search would fail on them, so the
  // parts are not rebuilt for it (the caller restores the partition).
  out.blocking_left = peeler.blocking_left();
  if (out.blocking_left > 0) return out;
  // The local checks should have kept every part valid; confirm once.
  std::vector<uint32_t> touched = peeler.touched_regions();
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index]) touched.push_back(q.region);
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  // The touched parts are checked side by side (first_invalid_part).
  std::vector<uint32_t> to_check;
  for (const Part& q : fresh->parts)
    if (std::binary_search(touched.begin(), touched.end(), q.region)) to_check.push_back(q.index);
  const bool ok = fresh->parts.size() == set.parts.size() &&
                  first_invalid_part(*fresh, to_check, false) < 0;
  if (!ok) {
    out.moved = 0;
    out.rejected = true;
    return out;  // the caller restores the partition
  }
  out.previous = std::move(set);
  set = std::move(*fresh);
  out.rebuilt = true;
  return out;
}

}  // namespace volseg::extract
