// The extraction test: vertex rays through shadow grids, edges by box intersection.
#include "extract/collision.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "detail/edge_buckets.h"
#include "detail/vec3_ops.h"

namespace volseg::extract {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Triangle = K::Triangle_3;
using Ray = K::Ray_3;
using Segment = K::Segment_3;
using Box3 = CGAL::Box_intersection_d::Box_with_info_d<double, 3, uint32_t,
                                                       CGAL::Box_intersection_d::ID_EXPLICIT>;
using Edge = std::array<uint32_t, 2>;

constexpr uint32_t kSecondSet = 0x80000000u;  // Box3 info tag: an edge of R

Point to_point(const Vec3& v) { return Point(v[0], v[1], v[2]); }
Vec3 axpy(const Vec3& x, double s, const Vec3& d) {
  return {x[0] + s * d[0], x[1] + s * d[1], x[2] + s * d[2]};
}

}  // namespace

// One part's faces with their global vertices and local index.
struct PartFaces {
  uint32_t part = 0;
  // What it was built from, to tell whether it is stale.
  std::vector<Tri> local_tris;
  std::vector<uint32_t> global_vertex;
  std::vector<Vec3> positions;  // of global_vertex
  // The faces the rays are cast against, their corners (global) and local
  // index: all but the zero-area ones (CGAL's ray test needs proper
  // triangles). The exact tests read the corners from the part set.
  std::vector<Tri> verts;
  std::vector<uint32_t> face;
  size_t degenerate = 0;    // zero-area faces left out
  // The edges the sweep needs, sorted and unique: every edge but those whose
  // two faces meet flat or reflex (exact predicate). Where P first touches R
  // with neither a vertex nor a face, it touches at an edge of each, and
  // there the solid is strictly convex: at a flat edge the two faces form one
  // plane (any first contact with it is at a vertex or at its border), and at
  // a reflex edge the faces beside the contact point rise ahead of it. On a
  // fine, smooth surface about half the edges are convex, so this quarters
  // the pairs to test.
  std::vector<Edge> edges;
  // Per edge, its two faces (local; kNoFace for a non-manifold edge). A
  // first contact at an edge of P can only push into R if P's wedge there
  // is not carried into itself by a small step along d, that is if one of
  // its faces faces d (n·d > 0); likewise R's wedge must have a face facing
  // -d. SweepTester keeps the edges that pass (`faces`).
  static constexpr uint32_t kNoFace = 0xFFFFFFFFu;
  std::vector<std::array<uint32_t, 2>> edge_faces;
  // Per local face, its unit outward normal, or zero where the face is too
  // thin for it to be trusted (within 1e-5 of a line).
  std::vector<Vec3> normals;
  // Per face of verts, a ball holding it: its corners' mean and the
  // largest distance to a corner, rounded up. A shadow grid rejects most
  // faces from the ball's projection alone, which reads no corner.
  struct Ball {
    Vec3 c;
    double r;
  };
  std::vector<Ball> balls;
  const Vec3& normal_of(uint32_t f) const {
    static const Vec3 kNone{0, 0, 0};
    return f == kNoFace ? kNone : normals[f];
  }

  PartFaces(const PartSet& set, uint32_t p) : part(p) {
    const Part& pr = set.parts[p];
    local_tris = pr.mesh.triangles;
    global_vertex = pr.global_vertex;
    positions.reserve(global_vertex.size());
    for (uint32_t g : global_vertex) positions.push_back(set.positions[g]);
    // The triangles and the convex edges are independent: side by side.
    tbb::parallel_invoke(
        [&] {
          verts.reserve(local_tris.size());
          face.reserve(local_tris.size());
          balls.reserve(local_tris.size());
          normals.resize(local_tris.size());
          for (uint32_t f = 0; f < local_tris.size(); ++f) {
            const Tri& t = local_tris[f];
            const Tri g{global_vertex[t[0]], global_vertex[t[1]], global_vertex[t[2]]};
            const Vec3 u = sub(set.positions[g[1]], set.positions[g[0]]),
                       v = sub(set.positions[g[2]], set.positions[g[0]]), n = cross(u, v);
            const double len = std::sqrt(dot(n, n));
            normals[f] = len > 1e-5 * std::sqrt(dot(u, u) * dot(v, v)) ? scale(n, 1 / len) : Vec3{0, 0, 0};
            Point a = to_point(set.positions[g[0]]), b = to_point(set.positions[g[1]]),
                  c = to_point(set.positions[g[2]]);
            if (CGAL::collinear(a, b, c)) {
              ++degenerate;
              continue;
            }
            Ball ball{scale(add(add(set.positions[g[0]], set.positions[g[1]]), set.positions[g[2]]), 1.0 / 3), 0};
            for (uint32_t k : g) ball.r = std::max(ball.r, norm(sub(set.positions[k], ball.c)));
            ball.r *= 1 + 1e-12;
            balls.push_back(ball);
            verts.push_back(g);
            face.push_back(f);
          }
        },
        [&] { find_convex_edges(set); });
  }
  PartFaces(const PartFaces&) = delete;
  PartFaces& operator=(const PartFaces&) = delete;

  void find_convex_edges(const PartSet& set) {
    // Half-edges by their lower global vertex, each vertex's by the other
    // end: the kept edges come out sorted.
    struct Half {
      uint32_t hi;              // the other end (global)
      uint32_t face, opposite;  // local face, its vertex off the edge (global)
    };
    std::vector<Tri> global_tris(local_tris.size());
    for (size_t f = 0; f < local_tris.size(); ++f)
      for (int k = 0; k < 3; ++k) global_tris[f][k] = global_vertex[local_tris[f][k]];
    std::vector<uint32_t> start;
    const std::vector<Half> half = detail::edges_by_low_vertex<Half>(
        global_tris, set.positions.size(),
        [&](uint32_t f, int k, uint32_t, uint32_t hi) { return Half{hi, f, global_tris[f][(k + 2) % 3]}; },
        start);
    // The buckets in fixed slices of about equal numbers of half-edges, side
    // by side (the exact predicate per edge is most of the cost), joined in order.
    constexpr uint32_t kSlices = 16;
    auto slice_start = [&](uint32_t s) {  // the first bucket of slice s
      const uint64_t want = uint64_t{start.back()} * s / kSlices;
      return static_cast<uint32_t>(std::lower_bound(start.begin(), start.end() - 1, want) - start.begin());
    };
    std::vector<std::vector<Edge>> slice_edges(kSlices);
    std::vector<std::vector<std::array<uint32_t, 2>>> slice_faces(kSlices);
    tbb::parallel_for(uint32_t{0}, kSlices, [&](uint32_t s) {
      const uint32_t g0 = slice_start(s), g1 = s + 1 == kSlices ? static_cast<uint32_t>(start.size() - 1)
                                                               : slice_start(s + 1);
      std::vector<Edge>& out_edges = slice_edges[s];
      std::vector<std::array<uint32_t, 2>>& out_faces = slice_faces[s];
      for (uint32_t g = g0; g < g1; ++g) {  // most buckets are empty: the part's vertices only
        const auto b0 = half.begin() + start[g], b1 = half.begin() + start[g + 1];
        for (auto it = b0; it != b1;) {
          auto jt = it + 1;
          while (jt != b1 && jt->hi == it->hi) ++jt;
          bool keep = true;  // a non-manifold edge stays (the parts are checked manifold elsewhere)
          std::array<uint32_t, 2> faces{kNoFace, kNoFace};
          if (jt - it == 2) {
            // The first face's plane, oriented outward (counter-clockwise seen
            // from outside): the other face's far vertex strictly inside means
            // a convex edge.
            const Tri& t = global_tris[it->face];
            keep = CGAL::orientation(to_point(set.positions[t[0]]), to_point(set.positions[t[1]]),
                                     to_point(set.positions[t[2]]),
                                     to_point(set.positions[(it + 1)->opposite])) == CGAL::NEGATIVE;
            faces = {it->face, (it + 1)->face};
          }
          if (keep) {
            out_edges.push_back({g, it->hi});
            out_faces.push_back(faces);
          }
          it = jt;
        }
      }
    });
    size_t total = 0;
    for (const auto& e : slice_edges) total += e.size();
    edges.reserve(total);
    edge_faces.reserve(total);
    for (uint32_t s = 0; s < kSlices; ++s) {
      edges.insert(edges.end(), slice_edges[s].begin(), slice_edges[s].end());
      edge_faces.insert(edge_faces.end(), slice_faces[s].begin(), slice_faces[s].end());
    }
  }

  bool matches(const PartSet& set, uint32_t p) const {
    const Part& pr = set.parts[p];
    if (pr.mesh.triangles != local_tris || pr.global_vertex != global_vertex) return false;
    for (size_t i = 0; i < global_vertex.size(); ++i)
      if (set.positions[global_vertex[i]] != positions[i]) return false;
    return true;
  }
};

namespace {

// The line through p and q misses the closed triangle abc when the three
// orientations of (p, q) against its edges have strictly opposite signs: an
// exact answer (each orientation is an exact predicate) that avoids CGAL's
// composite ray- and segment-triangle tests in the common near-degenerate
// case. A ray starting on a flat interface patch, or an edge of a carved
// patch, lies almost in the plane of the faces around it; CGAL's composite
// test first asks which side of the face's plane the ray's start lies on,
// which its interval filter cannot decide there, and then redoes the whole
// test in exact arithmetic. The line test decides such a face from the
// separate orientations, each filtered on its own.
bool line_misses(const Point& p, const Point& q, const Point& a, const Point& b, const Point& c) {
  const CGAL::Orientation s1 = CGAL::orientation(p, q, a, b);
  const CGAL::Orientation s2 = CGAL::orientation(p, q, b, c);
  const CGAL::Orientation s3 = CGAL::orientation(p, q, c, a);
  const bool pos = s1 == CGAL::POSITIVE || s2 == CGAL::POSITIVE || s3 == CGAL::POSITIVE;
  const bool neg = s1 == CGAL::NEGATIVE || s2 == CGAL::NEGATIVE || s3 == CGAL::NEGATIVE;
  return pos && neg;
}

bool ray_meets(const Ray& r, const Triangle& t) {
  if (line_misses(r.source(), r.second_point(), t[0], t[1], t[2])) return false;
  return CGAL::do_intersect(r, t);
}

bool segment_meets(const Point& a, const Point& b, const Point& c, const Point& p, const Point& q) {
  const CGAL::Orientation op = CGAL::orientation(a, b, c, p);
  if (op != CGAL::COPLANAR && op == CGAL::orientation(a, b, c, q)) return false;  // one side
  if (line_misses(p, q, a, b, c)) return false;
  return CGAL::do_intersect(Triangle(a, b, c), Segment(p, q));
}

// Coordinates across d (e1, e2) and along it, from an origin on the parts,
// so that their size is the model's and not its distance from zero.
struct Frame {
  Vec3 o{0, 0, 0}, e1{1, 0, 0}, e2{0, 1, 0}, d{0, 0, 1};
  void of(const Vec3& x, double c[3]) const {
    const Vec3 y{x[0] - o[0], x[1] - o[1], x[2] - o[2]};
    c[0] = dot(y, e1), c[1] = dot(y, e2), c[2] = dot(y, d);
  }
};

// The vertices' coordinates in a frame, worked out once per direction: by
// slot, a dense numbering of the vertices of P and R (SweepTester::Impl).
struct Projected {
  const std::vector<uint32_t>* slot_of = nullptr;  // by global vertex
  std::vector<std::array<double, 3>> at;           // by slot
  const double* of(uint32_t g) const { return at[(*slot_of)[g]].data(); }
};

float float_down(double v) {
  const float f = static_cast<float>(v);
  return static_cast<double>(f) > v ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float float_up(double v) {
  const float f = static_cast<float>(v);
  return static_cast<double>(f) < v ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}

// Whether a face with unit normal n (PartFaces::normals) faces along v:
// n·v > 0, or within `tol` of square to it; a face without a trusted
// normal always does. Both facing filters of the test ask this: a ray along
// r can enter a solid through a face that faces -r (and a ray that enters
// a closed solid anywhere but at its own start meets such a face, even where
// it enters at an edge or a vertex), and an edge's wedge can push along v
// only if one of its faces faces v.
bool faces(const Vec3& n, const Vec3& v, double tol) { return dot(n, v) > -tol; }

// Which of the faces a shadow grid lists: those a ray can enter through, or the others.
enum class Facing { kFront, kBack };

// The faces of some parts as rays along d (or -d) see them: each face's
// shadow box across d and the depth along d it reaches, grown by a margin
// and rounded outward to floats, in a uniform grid over the window where
// rays can meet them. Each cell lists, in face order, the faces whose box
// meets it. A ray can meet a face only if the face's box holds the ray's
// start, its depth reaches ahead of it and its shadow triangle (grown by the
// margin) holds the start, and then the face is listed in the start's cell:
// a conservative filter, and the exact test on what passes decides. A ray
// looks at one cell's list, where a walk down an AABB tree visited every
// box along its way; those boxes are aligned with the axes, not with d, and
// a ray that grazes the surface it starts on crosses many. Built for each
// test in two passes over the faces, which costs less than a tree and needs
// no cache. The shadow triangle is worked out when a face gets that far (a
// copy for every face made tests that cast few rays slower).
class ShadowGrid {
 public:
  // ahead: rays run along +d and can meet only faces reaching depth
  // z_limit or more; else along -d, faces reaching z_limit or less. window:
  // (lo e1, lo e2, hi e1, hi e2), where the rays start. `xyz` holds the
  // coordinates of every vertex of `parts` in `frame`; `parts` and `xyz`
  // must outlive the grid.
  // facing: only the faces a ray can enter through (kFront: `faces` -ray
  // within facing_tol), or only the others (kBack).
  ShadowGrid(const std::vector<const PartFaces*>& parts, const Frame& frame, const Projected& xyz,
             const double window[4], bool ahead, double z_limit, double margin, Facing facing,
             double facing_tol)
      : ahead_(ahead) {
    const Vec3 against = ahead ? Vec3{-frame.d[0], -frame.d[1], -frame.d[2]} : frame.d;  // -ray
    offset_.push_back(0);
    for (const PartFaces* pf : parts) offset_.push_back(offset_.back() + static_cast<uint32_t>(pf->verts.size()));
    const uint32_t n_all = offset_.back();
    auto corners = [&](uint32_t ref, uint32_t& slot) -> const Tri& {
      while (ref >= offset_[slot + 1]) ++slot;
      return parts[slot]->verts[ref - offset_[slot]];
    };
    auto front = [&](uint32_t ref, uint32_t slot) {  // slot: ref's, as `triangle` left it
      const PartFaces& pf = *parts[slot];
      return faces(pf.normals[pf.face[ref - offset_[slot]]], against, facing_tol);
    };
    auto first_slot = [&](uint32_t ref) {
      return static_cast<uint32_t>(std::upper_bound(offset_.begin(), offset_.end(), ref) - offset_.begin() - 1);
    };
    // The corners across d and the box grown by the margin (lo, hi: e1, e2, d).
    auto project = [&](const Tri& t, double lo[3], double hi[3]) {
      for (int k = 0; k < 3; ++k) {
        const double* c = xyz.of(t[k]);
        for (int a = 0; a < 3; ++a) {
          lo[a] = k == 0 ? c[a] : std::min(lo[a], c[a]);
          hi[a] = k == 0 ? c[a] : std::max(hi[a], c[a]);
        }
      }
      for (int a = 0; a < 3; ++a) lo[a] -= margin, hi[a] += margin;
    };
    // Whether a face's box (lo, hi) can hold a ray's start and reach its depth.
    auto can_meet = [&](const double lo[3], const double hi[3]) {
      return !(hi[0] < window[0] || lo[0] > window[2] || hi[1] < window[1] || lo[1] > window[3] ||
               (ahead ? hi[2] < z_limit : lo[2] > z_limit));
    };
    // Which faces can be met at all (a pass over every face), then those
    // faces' entries (a pass over the kept ones). The pass asks the facing
    // first, then the face's ball, and only then its corners: a ball's
    // projection holds the corners' (whose rounding is far below the
    // margin), so a box grown from it by one more margin holds the face's
    // box, and a face whose ball's box misses cannot be met.
    std::vector<char> keep(n_all, 0);
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n_all, 4096), [&](const tbb::blocked_range<uint32_t>& r) {
      uint32_t slot = first_slot(r.begin());
      for (uint32_t ref = r.begin(); ref != r.end(); ++ref) {
        const Tri& t = corners(ref, slot);
        if (front(ref, slot) != (facing == Facing::kFront)) continue;
        const PartFaces::Ball& ball = parts[slot]->balls[ref - offset_[slot]];
        double lo[3], hi[3];
        frame.of(ball.c, lo);
        for (int a = 0; a < 3; ++a) hi[a] = lo[a] + ball.r + 2 * margin, lo[a] -= ball.r + 2 * margin;
        if (!can_meet(lo, hi)) continue;
        project(t, lo, hi);
        keep[ref] = can_meet(lo, hi);
      }
    });
    std::vector<uint32_t> kept;
    for (uint32_t ref = 0; ref < n_all; ++ref)
      if (keep[ref]) kept.push_back(ref);
    if (kept.empty()) return;
    margin_ = margin;
    xyz_ = &xyz;
    parts_ = &parts;
    faces_.resize(kept.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, kept.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
      uint32_t slot = first_slot(kept[r.begin()]);
      for (size_t i = r.begin(); i != r.end(); ++i) {
        double lo[3], hi[3];
        project(corners(kept[i], slot), lo, hi);
        faces_[i] = Face{{float_down(lo[0]), float_down(lo[1])},
                         {float_up(hi[0]), float_up(hi[1])},
                         ahead ? float_up(hi[2]) : float_down(lo[2]),
                         kept[i]};
      }
    });

    // About one cell per face over the window, fewer when big faces would
    // be listed in too many cells.
    bins_.x0 = window[0], bins_.y0 = window[1];
    bins_.w = std::max(0.0, window[2] - window[0]), bins_.h = std::max(0.0, window[3] - window[1]);
    const double wx = bins_.w, wy = bins_.h;
    const auto n = static_cast<double>(faces_.size());
    const double h = wx * wy > 0 ? std::sqrt(wx * wy / n) : std::max(wx, wy) / n;
    constexpr double kMaxSide = 4096;
    auto side = [&](double w) { return h > 0 && w > 0 ? std::clamp(std::ceil(w / h), 1.0, kMaxSide) : 1.0; };
    bins_.shape(static_cast<uint32_t>(side(wx)), static_cast<uint32_t>(side(wy)));
    for (;;) {
      size_t items = 0;
      for (const Face& f : faces_) {
        const auto [x_lo, x_hi, y_lo, y_hi] = bins_.cells_of(f);
        items += size_t{x_hi - x_lo + 1} * (y_hi - y_lo + 1);
      }
      if (items <= 16 * faces_.size() + 4096 || (bins_.nx == 1 && bins_.ny == 1)) break;
      bins_.shape(std::max(1u, bins_.nx / 2), std::max(1u, bins_.ny / 2));
    }
    bins_.fill(faces_, faces_.size(), [](size_t k) { return static_cast<uint32_t>(k); });
    // Faces are not spread evenly: fine interfaces pile many small faces
    // into a cell sized for the average. A crowded cell gets a grid of its
    // own over its extent, made when a ray first reads the cell (a test that
    // gives up after a few hits reads few cells). Faces stacked along d at
    // one place stay together in any grid; the depth and shadow tests sort those.
    sub_of_.assign(size_t{bins_.nx} * bins_.ny, -1);
    for (size_t cell = 0; cell < sub_of_.size(); ++cell)
      if (bins_.start[cell + 1] - bins_.start[cell] > kCrowded) {
        sub_of_[cell] = static_cast<int32_t>(subs_.size());
        subs_.push_back(std::make_unique<Sub>());
      }
  }

  // f(global corners) for each face the grid lists.
  template <class F>
  void each_face(F&& f) const {
    uint32_t slot = 0;
    for (const Face& face : faces_) {  // in ref order
      while (face.ref >= offset_[slot + 1]) ++slot;
      f((*parts_)[slot]->verts[face.ref - offset_[slot]]);
    }
  }

  // visit(slot, tri) for each face a ray from the point at coordinates c can
  // meet, in face order, until it returns true; whether one did.
  template <class Visit>
  bool visit(const double c[3], Visit&& v) const {
    if (faces_.empty()) return false;
    const size_t cell = bins_.cell_of(c);
    const Bins* bins = &bins_;
    size_t at = cell;
    if (sub_of_[cell] >= 0) {
      Sub& sub = *subs_[static_cast<size_t>(sub_of_[cell])];
      std::call_once(sub.once, [&] { fill_sub(sub.bins, cell); });
      bins = &sub.bins;
      at = sub.bins.cell_of(c);
    }
    const uint32_t* first = bins->items.data() + bins->start[at];
    const uint32_t* last = bins->items.data() + bins->start[at + 1];
    for (const uint32_t* it = first; it != last; ++it) {
      const Face& f = faces_[*it];
      if (ahead_ ? c[2] > f.z : c[2] < f.z) continue;
      if (c[0] < f.lo[0] || c[0] > f.hi[0] || c[1] < f.lo[1] || c[1] > f.hi[1]) continue;
      const auto slot = static_cast<uint32_t>(
          std::upper_bound(offset_.begin(), offset_.end(), f.ref) - offset_.begin() - 1);
      {
        const Tri& t = (*parts_)[slot]->verts[f.ref - offset_[slot]];
        std::array<double, 6> q;
        for (int k = 0; k < 3; ++k) {
          const double* p = xyz_->of(t[k]);
          q[2 * k] = p[0], q[2 * k + 1] = p[1];
        }
        if (!in_shadow(q, c)) continue;
      }
      if (v(slot, f.ref - offset_[slot])) return true;
    }
    return false;
  }

 private:
  struct Face {
    float lo[2], hi[2];
    float z;       // the depth it reaches: its far end (rays along d) or its near end
    uint32_t ref;  // into the parts' faces, one after the other
  };
  // Whether the point (c[0], c[1]) can be in the face's shadow, the triangle
  // of its corners across d grown by the margin: against each edge whose
  // third corner lies clearly off its line, the point must not be more than
  // the margin beyond the line on the other side. The coordinates are within
  // 4e-16 × (the largest coordinate + the scene's extent) of the exact ones,
  // at most 1/2000 of the margin, so a face that fails cannot be met: an edge
  // shorter than 1/1000 of the face's longest (where that error, seen from
  // the far corner, would grow past the margin) does not count, nor does an
  // edge with its third corner within the margin of its line (a face seen
  // edge-on).
  bool in_shadow(const std::array<double, 6>& q, const double c[3]) const {
    double ex[3], ey[3], len[3], longest = 0;
    for (int j = 0; j < 3; ++j) {
      const int n = (j + 1) % 3;
      ex[j] = q[2 * n] - q[2 * j], ey[j] = q[2 * n + 1] - q[2 * j + 1];
      len[j] = std::sqrt(ex[j] * ex[j] + ey[j] * ey[j]);
      longest = std::max(longest, len[j]);
    }
    for (int j = 0; j < 3; ++j) {
      if (!(len[j] >= 1e-3 * longest) || !(len[j] > 0)) continue;
      const double ax = q[2 * j], ay = q[2 * j + 1];
      const int o = (j + 2) % 3;
      const double third = (ex[j] * (q[2 * o + 1] - ay) - ey[j] * (q[2 * o] - ax)) / len[j];
      if (!(std::fabs(third) > margin_)) continue;
      const double point = (ex[j] * (c[1] - ay) - ey[j] * (c[0] - ax)) / len[j];
      if ((third > 0 ? point : -point) < -margin_) return false;
    }
    return true;
  }
  // A uniform grid over a rectangle, each cell listing faces (indices into
  // faces_) whose box meets it. Cell indices are monotonic in the coordinate
  // (a rounded subtraction and product, then clamped), so a point in a
  // face's box is in one of the face's cells.
  struct Bins {
    double x0 = 0, y0 = 0, w = 0, h = 0;  // the rectangle
    double inv_x = 0, inv_y = 0;
    uint32_t nx = 1, ny = 1;
    std::vector<uint32_t> start, items;  // per cell: its range of items

    void shape(uint32_t cells_x, uint32_t cells_y) {
      nx = cells_x, ny = cells_y;
      inv_x = w > 0 ? nx / w : 0, inv_y = h > 0 ? ny / h : 0;
    }
    static uint32_t clamp_cell(double t, uint32_t n) {
      if (!(t > 0)) return 0;
      if (t >= n) return n - 1;
      return static_cast<uint32_t>(t);
    }
    size_t cell_of(const double c[3]) const {
      return size_t{clamp_cell((c[1] - y0) * inv_y, ny)} * nx + clamp_cell((c[0] - x0) * inv_x, nx);
    }
    std::array<uint32_t, 4> cells_of(const Face& f) const {
      return {clamp_cell((f.lo[0] - x0) * inv_x, nx), clamp_cell((f.hi[0] - x0) * inv_x, nx),
              clamp_cell((f.lo[1] - y0) * inv_y, ny), clamp_cell((f.hi[1] - y0) * inv_y, ny)};
    }
    // Lists faces[index(k)] for k < n in the cells their boxes meet, in that order.
    template <class Index>
    void fill(const std::vector<Face>& faces, size_t n, Index index) {
      start.assign(size_t{nx} * ny + 1, 0);
      for (size_t k = 0; k < n; ++k) {
        const auto [x_lo, x_hi, y_lo, y_hi] = cells_of(faces[index(k)]);
        for (uint32_t y = y_lo; y <= y_hi; ++y)
          for (uint32_t x = x_lo; x <= x_hi; ++x) ++start[size_t{y} * nx + x + 1];
      }
      for (size_t i = 1; i < start.size(); ++i) start[i] += start[i - 1];
      items.resize(start.back());
      std::vector<uint32_t> at(start.begin(), start.end() - 1);
      for (size_t k = 0; k < n; ++k) {
        const uint32_t i = index(k);
        const auto [x_lo, x_hi, y_lo, y_hi] = cells_of(faces[i]);
        for (uint32_t y = y_lo; y <= y_hi; ++y)
          for (uint32_t x = x_lo; x <= x_hi; ++x) items[at[size_t{y} * nx + x]++] = i;
      }
    }
  };

  // A crowded cell's own grid over the cell's extent.
  struct Sub {
    std::once_flag once;
    Bins bins;
  };
  static constexpr uint32_t kCrowded = 32;  // faces in a cell above which it gets its own grid

  // About four faces a sub-cell, up to 64 × 64.
  void fill_sub(Bins& sub, size_t cell) const {
    const uint32_t b = bins_.start[cell], e = bins_.start[cell + 1];
    const auto side = static_cast<uint32_t>(std::clamp(std::ceil(std::sqrt((e - b) / 4.0)), 2.0, 64.0));
    sub.w = bins_.w / bins_.nx, sub.h = bins_.h / bins_.ny;
    sub.x0 = bins_.x0 + static_cast<double>(cell % bins_.nx) * sub.w;
    sub.y0 = bins_.y0 + static_cast<double>(cell / bins_.nx) * sub.h;
    sub.shape(sub.w > 0 ? side : 1, sub.h > 0 ? side : 1);
    sub.fill(faces_, e - b, [&](size_t k) { return bins_.items[b + k]; });
  }

  bool ahead_;
  Bins bins_;                    // over the window
  std::vector<int32_t> sub_of_;  // per cell of bins_: its Sub, or -1
  std::vector<std::unique_ptr<Sub>> subs_;  // filled on first use (call_once)
  std::vector<uint32_t> offset_;  // per part: its first face's ref
  std::vector<Face> faces_;       // those that can be met, in ref order
  const Projected* xyz_ = nullptr;
  const std::vector<const PartFaces*>* parts_ = nullptr;
  double margin_ = 0;
};

bool incident(const Tri& t, uint32_t v) { return t[0] == v || t[1] == v || t[2] == v; }

// The i < n with keep(i), in increasing order, as item(i): blocks side by
// side, joined in order.
template <class T, class Keep, class Item>
std::vector<T> filter_in_order(size_t n, Keep keep, Item item) {
  constexpr size_t kBlock = 16384;
  const size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<std::vector<T>> kept(blocks);
  tbb::parallel_for(size_t{0}, blocks, [&](size_t b) {
    for (size_t i = b * kBlock, end = std::min(n, i + kBlock); i < end; ++i)
      if (keep(i)) kept[b].push_back(item(i));
  });
  std::vector<T> out;
  size_t total = 0;
  for (const auto& k : kept) total += k.size();
  out.reserve(total);
  for (const auto& k : kept) out.insert(out.end(), k.begin(), k.end());
  return out;
}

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

}  // namespace

struct PartFacesCache::Impl {
  std::mutex mutex;
  std::vector<std::shared_ptr<const PartFaces>> entries;  // by part index
  // A passing full test: what it ran on (weak: a replaced entry expires or
  // differs, and the verdict no longer applies) and its counts.
  struct Verdict {
    uint32_t part = 0;
    std::vector<char> in_r;
    Vec3 d{0, 0, 0};
    std::weak_ptr<const PartFaces> p_faces;
    std::vector<std::weak_ptr<const PartFaces>> r_faces;
    SweepHits hits;
  };
  std::vector<Verdict> verdicts;  // the latest few, oldest first
  size_t reused = 0;
};

size_t PartFacesCache::reused_verdicts() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->reused;
}

PartFacesCache::PartFacesCache() : impl_(std::make_unique<Impl>()) {}
PartFacesCache::~PartFacesCache() = default;

std::shared_ptr<const PartFaces> PartFacesCache::get(const PartSet& set, uint32_t p) {
  std::shared_ptr<const PartFaces> have;
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    if (p < impl_->entries.size()) have = impl_->entries[p];
  }
  if (have && have->matches(set, p)) return have;
  auto fresh = std::make_shared<const PartFaces>(set, p);
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (impl_->entries.size() <= p) impl_->entries.resize(p + 1);
  impl_->entries[p] = fresh;
  return fresh;
}

std::vector<std::shared_ptr<const PartFaces>> PartFacesCache::prepare(
    const PartSet& set, const std::vector<uint32_t>& parts) {
  std::vector<std::shared_ptr<const PartFaces>> out(parts.size());
  tbb::parallel_for(size_t{0}, parts.size(), [&](size_t i) {
    if (parts[i] < set.parts.size()) out[i] = get(set, parts[i]);
  });
  return out;
}

struct PartScene::Impl {
  std::vector<std::shared_ptr<const PartFaces>> by_part;  // null: not in the scene
};

PartScene::PartScene(const PartSet& set, const std::vector<uint32_t>& parts, PartFacesCache* cache)
    : impl_(std::make_unique<Impl>()) {
  impl_->by_part.assign(set.parts.size(), nullptr);
  std::vector<uint32_t> wanted;
  for (uint32_t p : parts)
    if (p < set.parts.size() && std::find(wanted.begin(), wanted.end(), p) == wanted.end())
      wanted.push_back(p);
  PartFacesCache own;
  PartFacesCache& from = cache ? *cache : own;
  const auto entries = from.prepare(set, wanted);
  for (size_t i = 0; i < wanted.size(); ++i) {
    impl_->by_part[wanted[i]] = entries[i];
  }
}
PartScene::~PartScene() = default;

struct SweepTester::Impl {
  const PartSet* set = nullptr;
  uint32_t part = 0;
  PartFacesCache* cache = nullptr;
  std::vector<char> in_r;  // by part index
  std::shared_ptr<const PartScene> scene;
  std::shared_ptr<const PartFaces> p_faces;
  std::vector<const PartFaces*> r_faces;  // the scene's parts that are in R
  std::vector<std::weak_ptr<const PartFaces>> r_owned;  // the same, for the verdicts
  std::vector<uint32_t> p_vertices, r_vertices;
  // P's and R's vertices numbered densely (Projected): global of each slot,
  // slot of each global vertex (kNoSlot elsewhere).
  static constexpr uint32_t kNoSlot = 0xFFFFFFFFu;
  std::vector<uint32_t> slot_vertex, slot_of;
  double far = 0;  // the largest coordinate of those vertices, for the rounding of the differences
  size_t r_degenerate = 0;
  std::string error;
};

SweepTester::SweepTester(const PartSet& set, uint32_t part, const std::vector<uint32_t>& remaining,
                         std::shared_ptr<const PartScene> scene, PartFacesCache* cache)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.set = &set;
  m.part = part;
  m.cache = cache;
  m.scene = std::move(scene);
  if (part >= set.parts.size()) {
    m.error = "part " + std::to_string(part) + " out of range (" +
              std::to_string(set.parts.size()) + " parts)";
    return;
  }
  m.in_r.assign(set.parts.size(), 0);
  for (uint32_t r : remaining) {
    if (r >= set.parts.size() || r == part) {
      m.error = "remaining part " + std::to_string(r) + " is " +
                (r == part ? "the part itself" : "out of range");
      return;
    }
    m.in_r[r] = 1;
  }
  m.p_faces = cache ? cache->get(set, part) : std::make_shared<const PartFaces>(set, part);
  m.p_vertices = set.parts[part].global_vertex;
  if (!m.scene) {
    m.error = "no scene";
    return;
  }
  const auto& by_part = m.scene->impl().by_part;
  std::vector<char> seen(set.positions.size(), 0);
  for (uint32_t r = 0; r < set.parts.size(); ++r) {
    if (!m.in_r[r]) continue;
    if (r >= by_part.size() || !by_part[r]) {
      m.error = "remaining part " + std::to_string(r) + " is not in the scene";
      return;
    }
    m.r_faces.push_back(by_part[r].get());
    m.r_owned.push_back(by_part[r]);
    m.r_degenerate += by_part[r]->degenerate;
    for (uint32_t g : set.parts[r].global_vertex)
      if (!seen[g]) seen[g] = 1, m.r_vertices.push_back(g);
  }
  m.slot_of.assign(set.positions.size(), Impl::kNoSlot);
  for (const std::vector<uint32_t>* list : {&m.p_vertices, &m.r_vertices})
    for (uint32_t g : *list)
      if (m.slot_of[g] == Impl::kNoSlot) {
        m.slot_of[g] = static_cast<uint32_t>(m.slot_vertex.size());
        m.slot_vertex.push_back(g);
        const Vec3& x = set.positions[g];
        m.far = std::max({m.far, std::fabs(x[0]), std::fabs(x[1]), std::fabs(x[2])});
      }
}
SweepTester::~SweepTester() = default;

SweepHits SweepTester::test(const Vec3& dir, bool stop_at_first) const {
  const Impl& m = *impl_;
  const double len = std::sqrt(dot(dir, dir));
  if (!m.cache || !m.error.empty() || !(len > 0) || !std::isfinite(len))
    return run(dir, stop_at_first ? 0 : std::numeric_limits<size_t>::max(), true);
  const Vec3 d{dir[0] / len, dir[1] / len, dir[2] / len};
  using Verdict = PartFacesCache::Impl::Verdict;
  auto same = [&](const Verdict& v) {
    if (v.part != m.part || v.d != d || v.in_r != m.in_r || v.r_faces.size() != m.r_faces.size())
      return false;
    if (v.p_faces.lock().get() != m.p_faces.get()) return false;
    for (size_t k = 0; k < m.r_faces.size(); ++k)
      if (v.r_faces[k].lock().get() != m.r_faces[k]) return false;
    return true;
  };
  PartFacesCache::Impl& c = *m.cache->impl_;
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    for (const Verdict& v : c.verdicts)
      if (same(v)) {
        ++c.reused;
        return v.hits;
      }
  }
  // A passing test ran every ray and pair whether or not it was to stop at
  // the first hit, so its counts are those of a full test.
  SweepHits h = run(dir, stop_at_first ? 0 : std::numeric_limits<size_t>::max(), true);
  if (h.collides()) return h;
  Verdict v;
  v.part = m.part;
  v.in_r = m.in_r;
  v.d = d;
  v.p_faces = m.p_faces;
  v.r_faces = m.r_owned;
  v.hits = h;
  std::lock_guard<std::mutex> lock(c.mutex);
  constexpr size_t kKept = 256;
  if (c.verdicts.size() >= kKept) c.verdicts.erase(c.verdicts.begin());
  c.verdicts.push_back(std::move(v));
  return h;
}

SweepHits SweepTester::vertex_hits(const Vec3& dir, size_t give_up_after) const {
  return run(dir, give_up_after, false);
}

SweepHits SweepTester::run(const Vec3& dir, size_t give_up_after, bool edges) const {
  auto enough = [&](const SweepHits& h) { return h.forward_hits + h.backward_hits > give_up_after; };
  const Impl& m = *impl_;
  SweepHits out;
  if (!m.error.empty()) {
    out.error = m.error;
    return out;
  }
  const double len = std::sqrt(dot(dir, dir));
  if (!(len > 0) || !std::isfinite(len)) {
    out.error = "direction has no length";
    return out;
  }
  const Vec3 d{dir[0] / len, dir[1] / len, dir[2] / len};
  const PartSet& set = *m.set;
  out.degenerate_faces = m.p_faces->degenerate + m.r_degenerate;

  // Coordinates across (e1, e2) and along d, to cull what cannot meet.
  const int small = std::fabs(d[0]) <= std::fabs(d[1])
                        ? (std::fabs(d[0]) <= std::fabs(d[2]) ? 0 : 2)
                        : (std::fabs(d[1]) <= std::fabs(d[2]) ? 1 : 2);
  Vec3 axis{0, 0, 0};
  axis[small] = 1;
  Vec3 e1 = cross(d, axis);
  const double l1 = std::sqrt(dot(e1, e1));
  e1 = {e1[0] / l1, e1[1] / l1, e1[2] / l1};
  const Vec3 e2 = cross(d, e1);
  struct Range {
    double lo[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                    std::numeric_limits<double>::infinity()};
    double hi[3] = {-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                    -std::numeric_limits<double>::infinity()};
    void add(const double c[3]) {
      for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], c[k]), hi[k] = std::max(hi[k], c[k]);
    }
    void add(const Range& r) {
      for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], r.lo[k]), hi[k] = std::max(hi[k], r.hi[k]);
    }
    bool covers2(const double c[3], double tol) const {
      return c[0] >= lo[0] - tol && c[0] <= hi[0] + tol && c[1] >= lo[1] - tol &&
             c[1] <= hi[1] + tol;
    }
  };
  if (m.r_vertices.empty() || m.p_vertices.empty()) return out;
  Frame frame;
  frame.o = set.positions[m.p_vertices[0]];
  frame.e1 = e1, frame.e2 = e2, frame.d = d;
  // Every vertex of P and R in the frame, once: the grids, the rays and the
  // edges read them from here.
  Projected xyz;
  xyz.slot_of = &m.slot_of;
  xyz.at.resize(m.slot_vertex.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, xyz.at.size(), 8192), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) frame.of(set.positions[m.slot_vertex[i]], xyz.at[i].data());
  });
  Range pr, rr;
  const double far = m.far;
  // Each side's extent, in blocks side by side (min and max: any order gives the same).
  auto extent = [&](const std::vector<uint32_t>& vertices) {
    constexpr size_t kBlock = 16384;
    std::vector<Range> parts((vertices.size() + kBlock - 1) / kBlock);
    tbb::parallel_for(size_t{0}, parts.size(), [&](size_t b) {
      for (size_t i = b * kBlock, end = std::min(vertices.size(), i + kBlock); i < end; ++i)
        parts[b].add(xyz.of(vertices[i]));
    });
    Range all;
    for (const Range& r : parts) all.add(r);
    return all;
  };
  pr = extent(m.p_vertices);
  rr = extent(m.r_vertices);
  double scale = 1;
  for (int k = 0; k < 3; ++k)
    scale = std::max(scale, std::max(pr.hi[k], rr.hi[k]) - std::min(pr.lo[k], rr.lo[k]));
  const double tol = 1e-9 * scale;
  // What the shadow grids grow the faces' boxes by: the tolerance, which
  // also covers the rounding of a ray's second point, far along d, and the
  // rounding of the coordinates' differences from the frame's origin.
  const double margin = tol + 1e-12 * far;
  // Nothing of R ahead of P along d, or their shadows across d apart: no contact.
  if (rr.hi[2] < pr.lo[2] - tol) return out;
  if (rr.hi[0] < pr.lo[0] - tol || pr.hi[0] < rr.lo[0] - tol || rr.hi[1] < pr.lo[1] - tol ||
      pr.hi[1] < rr.lo[1] - tol)
    return out;

  try {
    // Rays run in chunks: a chunk's rays are cast in parallel, then read in
    // order, so the counts, where the test stops and the first hit reported
    // are exactly those of one ray after the other.
    constexpr size_t kChunk = 4096;
    std::vector<int64_t> hit(kChunk);  // per ray of a chunk: -1, or what it hit
    // prepare: builds what first_hit_of reads, once there are rays to cast.
    // first_hit_of(g, false) may defer a ray (kDeferred) that needs the grid
    // prepare_rest builds: those rays run after all the others, so that a
    // test which gives up early (or stops at a hit) need not build it.
    constexpr int64_t kDeferred = -2;
    auto cast = [&](const std::vector<uint32_t>& from, auto&& wanted, auto&& first_hit_of,
                    auto&& prepare, auto&& prepare_rest, size_t& rays, size_t& hits, auto&& describe) {
      const std::vector<uint32_t> todo = filter_in_order<uint32_t>(
          from.size(), [&](size_t i) { return wanted(from[i]); }, [&](size_t i) { return from[i]; });
      if (todo.empty()) return false;
      prepare();
      std::vector<uint32_t> deferred;
      for (bool rest : {false, true}) {
        const std::vector<uint32_t>& list = rest ? deferred : todo;
        if (list.empty()) break;
        if (rest) prepare_rest();
        for (size_t c0 = 0; c0 < list.size(); c0 += kChunk) {
          const size_t n = std::min(kChunk, list.size() - c0);
          tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) hit[i] = first_hit_of(list[c0 + i], rest);
          });
          for (size_t i = 0; i < n; ++i) {
            if (hit[i] == kDeferred) {
              deferred.push_back(list[c0 + i]);
              continue;
            }
            ++rays;
            if (hit[i] < 0) continue;
            if (out.first.empty()) out.first = describe(list[c0 + i], hit[i]);
            ++hits;
            if (enough(out)) return true;
          }
        }
      }
      return false;
    };
    // Only faces a ray can enter through (`faces`) are cast against, since
    // a ray that enters the other side anywhere past its start meets one;
    // the tolerance also covers the turn that the rounding of the ray's far
    // point gives it. A ray that may enter at its very start, where it skips
    // the faces at its vertex, is one from a vertex with such a face of the
    // other side at it ("open"): that ray is cast against every face, as it
    // leaves through one that is not at its vertex.
    const double ray_tol = 1e-8 + 1e-15 * (far + scale) / scale;
    // What the rays one way are cast against: the grid of the faces they can
    // enter through and which vertices are open (prepare), then, for the
    // deferred rays, the grid of the others (prepare_rest).
    struct Target {
      const std::vector<const PartFaces*>& faces;
      bool ahead;      // rays along +d
      double z_limit;  // ShadowGrid's
      std::optional<ShadowGrid> front, back;
      std::vector<char> open;
    };
    // Rays start where both shadows are.
    const double window[4] = {std::max(pr.lo[0], rr.lo[0]) - tol, std::max(pr.lo[1], rr.lo[1]) - tol,
                              std::min(pr.hi[0], rr.hi[0]) + tol, std::min(pr.hi[1], rr.hi[1]) + tol};
    auto prepare = [&](Target& t) {
      t.front.emplace(t.faces, frame, xyz, window, t.ahead, t.z_limit, margin, Facing::kFront, ray_tol);
      // The open vertices a ray can start from: those of the front grid's
      // faces. A face at a ray's start reaches the start's depth and its
      // box holds the start, which lies in the window, so the grid kept it.
      t.open.assign(m.slot_vertex.size(), 0);  // by slot
      t.front->each_face([&](const Tri& v) {
        for (uint32_t g : v) t.open[m.slot_of[g]] = 1;
      });
    };
    auto prepare_rest = [&](Target& t) {
      t.back.emplace(t.faces, frame, xyz, window, t.ahead, t.z_limit, margin, Facing::kBack, ray_tol);
    };
    // The ray from vertex g along d (or -d: the target's way) against
    // the faces the target's grids list (the back grid too when g is open;
    // before that grid is made, an open ray that meets no facing face is
    // deferred): (part slot << 32 | face) of the first it meets, skipping
    // those at g, or -1.
    auto shoot = [&](const Target& t, uint32_t g, bool with_back) -> int64_t {
      const std::vector<const PartFaces*>& faces = t.faces;
      const double reach = t.ahead ? scale : -scale;
      const Vec3& x = set.positions[g];
      const double* cg = xyz.of(g);
      std::optional<Ray> ray;
      int64_t found = -1;
      auto meets = [&](uint32_t k, uint32_t i) {
        const PartFaces* pf = faces[k];
        if (incident(pf->verts[i], g)) return false;
        if (!ray) ray.emplace(to_point(x), to_point(axpy(x, reach, d)));
        const Tri& v = pf->verts[i];
        if (!ray_meets(*ray, Triangle(to_point(set.positions[v[0]]), to_point(set.positions[v[1]]),
                                      to_point(set.positions[v[2]]))))
          return false;
        found = static_cast<int64_t>((uint64_t{k} << 32) | i);
        return true;
      };
      if (!t.front->visit(cg, meets) && t.open[m.slot_of[g]]) {
        if (!with_back) return kDeferred;
        t.back->visit(cg, meets);
      }
      return found;
    };
    // Rays from P's vertices along d against R's faces.
    Target r_target{m.r_faces, true, pr.lo[2] - tol, {}, {}, {}};
    const bool stop_forward = cast(
        m.p_vertices,
        [&](uint32_t g) {
          const double* cg = xyz.of(g);
          return !(cg[2] > rr.hi[2] + tol || !rr.covers2(cg, tol));
        },
        [&](uint32_t g, bool rest) { return shoot(r_target, g, rest); },
        [&] { prepare(r_target); }, [&] { prepare_rest(r_target); },
        out.forward_rays, out.forward_hits,
        [&](uint32_t g, int64_t h) {
          const PartFaces* rf = m.r_faces[static_cast<uint64_t>(h) >> 32];
          const auto face = static_cast<uint32_t>(h & 0xFFFFFFFF);
          return "vertex " + std::to_string(g) + " of part " + std::to_string(m.part) +
                 " moving along d hits face " + std::to_string(rf->face[face]) + " of part " +
                 std::to_string(rf->part);
        });
    if (stop_forward) return out;
    // Rays from R's vertices along -d against P's faces.
    const std::vector<const PartFaces*> p_only{m.p_faces.get()};
    Target p_target{p_only, false, rr.hi[2] + tol, {}, {}, {}};
    const bool stop_backward = cast(
        m.r_vertices,
        [&](uint32_t g) {
          const double* cg = xyz.of(g);
          return !(cg[2] < pr.lo[2] - tol || !pr.covers2(cg, tol));
        },
        [&](uint32_t g, bool rest) { return shoot(p_target, g, rest); },
        [&] { prepare(p_target); }, [&] { prepare_rest(p_target); },
        out.backward_rays, out.backward_hits,
        [&](uint32_t g, int64_t h) {
          return "face " + std::to_string(m.p_faces->face[static_cast<size_t>(h)]) + " of part " +
                 std::to_string(m.part) + " moving along d hits vertex " + std::to_string(g) +
                 " of a remaining part";
        });
    if (stop_backward) return out;
    if (!edges) return out;
    // Edges of P swept along d (to beyond R) against R's edges: pairs whose
    // shadows across d overlap and whose R edge is not wholly behind the P
    // edge along d (the swept strip starts at the edge), then the exact test
    // on the strip.
    const double L = (rr.hi[2] - pr.lo[2]) + 0.01 * scale;
    // Only edges whose wedge a small step along d can push into the other
    // side (PartFaces::edge_faces): P's with a face facing d, R's with a
    // face facing -d. The tolerance covers the normals' rounding and how far
    // the strips' rounded far ends turn the sweep from d.
    const double facing_tol = 1e-8 + 1e-15 * (far + L) / L;
    auto pushes = [&](const PartFaces& pf, size_t i, const Vec3& v) {
      const auto& [f0, f1] = pf.edge_faces[i];
      return faces(pf.normal_of(f0), v, facing_tol) || faces(pf.normal_of(f1), v, facing_tol);
    };
    const Vec3 back_d{-d[0], -d[1], -d[2]};
    // R's kept edges, merged (an edge two parts share, once: kept if either keeps it).
    std::vector<Edge> r_edges;
    for (const PartFaces* rf : m.r_faces) {
      const auto mid = static_cast<std::ptrdiff_t>(r_edges.size());
      const std::vector<Edge> kept = filter_in_order<Edge>(
          rf->edges.size(), [&](size_t i) { return pushes(*rf, i, back_d); },
          [&](size_t i) { return rf->edges[i]; });
      r_edges.insert(r_edges.end(), kept.begin(), kept.end());
      std::inplace_merge(r_edges.begin(), r_edges.begin() + mid, r_edges.end());
    }
    r_edges.erase(std::unique(r_edges.begin(), r_edges.end()), r_edges.end());
    std::vector<Box3> boxes;
    boxes.reserve(m.p_faces->edges.size() + r_edges.size());
    // a, b: the edge's ends' coordinates.
    auto edge_box = [&](const double* a, const double* b, uint32_t info) {
      const bool swept = (info & kSecondSet) == 0;  // an edge of P reaches to beyond R along d
      CGAL::Bbox_3 bb(std::min(a[0], b[0]) - tol, std::min(a[1], b[1]) - tol,
                      std::min(a[2], b[2]) - tol, std::max(a[0], b[0]) + tol,
                      std::max(a[1], b[1]) + tol,
                      (swept ? std::max(a[2], b[2]) + L : std::max(a[2], b[2])) + tol);
      boxes.emplace_back(bb, info);
    };
    const std::vector<Edge>& p_edges = m.p_faces->edges;
    for (uint32_t i = 0; i < p_edges.size(); ++i) {
      if (!pushes(*m.p_faces, i, d)) continue;
      const double *a = xyz.of(p_edges[i][0]), *b = xyz.of(p_edges[i][1]);
      if (!rr.covers2(a, tol) && !rr.covers2(b, tol)) {
        // Both ends outside R's shadow: the edge may still cross it; keep it
        // unless its whole box misses.
        if (std::max(a[0], b[0]) < rr.lo[0] - tol || std::min(a[0], b[0]) > rr.hi[0] + tol ||
            std::max(a[1], b[1]) < rr.lo[1] - tol || std::min(a[1], b[1]) > rr.hi[1] + tol)
          continue;
      }
      edge_box(a, b, i);
    }
    const size_t n_p = boxes.size();
    for (uint32_t i = 0; i < r_edges.size(); ++i) {
      const double *a = xyz.of(r_edges[i][0]), *b = xyz.of(r_edges[i][1]);
      if (std::max(a[2], b[2]) < pr.lo[2] - tol) continue;  // behind P
      if (std::max(a[0], b[0]) < pr.lo[0] - tol || std::min(a[0], b[0]) > pr.hi[0] + tol ||
          std::max(a[1], b[1]) < pr.lo[1] - tol || std::min(a[1], b[1]) > pr.hi[1] + tol)
        continue;
      edge_box(a, b, i | kSecondSet);
    }
    // In parallel, in strips across d: every pair is tested, and the first
    // hit reported is the least (P edge, R edge) pair, so the result does not
    // depend on the schedule.
    std::atomic<size_t> pairs{0}, crossings{0};
    std::mutex least_mutex;
    std::pair<uint32_t, uint32_t> least{std::numeric_limits<uint32_t>::max(), 0};
    auto callback = [&](const Box3& x, const Box3& y) {
      uint32_t pi = x.info(), ri = y.info();
      if (pi & kSecondSet) std::swap(pi, ri);
      if ((pi & kSecondSet) || !(ri & kSecondSet)) return;  // both from one set
      ri &= ~kSecondSet;
      const Edge& e = p_edges[pi];
      const Edge& g = r_edges[ri];
      if (e[0] == g[0] || e[0] == g[1] || e[1] == g[0] || e[1] == g[1]) return;
      pairs.fetch_add(1, std::memory_order_relaxed);
      const Vec3 &a = set.positions[e[0]], &b = set.positions[e[1]];
      const Point A = to_point(a), B = to_point(b), A2 = to_point(axpy(a, L, d)),
                  B2 = to_point(axpy(b, L, d));
      if (CGAL::collinear(A, B, B2)) return;  // parallel to d: its ends' rays cover it
      const Point P = to_point(set.positions[g[0]]), Q = to_point(set.positions[g[1]]);
      if (P == Q) return;
      if (segment_meets(A, B, B2, P, Q) || segment_meets(A, B2, A2, P, Q)) {
        crossings.fetch_add(1, std::memory_order_relaxed);
        std::lock_guard<std::mutex> lock(least_mutex);
        least = std::min(least, std::pair<uint32_t, uint32_t>{pi, ri});
      }
    };
    if (n_p > 0 && boxes.size() > n_p) sweep_in_strips(boxes, n_p, callback);
    out.p_edges_swept = n_p;
    out.r_edges_swept = boxes.size() - n_p;
    out.edge_pairs = pairs.load();
    out.edge_hits = crossings.load();
    if (out.edge_hits > 0 && out.first.empty()) {
      const Edge& e = p_edges[least.first];
      const Edge& g = r_edges[least.second];
      out.first = "edge (" + std::to_string(e[0]) + "," + std::to_string(e[1]) + ") of part " +
                  std::to_string(m.part) + " swept along d crosses edge (" + std::to_string(g[0]) +
                  "," + std::to_string(g[1]) + ") of a remaining part";
    }
  } catch (const std::exception& e) {
    out.error = std::string("CGAL: ") + e.what();
  }
  return out;
}

}  // namespace volseg::extract
