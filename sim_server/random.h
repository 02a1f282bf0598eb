// Internal: a small seeded generator with a platform-independent uniform draw
// (std::uniform_real_distribution is implementation-defined).
#ifndef DIREX_SIM_SERVER_RANDOM_H_
#define DIREX_SIM_SERVER_RANDOM_H_

#include <cstdint>

namespace direx::sim::detail {

// SplitMix64 (Steele, Lea, Flood 2014): a full-period 64-bit sequence.
class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}
  uint64_t next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1) with 53 random bits.
  double uniform01() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  // Uniform in [-1, 1).
  double uniformSymmetric() { return 2.0 * uniform01() - 1.0; }

 private:
  uint64_t state_;
};

// Independent streams from one seed (start pose, sensor noise).
inline uint64_t streamSeed(uint64_t seed, uint64_t stream) {
  SplitMix64 g(seed ^ (0xD1B54A32D192ED03ULL * (stream + 1)));
  return g.next();
}

}  // namespace direx::sim::detail

#endif  // DIREX_SIM_SERVER_RANDOM_H_
