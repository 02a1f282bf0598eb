// Counts heap allocations of a test executable, so that a test can assert that
// a step allocates nothing (MuJoCo's rule, docs/design.md). Include it in
// exactly one source file of the executable: it replaces malloc and its family
// (glibc allows that and keeps the originals reachable as __libc_*; Eigen
// allocates with malloc, not operator new) and operator new, which ends in the
// replaced malloc.
//
// Under AddressSanitizer or ThreadSanitizer (deploy/test.sh's build-asan and
// build-tsan) the sanitizer's allocator owns malloc and nothing is replaced:
// kCountsAllocations is false there, and tests that count skip:
//
//   if (!direx::test::kCountsAllocations) GTEST_SKIP() << direx::test::kNoCounter;
//   const long before = direx::test::Allocations();
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define DIREX_SANITIZER_ALLOCATOR 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define DIREX_SANITIZER_ALLOCATOR 1
#endif
#endif

namespace direx::test {

inline std::atomic<long> g_allocations{0};

#ifdef DIREX_SANITIZER_ALLOCATOR
inline constexpr bool kCountsAllocations = false;
#else
inline constexpr bool kCountsAllocations = true;
#endif
inline constexpr const char* kNoCounter =
    "a sanitizer's allocator owns malloc in this build: allocations are not counted";

// Allocations since the start of the process (0 if !kCountsAllocations).
inline long Allocations() { return g_allocations.load(std::memory_order_relaxed); }

}  // namespace direx::test

#ifndef DIREX_SANITIZER_ALLOCATOR
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t size) {
  direx::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  direx::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(count, size);
}
void* realloc(void* p, std::size_t size) {
  direx::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, size);
}
void* memalign(std::size_t alignment, std::size_t size) {
  direx::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) { return memalign(alignment, size); }
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  *out = memalign(alignment, size);
  return *out == nullptr ? 12 /* ENOMEM */ : 0;
}
void free(void* p) { __libc_free(p); }
}

// GCC sees malloc/free through these replacements and would warn at every
// inlined new/delete pair; the pairing is correct by construction.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#endif
