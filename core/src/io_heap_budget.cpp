// The replacement global operator new / delete behind detail::HeapBudget and
// detail::heap_count (detail/heap_budget.h). Outside a budget and a count they
// are malloc and free plus two relaxed loads. Sizes come from
// malloc_usable_size, so every form of delete (sized or not) frees alike; the
// aligned forms stay the standard library's, which pair among themselves.
#include <malloc.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "detail/heap_budget.h"

namespace volseg::detail {
namespace {

struct ThreadBudget {
  bool armed = false;
  bool exceeded = false;
  uint64_t limit = 0;
  uint64_t refused = 0;
  int64_t live = 0;
  int64_t peak = 0;
};
constinit thread_local ThreadBudget t_budget;

std::atomic<bool> g_counting{false};
std::atomic<int64_t> g_live{0}, g_peak{0};

void count(int64_t delta) {
  const int64_t now = g_live.fetch_add(delta, std::memory_order_relaxed) + delta;
  int64_t peak = g_peak.load(std::memory_order_relaxed);
  while (now > peak && !g_peak.compare_exchange_weak(peak, now, std::memory_order_relaxed)) {
  }
}

// nullptr when the thread's budget refuses `n` more bytes or malloc fails.
[[gnu::noinline]] void* budget_malloc(size_t n) noexcept {
  ThreadBudget& b = t_budget;
  if (b.armed && b.live + static_cast<int64_t>(n) > static_cast<int64_t>(b.limit)) {
    if (!b.exceeded) b.refused = n;
    b.exceeded = true;
    return nullptr;
  }
  void* p = std::malloc(n ? n : 1);
  if (!p) return nullptr;
  if (b.armed || g_counting.load(std::memory_order_relaxed)) {
    const auto size = static_cast<int64_t>(malloc_usable_size(p));
    if (b.armed) {
      b.live += size;
      if (b.live > b.peak) b.peak = b.live;
    }
    if (g_counting.load(std::memory_order_relaxed)) count(size);
  }
  return p;
}

[[gnu::noinline]] void budget_free(void* p) noexcept {
  if (!p) return;
  ThreadBudget& b = t_budget;
  if (b.armed || g_counting.load(std::memory_order_relaxed)) {
    const auto size = static_cast<int64_t>(malloc_usable_size(p));
    if (b.armed) b.live -= size;
    if (g_counting.load(std::memory_order_relaxed)) count(-size);
  }
  std::free(p);
}

void* budget_new(size_t n) {
  void* p = budget_malloc(n);
  if (!p) throw std::bad_alloc();
  return p;
}

}  // namespace

HeapBudget::HeapBudget(uint64_t bytes) { t_budget = {true, false, bytes, 0, 0, 0}; }
HeapBudget::~HeapBudget() { t_budget.armed = false; }
bool HeapBudget::exceeded() const { return t_budget.exceeded; }
uint64_t HeapBudget::refused_bytes() const { return t_budget.refused; }
int64_t HeapBudget::peak() const { return t_budget.peak; }

namespace heap_count {
void start() {
  g_live = 0;
  g_peak = 0;
  g_counting = true;
}
void stop() { g_counting = false; }
int64_t peak() { return g_peak.load(); }
}  // namespace heap_count

}  // namespace volseg::detail

using volseg::detail::budget_free;  // NOLINT: the replacements below are global
using volseg::detail::budget_malloc;
using volseg::detail::budget_new;

void* operator new(size_t n) { return budget_new(n); }
void* operator new[](size_t n) { return budget_new(n); }
void* operator new(size_t n, const std::nothrow_t&) noexcept { return budget_malloc(n); }
void* operator new[](size_t n, const std::nothrow_t&) noexcept { return budget_malloc(n); }
void operator delete(void* p) noexcept { budget_free(p); }
void operator delete[](void* p) noexcept { budget_free(p); }
void operator delete(void* p, size_t) noexcept { budget_free(p); }
void operator delete[](void* p, size_t) noexcept { budget_free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { budget_free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { budget_free(p); }
