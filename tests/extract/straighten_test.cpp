// Straightening (extract/straighten.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "extract/internal.h"
#include "stage4_cases.h"
#include "tet_edit/vertex_stars.h"
#include "volseg/extract.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

// A 6^3 box cut at z = 3: part 1 (the top half) leaves along d, mostly
// sideways and a little up (d_z = 0.05). The flat interface clears d, but an
// interior interface vertex raised by 0.3 makes a bump whose side facing -x
// overhangs d: one tet-scale lock that only moving that vertex removes.
struct Bump {
  Case c;
  Vec3 d = unit({1, 0, 0.05});
  uint32_t top = 0;     // the part above
  uint32_t bottom = 0;  // the part below
  uint32_t raised = 0;  // the vertex moved up
};

Bump bump_case() {
  Bump b;
  b.c = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[2] > 3 ? 1u : 0u; },
                 {0, 1});
  // Vertex (3, 3, 3) of the grid: interior, on the interface.
  b.raised = 3 + 7 * (3 + 7 * 3);
  EXPECT_EQ(b.c.tets.positions[b.raised], (Vec3{3, 3, 3}));
  b.c.tets.positions[b.raised][2] += 0.3;
  finish(b.c);
  for (const Part& p : b.c.parts.parts) (p.region == 1 ? b.top : b.bottom) = p.index;
  return b;
}

std::vector<char> remaining(const PartSet& set, uint32_t r) {
  std::vector<char> in_r(set.parts.size(), 0);
  in_r[r] = 1;
  return in_r;
}

TEST(ExtractTest, StraighteningSlidesAnOverhangClearOfTheDirection) {
  Bump b = bump_case();
  ASSERT_EQ(b.c.parts.parts.size(), 2u);
  EXPECT_FALSE(check_extractable(b.c.parts, b.top, b.d, {b.bottom}).ok())
      << "the bump's -x side faces against d";
  const std::vector<Vec3> before = b.c.tets.positions;
  tet_edit::VertexStars stars;
  stars.reset(b.c.tets);
  ExtractOptions opt;
  const extract::StraightenResult st = extract::straighten_part(
      b.c.tets, b.c.region, stars, b.c.parts, b.top, remaining(b.c.parts, b.bottom), b.d, opt);
  EXPECT_GT(st.blocking_before, 0u);
  EXPECT_EQ(st.blocking_after, 0u);
  EXPECT_GE(st.moved_vertices, 1u);
  // Only interior vertices moved: the outer surface is the input's.
  size_t moved = 0;
  for (size_t v = 0; v < before.size(); ++v) {
    if (before[v] == b.c.tets.positions[v]) continue;
    ++moved;
    EXPECT_FALSE(stars.outer(static_cast<uint32_t>(v))) << "outer vertex " << v << " moved";
  }
  EXPECT_EQ(moved, st.moved_vertices);
  // Every tet positive, the parts valid, and now the part leaves along d.
  finish(b.c);
  expect_valid(b.c);
  EXPECT_TRUE(check_extractable(b.c.parts, b.top, b.d, {b.bottom}).ok());
}

// Nothing blocks: nothing moves.
TEST(ExtractTest, StraighteningLeavesAClearInterfaceAlone) {
  Bump b = bump_case();
  const Vec3 up{0, 0, 1};  // the bump's faces all face up enough
  const std::vector<Vec3> before = b.c.tets.positions;
  tet_edit::VertexStars stars;
  stars.reset(b.c.tets);
  const extract::StraightenResult st = extract::straighten_part(
      b.c.tets, b.c.region, stars, b.c.parts, b.top, remaining(b.c.parts, b.bottom), up, {});
  EXPECT_EQ(st.blocking_before, 0u);
  EXPECT_EQ(st.moved_vertices, 0u);
  EXPECT_EQ(b.c.tets.positions, before);
}

}  // namespace
}  // namespace volseg
