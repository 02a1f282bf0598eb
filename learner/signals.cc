#include "learner/signals.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

namespace direx::learner {

Eigen::RowVectorXd Sine(int length, double period, double phase) {
  if (length < 0) throw std::invalid_argument("length must be >= 0");
  if (!(period > 0)) throw std::invalid_argument("period must be > 0");
  Eigen::RowVectorXd s(length);
  for (int n = 0; n < length; ++n) s(n) = std::sin(2.0 * M_PI * n / period + phase);
  return s;
}

Eigen::RowVectorXd MackeyGlass(int length, std::uint64_t seed, const MackeyGlassParams& p) {
  if (length < 0) throw std::invalid_argument("length must be >= 0");
  if (!(p.dt > 0)) throw std::invalid_argument("dt must be > 0");
  const double lag_steps = p.tau / p.dt;
  const long lag = std::lround(lag_steps);
  if (lag < 1 || std::abs(lag_steps - static_cast<double>(lag)) > 1e-9)
    throw std::invalid_argument("tau must be a positive integer multiple of dt");
  if (p.subsample < 1) throw std::invalid_argument("subsample must be >= 1");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const long total = static_cast<long>(length + p.discard) * p.subsample;
  std::vector<double> x(static_cast<size_t>(lag + total + 1));
  for (long i = 0; i <= lag; ++i) x[static_cast<size_t>(i)] = 1.2 + 0.2 * u(rng);
  auto f = [&p](double xt, double xd) {
    return p.beta * xd / (1.0 + std::pow(xd, p.n)) - p.gamma * xt;
  };
  for (long i = lag; i < lag + total; ++i) {
    const double xd0 = x[static_cast<size_t>(i - lag)];
    const double xd1 = x[static_cast<size_t>(i - lag + 1)];
    const double xdh = 0.5 * (xd0 + xd1);
    const double xi = x[static_cast<size_t>(i)];
    const double k1 = f(xi, xd0);
    const double k2 = f(xi + 0.5 * p.dt * k1, xdh);
    const double k3 = f(xi + 0.5 * p.dt * k2, xdh);
    const double k4 = f(xi + p.dt * k3, xd1);
    x[static_cast<size_t>(i + 1)] = xi + p.dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  Eigen::RowVectorXd out(length);
  for (int n = 0; n < length; ++n) {
    const double v = x[static_cast<size_t>(lag + static_cast<long>(n + p.discard) * p.subsample)];
    out(n) = p.squash ? std::tanh(v - 1.0) : v;
  }
  return out;
}

Eigen::RowVectorXd SineMackeyGlassSum(int length, std::uint64_t seed) {
  return 0.5 * Sine(length, kHighFrequencyPeriod) + MackeyGlass(length, seed);
}

Eigen::RowVectorXd Periodic5(int length, std::uint64_t seed, bool noisy) {
  if (length < 0) throw std::invalid_argument("length must be >= 0");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::VectorXd v(5);
  for (int i = 0; i < 5; ++i) v(i) = u(rng);
  if (noisy)
    for (int i = 0; i < 5; ++i) v(i) += 0.5 * g(rng);
  const double lo = v.minCoeff(), hi = v.maxCoeff();
  v = ((v.array() - lo) / (hi - lo) * 1.8 - 0.9).matrix();
  Eigen::RowVectorXd out(length);
  for (int n = 0; n < length; ++n) out(n) = v(n % 5);
  return out;
}

}  // namespace direx::learner
