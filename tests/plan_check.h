// Independent re-checks of an extraction plan (extract.h), shared by the
// tests of the stage, the pipeline and the export. The interior-point sweep
// is in plan_check.cpp (CGAL's point-in-solid test), the rest here.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <set>
#include <string>
#include <vector>

#include "volseg/extract.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg::test {

inline double plan_dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Independent of the stage's collision test: move the part along d in small
// steps and test its faces against the remaining parts' faces with verify.h's
// exact triangle-pair test. Returns the first step that intersects, or 0.
inline double sampled_sweep_collision(const PartSet& set, uint32_t part, const Vec3& dir,
                               const std::vector<uint32_t>& remaining, double step,
                               double distance) {
  const double len = std::sqrt(plan_dot(dir, dir));
  const Vec3 d{dir[0] / len, dir[1] / len, dir[2] / len};
  std::set<uint32_t> in_r(remaining.begin(), remaining.end());
  std::vector<Tri> fixed;
  for (uint32_t r : remaining) {
    const Part& p = set.parts[r];
    for (size_t f = 0; f < p.mesh.num_faces(); ++f) {
      const int32_t nb = p.face_neighbor[f];
      if (nb >= 0 && in_r.count(static_cast<uint32_t>(nb)) && static_cast<uint32_t>(nb) < r) continue;
      const Tri& t = p.mesh.triangles[f];
      fixed.push_back({p.global_vertex[t[0]], p.global_vertex[t[1]], p.global_vertex[t[2]]});
    }
  }
  const Part& moving = set.parts[part];
  // Beyond the point where the part has passed every remaining vertex along d
  // nothing can meet any more.
  double p_min = 1e300, r_max = -1e300;
  for (const Vec3& x : moving.mesh.positions) p_min = std::min(p_min, plan_dot(x, d));
  for (const Tri& t : fixed)
    for (uint32_t v : t) r_max = std::max(r_max, plan_dot(set.positions[v], d));
  distance = std::min(distance, r_max - p_min + step);
  const auto base = static_cast<uint32_t>(set.positions.size());
  for (double t = step; t <= distance; t += step) {
    std::vector<Vec3> pos = set.positions;
    for (const Vec3& x : moving.mesh.positions)
      pos.push_back({x[0] + t * d[0], x[1] + t * d[1], x[2] + t * d[2]});
    std::vector<Tri> soup = fixed;
    for (const Tri& f : moving.mesh.triangles) soup.push_back({base + f[0], base + f[1], base + f[2]});
    SoupIntersections si = soup_self_intersections(pos, soup, 1);
    EXPECT_TRUE(si.error.empty()) << si.error;
    if (si.pairs > 0) return t;
  }
  return 0;
}

// Independent of the stage too, and tolerant of sliding contact: points
// `depth` inside the moving part (under each face, strictly inside it and
// depth / 2 from its surface; depth = depth_rel × its median edge length),
// moved along d in small steps, tested strictly inside each remaining part
// (CGAL's Side_of_triangle_mesh), and the remaining parts' points the same
// way in the moving part moved (a part it would swallow). The exact sweep
// above counts faces that touch as meeting, so a part that slides out along
// a face it shares with a remaining part (a trimmed ring piece along the bar
// it was cut against) fails it without overlapping anything; here a point
// moved along a contact stays `depth` outside, and an overlap deeper than
// about depth is found.
struct SweepPenetration {
  double first_step = 0;  // the first step with a point inside, 0 when none
  size_t points = 0;      // points inside at that step
  size_t samples = 0;     // interior points tested per step (both sides)
  double depth = 0;       // mm
};
SweepPenetration sampled_sweep_penetration(const PartSet& set, uint32_t part, const Vec3& dir,
                                           const std::vector<uint32_t>& remaining, double step,
                                           double distance, double depth_rel = 0.1);

// The plan, re-checked from scratch: in the reported order, each part with
// its direction against the parts after it, by check_extractable and (when
// sweep_step > 0) by the interior-point sweep.
inline void expect_plan_holds(const PartSet& set, const ExtractionPlan& plan, double sweep_step) {
  ASSERT_EQ(plan.parts.size(), set.parts.size());
  ASSERT_EQ(plan.extraction_order.size(), set.parts.size());
  std::set<uint32_t> seen(plan.extraction_order.begin(), plan.extraction_order.end());
  EXPECT_EQ(seen.size(), set.parts.size()) << "every part exactly once";
  std::vector<uint32_t> rev(plan.extraction_order.rbegin(), plan.extraction_order.rend());
  EXPECT_EQ(plan.assembly_order, rev);
  const double diag = bounding_box(set.positions).diagonal();
  size_t verified = 0;
  for (size_t k = 0; k < plan.extraction_order.size(); ++k) {
    const uint32_t p = plan.extraction_order[k];
    SCOPED_TRACE("part " + std::to_string(p) + " at position " + std::to_string(k));
    EXPECT_EQ(plan.parts[p].order, static_cast<int32_t>(k));
    EXPECT_NEAR(std::sqrt(plan_dot(plan.parts[p].direction, plan.parts[p].direction)), 1.0, 1e-12);
    std::vector<uint32_t> after(plan.extraction_order.begin() + static_cast<std::ptrdiff_t>(k) + 1,
                                plan.extraction_order.end());
    ExtractabilityCheck chk = check_extractable(set, p, plan.parts[p].direction, after);
    EXPECT_EQ(chk.ok(), plan.parts[p].verified) << chk.message << " / " << plan.parts[p].problem;
    if (plan.parts[p].verified) {
      ++verified;
      EXPECT_EQ(chk.degenerate_faces, 0u);
      if (sweep_step > 0 && !after.empty()) {
        const SweepPenetration pen =
            sampled_sweep_penetration(set, p, plan.parts[p].direction, after, sweep_step, 1.2 * diag);
        EXPECT_GT(pen.samples, 0u) << "no interior points to test";
        EXPECT_EQ(pen.first_step, 0.0) << pen.points << " of " << pen.samples
                                        << " interior points inside another part (depth " << pen.depth << " mm)";
      }
    }
  }
  EXPECT_EQ(plan.verified, verified == set.parts.size() && plan.unextractable.empty());
}

}  // namespace volseg::test
