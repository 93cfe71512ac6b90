// Stage 4's bi-split (§3.4, Fig. 15): the candidate planes, from the part's
// interface vertices and the blocked direction o_i. split.cpp ranks and cuts them.
#include "extract/split_planes.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace volseg::extract {

namespace {

// r_i: two points farthest apart, exact among the extremes along many
// directions (the true pair is within cos(spacing) of it).
std::pair<Vec3, Vec3> farthest_pair(const std::vector<Vec3>& pts) {
  if (pts.empty()) return {};
  std::vector<size_t> idx;
  for (const Vec3& d : fibonacci_sphere(96)) {
    size_t lo = 0, hi = 0;
    for (size_t i = 1; i < pts.size(); ++i) {
      if (dot(pts[i], d) < dot(pts[lo], d)) lo = i;
      if (dot(pts[i], d) > dot(pts[hi], d)) hi = i;
    }
    idx.push_back(lo), idx.push_back(hi);
  }
  std::sort(idx.begin(), idx.end());
  idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
  double best = -1;
  std::pair<Vec3, Vec3> out{pts[0], pts[0]};
  for (size_t a = 0; a < idx.size(); ++a)
    for (size_t b = a + 1; b < idx.size(); ++b) {
      const Vec3 d = sub(pts[idx[b]], pts[idx[a]]);
      if (dot(d, d) > best) best = dot(d, d), out = {pts[idx[a]], pts[idx[b]]};
    }
  return out;
}

}  // namespace

// The part's interface vertices: with the parts in place, else all, else every vertex.
std::vector<Vec3> interface_points(const PartSet& set, const Part& p, const std::vector<char>& in_r) {
  std::vector<char> mark(set.positions.size(), 0);
  std::vector<Vec3> pts;
  for (int pass = 0; pass < 3 && pts.empty(); ++pass) {
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      const int32_t nb = p.face_neighbor[f];
      if (pass == 0 && (nb < 0 || !in_r[static_cast<size_t>(nb)])) continue;
      if (pass == 1 && nb < 0) continue;
      for (uint32_t v : p.mesh.triangles[f]) {
        const uint32_t g = p.global_vertex[v];
        if (!mark[g]) mark[g] = 1, pts.push_back(set.positions[g]);
      }
    }
  }
  return pts;
}

PaperPlane paper_plane(const std::vector<Vec3>& pts, const Vec3& o) {
  PaperPlane pp;
  for (const Vec3& x : pts) pp.anchor = add(pp.anchor, x);
  pp.anchor = scale(pp.anchor, 1.0 / static_cast<double>(pts.size()));
  auto [r0, r1] = farthest_pair(pts);
  pp.r = sub(r1, r0);
  Vec3 n0 = cross(o, pp.r);
  if (!(norm(n0) > 1e-9 * norm(pp.r))) {
    // r_i along o_i: the widest pair across o_i instead.
    std::vector<Vec3> flat;
    for (const Vec3& x : pts) flat.push_back(sub(x, scale(o, dot(x, o))));
    auto [f0, f1] = farthest_pair(flat);
    pp.r = sub(f1, f0);
    n0 = cross(o, pp.r);
  }
  if (!normalize(n0)) {
    Vec3 axis{0, 0, 0};
    axis[std::fabs(o[0]) < 0.6 ? 0 : (std::fabs(o[1]) < 0.6 ? 1 : 2)] = 1;
    n0 = cross(o, axis);
    normalize(n0);
  }
  pp.n0 = n0;
  pp.o = o;
  normalize(pp.o);
  pp.m0 = cross(o, n0);
  normalize(pp.m0);
  return pp;
}

double mean_edge_length(const TriMesh& m) {
  double edge_sum = 0;
  size_t edge_count = 0;
  for (const Tri& t : m.triangles)
    for (int k = 0; k < 3; ++k)
      edge_sum += norm(sub(m.positions[t[k]], m.positions[t[(k + 1) % 3]])), ++edge_count;
  return edge_count ? edge_sum / static_cast<double>(edge_count) : 1;
}

// Trials: the paper's plane, the normal rotated about o_i, then offsets.
std::vector<Plane> trial_planes(const PartSet& set, const Part& p, const PaperPlane& pp,
                                const ExtractOptions& opt) {
  double lo = 1e300, hi = -1e300;
  for (uint32_t g : p.global_vertex) {
    lo = std::min(lo, dot(sub(set.positions[g], pp.anchor), pp.n0));
    hi = std::max(hi, dot(sub(set.positions[g], pp.anchor), pp.n0));
  }
  struct Trial {
    double angle, offset, tilt;
  };
  std::vector<Trial> trials{{0, 0, 0}};
  for (int k = 1; k <= 3; ++k) trials.push_back({k * kPi / 8, 0, 0}), trials.push_back({-k * kPi / 8, 0, 0});
  trials.push_back({kPi / 2, 0, 0});
  for (double f : {0.25, -0.25, 0.5, -0.5, 0.75})
    trials.push_back({0, f * (f > 0 ? hi : -lo), 0});
  // The plane across the part (normal m0) tilted by ±22.5° toward o_i.
  for (double t : {kPi / 8, -kPi / 8}) trials.push_back({kPi / 2, 0, t});
  trials.push_back({0, 0.75 * lo, 0});
  if (trials.size() > static_cast<size_t>(opt.plane_trials)) trials.resize(static_cast<size_t>(opt.plane_trials));
  std::vector<Plane> planes;
  for (const Trial& tr : trials) {
    Plane plane;
    plane.normal = add(scale(pp.n0, std::cos(tr.angle)), scale(pp.m0, std::sin(tr.angle)));
    plane.normal = add(scale(plane.normal, std::cos(tr.tilt)), scale(pp.o, std::sin(tr.tilt)));
    normalize(plane.normal);
    plane.anchor = add(pp.anchor, scale(plane.normal, tr.offset));
    planes.push_back(plane);
  }
  return planes;
}

// A tet-scale lock (at most straighten_max_blocking of the shared area
// blocks o_i): planes through the blocking faces' area-weighted centroid,
// normal to o_i, to the paper's normal and to the third axis, through it
// and 2 and 4 mean edge lengths to either side. The paper's plane through
// the part's centroid tends to leave such a lock inside one piece, which
// is then cut again (method-extraction.md, "Local planes"). Whether they
// were added: whether the lock is small.
bool add_local_planes(const PartSet& set, const Part& p, const std::vector<char>& in_r, const Vec3& o,
                      const PaperPlane& pp, double mean_edge, const ExtractOptions& opt,
                      std::vector<Plane>& planes) {
  Vec3 c{0, 0, 0};
  double w = 0, shared_area = 0;
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0 || !in_r[static_cast<size_t>(nb)]) continue;
    const Tri& t = p.mesh.triangles[f];
    const Vec3& a = set.positions[p.global_vertex[t[0]]];
    const Vec3& b = set.positions[p.global_vertex[t[1]]];
    const Vec3& cc = set.positions[p.global_vertex[t[2]]];
    Vec3 n = cross(sub(b, a), sub(cc, a));
    const double l = norm(n);
    shared_area += l;
    if (!(l > 0) || -dot(o, n) / l >= opt.min_clearance) continue;
    c = add(c, scale(add(add(a, b), cc), l / 3));
    w += l;
  }
  if (!(w > 0 && w <= opt.straighten_max_blocking * shared_area)) return false;
  c = scale(c, 1 / w);
  for (const Vec3& nrm : {o, pp.n0, pp.m0}) {
    for (double off : {0.0, 2.0, -2.0, 4.0, -4.0}) {
      Plane pl;
      pl.normal = nrm;
      pl.anchor = add(c, scale(nrm, off * mean_edge));
      planes.push_back(pl);
    }
  }
  return true;
}

// A chip: a plane that leaves more than this share of the part in one
// piece. On a part whose lock is global (it winds round another part) the
// rest keeps the lock, however well the chips leave (method-extraction.md,
// "Chips last").
constexpr double kChipShare = 0.8;

// Planes the estimate cannot work out first (their cut decides); then the
// usable ones by passing pieces, with `chips_last` the chips after the
// other planes with as many passing pieces, then by the worst clearance;
// ties to the earlier trial (the paper's plane first).
std::vector<size_t> rank_planes(const std::vector<PlaneScore>& s, bool chips_last) {
  auto chip = [&](const PlaneScore& x) { return chips_last && x.largest > kChipShare; };
  std::vector<size_t> order(s.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const PlaneScore &x = s[a], &y = s[b];
    if (x.exact != y.exact) return !x.exact;
    if (!x.exact) return false;
    if (x.usable != y.usable) return x.usable;
    if (x.passing != y.passing) return x.passing > y.passing;
    if (chip(x) != chip(y)) return chip(y);
    return x.worst > y.worst + 1e-9;
  });
  return order;
}

}  // namespace volseg::extract
