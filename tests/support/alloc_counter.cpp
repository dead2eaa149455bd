// Replaces the global allocation functions to count heap allocations (see alloc_counter.hpp).
// malloc itself is wrapped through glibc's __libc_malloc so that C code (and libstdc++'s own
// operator new, were it not replaced) is counted as well.
#include "tests/support/alloc_counter.hpp"
#include "tests/support/sanitizers.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

// ASan and TSan own malloc: wrapping it past them would hide frees from TSan, whose shadow
// memory then reports a reused block as a race.
#if defined(TRIBORS_UNDER_SANITIZER)
#define TRIBORS_NO_MALLOC_HOOK 1
#endif

namespace {
std::atomic<bool> g_counting{false};
std::atomic<std::uint64_t> g_allocations{0};
std::atomic<std::uint64_t> g_bytes{0};

inline void Count(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
    g_bytes.fetch_add(n, std::memory_order_relaxed);
  }
}
}  // namespace

namespace tribors::test {
void StartCountingAllocations() {
  g_allocations = 0;
  g_bytes = 0;
  g_counting = true;
}
AllocStats StopCountingAllocations() {
  g_counting = false;
  return {g_allocations.load(), g_bytes.load()};
}
}  // namespace tribors::test

#if !defined(TRIBORS_NO_MALLOC_HOOK)
// Under ASan and TSan the sanitizer owns malloc; only operator new is replaced there.
extern "C" {
void* malloc(std::size_t n) {
  Count(n);
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  Count(a * b);
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  Count(n);
  return __libc_realloc(p, n);
}
void free(void* p) {
  __libc_free(p);
}
}
#endif

namespace {
void* AllocOrThrow(std::size_t n) {
  Count(n);
  if (n == 0) n = 1;
#if !defined(TRIBORS_NO_MALLOC_HOOK)
  void* p = __libc_malloc(n);
#else
  void* p = std::malloc(n);
#endif
  if (!p) throw std::bad_alloc();
  return p;
}
void* AlignedAllocOrThrow(std::size_t n, std::size_t align) {
  Count(n);
  if (n == 0) n = 1;
#if !defined(TRIBORS_NO_MALLOC_HOOK)
  void* p = __libc_memalign(align, n);
#else
  void* p = std::aligned_alloc(align, (n + align - 1) / align * align);
#endif
  if (!p) throw std::bad_alloc();
  return p;
}
void Release(void* p) {
#if !defined(TRIBORS_NO_MALLOC_HOOK)
  __libc_free(p);
#else
  std::free(p);
#endif
}
}  // namespace

void* operator new(std::size_t n) {
  return AllocOrThrow(n);
}
void* operator new[](std::size_t n) {
  return AllocOrThrow(n);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return AllocOrThrow(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return AllocOrThrow(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t a) {
  return AlignedAllocOrThrow(n, static_cast<std::size_t>(a));
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return AlignedAllocOrThrow(n, static_cast<std::size_t>(a));
}
void operator delete(void* p) noexcept {
  Release(p);
}
void operator delete[](void* p) noexcept {
  Release(p);
}
void operator delete(void* p, std::size_t) noexcept {
  Release(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  Release(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  Release(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  Release(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  Release(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  Release(p);
}
