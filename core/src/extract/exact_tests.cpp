// Exact predicates of the collision test (exact_tests.h).
#include "extract/exact_tests.h"

#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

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

bool segment_meets(const Point& a, const Point& b, const Point& c, const Point& p, const Point& q) {
  const CGAL::Orientation op = CGAL::orientation(a, b, c, p);
  const CGAL::Orientation oq = CGAL::orientation(a, b, c, q);
  if (op != CGAL::COPLANAR && op == oq) return false;  // one side
  if (op == CGAL::COPLANAR && oq == CGAL::COPLANAR && !CGAL::collinear(a, b, c))
    return false;  // in the strip's plane: sliding contact
  // Only an end in the strip's plane: the segment can touch it only there,
  // a vertex against the swept edge, which the vertex rays decide.
  if ((op == CGAL::COPLANAR) != (oq == CGAL::COPLANAR)) return false;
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

bool strip_meets_segment(const Vec3& a, const Vec3& b, const Vec3& a2, const Vec3& b2,
                         const Vec3& p, const Vec3& q) {
  const Point A = to_point(a), B = to_point(b), A2 = to_point(a2), B2 = to_point(b2);
  if (CGAL::collinear(A, B, B2)) return false;  // parallel to d: its ends' rays cover it
  const Point P = to_point(p), Q = to_point(q);
  if (P == Q) return false;
  return segment_meets(A, B, B2, P, Q) || segment_meets(A, B2, A2, P, Q);
}

}  // namespace volseg::extract
