// CG on several fields in lockstep: each field must come out bit for bit as
// solved alone, whatever the group around it and the thread count, and a
// field that does not converge fails alone.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "partition/lockstep_cg.h"

namespace volseg::detail {
namespace {

// A 3-D grid graph Laplacian plus a small shift (SPD), side^3 unknowns.
struct Grid {
  std::vector<int32_t> row_start{0}, col;
  std::vector<double> val, inv_diag;
  CsrView view() const {
    return {static_cast<uint32_t>(inv_diag.size()), row_start.data(), col.data(), val.data(), inv_diag.data()};
  }
};

Grid grid(int side) {
  Grid g;
  auto at = [&](int x, int y, int z) { return (z * side + y) * side + x; };
  for (int z = 0; z < side; ++z)
    for (int y = 0; y < side; ++y)
      for (int x = 0; x < side; ++x) {
        const int u = at(x, y, z);
        double diag = 0.01;
        std::vector<std::pair<int32_t, double>> row;
        const int d[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
        for (const auto& e : d) {
          const int a = x + e[0], b = y + e[1], c = z + e[2];
          if (a < 0 || b < 0 || c < 0 || a >= side || b >= side || c >= side) continue;
          const double w = 1.0 + 0.1 * ((u + at(a, b, c)) % 7);  // symmetric in the pair
          diag += w;
          row.push_back({at(a, b, c), -w});
        }
        row.push_back({u, diag});
        std::sort(row.begin(), row.end());
        for (auto [c, v] : row) g.col.push_back(c), g.val.push_back(v);
        g.row_start.push_back(static_cast<int32_t>(g.col.size()));
        g.inv_diag.push_back(1.0 / diag);
      }
  return g;
}

struct Solved {
  std::vector<std::vector<double>> x;
  std::vector<CgField> fields;
};

// Fields `which` of the right-hand sides bs, solved together.
Solved solve(const Grid& g, const std::vector<std::vector<double>>& bs, const std::vector<size_t>& which,
             uint32_t max_iterations = 2000) {
  Solved s;
  s.x.assign(which.size(), std::vector<double>(g.inv_diag.size(), 0.0));
  for (size_t i = 0; i < which.size(); ++i)
    s.fields.push_back({&bs[which[i]], &s.x[i], static_cast<uint32_t>(which[i]), 0, 0, {}});
  Context ctx;
  EXPECT_TRUE(lockstep_pcg(g.view(), s.fields, 1e-10, max_iterations, ctx).ok());
  return s;
}

std::vector<std::vector<double>> right_hand_sides(size_t n, size_t count) {
  std::vector<std::vector<double>> bs(count, std::vector<double>(n, 0.0));
  for (size_t f = 0; f < count; ++f)
    for (size_t i = 0; i < n; ++i) bs[f][i] = f == 3 ? 0.0 : std::sin(0.37 * (f + 1) * i) + (i % (f + 2));
  return bs;  // field 3: b = 0
}

TEST(LockstepCg, EachFieldAsSolvedAloneInEveryGroupAndOnOneThread) {
  const Grid g = grid(24);  // 13,824 unknowns: several reduction blocks
  const size_t nf = 11;  // two groups of at most 8
  const auto bs = right_hand_sides(g.inv_diag.size(), nf);
  std::vector<size_t> all;
  for (size_t f = 0; f < nf; ++f) all.push_back(f);
  const Solved together = solve(g, bs, all);
  Solved serial;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    serial = solve(g, bs, all);
  }
  std::set<uint32_t> counts;
  for (size_t f = 0; f < nf; ++f) {
    const Solved alone = solve(g, bs, {f});
    EXPECT_EQ(alone.x[0], together.x[f]) << "field " << f;
    EXPECT_EQ(serial.x[f], together.x[f]) << "field " << f << " on one thread";
    EXPECT_EQ(alone.fields[0].iterations, together.fields[f].iterations) << "field " << f;
    EXPECT_TRUE(together.fields[f].status.ok());
    if (f != 3) {
      EXPECT_LE(together.fields[f].relative_residual, 1e-10);
    }
    counts.insert(together.fields[f].iterations);
  }
  EXPECT_EQ(together.fields[3].iterations, 0u);
  EXPECT_EQ(together.x[3], std::vector<double>(g.inv_diag.size(), 0.0));
  EXPECT_GT(counts.size(), 2u) << "the fields should converge after different counts";
}

TEST(LockstepCg, AFieldOutOfIterationsFailsAloneAndNamesItsRegion) {
  const Grid g = grid(10);
  const auto bs = right_hand_sides(g.inv_diag.size(), 3);
  const Solved full = solve(g, bs, {0, 1, 2});
  const uint32_t most = std::max(full.fields[0].iterations, full.fields[1].iterations);
  ASSERT_GT(most, full.fields[2].iterations + 1);
  // A budget field 2 meets and at least one of the others does not.
  const Solved cut = solve(g, bs, {0, 1, 2}, full.fields[2].iterations);
  EXPECT_TRUE(cut.fields[2].status.ok());
  EXPECT_EQ(cut.x[2], full.x[2]);
  size_t failed = 0;
  for (size_t f = 0; f < 2; ++f) {
    if (cut.fields[f].status.ok()) continue;
    ++failed;
    EXPECT_EQ(cut.fields[f].status.error().code, ErrorCode::kPartitionFailed);
    EXPECT_NE(cut.fields[f].status.error().message.find("region " + std::to_string(f)), std::string::npos);
  }
  EXPECT_GE(failed, 1u);
}

}  // namespace
}  // namespace volseg::detail
