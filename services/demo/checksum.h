// FNV-1a, to check that a payload arrived intact.
#pragma once

#include <cstdint>
#include <string_view>

namespace direx {

inline uint64_t fnv1a(std::string_view bytes) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace direx
