#include "learner/metrics.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace direx::learner {
namespace {

void CheckPair(const Eigen::MatrixXd& target, const Eigen::MatrixXd& output) {
  if (target.size() == 0) throw std::invalid_argument("target must not be empty");
  if (target.rows() != output.rows() || target.cols() != output.cols())
    throw std::invalid_argument("output must have the same size as target");
}

// Second derivatives of the natural cubic spline through y(0..n-1) at unit spacing.
std::vector<double> SplineSecondDerivatives(const Eigen::RowVectorXd& y) {
  const Eigen::Index n = y.size();
  std::vector<double> m(static_cast<size_t>(n), 0.0);
  if (n < 3) return m;
  // Thomas algorithm on 4 m_i + m_{i-1} + m_{i+1} = 6 (y_{i+1} - 2 y_i + y_{i-1}).
  std::vector<double> c(static_cast<size_t>(n), 0.0), d(static_cast<size_t>(n), 0.0);
  for (Eigen::Index i = 1; i < n - 1; ++i) {
    const double rhs = 6.0 * (y(i + 1) - 2.0 * y(i) + y(i - 1));
    const double denom = 4.0 - (i > 1 ? c[static_cast<size_t>(i - 1)] : 0.0);
    c[static_cast<size_t>(i)] = 1.0 / denom;
    d[static_cast<size_t>(i)] = (rhs - (i > 1 ? d[static_cast<size_t>(i - 1)] : 0.0)) / denom;
  }
  for (Eigen::Index i = n - 2; i >= 1; --i)
    m[static_cast<size_t>(i)] =
        d[static_cast<size_t>(i)] - c[static_cast<size_t>(i)] * m[static_cast<size_t>(i + 1)];
  return m;
}

double SplineAt(const Eigen::RowVectorXd& y, const std::vector<double>& m, double t) {
  const Eigen::Index n = y.size();
  Eigen::Index i = static_cast<Eigen::Index>(std::floor(t));
  if (i >= n - 1) i = n - 2;
  if (i < 0) i = 0;
  const double u = t - static_cast<double>(i);
  const double a = 1.0 - u;
  const auto mi = m[static_cast<size_t>(i)], mj = m[static_cast<size_t>(i + 1)];
  return a * y(i) + u * y(i + 1) + ((a * a * a - a) * mi + (u * u * u - u) * mj) / 6.0;
}

}  // namespace

double Nrmse(const Eigen::MatrixXd& target, const Eigen::MatrixXd& output) {
  CheckPair(target, output);
  double sum = 0.0;
  for (Eigen::Index r = 0; r < target.rows(); ++r) {
    const double mean = target.row(r).mean();
    const double var = (target.row(r).array() - mean).square().mean();
    const double mse = (target.row(r) - output.row(r)).array().square().mean();
    sum += std::sqrt(mse / var);
  }
  return sum / static_cast<double>(target.rows());
}

double NrmseJaeger(const Eigen::MatrixXd& target, const Eigen::MatrixXd& output) {
  CheckPair(target, output);
  if (target.cols() < 2) throw std::invalid_argument("target must have at least 2 samples");
  double sum = 0.0;
  const double n1 = static_cast<double>(target.cols() - 1);
  for (Eigen::Index r = 0; r < target.rows(); ++r) {
    const double vt = (target.row(r).array() - target.row(r).mean()).square().sum() / n1;
    const double vo = (output.row(r).array() - output.row(r).mean()).square().sum() / n1;
    const double mse = (target.row(r) - output.row(r)).array().square().mean();
    sum += std::sqrt(mse / (0.5 * (vt + vo)));
  }
  return sum / static_cast<double>(target.rows());
}

PhaseAlignment PhaseAlignedNrmse(const Eigen::RowVectorXd& templ, const Eigen::RowVectorXd& output,
                                 int oversample) {
  if (templ.size() < 2) throw std::invalid_argument("template must have at least 2 samples");
  if (oversample < 1) throw std::invalid_argument("oversample must be >= 1");
  const Eigen::Index len = templ.size();
  if (output.size() < len + 1)
    throw std::invalid_argument("output must be longer than the template");
  const std::vector<double> m = SplineSecondDerivatives(output);
  // Shifts s with s + len - 1 < output.size() - 1: the last sample never starts or ends a fit.
  const double max_shift = static_cast<double>(output.size() - 1 - len);
  const long steps = static_cast<long>(std::floor(max_shift * oversample));
  double best = std::numeric_limits<double>::infinity();
  double best_shift = 0.0;
  for (long k = 0; k <= steps; ++k) {
    const double s = static_cast<double>(k) / oversample;
    double err = 0.0;
    for (Eigen::Index i = 0; i < len && err < best; ++i) {
      const double e = templ(i) - SplineAt(output, m, s + static_cast<double>(i));
      err += e * e;
    }
    if (err < best) {
      best = err;
      best_shift = s;
    }
  }
  Eigen::RowVectorXd aligned(len);
  for (Eigen::Index i = 0; i < len; ++i)
    aligned(i) = SplineAt(output, m, best_shift + static_cast<double>(i));
  return {Nrmse(templ, aligned), best_shift};
}

int ValidSteps(const Eigen::MatrixXd& target, const Eigen::MatrixXd& output, double threshold) {
  CheckPair(target, output);
  int valid = static_cast<int>(target.cols());
  for (Eigen::Index r = 0; r < target.rows(); ++r) {
    const double mean = target.row(r).mean();
    const double sd = std::sqrt((target.row(r).array() - mean).square().mean());
    int t = 0;
    while (t < target.cols() && std::abs(target(r, t) - output(r, t)) < threshold * sd) ++t;
    valid = std::min(valid, t);
  }
  return valid;
}

double MeanPeriod(const Eigen::RowVectorXd& signal) {
  const double mean = signal.mean();
  double first = -1.0, last = -1.0;
  int crossings = 0;
  for (Eigen::Index t = 1; t < signal.size(); ++t) {
    const double a = signal(t - 1) - mean, b = signal(t) - mean;
    if (a < 0 && b >= 0) {
      const double at = static_cast<double>(t - 1) + a / (a - b);
      if (crossings == 0) first = at;
      last = at;
      ++crossings;
    }
  }
  if (crossings < 2) return 0.0;
  return (last - first) / (crossings - 1);
}

}  // namespace direx::learner
