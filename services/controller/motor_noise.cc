#include "services/controller/motor_noise.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <sstream>
#include <stdexcept>

namespace direx::controller {

namespace {

// Autocorrelations rho_1..rho_p of a stationary AR(p) (Yule-Walker: rho_j = sum_k a_k rho_|j-k|,
// rho_0 = 1), solved as a p x p linear system.
Eigen::VectorXd Autocorrelations(const std::vector<double>& ar) {
  const int p = static_cast<int>(ar.size());
  Eigen::MatrixXd m = Eigen::MatrixXd::Identity(p, p);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(p);
  for (int j = 1; j <= p; ++j) {
    for (int k = 1; k <= p; ++k) {
      const int lag = std::abs(j - k);
      if (lag == 0) {
        b[j - 1] += ar[static_cast<std::size_t>(k - 1)];
      } else {
        m(j - 1, lag - 1) -= ar[static_cast<std::size_t>(k - 1)];
      }
    }
  }
  return m.colPivHouseholderQr().solve(b);
}

}  // namespace

bool IsStationary(const std::vector<double>& ar) {
  // Roots of the characteristic polynomial q^p - a_1 q^(p-1) - ... - a_p inside the unit
  // circle (the reciprocals of the roots of 1 - sum a_k q^k): eigenvalues of the companion matrix.
  const int p = static_cast<int>(ar.size());
  if (p == 0) return true;
  for (double a : ar) {
    if (!std::isfinite(a)) return false;
  }
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(p, p);
  for (int k = 0; k < p; ++k) companion(0, k) = ar[static_cast<std::size_t>(k)];
  for (int k = 1; k < p; ++k) companion(k, k - 1) = 1.0;
  const Eigen::VectorXcd roots = companion.eigenvalues();
  for (Eigen::Index i = 0; i < roots.size(); ++i) {
    if (std::abs(roots[i]) >= 1.0 - 1e-9) return false;
  }
  return true;
}

void MotorNoiseParams::Validate(int num_motors) const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("motor noise: " + what); };
  if (ar.size() > static_cast<std::size_t>(kMaxOrder)) {
    fail("'ar' has " + std::to_string(ar.size()) + " coefficients, at most " +
         std::to_string(kMaxOrder));
  }
  if (!IsStationary(ar)) {
    std::ostringstream out;
    out << "'ar' = [";
    for (std::size_t k = 0; k < ar.size(); ++k) out << (k ? ", " : "") << ar[k];
    out << "] is not a stationary AR process (a root of 1 - sum ar[k] q^(k+1) is on or inside "
           "the unit circle)";
    fail(out.str());
  }
  if (!(innovation_sd >= 0.0 && innovation_sd <= 10.0)) {
    std::ostringstream out;
    out << "parameter 'innovation_sd' = " << innovation_sd << " is out of range [0, 10]";
    fail(out.str());
  }
  if (!mean.empty() && static_cast<int>(mean.size()) != num_motors) {
    fail("'mean' has " + std::to_string(mean.size()) + " values for " + std::to_string(num_motors) +
         " motors (give one per motor, or none)");
  }
  for (std::size_t i = 0; i < mean.size(); ++i) {
    if (!(mean[i] >= -1.0 && mean[i] <= 1.0)) {
      std::ostringstream out;
      out << "'mean[" << i << "]' = " << mean[i] << " is out of range [-1, 1]";
      fail(out.str());
    }
  }
}

double MotorNoiseParams::StationarySd() const {
  if (ar.empty()) return innovation_sd;
  const Eigen::VectorXd rho = Autocorrelations(ar);
  double s = 1.0;
  for (std::size_t k = 0; k < ar.size(); ++k) s -= ar[k] * rho[static_cast<Eigen::Index>(k)];
  return innovation_sd / std::sqrt(s);
}

namespace {
const MotorNoiseParams& Validated(const MotorNoiseParams& p, int num_motors) {
  p.Validate(num_motors);
  return p;
}
}  // namespace

MotorNoise::MotorNoise(const MotorNoiseParams& params, int num_motors)
    : params_(Validated(params, num_motors)),
      history_(
          Eigen::MatrixXd::Zero(num_motors, std::max<int>(1, static_cast<int>(params.ar.size())))),
      mean_(Eigen::VectorXd::Zero(num_motors)),
      rng_(params.seed) {
  for (std::size_t i = 0; i < params_.mean.size(); ++i) {
    mean_[static_cast<Eigen::Index>(i)] = params_.mean[i];
  }
}

void MotorNoise::Next(Eigen::Ref<Eigen::VectorXd> y) {
  // history_ is a ring per channel: column head_ holds z_(t-1), head_ - k holds z_(t-1-k).
  const int p = static_cast<int>(params_.ar.size());
  const int slots = static_cast<int>(history_.cols());
  const int next = (head_ + 1) % slots;
  for (Eigen::Index i = 0; i < y.size(); ++i) {
    double z = params_.innovation_sd * normal_(rng_);
    for (int k = 0; k < p; ++k) {
      const int slot = head_ - k < 0 ? head_ - k + slots : head_ - k;
      z += params_.ar[static_cast<std::size_t>(k)] * history_(i, slot);
    }
    history_(i, next) = z;  // the oldest, z_(t-p), is no longer needed
    y[i] = std::clamp(mean_[i] + z, -1.0, 1.0);
  }
  head_ = next;
}

}  // namespace direx::controller
