// Every component's seed derives from the run seed: no global random state.
#pragma once

#include <cstdint>
#include <string_view>

namespace direx {

// splitmix64 finaliser: a well-mixed 64-bit function of its input.
constexpr uint64_t mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// The seed of component `name` (e.g. "controller", "sim") for robot `robot`
// in a run with seed `run_seed`. Distinct names and robots give unrelated seeds.
constexpr uint64_t derive_seed(uint64_t run_seed, std::string_view name, uint64_t robot = 0) {
  uint64_t h = 1469598103934665603ull;  // FNV-1a of the name
  for (char c : name) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return mix64(mix64(run_seed ^ h) ^ robot);
}

}  // namespace direx
