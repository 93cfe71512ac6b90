// Exact predicates of the collision test (exact_tests.h).
#include "extract/exact_tests.h"

#include <algorithm>

#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include "detail/vec3_ops.h"

namespace volseg::extract {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Triangle = K::Triangle_3;
using Ray = K::Ray_3;
using Segment = K::Segment_3;

Point to_point(const Vec3& v) { return Point(v[0], v[1], v[2]); }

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

// The triangle abc of a strip whose side (the path of one end of the swept
// edge) is the line through s and t, against the segment pq.
bool segment_meets(const Point& a, const Point& b, const Point& c, const Point& s, const Point& t,
                   const Point& p, const Point& q) {
  const CGAL::Orientation op = CGAL::orientation(a, b, c, p);
  const CGAL::Orientation oq = CGAL::orientation(a, b, c, q);
  if (op != CGAL::COPLANAR && op == oq) return false;  // one side
  if (op == CGAL::COPLANAR && oq == CGAL::COPLANAR && !CGAL::collinear(a, b, c))
    return false;  // in the strip's plane: sliding contact
  // Only an end in the strip's plane: the segment can touch it only there,
  // a vertex against the swept edge, which the vertex rays decide.
  if ((op == CGAL::COPLANAR) != (oq == CGAL::COPLANAR)) return false;
  // Crossing the plane on the strip's side: the swept edge's end passes
  // through the segment, a vertex against an edge, which that end's ray
  // decides (touches_only, with both solids' faces there).
  if (CGAL::orientation(s, t, p, q) == CGAL::COPLANAR) return false;
  if (line_misses(p, q, a, b, c)) return false;
  return CGAL::do_intersect(Triangle(a, b, c), Segment(p, q));
}


}  // namespace

bool exactly_collinear(const Vec3& a, const Vec3& b, const Vec3& c) {
  return CGAL::collinear(to_point(a), to_point(b), to_point(c));
}

bool strictly_below(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& p) {
  return CGAL::orientation(to_point(a), to_point(b), to_point(c), to_point(p)) == CGAL::NEGATIVE;
}

bool exactly_parallel(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  using E = CGAL::Exact_predicates_exact_constructions_kernel;
  const E::Point_3 A(a[0], a[1], a[2]), B(b[0], b[1], b[2]), C(c[0], c[1], c[2]);
  const E::Vector_3 D(d[0], d[1], d[2]);
  if (D == CGAL::NULL_VECTOR || CGAL::collinear(A, B, C)) return false;
  return CGAL::orientation(B - A, C - A, D) == CGAL::COPLANAR;
}

bool ray_runs_in_corner(const Vec3& g, const Vec3& u, const Vec3& w, const Vec3& second) {
  const Point G = to_point(g), U = to_point(u), W = to_point(w), S = to_point(second);
  if (G == S || CGAL::collinear(G, U, W) || CGAL::orientation(G, U, W, S) != CGAL::COPLANAR)
    return false;
  return CGAL::coplanar_orientation(G, U, W, S) != CGAL::NEGATIVE &&
         CGAL::coplanar_orientation(G, W, U, S) != CGAL::NEGATIVE;
}

bool ray_meets(const Vec3& source, const Vec3& second, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Point A = to_point(a), B = to_point(b), C = to_point(c), S = to_point(source),
              T = to_point(second);
  if (CGAL::orientation(A, B, C, S) == CGAL::COPLANAR &&
      CGAL::orientation(A, B, C, T) == CGAL::COPLANAR && !CGAL::collinear(A, B, C))
    return false;  // in the face's plane: sliding on it
  return ray_meets(Ray(S, T), Triangle(A, B, C));
}

RayMeeting ray_meeting(const Vec3& source, const Vec3& second, const Vec3& a, const Vec3& b,
                       const Vec3& c) {
  if (!ray_meets(source, second, a, b, c)) return {};
  const Point S = to_point(source), T = to_point(second);
  const Point P[3] = {to_point(a), to_point(b), to_point(c)};
  // Not in the plane (ray_meets), the ray's line meets it once, on the
  // line of edge k exactly when it is coplanar with that edge.
  bool on[3];
  int zeros = 0;
  for (int k = 0; k < 3; ++k) zeros += on[k] = CGAL::orientation(S, T, P[k], P[(k + 1) % 3]) == CGAL::COPLANAR;
  if (zeros == 1) return {RayMeeting::kEdge, on[0] ? 0 : on[1] ? 1 : 2};
  if (zeros == 2) return {RayMeeting::kCorner, !on[0] ? 2 : !on[1] ? 0 : 1};  // the two lines' common corner
  return {RayMeeting::kInside, 0};
}

namespace {

// A plane through the ray, from a target face in it: H+ is its outer side,
// the side of `up`.
struct Side {
  Point f[3];
  Point up;
  CGAL::Orientation of(const Point& p) const { return CGAL::orientation(f[0], f[1], f[2], p); }
  bool holds(const Point g[3]) const {
    return of(g[0]) == CGAL::COPLANAR && of(g[1]) == CGAL::COPLANAR && of(g[2]) == CGAL::COPLANAR;
  }
};
using Sides = std::vector<const Side*>;

Point corner(const Corners& c, int k) { return to_point(c[k]); }

// Whether the open prism Q (the points strictly inside every side's H-)
// meets the segment ab: u in [0, 1] with every h(a + u (b - a)) < 0, h the
// sides' exact orientation determinants.
bool segment_enters(const Sides& q, const Point& a, const Point& b) {
  using E = CGAL::Exact_predicates_exact_constructions_kernel;
  auto h = [](const Side& sd, const Point& p) {
    const E::Point_3 o(sd.f[0].x(), sd.f[0].y(), sd.f[0].z());
    auto v = [&](const Point& x) { return E::Point_3(x.x(), x.y(), x.z()) - o; };
    return CGAL::determinant(v(sd.f[1]), v(sd.f[2]), v(p));
  };
  std::vector<E::FT> lower, upper;  // strict bounds on u
  for (const Side* sd : q) {
    const E::FT ha = h(*sd, a), hb = h(*sd, b);
    if (ha >= 0 && hb >= 0) return false;
    if (ha < 0 && hb < 0) continue;
    (ha < 0 ? upper : lower).push_back(ha / (ha - hb));
  }
  for (const E::FT& l : lower)
    for (const E::FT& u : upper)
      if (!(l < u)) return false;
  return true;
}

// Whether a solid's cone lies in the closed prism Q: its faces do, and one of
// them lies in a side facing out of it (then the open outside of Q, which
// its boundary does not reach, is outside the solid).
bool cone_inside(const Cone& cone, const Sides& q) {
  bool faced = false;
  for (const Corners& c : cone) {
    const Point g[3] = {corner(c, 0), corner(c, 1), corner(c, 2)};
    for (const Side* sd : q)
      for (const Point& v : g)
        if (sd->of(v) == CGAL::POSITIVE) return false;
    if (CGAL::collinear(g[0], g[1], g[2])) continue;
    for (const Side* sd : q)
      faced = faced || (sd->holds(g) && CGAL::orientation(g[0], g[1], g[2], sd->up) == CGAL::POSITIVE);
  }
  return faced;
}

// How a solid's cone at `apex` (a corner of its faces, or an edge's two
// ends) lies against the open prism Q, whose edge line holds the apex (or
// crosses the edge): whether a face enters Q; whether one lies in a side,
// inside Q's other sides, facing into Q (`faced`: then Q, which no face
// enters, is outside the solid), and whether any face lies so whichever way
// it faces (`on_side`). Q is a cone about every point of its edge line, so a
// face (x a b) at the corner x enters it if the segment ab does, and a face
// (a b c) at the edge ab if ac or bc does.
struct Outside {
  bool enters = false, faced = false, on_side = false;
};
Outside cone_outside(const Cone& cone, const std::vector<Point>& apex, const Sides& q) {
  Outside out;
  for (const Corners& c : cone) {
    const Point g[3] = {corner(c, 0), corner(c, 1), corner(c, 2)};
    std::vector<Point> off;
    for (const Point& v : g)
      if (std::find(apex.begin(), apex.end(), v) == apex.end()) off.push_back(v);
    if (off.size() + apex.size() != 3 ||
        (apex.size() == 1 ? segment_enters(q, off[0], off[1])
                          : segment_enters(q, apex[0], off[0]) || segment_enters(q, apex[1], off[0]))) {
      out.enters = true;
      return out;
    }
    if (CGAL::collinear(g[0], g[1], g[2])) continue;
    for (const Side* sd : q) {
      if (!sd->holds(g)) continue;
      bool within = true;
      for (const Side* other : q)
        for (const Point& v : g) within = within && (other == sd || other->of(v) != CGAL::POSITIVE);
      out.on_side = out.on_side || within;
      out.faced = out.faced || (within && CGAL::orientation(g[0], g[1], g[2], sd->up) == CGAL::NEGATIVE);
    }
  }
  return out;
}

// Whether every outer cone keeps out of the open Q. One that no face enters
// has Q wholly in or out of it; its own face on a side says which, and so
// does another cone's, for a cone with no face on Q's sides: the solids of
// one side are parts of one mesh, with disjoint interiors, and one that held
// Q would hold the other's face there (it has no boundary there) and the
// other's interior behind it.
bool cones_outside(const std::vector<Cone>& outer, const std::vector<Point>& apex, const Sides& q) {
  std::vector<Outside> each;
  bool any_faced = false;
  for (const Cone& cone : outer) {
    each.push_back(cone_outside(cone, apex, q));
    if (each.back().enters) return false;
    any_faced = any_faced || each.back().faced;
  }
  for (const Outside& o : each)
    if (!o.faced && (o.on_side || !any_faced)) return false;
  return true;
}

// Whether the planes of `inner`'s faces that hold the ray S T exactly (at
// most kMost distinct ones, each with its outer side) bound a prism Q, the
// points strictly inside some of them (a plane with its opposite makes none),
// with every inner cone in the closed Q and every outer cone (at `apex`)
// out of the open Q.
bool prism_apart(const Point& S, const Point& T, const std::vector<Cone>& inner,
                 const std::vector<Cone>& outer, const std::vector<Point>& apex) {
  constexpr size_t kMost = 4;
  std::vector<Side> sides;
  for (const Cone& cone : inner)
    for (const Corners& c : cone) {
      Side sd{{corner(c, 0), corner(c, 1), corner(c, 2)}, Point()};
      if (sides.size() == kMost || CGAL::collinear(sd.f[0], sd.f[1], sd.f[2]) ||
          sd.of(S) != CGAL::COPLANAR || sd.of(T) != CGAL::COPLANAR)
        continue;
      // A point on the face's outer side (rounded, so checked exactly).
      sd.up = to_point(add(c[0], cross(sub(c[1], c[0]), sub(c[2], c[0]))));
      if (sd.of(sd.up) != CGAL::POSITIVE) continue;
      bool known = false;
      for (const Side& o : sides) known = known || (o.holds(sd.f) && o.of(sd.up) == CGAL::POSITIVE);
      if (!known) sides.push_back(sd);
    }
  for (uint32_t mask = 1; mask < (1u << sides.size()); ++mask) {
    Sides q;
    bool flat = false;
    for (size_t i = 0; i < sides.size(); ++i) {
      if (!(mask >> i & 1)) continue;
      for (const Side* o : q) flat = flat || o->holds(sides[i].f);
      q.push_back(&sides[i]);
    }
    if (flat) continue;
    bool apart = true;
    for (const Cone& cone : inner) apart = apart && cone_inside(cone, q);
    apart = apart && cones_outside(outer, apex, q);
    if (apart) return true;
  }
  return false;
}

}  // namespace

bool touches_only(const Vec3& source, const Vec3& second, const std::vector<Cone>& target,
                  const std::vector<Vec3>& met, const std::vector<Cone>& origin) {
  if (target.empty() || origin.empty() || met.empty() || met.size() > 2) return false;
  const Point S = to_point(source), T = to_point(second);
  std::vector<Point> at;
  for (const Vec3& v : met) at.push_back(to_point(v));
  // Either side may be the one in the prism: the target past a window's
  // edge, or the slider past the reflex corner of the window's rim.
  return prism_apart(S, T, target, origin, {S}) || prism_apart(S, T, origin, target, at);
}

bool strip_meets_segment(const Vec3& a, const Vec3& b, const Vec3& a2, const Vec3& b2,
                         const Vec3& p, const Vec3& q) {
  const Point A = to_point(a), B = to_point(b), A2 = to_point(a2), B2 = to_point(b2);
  if (CGAL::collinear(A, B, B2)) return false;  // parallel to d: its ends' rays cover it
  const Point P = to_point(p), Q = to_point(q);
  if (P == Q) return false;
  return segment_meets(A, B, B2, B, B2, P, Q) || segment_meets(A, B2, A2, A, A2, P, Q);
}

}  // namespace volseg::extract
