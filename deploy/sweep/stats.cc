#include "deploy/sweep/stats.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace direx::sweep {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Of(Statistic statistic, std::vector<double> x) {
  return statistic == Statistic::kMedian ? Median(std::move(x)) : InterquartileMean(std::move(x));
}

}  // namespace

double Median(std::vector<double> x) {
  if (x.empty()) return kNaN;
  std::sort(x.begin(), x.end());
  const size_t n = x.size();
  return n % 2 == 1 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

double InterquartileMean(std::vector<double> x) {
  if (x.empty()) return kNaN;
  std::sort(x.begin(), x.end());
  const size_t cut = x.size() / 4;
  double sum = 0;
  for (size_t i = cut; i < x.size() - cut; ++i) sum += x[i];
  return sum / static_cast<double>(x.size() - 2 * cut);
}

double Quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return kNaN;
  const double h = q * static_cast<double>(sorted.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(h));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (h - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

Interval BootstrapInterval(const std::vector<double>& x, Statistic statistic, int resamples,
                           uint64_t seed, double level) {
  if (x.empty()) return {kNaN, kNaN};
  std::mt19937_64 rng(seed);
  const uint64_t n = x.size();
  std::vector<double> stats, sample(x.size());
  stats.reserve(static_cast<size_t>(std::max(resamples, 1)));
  for (int b = 0; b < std::max(resamples, 1); ++b) {
    // A 64-bit draw modulo n: the same on every platform (unlike
    // std::uniform_int_distribution), with a bias below n / 2^64.
    for (double& s : sample) s = x[static_cast<size_t>(rng() % n)];
    stats.push_back(Of(statistic, sample));
  }
  std::sort(stats.begin(), stats.end());
  const double tail = (1 - level) / 2;
  return {Quantile(stats, tail), Quantile(stats, 1 - tail)};
}

}  // namespace direx::sweep
