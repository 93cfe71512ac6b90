// The collapse step with flips (tet_edit/collapse.h, CollapseOptions::flips):
// collapses refused because they would turn tets over are made after flips
// inside one region, with every rule of a collapse kept; and the queue of
// short edges tries only edges that are short now.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <queue>
#include <random>
#include <set>
#include <vector>

#include "stage4_cases.h"
#include "test_support.h"
#include "tet_edit/collapse.h"
#include "tet_edit/collapser.h"
#include "tet_edit/slanted_collapse.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

struct Outcome {
  size_t refused = 0, unblocked = 0, flips = 0, small_left = 0, invalid = 0;
};

// The step on the slanted-cut boxes (small-angle pass on), flips on or off;
// every part rebuilt and checked a valid single-label solid.
Outcome run_cases(bool flips) {
  Outcome out;
  tet_edit::CollapseOptions co;
  co.min_edge_rel = 0.025;
  co.flips = flips;
  out.invalid = collapse_slanted_cases(co, [&](const tet_edit::CollapseResult& r, const Case&) {
    out.refused += r.refused, out.unblocked += r.unblocked, out.flips += r.flips;
    out.small_left += r.small_angle_left;
  });
  return out;
}

TEST(TetEditCollapseFlips, FlipsUnblockCollapsesAndKeepThePartsValid) {
  const Outcome off = run_cases(false), on = run_cases(true);
  std::printf("[ measure ] short edges refused %zu without flips, %zu with (%zu collapses after %zu flips); "
              "small-angle part faces left %zu, %zu\n",
              off.refused, on.refused, on.unblocked, on.flips, off.small_left, on.small_left);
  EXPECT_EQ(off.unblocked, 0u);
  EXPECT_GT(on.unblocked, 0u);
  EXPECT_GE(on.flips, on.unblocked);
  EXPECT_LT(on.refused, off.refused);
  EXPECT_EQ(on.invalid, 0u);
}

// The whole-mesh scans for part faces (flat in float32, below 1°) read only
// the faces whose corners are all on a part's surface: the same step, edit
// for edit and bit for bit, as reading every tet face, on the slanted-cut
// boxes (cuts 100 nm to 1 mm off the grid: float32-flat faces and small
// angles both).
TEST(TetEditCollapseFlips, SurfaceScansFindWhatFullScansFind) {
  size_t small_angle = 0;
  for (double offset : {1e-3, 1e-4, 1e-7}) {
    Case fast = box_with_slanted_cuts(offset), full = box_with_slanted_cuts(offset);
    tet_edit::CollapseOptions co;  // the pipeline's defaults (ExtractOptions)
    co.min_edge_mm = 2e-3;
    co.min_edge_rel = 0.025;
    co.min_angle_deg = 1;
    tet_edit::detail::Collapser kf(fast.tets, fast.region, co, nullptr), ka(full.tets, full.region, co, nullptr);
    ka.scan_every_face = true;
    Context ctx;
    ASSERT_TRUE(kf.run(ctx).ok());
    ASSERT_TRUE(ka.run(ctx).ok());
    ASSERT_GT(kf.result.collapsed, 0u);
    ASSERT_TRUE(kf.finish().ok());
    ASSERT_TRUE(ka.finish().ok());
    EXPECT_EQ(kf.result.collapsed, ka.result.collapsed) << offset;
    EXPECT_EQ(kf.result.small_angle_faces, ka.result.small_angle_faces) << offset;
    EXPECT_EQ(kf.result.small_angle_left, ka.result.small_angle_left) << offset;
    EXPECT_EQ(kf.result.angle_edits, ka.result.angle_edits) << offset;
    EXPECT_EQ(kf.result.refused, ka.result.refused) << offset;
    expect_same_tet_mesh(fast.tets, full.tets);
    EXPECT_EQ(fast.region, full.region);
    small_angle += ka.result.small_angle_faces;
  }
  EXPECT_GT(small_angle, 0u);  // the scans had faces to find
}

// A queued edge that is no longer short (here: the mesh scaled after the
// queue was filled; in the step, a vertex id an undone edit queued and a
// later split reused) is not tried.
TEST(TetEditCollapseFlips, StaleQueueEntriesAreNotTried) {
  for (double scale : {1.0, 2.0}) {
    Case c = box_case(3, 3, 3, {1, 1, 1}, {0, 0, 0}, [](const Vec3&) { return 0u; }, {0});
    tet_edit::CollapseOptions co;
    co.min_edge_mm = 1.1;  // the unit edges
    co.min_angle_deg = 0;
    tet_edit::detail::Collapser k(c.tets, c.region, co, nullptr);
    for (Vec3& p : c.tets.positions)
      for (double& x : p) x *= scale;
    Context ctx;
    ASSERT_TRUE(k.drain(ctx).ok());
    if (scale == 1.0) {
      EXPECT_GT(k.result.short_edges, 0u);
    } else {
      EXPECT_EQ(k.result.short_edges, 0u);
      EXPECT_EQ(k.result.collapsed, 0u);
    }
  }
}

// The queue (collapser.h's EdgeQueue: the first scan sorted, later entries
// in a heap) pops what one ordered set of the waiting entries pops, in that
// order, with pushes between the pops and repeated entries: an entry pushed
// while an identical one waits is dropped, one pushed after it left comes
// out again.
TEST(TetEditCollapseFlips, TheQueuePopsAsOneOrderedSet) {
  using tet_edit::detail::ShortEdge;
  std::mt19937 rng(7);
  auto entry = [&] {
    const uint32_t a = rng() % 40, b = a + 1 + rng() % 40;
    return ShortEdge{static_cast<double>(rng() % 25) * 1e-4, a, b};
  };
  auto less = [](const ShortEdge& x, const ShortEdge& y) { return y > x; };
  std::vector<ShortEdge> first(300);
  for (auto& e : first) e = entry();
  std::set<ShortEdge, decltype(less)> waiting(first.begin(), first.end(), less);
  std::sort(first.begin(), first.end(), less);
  tet_edit::detail::EdgeQueue queue;
  queue.start(first);
  size_t pops = 0, dropped = 0, again = 0;
  std::set<ShortEdge, decltype(less)> popped(less);
  while (!waiting.empty()) {
    ASSERT_FALSE(queue.empty());
    const ShortEdge want = *waiting.begin(), got = queue.pop();
    waiting.erase(waiting.begin());
    popped.insert(got);
    ASSERT_TRUE(!(want > got) && !(got > want)) << "pop " << pops;
    if (++pops % 3 == 0 && pops < 600)
      for (int k = 0; k < 2; ++k) {
        const ShortEdge e = entry();
        dropped += waiting.count(e);
        again += popped.count(e) && !waiting.count(e);
        waiting.insert(e), queue.push(e);
      }
  }
  EXPECT_TRUE(queue.empty());
  EXPECT_GT(pops, 300u);
  EXPECT_GT(dropped, 0u);  // the case this tests arose
  EXPECT_GT(again, 0u);
  // Started empty, its set of waiting entries grows as they come.
  tet_edit::detail::EdgeQueue grown;
  grown.start({});
  std::set<ShortEdge, decltype(less)> want(less);
  for (int k = 0; k < 3000; ++k) {
    const ShortEdge e = entry();
    want.insert(e), grown.push(e);
  }
  EXPECT_GT(want.size(), 1000u);
  for (const ShortEdge& w : want) {
    ASSERT_FALSE(grown.empty());
    const ShortEdge got = grown.pop();
    ASSERT_TRUE(!(w > got) && !(got > w));
  }
  EXPECT_TRUE(grown.empty());
}

}  // namespace
}  // namespace volseg
