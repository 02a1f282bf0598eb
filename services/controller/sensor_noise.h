// Sensor noise of the LpzRobots wiring (specs/homeokinesis.md §2), seeded. No DDS.
//
// LpzRobots adds noise to the sensors in the wiring, i.e. on the controller side, and that
// noise is what breaks the symmetry of the resting state. Two generators:
//  * kColoredUniform: per channel m ← m + sqrt(τ)·σ·U(−1,1) − τ·m, x ← x + m.
//    AR(1) noise with s.d. σ/sqrt(3(2−τ)) ≈ 0.42σ and correlation time ≈ 1/τ steps.
//  * kWhiteUniform: x ← x + σ·U(−1,1).
#ifndef DIREX_SERVICES_CONTROLLER_SENSOR_NOISE_H_
#define DIREX_SERVICES_CONTROLLER_SENSOR_NOISE_H_

#include <Eigen/Dense>
#include <cstdint>
#include <random>

namespace direx::controller {

struct SensorNoiseParams {
  enum class Kind { kNone, kColoredUniform, kWhiteUniform };
  Kind kind = Kind::kColoredUniform;
  // σ: the global `noise` strength. Range [0, 10]. 0 switches noise off.
  double strength = 0.1;
  // τ of the coloured noise (LpzRobots default 0.05; the thesis' sphere 0.25). Range (0, 1].
  double tau = 0.05;
  // Seed of the generator.
  std::uint64_t seed = 0;

  // Throws std::invalid_argument naming the parameter.
  void Validate() const;
};

class SensorNoise {
 public:
  SensorNoise(const SensorNoiseParams& params, int num_sensors);
  // Adds noise to x in place. No heap allocation.
  void Apply(Eigen::Ref<Eigen::VectorXd> x);
  // Zero coloured state and reseed.
  void Reset(std::uint64_t seed);
  // A runtime parameter (idl/parameter.proto): σ from the next Apply on. Throws
  // std::invalid_argument (and changes nothing) outside [0, 10] or for NaN.
  void SetStrength(double strength);
  const SensorNoiseParams& params() const { return params_; }

 private:
  SensorNoiseParams params_;  // changes only in SetStrength
  Eigen::VectorXd colored_;
  std::mt19937_64 rng_;
};

}  // namespace direx::controller

#endif  // DIREX_SERVICES_CONTROLLER_SENSOR_NOISE_H_
