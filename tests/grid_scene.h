// A tet grid partitioned by a rule on cube centres, its input surface
// labelled to match, and the parts of that partition: the common starting
// point of the parts, verify, thickness and smoothing tests.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <utility>
#include <vector>

#include "tet_grid.h"
#include "volseg/context.h"
#include "volseg/parts.h"

namespace volseg::test {

struct GridScene {
  TetGrid g;
  std::vector<uint32_t> region, labels;  // region per tet; label per region
  PartSet ps;
};

inline GridScene partition_grid(TetGrid g, const std::function<uint32_t(const Vec3&)>& rule,
                                std::vector<uint32_t> labels) {
  GridScene s{std::move(g), {}, std::move(labels), {}};
  s.region = regions_by_cube(s.g, rule);
  use_fine_input(s.g, [&](size_t t) { return s.labels[s.region[t]]; });
  Context ctx;
  auto ps = extract_parts(s.g.tets, s.region, s.labels, ctx);
  EXPECT_TRUE(ps.ok()) << ps.error().to_string();
  if (ps.ok()) s.ps = std::move(ps.value());
  return s;
}

}  // namespace volseg::test
