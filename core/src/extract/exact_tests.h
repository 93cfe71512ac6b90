// The collision test's exact predicates (CGAL Epick, inside exact_tests.cpp),
// on Vec3 so that the other files need no CGAL header. CGAL may throw on a
// failed precondition; SweepTester::run catches it.
#pragma once

#include "volseg/mesh.h"

namespace volseg::extract {

// Whether a, b, c lie on one line (exactly).
bool exactly_collinear(const Vec3& a, const Vec3& b, const Vec3& c);
// Whether p lies strictly below the plane of the triangle abc, counter-
// clockwise seen from above (exact orientation, negative).
bool strictly_below(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& p);
// Whether the ray from `source` through `second` meets the closed triangle abc.
bool ray_meets(const Vec3& source, const Vec3& second, const Vec3& a, const Vec3& b, const Vec3& c);
// Whether the strip swept by the edge ab moving to a2 b2 (a parallelogram,
// as two triangles a b b2 and a b2 a2) meets the segment pq. False when ab
// is parallel to the motion (its ends' rays cover it) or p = q.
bool strip_meets_segment(const Vec3& a, const Vec3& b, const Vec3& a2, const Vec3& b2,
                         const Vec3& p, const Vec3& q);

}  // namespace volseg::extract
