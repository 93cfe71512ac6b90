// The collision test's edge sweep (collision_internal.h): edges of P swept
// along d (to beyond R) against R's edges. Pairs whose shadows across d
// overlap and whose R edge is not wholly behind the P edge along d (the
// swept strip starts at the edge) come from CGAL's box intersection; the
// exact test on the strip decides.
#include <CGAL/box_intersection_d.h>

#include <algorithm>
#include <atomic>

#include <tbb/parallel_for.h>

#include "extract/collision_internal.h"
#include "extract/exact_tests.h"

namespace volseg::extract {
namespace {

using Box3 = CGAL::Box_intersection_d::Box_with_info_d<double, 3, uint32_t,
                                                       CGAL::Box_intersection_d::ID_EXPLICIT>;
constexpr uint32_t kSecondSet = 0x80000000u;  // Box3 info tag: an edge of R

// CGAL's box intersection of boxes[0, n_p) against boxes[n_p, end), in
// strips along the first axis run side by side: the first set, sorted by
// its boxes' low ends, is cut into strips of equal counts, and each strip
// is intersected with the boxes of the second set that overlap its extent
// along that axis. A pair that intersects overlaps along every axis, so it
// is reported exactly once, by the strip of its first box. (CGAL's own
// Parallel_tag copies both sets four times and splits them by index, not
// by place; strips split the work where it is.) Reorders `boxes`.
template <class Callback>
void sweep_in_strips(std::vector<Box3>& boxes, size_t n_p, Callback& callback) {
  const auto mid = boxes.begin() + static_cast<std::ptrdiff_t>(n_p);
  constexpr size_t kMinPerStrip = 2048;
  const size_t strips = std::min<size_t>(8, n_p / kMinPerStrip);
  if (strips < 2) {
    CGAL::box_intersection_d<CGAL::Sequential_tag>(boxes.begin(), mid, mid, boxes.end(), callback);
    return;
  }
  auto lo_x = [](const Box3& b) { return b.min_coord(0); };
  std::sort(boxes.begin(), mid, [&](const Box3& a, const Box3& b) { return lo_x(a) < lo_x(b); });
  tbb::parallel_for(size_t{0}, strips, [&](size_t k) {
    // Each strip is its own slice of the first set (the intersection
    // reorders only its slice); the second set is shared, so each strip copies its part.
    const auto first = boxes.begin() + static_cast<std::ptrdiff_t>(n_p * k / strips);
    const auto last = boxes.begin() + static_cast<std::ptrdiff_t>(n_p * (k + 1) / strips);
    double x0 = std::numeric_limits<double>::infinity(), x1 = -x0;
    for (auto b = first; b != last; ++b) x0 = std::min(x0, b->min_coord(0)), x1 = std::max(x1, b->max_coord(0));
    std::vector<Box3> theirs;
    for (auto it = mid; it != boxes.end(); ++it)
      if (it->max_coord(0) >= x0 && it->min_coord(0) <= x1) theirs.push_back(*it);
    if (theirs.empty()) return;
    CGAL::box_intersection_d<CGAL::Sequential_tag>(first, last, theirs.begin(), theirs.end(), callback);
  });
}

// One test's sweep: the edges kept, their boxes, then the pairs.
class EdgeSweep {
 public:
  explicit EdgeSweep(const SweepSetup& s) : s_(s), p_edges_(s.m.p_faces->edges) {
    const double scale = s.scale;
    L_ = (s.rr.hi[2] - s.pr.lo[2]) + 0.01 * scale;
    // The tolerance covers the normals' rounding and how far the strips'
    // rounded far ends turn the sweep from d.
    facing_tol_ = 1e-8 + 1e-15 * (s.far + L_) / L_;
  }
  void run(SweepHits& out);

 private:
  // Only edges whose wedge a small step along d can push into the other
  // side (PartFaces::edge_faces): P's with a face facing d, R's with a
  // face facing -d.
  bool pushes(const PartFaces& pf, size_t i, const Vec3& v) const {
    const auto& [f0, f1] = pf.edge_faces[i];
    return faces(pf.normal_of(f0), v, facing_tol_) || faces(pf.normal_of(f1), v, facing_tol_);
  }
  void merge_r_edges();
  void edge_box(const double* a, const double* b, uint32_t info);
  size_t make_boxes();

  const SweepSetup& s_;
  const std::vector<Edge>& p_edges_;
  double L_ = 0, facing_tol_ = 0;
  std::vector<Edge> r_edges_;
  std::vector<Box3> boxes_;
};

// R's kept edges, merged (an edge two parts share, once: kept if either keeps it).
void EdgeSweep::merge_r_edges() {
  const Vec3 back_d{-s_.d[0], -s_.d[1], -s_.d[2]};
  for (const PartFaces* rf : s_.m.r_faces) {
    const auto mid = static_cast<std::ptrdiff_t>(r_edges_.size());
    const std::vector<Edge> kept = filter_in_order<Edge>(
        rf->edges.size(), [&](size_t i) { return pushes(*rf, i, back_d); },
        [&](size_t i) { return rf->edges[i]; });
    r_edges_.insert(r_edges_.end(), kept.begin(), kept.end());
    std::inplace_merge(r_edges_.begin(), r_edges_.begin() + mid, r_edges_.end());
  }
  r_edges_.erase(std::unique(r_edges_.begin(), r_edges_.end()), r_edges_.end());
}

// a, b: the edge's ends' coordinates.
void EdgeSweep::edge_box(const double* a, const double* b, uint32_t info) {
  const double tol = s_.tol;
  const bool swept = (info & kSecondSet) == 0;  // an edge of P reaches to beyond R along d
  CGAL::Bbox_3 bb(std::min(a[0], b[0]) - tol, std::min(a[1], b[1]) - tol,
                  std::min(a[2], b[2]) - tol, std::max(a[0], b[0]) + tol,
                  std::max(a[1], b[1]) + tol,
                  (swept ? std::max(a[2], b[2]) + L_ : std::max(a[2], b[2])) + tol);
  boxes_.emplace_back(bb, info);
}

// The boxes of P's edges, then of R's; the number of P's.
size_t EdgeSweep::make_boxes() {
  const Range &pr = s_.pr, &rr = s_.rr;
  const double tol = s_.tol;
  boxes_.reserve(p_edges_.size() + r_edges_.size());
  for (uint32_t i = 0; i < p_edges_.size(); ++i) {
    if (!pushes(*s_.m.p_faces, i, s_.d)) continue;
    const double *a = s_.xyz.of(p_edges_[i][0]), *b = s_.xyz.of(p_edges_[i][1]);
    if (!rr.covers2(a, tol) && !rr.covers2(b, tol)) {
      // Both ends outside R's shadow: the edge may still cross it; keep it
      // unless its whole box misses.
      if (std::max(a[0], b[0]) < rr.lo[0] - tol || std::min(a[0], b[0]) > rr.hi[0] + tol ||
          std::max(a[1], b[1]) < rr.lo[1] - tol || std::min(a[1], b[1]) > rr.hi[1] + tol)
        continue;
    }
    edge_box(a, b, i);
  }
  const size_t n_p = boxes_.size();
  for (uint32_t i = 0; i < r_edges_.size(); ++i) {
    const double *a = s_.xyz.of(r_edges_[i][0]), *b = s_.xyz.of(r_edges_[i][1]);
    if (std::max(a[2], b[2]) < pr.lo[2] - tol) continue;  // behind P
    if (std::max(a[0], b[0]) < pr.lo[0] - tol || std::min(a[0], b[0]) > pr.hi[0] + tol ||
        std::max(a[1], b[1]) < pr.lo[1] - tol || std::min(a[1], b[1]) > pr.hi[1] + tol)
      continue;
    edge_box(a, b, i | kSecondSet);
  }
  return n_p;
}

// In parallel, in strips across d: every pair is tested, and the first hit
// reported is the least (P edge, R edge) pair, so the result does not
// depend on the schedule.
void EdgeSweep::run(SweepHits& out) {
  merge_r_edges();
  const size_t n_p = make_boxes();
  const PartSet& set = s_.set;
  std::atomic<size_t> pairs{0}, crossings{0};
  std::mutex least_mutex;
  std::pair<uint32_t, uint32_t> least{std::numeric_limits<uint32_t>::max(), 0};
  auto callback = [&](const Box3& x, const Box3& y) {
    uint32_t pi = x.info(), ri = y.info();
    if (pi & kSecondSet) std::swap(pi, ri);
    if ((pi & kSecondSet) || !(ri & kSecondSet)) return;  // both from one set
    ri &= ~kSecondSet;
    const Edge& e = p_edges_[pi];
    const Edge& g = r_edges_[ri];
    if (e[0] == g[0] || e[0] == g[1] || e[1] == g[0] || e[1] == g[1]) return;
    pairs.fetch_add(1, std::memory_order_relaxed);
    const Vec3 &a = set.positions[e[0]], &b = set.positions[e[1]];
    if (strip_meets_segment(a, b, axpy(a, L_, s_.d), axpy(b, L_, s_.d), set.positions[g[0]],
                            set.positions[g[1]])) {
      crossings.fetch_add(1, std::memory_order_relaxed);
      std::lock_guard<std::mutex> lock(least_mutex);
      least = std::min(least, std::pair<uint32_t, uint32_t>{pi, ri});
    }
  };
  if (n_p > 0 && boxes_.size() > n_p) sweep_in_strips(boxes_, n_p, callback);
  out.p_edges_swept = n_p;
  out.r_edges_swept = boxes_.size() - n_p;
  out.edge_pairs = pairs.load();
  out.edge_hits = crossings.load();
  if (out.edge_hits > 0 && out.first.empty()) {
    const Edge& e = p_edges_[least.first];
    const Edge& g = r_edges_[least.second];
    out.first = "edge (" + std::to_string(e[0]) + "," + std::to_string(e[1]) + ") of part " +
                std::to_string(s_.m.part) + " swept along d crosses edge (" + std::to_string(g[0]) +
                "," + std::to_string(g[1]) + ") of a remaining part";
  }
}

}  // namespace

void sweep_edges(const SweepSetup& s, SweepHits& out) { EdgeSweep(s).run(out); }

}  // namespace volseg::extract
