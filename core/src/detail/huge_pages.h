// Transparent huge pages for the few arrays of tens of MB that a job fills
// from scratch (TetGen's reply, the tet mesh, the tets around each vertex).
//
// A fresh array's every 4 KiB page costs a page fault on first touch; on the
// benchmark machine's VM one fault takes about 19 us, so filling 48 MB costs
// 0.22 s, and 0.02 s with 2 MiB pages (measured with THP in "madvise" mode,
// the default of most distributions). reserve_huge() reserves, then asks the
// kernel for huge pages on the whole 2 MiB-aligned interior of the buffer;
// nothing else changes: the contents, sizes and capacity are the vector's own.
// Where THP is off or the advice fails, the pages stay small.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace volseg::detail {

// Below this a buffer's faults cost little; advising it would only round the
// memory up to 2 MiB pages.
constexpr size_t kHugePageMinBytes = size_t{8} << 20;

inline void advise_huge_pages(void* data, size_t bytes) {
  constexpr uintptr_t kHuge = uintptr_t{2} << 20;
  if (bytes < kHugePageMinBytes) return;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kHuge - 1);
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

// v.reserve(n), then huge pages for the new buffer. Meant for empty vectors:
// contents are copied into the new buffer before the advice, on small pages.
template <class T, class A>
void reserve_huge(std::vector<T, A>& v, size_t n) {
  if (n <= v.capacity()) return;
  v.reserve(n);
  advise_huge_pages(v.data(), v.capacity() * sizeof(T));
}

}  // namespace volseg::detail
