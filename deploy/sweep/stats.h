// Statistics of a sweep cell (the runs of one design point, one per seed):
// median, interquartile mean and percentile bootstrap intervals, seeded, as
// recommended for few-seed comparisons (Agarwal et al. 2021, "Deep RL at the
// edge of the statistical precipice": IQM with bootstrap intervals).
#pragma once

#include <cstdint>
#include <vector>

namespace direx::sweep {

// Middle value of `x` (mean of the two middle values for an even count); NaN
// when empty.
double Median(std::vector<double> x);

// Mean of `x` without its lowest and highest floor(n/4) values (the 25 %
// trimmed mean, as scipy.stats.trim_mean(x, 0.25)); NaN when empty.
double InterquartileMean(std::vector<double> x);

struct Interval {
  double low = 0, high = 0;
};

enum class Statistic { kMedian, kInterquartileMean };

// The 95 % percentile bootstrap interval of `statistic` over `x`: `resamples`
// resamples with replacement drawn with std::mt19937_64 seeded by `seed`,
// the 2.5 % and 97.5 % quantiles of their statistic (linear interpolation
// between order statistics). NaN bounds when `x` is empty; [x, x] for one value.
Interval BootstrapInterval(const std::vector<double>& x, Statistic statistic, int resamples,
                           uint64_t seed, double level = 0.95);

// The q-quantile (0..1) of sorted values, interpolated linearly between order
// statistics (type 7 of Hyndman and Fan).
double Quantile(const std::vector<double>& sorted, double q);

}  // namespace direx::sweep
