// The lowest index that fails a check, found in parallel: the same index
// whatever the thread count, so an error names the same element as a serial
// scan would.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cstddef>

namespace volseg::detail {

// The smallest i < n with bad(i), or n. bad must be safe to call concurrently.
template <class Pred>
size_t first_where(size_t n, const Pred& bad) {
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, n, 16384), n,
      [&](const tbb::blocked_range<size_t>& r, size_t first) {
        for (size_t i = r.begin(); i < r.end() && i < first; ++i)
          if (bad(i)) return i;
        return first;
      },
      [](size_t a, size_t b) { return std::min(a, b); });
}

}  // namespace volseg::detail
