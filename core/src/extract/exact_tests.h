// The collision test's exact predicates (CGAL Epick, inside exact_tests.cpp),
// on Vec3 so that the other files need no CGAL header. CGAL may throw on a
// failed precondition; SweepTester::run catches it.
#pragma once

#include <array>
#include <vector>

#include "volseg/mesh.h"

namespace volseg::extract {

// Whether a, b, c lie on one line (exactly).
bool exactly_collinear(const Vec3& a, const Vec3& b, const Vec3& c);
// Whether p lies strictly below the plane of the triangle abc, counter-
// clockwise seen from above (exact orientation, negative).
bool strictly_below(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& p);
// Whether the direction d lies exactly in the plane of the triangle abc
// (det(b - a, c - a, d) = 0 in exact arithmetic): a face the motion along d
// slides on. False for a degenerate triangle or d = 0.
bool exactly_parallel(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);
// Whether the ray from the corner g of the triangle g u w through `second`
// runs in the triangle's plane into its corner (the closed wedge at g): on a
// solid whose face it is, such a ray starts along the surface, not inside.
bool ray_runs_in_corner(const Vec3& g, const Vec3& u, const Vec3& w, const Vec3& second);
// Whether the ray from `source` through `second` meets the closed triangle abc
// other than by running in its plane: a ray lying exactly in the triangle's
// plane slides on it and cannot enter the solid behind it there (where it
// enters, it crosses a face that is not in its plane, or that face's edge).
bool ray_meets(const Vec3& source, const Vec3& second, const Vec3& a, const Vec3& b, const Vec3& c);
// Where ray_meets finds the ray: inside the triangle, on the open edge from
// corner k to corner k + 1, or at corner k (kNone: it does not meet it).
struct RayMeeting {
  enum Kind { kNone, kInside, kEdge, kCorner } kind = kNone;
  int k = 0;
};
RayMeeting ray_meeting(const Vec3& source, const Vec3& second, const Vec3& a, const Vec3& b,
                       const Vec3& c);
// A solid's faces at one point of its surface, counter-clockwise seen from
// outside: the solid's local cone there.
using Corners = std::array<Vec3, 3>;
using Cone = std::vector<Corners>;
// Whether the ray from `source` through `second` only touches where it meets
// the border of a face: `met` is the edge (its two ends) or the corner the
// ray meets, `target` each solid's faces there (those containing it),
// `origin` each moving solid's faces at `source` (a corner of each). True
// when the faces of one side whose planes hold the ray exactly bound a prism
// Q along it (the points strictly inside some of them) such that every cone
// of that side lies in Q and every cone of the other side keeps out of it.
// Moving the origin along the ray, which lies in every one of those planes,
// keeps the two apart: sliding contact (a block past a floor's edge: one
// plane; a slider's corner passing the reflex corner of its window's rim:
// the slider's two walls). Each is decided from the faces: a cone whose faces
// lie in the closed Q (keep out of the open Q) has the outside of Q (Q) wholly
// in or out of it, and a face of it in a plane of Q says which. False (a
// hit) in every other case, the ray crossing a wedge included.
bool touches_only(const Vec3& source, const Vec3& second, const std::vector<Cone>& target,
                  const std::vector<Vec3>& met, const std::vector<Cone>& origin);
// Whether the strip swept by the edge ab moving to a2 b2 (a parallelogram,
// as two triangles a b b2 and a b2 a2) meets the segment pq. False when ab
// is parallel to the motion (its ends' rays cover it) or p = q, and for a
// triangle of the strip that pq lies in exactly (edges sliding in one plane
// touch without pushing in: the faces that would be entered are not in it)
// or meets at one end only, or crosses the strip's plane on one of its
// sides, the paths of a and b (a vertex touching an edge: the vertex rays
// decide such a contact).
bool strip_meets_segment(const Vec3& a, const Vec3& b, const Vec3& a2, const Vec3& b2,
                         const Vec3& p, const Vec3& q);

}  // namespace volseg::extract
