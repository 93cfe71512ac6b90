// A cap on the heap one thread may take while it runs third-party code that
// trusts counts read from a file (libdraco), and the heap counting the memory
// tests use. Both work through this library's replacement of the global
// operator new / delete (io_heap_budget.cpp): the only one in the program, so
// a test or tool must count through HeapCount below instead of defining its own.
//
// While a HeapBudget is alive on a thread, every operator new on that thread
// that would take the thread's net heap (allocated minus freed since the
// budget began) above the budget throws std::bad_alloc (the nothrow forms
// return nullptr) and the budget records that it was exceeded.
#pragma once

#include <cstdint>

namespace volseg::detail {

class HeapBudget {
 public:
  explicit HeapBudget(uint64_t bytes);
  ~HeapBudget();
  HeapBudget(const HeapBudget&) = delete;
  HeapBudget& operator=(const HeapBudget&) = delete;
  bool exceeded() const;         // an allocation was refused
  uint64_t refused_bytes() const;  // the size of the first one refused (0: none)
  int64_t peak() const;          // the thread's peak net heap since the budget began
};

// Process-wide net heap counting (all threads), for tests and benchmarks:
// peak bytes allocated minus freed between start() and now.
namespace heap_count {
void start();
void stop();
int64_t peak();
}  // namespace heap_count

}  // namespace volseg::detail
