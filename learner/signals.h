// Test patterns of the thesis (chapter 4.2) and of Jaeger's 4-pattern demo.
#pragma once

#include <Eigen/Dense>
#include <cstdint>

namespace direx::learner {

/// Thesis patterns. The thesis gives no numbers for its sines; direx uses
/// these (stated in docs/results/learner.md).
inline constexpr double kLowFrequencyPeriod = 104.7;  ///< LF sine period, samples.
inline constexpr double kHighFrequencyPeriod = 7.3;   ///< HF sine period, samples.

/// sin(2π n / period + phase), n = 0..length-1.
Eigen::RowVectorXd Sine(int length, double period, double phase = 0.0);

/// Mackey-Glass, dx/dt = β x(t-τ)/(1 + x(t-τ)^n) - γ x, integrated by RK4
/// with step dt (τ/dt must be an integer; the delayed value at a half step
/// is the mean of its two neighbouring nodes) and sampled every `subsample`
/// steps.
/// The initial history is 1.2 + 0.2 U(-1, 1) per node, seeded. The first
/// `discard` samples are dropped. Returns tanh(x - 1) when `squash`.
struct MackeyGlassParams {
  double tau = 17.0;
  double beta = 0.2;
  double gamma = 0.1;
  double n = 10.0;
  double dt = 0.1;
  int subsample = 10;
  int discard = 1000;
  bool squash = true;
};
Eigen::RowVectorXd MackeyGlass(int length, std::uint64_t seed,
                               const MackeyGlassParams& params = {});

/// The thesis' weighted sum: 0.5 HF sine + MG (squashed), as used by direx.
Eigen::RowVectorXd SineMackeyGlassSum(int length, std::uint64_t seed);

/// Jaeger's random 5-periodic pattern (uniform values min-max scaled to
/// [-0.9, 0.9]) repeated to `length`; `noisy` adds 0.5 N(0,1) per point to
/// the 5 values before rescaling (his 4th pattern).
Eigen::RowVectorXd Periodic5(int length, std::uint64_t seed, bool noisy);

}  // namespace direx::learner
