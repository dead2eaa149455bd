#pragma once
/// Heap allocation counting for tests whose file name ends in _alloc_test.cpp: those binaries link
/// tests/support/alloc_counter.cpp, which replaces the global operator new/delete and malloc
/// family. Count only between Start() and Stop(); the counter is per process, all threads.

#include <cstddef>
#include <cstdint>

namespace tribors::test {

struct AllocStats {
  std::uint64_t allocations = 0;  ///< calls of new/new[]/malloc/calloc/realloc/aligned variants
  std::uint64_t bytes = 0;        ///< requested bytes
};

void StartCountingAllocations();
AllocStats StopCountingAllocations();

}  // namespace tribors::test
