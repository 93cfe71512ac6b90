#include "extract/internal.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <tbb/parallel_for.h>

#include "detail/rebuild_parts.h"

namespace volseg::extract {

namespace {

// A loop edge e between the part's outer face A and a remaining part's outer face B.
struct Loop {
  Vec3 u0, n_a;   // unit: into A across e, A's outer normal
  double lo, hi;  // the wedge's usable angles
};

std::vector<Loop> loop_wedges(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                              const std::vector<uint32_t>& region_label, const PartSet& set,
                              uint32_t part, const std::vector<char>& in_r_part) {
  const uint32_t rp = set.parts[part].region;
  std::vector<char> in_r(region_label.size(), 0);
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index] && q.region < in_r.size()) in_r[q.region] = 1;
  struct Side {
    uint32_t third, tet;
    bool mine;
  };
  // Outer edges of the part's faces and of the remaining parts' faces, by
  // key; only those with both ends on both (a loop edge's), so the sort
  // below sees the loop and not the whole outer surface.
  std::vector<uint8_t> on(tets.positions.size(), 0);  // 1: on the part's outer faces, 2: on R's
  for (const BoundaryFace& bf : tets.boundary) {
    const uint32_t r = tet_region[bf.tet];
    const uint8_t bit = r == rp ? 1 : (r < in_r.size() && in_r[r]) ? 2 : 0;
    if (bit == 0) continue;
    for (int k = 0; k < 3; ++k) on[tets.tets[bf.tet][kTetFace[bf.local][k]]] |= bit;
  }
  std::vector<std::pair<std::pair<uint32_t, uint32_t>, Side>> half;
  for (const BoundaryFace& bf : tets.boundary) {
    const uint32_t r = tet_region[bf.tet];
    if (r != rp && !(r < in_r.size() && in_r[r])) continue;
    const auto& tt = tets.tets[bf.tet];
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = tt[kTetFace[bf.local][k]], b = tt[kTetFace[bf.local][(k + 1) % 3]];
      if (on[a] != 3 || on[b] != 3) continue;
      half.push_back({{std::min(a, b), std::max(a, b)}, {tt[kTetFace[bf.local][(k + 2) % 3]], bf.tet, r == rp}});
    }
  }
  std::sort(half.begin(), half.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  std::vector<std::pair<std::pair<uint32_t, uint32_t>, std::vector<Side>>> edges;
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    std::vector<Side> sides;
    while (j < half.size() && half[j].first == half[i].first) sides.push_back(half[j++].second);
    edges.emplace_back(half[i].first, std::move(sides));
    i = j;
  }
  std::vector<Loop> loop;
  for (const auto& [key, sides] : edges) {
    if (sides.size() != 2 || sides[0].mine == sides[1].mine) continue;
    const Side& mine = sides[0].mine ? sides[0] : sides[1];
    const Side& theirs = sides[0].mine ? sides[1] : sides[0];
    const Vec3& a = tets.positions[key.first];
    Vec3 e = sub(tets.positions[key.second], a);
    if (!normalize(e)) continue;
    auto across = [&](uint32_t third) {  // unit, perpendicular to e, towards `third`
      Vec3 w = sub(tets.positions[third], a);
      w = sub(w, scale(e, dot(w, e)));
      return normalize(w) ? w : Vec3{0, 0, 0};
    };
    Loop l;
    l.u0 = across(mine.third);
    const Vec3 ub = across(theirs.third);
    // A's outer normal: perpendicular to e and u0, pointing away from the solid,
    // which lies on B's side of A's plane... unless the wedge is reflex.
    Vec3 n = cross(e, l.u0);
    // Orient n by the wedge: B's direction seen from A, taken the short way
    // round through the inside, is a rotation of u0 towards -n_A.
    const Vec3 tet_inside = [&] {
      const auto& tt = tets.tets[mine.tet];
      Vec3 c{0, 0, 0};
      for (uint32_t v : tt) c = add(c, scale(tets.positions[v], 0.25));
      return sub(c, a);
    }();
    if (dot(n, tet_inside) > 0) n = scale(n, -1);
    l.n_a = n;
    double w = std::atan2(dot(ub, scale(n, -1)), dot(ub, l.u0));
    if (w <= 0) w += 2 * 3.14159265358979323846;
    l.lo = 0.1 * w;
    l.hi = 0.9 * w;
    loop.push_back(l);
  }
  return loop;
}

// Whether no interface face through some loop edge can clear d.
bool folds_at_loop(const std::vector<Loop>& loop, const Vec3& d, const ExtractOptions& opt) {
  for (const Loop& l : loop) {
    const double su = dot(d, l.u0), cn = dot(d, l.n_a);
    auto g = [&](double t) { return std::sin(t) * su + std::cos(t) * cn; };
    double best = std::max(g(l.lo), g(l.hi));
    for (double t = std::atan2(su, cn); t < l.hi + 7; t += 3.14159265358979323846)
      if (t > l.lo && t < l.hi) best = std::max(best, g(t));
    if (best < 2 * opt.min_clearance) return true;
  }
  return false;
}

}  // namespace

std::vector<Vec3> carve_directions(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                                   const std::vector<uint32_t>& region_label, const PartSet& set,
                                   uint32_t part, const std::vector<char>& in_r_part,
                                   const std::vector<uint32_t>& remaining, LazyScene& scene,
                                   const std::vector<Vec3>& sphere, const ExtractOptions& opt) {
  const std::vector<Loop> loop = loop_wedges(tets, tet_region, region_label, set, part, in_r_part);
  const Part& p = set.parts[part];
  const SharedNormals sn = shared_normals(set, part, in_r_part);
  if (sn.n2.empty() || !(sn.area > 0)) return {};
  Candidates cand;
  cand.add_dir(scale(sn.total, -1));
  for (const Vec3& d : sphere) cand.add_dir(d);
  // Each candidate against the loop and the shared faces: in parallel, then
  // read in order (-1: folds at the loop).
  std::vector<double> blocked_of(cand.dirs.size(), -1);
  tbb::parallel_for(size_t{0}, cand.dirs.size(), [&](size_t i) {
    const Vec3& d = cand.dirs[i];
    if (!folds_at_loop(loop, d, opt)) blocked_of[i] = 1 - sn.passing_area(d, opt.min_clearance) / sn.area;
  });
  std::vector<std::pair<double, uint32_t>> ranked;  // (blocked fraction, candidate)
  for (uint32_t i = 0; i < cand.dirs.size(); ++i) {
    const double blocked = blocked_of[i];
    if (blocked > 0 && blocked <= opt.straighten_max_blocking) ranked.emplace_back(blocked, i);
  }
  std::stable_sort(ranked.begin(), ranked.end());
  // A carving only mends tet-scale locks: a direction along which the part's
  // bulk runs into another part (vertex hits on more than 2 % of its
  // vertices) is left out. At most twice the wanted number are tested.
  const double apart = std::cos(15.0 * 3.14159265358979323846 / 180);
  std::vector<Vec3> out;
  std::optional<SweepTester> tester;
  const size_t wanted = static_cast<size_t>(opt.straighten_directions);
  size_t tested = 0;
  for (const auto& [blocked, i] : ranked) {
    if (out.size() >= wanted || tested >= 2 * wanted) break;
    bool far = true;
    for (const Vec3& e : out) far = far && dot(cand.dirs[i], e) < apart;
    if (!far) continue;
    if (!remaining.empty()) {
      if (!tester) tester.emplace(set, part, remaining, scene.get(), scene.cache());
      ++tested;
      const auto limit = static_cast<size_t>(0.02 * static_cast<double>(p.mesh.positions.size()));
      const SweepHits h = tester->vertex_hits(cand.dirs[i], limit);
      if (!h.error.empty() || h.forward_hits + h.backward_hits > limit) continue;
    }
    out.push_back(cand.dirs[i]);
  }
  return out;
}

CarvePlan plan_carving(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                       const std::vector<uint32_t>& region_label, const PartSet& set, uint32_t part,
                       const std::vector<char>& in_r_part, const Vec3& d, const ExtractOptions& opt) {
  CarvePlan cp;
  const uint32_t rp = set.parts[part].region;
  std::vector<char> in_r(region_label.size(), 0);  // by region
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index] && q.region < in_r.size()) in_r[q.region] = 1;
  const double target = 2 * opt.min_clearance;
  CarveOptions& co = cp.options;
  co.sin_tilt = 3 * opt.min_clearance;
  co.snap_tolerance = opt.snap_rel_tol * bounding_box(set.positions).diagonal();
  co.feature_rel = opt.carve_min_feature_rel;
  co.feature_mm = opt.carve_min_feature_mm;
  co.sin_tilt = std::max(co.sin_tilt, opt.carve_sin_tilt);
  co.max_volume_mm3 = opt.carve_max_volume * set.parts[part].volume_mm3;
  co.max_new_tets = static_cast<size_t>(opt.carve_max_new_tets * static_cast<double>(tets.tets.size()));
  auto source_of = [&](uint32_t t) {
    CarveSource src;
    for (int k = 0; k < 4; ++k) src.corners[k] = tets.positions[tets.tets[t][k]];
    src.region = tet_region[t];
    src.tet = t;  // a cut keeps the index for one of its pieces
    return src;
  };
  cp.touched.assign(region_label.size(), 0);
  cp.touched[rp] = 1;
  // From the part's shared faces (sorted as a scan of the tets would meet them).
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (const auto& [t, f] : shared_tet_faces(tets, set, part, in_r_part)) {
    const int32_t nb = tets.neighbors[t][f];
    if (nb < 0 || !in_r[tet_region[static_cast<size_t>(nb)]]) continue;
    if (tet_face_clearance(tets, t, f, d, -1.0) < target) pairs.emplace_back(t, static_cast<uint32_t>(nb));
  }
  for (const auto& pr : pairs) cp.locking.push_back(pr.second);
  std::sort(cp.locking.begin(), cp.locking.end());
  cp.locking.erase(std::unique(cp.locking.begin(), cp.locking.end()), cp.locking.end());
  for (uint32_t t : cp.locking) cp.sources.push_back(source_of(t));
  for (const CarveSource& src : cp.sources) cp.touched[src.region] = 1;
  for (const auto& pr : pairs) cp.mine_by_lock[pr.second].push_back(source_of(pr.first));
  return cp;
}

Result<CarveOutcome> carve_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                const std::vector<uint32_t>& region_label, const PartSet& set,
                                uint32_t part, const CarvePlan& cp, const Vec3& d, Context& ctx,
                                CarveScratch& marks) {
  CarveOutcome out;
  const uint32_t rp = set.parts[part].region;
  const uint32_t scratch = static_cast<uint32_t>(region_label.size());
  if (cp.sources.empty()) return out;
  // The part's material under each locking tet goes to the lock's part...
  auto carved = carve_under(tets, tet_region, rp, scratch, cp.sources, d, cp.options, ctx, &marks);
  if (!carved.ok()) return carved.error();
  if (carved->over_budget) return out;  // the caller restores the mesh
  out.moved_tets = carved->moved_tets;
  // ... unless that would take the part's outer surface (its outer face
  // faces away from d at the loop): then the lock's material above the
  // part's tets comes to the part instead.
  std::map<uint32_t, std::vector<CarveSource>> reverse;  // by the lock's region
  for (uint32_t k : carved->skipped) {
    const auto& list = cp.mine_by_lock.at(cp.locking[k]);
    auto& into = reverse[cp.sources[k].region];
    into.insert(into.end(), list.begin(), list.end());
  }
  // One budget for the whole carving: the reversed passes go on from the
  // tets the forward pass made (each pass with a budget of its own let the
  // level-set cap's carving make 80k + 88k tets against 88k).
  CarveOptions back_options = cp.options;
  back_options.new_tets_before = carved->new_tets;
  for (auto& [q, srcs] : reverse) {
    auto back = carve_under(tets, tet_region, q, scratch, srcs, scale(d, -1), back_options, ctx, &marks);
    if (!back.ok()) return back.error();
    if (back->over_budget) return out;  // the caller restores the mesh
    back_options.new_tets_before += back->new_tets;
    out.moved_tets += back->moved_tets;
  }
  if (out.moved_tets == 0) return out;
  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  if (fresh->parts.size() != set.parts.size()) return out;
  std::vector<uint32_t> to_check;
  for (const Part& q : fresh->parts)
    if (cp.touched[q.region]) to_check.push_back(q.index);
  if (first_invalid_part(*fresh, to_check, false) >= 0) return out;
  out.fresh = std::move(*fresh);
  out.rebuilt = true;
  return out;
}

}  // namespace volseg::extract
