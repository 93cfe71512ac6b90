// The collapse step keeps every outer face on a tet of its own region
// (tet_edit/collapse.cpp, outer_owners_stay): a collapse that removes a tet
// with an outer face hands that face to the tet across, which may be of
// another region. Found on fandisk at 4 patches with the small-angle pass on.
#include <gtest/gtest.h>

#include <array>

#include "detail/rebuild_parts.h"
#include "tet_edit/collapse.h"
#include "tet_edit/edge_bisection.h"
#include "tet_grid.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

// One Kuhn cube (6 tets around the diagonal 000-111) whose top diagonal
// 001-111 is split 1/1000 of the way from b = 001: the new vertex a is 1.4 µm
// from b, on the top face, on both of its input triangles. Each top tet is
// now two: the one with a and b has its side face (000, 001, 101) or
// (000, 001, 011) outer, and shares (000, a, 101) or (000, a, 011) with its
// sibling. `mixed`: each sibling pair is of two regions (so a is on the loop
// where the regions meet the outer surface); else each pair of one.
struct SplitCube {
  TetMesh tets;
  std::vector<uint32_t> region;
  std::vector<uint32_t> region_label{0, 1};
  uint32_t a = 0, b = 0;
};

SplitCube split_cube(bool mixed) {
  test::TetGrid g = test::make_tet_grid(1, 1, 1);
  SplitCube c;
  c.tets = std::move(g.tets);
  c.b = 4;  // vid(0, 0, 1)
  const uint32_t top = 7, x_side = 5, y_side = 6;  // 111, 101, 011
  c.region.assign(c.tets.num_tets(), 0);
  tet_edit::split_edges(c.tets, {{c.b, top, 1e-3}}, &c.region);
  c.a = static_cast<uint32_t>(c.tets.positions.size() - 1);
  for (size_t t = 0; t < c.tets.num_tets(); ++t) {
    const auto& q = c.tets.tets[t];
    auto has = [&](uint32_t v) { return q[0] == v || q[1] == v || q[2] == v || q[3] == v; };
    if (!has(c.a)) continue;
    const bool with_b = has(c.b);
    if (has(x_side)) c.region[t] = mixed ? !with_b : 0;  // mixed: with b 0, its sibling 1
    if (has(y_side)) c.region[t] = mixed ? with_b : 1;   // mixed: with b 1, its sibling 0
  }
  for (BoundaryFace& bf : c.tets.boundary) bf.label = c.region_label[c.region[bf.tet]];
  return c;
}

// Every outer face's record names the label of the tet that has it, and the
// parts built from the mesh are of one label each.
void expect_labels_kept(const SplitCube& c) {
  for (const BoundaryFace& bf : c.tets.boundary)
    EXPECT_EQ(bf.label, c.region_label[c.region[bf.tet]]) << "outer face of tet " << bf.tet;
  for (size_t t = 0; t < c.tets.num_tets(); ++t) EXPECT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
  Context ctx;
  auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(parts.ok()) << parts.error().to_string();
  for (const Part& p : parts->parts) {
    const PartCheck pc = check_part(p, {});
    EXPECT_TRUE(pc.single_label) << pc.message;
  }
}

// a onto b passes every other rule (b, a corner of three sides, cannot move):
// the regions at a are those at ab, a moves along an outer edge inside its
// two input triangles' plane, the link condition holds and the two tets left
// at a become the cube's own. But each removed tet's side face would go to
// its sibling, of the other region: the collapse is refused.
TEST(TetEditCollapseOuter, AnOuterFaceDoesNotMoveToAnotherRegion) {
  SplitCube c = split_cube(true);
  expect_labels_kept(c);
  Context ctx;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, {}, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->collapsed, 0u);
  EXPECT_EQ(r->refused, 1u);
  expect_labels_kept(c);
}

// The same edge, each sibling pair of one region: the collapse is made, and
// the cube is back to its six tets.
TEST(TetEditCollapseOuter, TheSameCollapseWithinOneRegionIsMade) {
  SplitCube c = split_cube(false);
  Context ctx;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, {}, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->collapsed, 1u);
  EXPECT_EQ(c.tets.num_tets(), 6u);
  EXPECT_EQ(c.tets.boundary.size(), 12u);
  expect_labels_kept(c);
}

}  // namespace
}  // namespace volseg
