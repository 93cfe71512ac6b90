// The collapse step on the slanted-cut boxes (slanted_cuts.h), shared by
// collapse_flips_test and collapse_ends_test: each case collapsed, then
// checked: every tet positive, the total volume kept, the parts rebuilt and
// valid single-label solids.
#pragma once

#include <gtest/gtest.h>

#include "detail/rebuild_parts.h"
#include "extract/internal.h"
#include "tet_edit/collapse.h"
#include "tet_edit/slanted_cuts.h"

namespace volseg::test {

// visit(result, case) sees each case after its checks; returns how many
// cases had an invalid part set.
template <class Visit>
size_t collapse_slanted_cases(const tet_edit::CollapseOptions& co, Visit visit) {
  size_t invalid = 0;
  for (double offset : {1e-3, 3e-4, 1e-4, 1e-5}) {
    Case c = box_with_slanted_cuts(offset);
    const double volume0 = total_volume(c.tets);
    Context ctx;
    auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
    EXPECT_TRUE(r.ok()) << r.error().to_string();
    if (!r.ok()) continue;
    for (size_t t = 0; t < c.tets.num_tets(); ++t) EXPECT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
    EXPECT_NEAR(total_volume(c.tets), volume0, 1e-9 * volume0);
    auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
    EXPECT_TRUE(parts.ok()) << parts.error().to_string();
    if (!parts.ok()) continue;
    c.parts = std::move(*parts);
    const PartSetCheck chk = check_partset(c.parts, c.tets, c.input);
    invalid += !chk.ok();
    EXPECT_TRUE(chk.ok()) << chk.message;
    visit(*r, c);
  }
  return invalid;
}

}  // namespace volseg::test
