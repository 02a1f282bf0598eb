// Summary statistics of a sweep cell: median, interquartile mean, seeded
// percentile bootstrap intervals.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "deploy/sweep/stats.h"

namespace direx::sweep {
namespace {

TEST(SweepStats, MedianOfOddAndEvenCounts) {
  EXPECT_DOUBLE_EQ(Median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(Median({7}), 7);
  EXPECT_TRUE(std::isnan(Median({})));
}

TEST(SweepStats, InterquartileMeanDropsTheOuterQuarters) {
  // n = 8: two off each end; the mean of 3, 4, 5, 6.
  EXPECT_DOUBLE_EQ(InterquartileMean({100, 1, 2, 3, 4, 5, 6, -50}), 3.5);
  // n = 10: floor(10 / 4) = 2 off each end, as scipy.stats.trim_mean(x, 0.25).
  EXPECT_DOUBLE_EQ(InterquartileMean({1, 2, 3, 4, 5, 6, 7, 8, 9, 1000}), 5.5);
  // n < 4: nothing dropped.
  EXPECT_DOUBLE_EQ(InterquartileMean({1, 2, 6}), 3);
  EXPECT_TRUE(std::isnan(InterquartileMean({})));
}

TEST(SweepStats, QuantileInterpolatesBetweenOrderStatistics) {
  const std::vector<double> x{0, 10, 20, 30};
  EXPECT_DOUBLE_EQ(Quantile(x, 0), 0);
  EXPECT_DOUBLE_EQ(Quantile(x, 1), 30);
  EXPECT_DOUBLE_EQ(Quantile(x, 0.5), 15);
  EXPECT_DOUBLE_EQ(Quantile(x, 0.25), 7.5);
}

TEST(SweepStats, BootstrapIsSeededAndHoldsTheStatistic) {
  std::vector<double> x;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(5, 1);
  for (int i = 0; i < 40; ++i) x.push_back(normal(rng));
  const Interval a = BootstrapInterval(x, Statistic::kMedian, 2000, 11);
  const Interval b = BootstrapInterval(x, Statistic::kMedian, 2000, 11);
  EXPECT_EQ(a.low, b.low);
  EXPECT_EQ(a.high, b.high);
  // Another seed, other resamples (the median's bootstrap quantiles fall on
  // order statistics and may well coincide; the IQM's do not).
  EXPECT_NE(BootstrapInterval(x, Statistic::kInterquartileMean, 2000, 11).low,
            BootstrapInterval(x, Statistic::kInterquartileMean, 2000, 12).low);
  EXPECT_LT(a.low, Median(x));
  EXPECT_GT(a.high, Median(x));
  // 40 draws of N(5, 1): the median's standard error is about 0.2, so the
  // 95 % interval is about 0.8 wide and holds 5.
  EXPECT_GT(a.high - a.low, 0.3);
  EXPECT_LT(a.high - a.low, 1.6);
  EXPECT_LT(a.low, 5);
  EXPECT_GT(a.high, 5);
  const Interval iqm = BootstrapInterval(x, Statistic::kInterquartileMean, 2000, 11);
  EXPECT_LT(iqm.low, InterquartileMean(x));
  EXPECT_GT(iqm.high, InterquartileMean(x));
}

TEST(SweepStats, BootstrapOfOneValueIsThatValue) {
  const Interval one = BootstrapInterval({2.5}, Statistic::kMedian, 100, 1);
  EXPECT_EQ(one.low, 2.5);
  EXPECT_EQ(one.high, 2.5);
  EXPECT_TRUE(std::isnan(BootstrapInterval({}, Statistic::kMedian, 100, 1).low));
}

// The interval covers the true median in about 95 % of samples.
TEST(SweepStats, BootstrapIntervalCoversAboutNinetyFivePercent) {
  std::mt19937_64 rng(5);
  std::exponential_distribution<double> exponential(1.0);
  const double true_median = std::log(2.0);
  int covered = 0;
  const int trials = 300;
  for (int t = 0; t < trials; ++t) {
    std::vector<double> x;
    for (int i = 0; i < 30; ++i) x.push_back(exponential(rng));
    const Interval ci = BootstrapInterval(x, Statistic::kMedian, 500, static_cast<uint64_t>(t));
    covered += ci.low <= true_median && true_median <= ci.high ? 1 : 0;
  }
  // Binomial(300, 0.95) lies in [270, 297] with probability > 0.999; the
  // percentile bootstrap of a median runs a little under nominal at n = 30.
  EXPECT_GE(covered, 255);
  EXPECT_LE(covered, 297);
}

}  // namespace
}  // namespace direx::sweep
