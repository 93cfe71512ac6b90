// What the trim tests (tests/extract/trim*_test.cpp) ask of a part set.
#pragma once

#include <gtest/gtest.h>

#include <map>

#include "detail/vec3_ops.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg::test {

inline uint32_t part_of_region(const PartSet& set, uint32_t region) {
  for (const Part& p : set.parts)
    if (p.region == region) return p.index;
  ADD_FAILURE() << "no part of region " << region;
  return 0;
}

// Per label: the outer faces' count and area.
inline std::map<uint32_t, std::pair<size_t, double>> outer_surface(const PartSet& set) {
  std::map<uint32_t, std::pair<size_t, double>> out;
  for (const Part& p : set.parts)
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      if (p.face_neighbor[f] != -1) continue;
      const auto& t = p.mesh.triangles[f];
      const Vec3& a = p.mesh.positions[t[0]];
      ++out[p.label].first;
      out[p.label].second +=
          0.5 * norm(cross(sub(p.mesh.positions[t[1]], a), sub(p.mesh.positions[t[2]], a)));
    }
  return out;
}

inline double total_volume(const PartSet& set) {
  double v = 0;
  for (const Part& p : set.parts) v += p.volume_mm3;
  return v;
}

// What a kept trim leaves as it was: the total volume, each label's outer
// faces (count and area); and every part a valid solid.
inline void expect_trim_kept_surface(const PartSet& set,
                                     const std::map<uint32_t, std::pair<size_t, double>>& before,
                                     double volume_before) {
  EXPECT_NEAR(total_volume(set), volume_before, 1e-9);
  const auto after = outer_surface(set);
  EXPECT_EQ(after.size(), before.size());
  for (const auto& [label, was] : before) {
    ASSERT_TRUE(after.count(label)) << "label " << label;
    EXPECT_EQ(after.at(label).first, was.first) << "label " << label;
    EXPECT_NEAR(after.at(label).second, was.second, 1e-9) << "label " << label;
  }
  for (const Part& p : set.parts) {
    const PartCheck pc = check_part(p);
    EXPECT_TRUE(pc.ok()) << "part " << p.index << ": " << pc.message;
  }
}

}  // namespace volseg::test
