// Replaces the global operator new of a test executable with one that counts
// calls, so that tests can assert that a step allocates nothing. Include it
// in exactly one source file per test executable.
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

// GCC sees malloc/free through these replacements and would warn at every
// inlined new/delete pair; the pairing is correct by construction.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

inline std::atomic<long> g_allocations{0};

void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
