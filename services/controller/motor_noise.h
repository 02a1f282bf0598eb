// The motor stream of the undirected baseline (controller.motor_output AR_NOISE,
// docs/primitives.md "Known limits", docs/RESULTS.md "Undirected baseline"): per motor
// channel an autoregressive process
//
//   z_t = sum_k ar[k] z_(t-k) + innovation_sd e_t,   e_t ~ N(0, 1),   y_t = clamp(mean + z_t, -1,
//   1)
//
// with its coefficients fitted to a recorded motor stream (deploy/experiments/noise_fit.py),
// so the noise has that stream's spectrum; no coefficients is white noise. Seeded. No DDS.
#ifndef DIREX_SERVICES_CONTROLLER_MOTOR_NOISE_H_
#define DIREX_SERVICES_CONTROLLER_MOTOR_NOISE_H_

#include <Eigen/Dense>
#include <cstdint>
#include <random>
#include <vector>

namespace direx::controller {

struct MotorNoiseParams {
  // ar[k] multiplies z_(t-1-k). At most kMaxOrder; the process must be stationary.
  std::vector<double> ar;
  // s.d. of the innovation. Range [0, 10].
  double innovation_sd = 0.0;
  // One per motor, or empty (0). Each in [-1, 1].
  std::vector<double> mean;
  std::uint64_t seed = 0;

  static constexpr int kMaxOrder = 1024;
  // Throws std::invalid_argument naming the parameter (a non-stationary `ar` included).
  void Validate(int num_motors) const;
  // The stationary s.d. of z (before the clamp): innovation_sd / sqrt(1 - sum_k ar[k] rho_(k+1)),
  // rho from the Yule-Walker equations.
  double StationarySd() const;
};

// True when all roots of 1 - sum_k ar[k] q^(k+1) lie outside the unit circle.
bool IsStationary(const std::vector<double>& ar);

class MotorNoise {
 public:
  // Throws std::invalid_argument (see MotorNoiseParams::Validate).
  MotorNoise(const MotorNoiseParams& params, int num_motors);
  // y = the next sample of every channel. No heap allocation.
  void Next(Eigen::Ref<Eigen::VectorXd> y);
  const MotorNoiseParams& params() const { return params_; }

 private:
  MotorNoiseParams params_;
  Eigen::MatrixXd history_;  // num_motors x order, a ring of z_(t-1), z_(t-2), ...
  int head_ = 0;             // the column of z_(t-1)
  Eigen::VectorXd mean_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_;
};

}  // namespace direx::controller

#endif  // DIREX_SERVICES_CONTROLLER_MOTOR_NOISE_H_
