#include "services/controller/motor_noise.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace direx::controller {
namespace {

using ::testing::HasSubstr;

struct Moments {
  double mean = 0, sd = 0, rho1 = 0, rho2 = 0;
};

Moments Measure(MotorNoise& noise, int channel, int steps) {
  const int m = 2;
  Eigen::VectorXd y(m);
  std::vector<double> v(static_cast<std::size_t>(steps));
  for (int t = 0; t < steps; ++t) {
    noise.Next(y);
    v[static_cast<std::size_t>(t)] = y[channel];
  }
  Moments r;
  for (double x : v) r.mean += x;
  r.mean /= steps;
  double c0 = 0, c1 = 0, c2 = 0;
  for (int t = 0; t < steps; ++t) {
    const double a = v[static_cast<std::size_t>(t)] - r.mean;
    c0 += a * a;
    if (t >= 1) c1 += a * (v[static_cast<std::size_t>(t - 1)] - r.mean);
    if (t >= 2) c2 += a * (v[static_cast<std::size_t>(t - 2)] - r.mean);
  }
  r.sd = std::sqrt(c0 / steps);
  r.rho1 = c1 / c0;
  r.rho2 = c2 / c0;
  return r;
}

// An oscillatory AR(2) (complex roots, a spectral peak): the samples have the Yule-Walker
// autocorrelations rho1 = a1 / (1 - a2), rho2 = a1 rho1 + a2, the stationary s.d. and the
// channel's mean.
TEST(MotorNoise, Ar2HasItsAutocorrelationsAndSd) {
  MotorNoiseParams p;
  p.ar = {1.8, -0.9};
  p.innovation_sd = 0.01;
  p.mean = {0.2, -0.1};
  p.seed = 3;
  MotorNoise noise(p, 2);
  const Moments got = Measure(noise, 0, 400000);
  const double rho1 = 1.8 / (1 + 0.9);
  const double rho2 = 1.8 * rho1 - 0.9;
  EXPECT_NEAR(got.rho1, rho1, 0.005);
  EXPECT_NEAR(got.rho2, rho2, 0.01);
  // Closed form for AR(2): var = (1 - a2) s^2 / ((1 + a2)((1 - a2)^2 - a1^2)).
  const double var = (1 + 0.9) * 1e-4 / ((1 - 0.9) * ((1 + 0.9) * (1 + 0.9) - 1.8 * 1.8));
  EXPECT_NEAR(p.StationarySd(), std::sqrt(var), 1e-9);
  EXPECT_NEAR(got.sd, std::sqrt(var), 0.05 * std::sqrt(var));
  EXPECT_NEAR(got.mean, 0.2, 0.02);
}

// A long order (the fits are of order 300): z_t = 0.5 z_(t-300) + e_t has autocorrelation
// 0.5 at lag 300 and none at lag 1, so the ring of the last 300 values is indexed right.
TEST(MotorNoise, LongOrderReachesItsLastLag) {
  MotorNoiseParams p;
  p.ar.assign(300, 0.0);
  p.ar.back() = 0.5;
  p.innovation_sd = 0.1;
  p.seed = 11;
  MotorNoise noise(p, 1);
  const int kSteps = 300000;
  std::vector<double> v(kSteps);
  Eigen::VectorXd y(1);
  for (int t = 0; t < kSteps; ++t) {
    noise.Next(y);
    v[static_cast<std::size_t>(t)] = y[0];
  }
  auto acf = [&](int lag) {
    double c0 = 0, c = 0;
    for (int t = 0; t < kSteps; ++t)
      c0 += v[static_cast<std::size_t>(t)] * v[static_cast<std::size_t>(t)];
    for (int t = lag; t < kSteps; ++t) {
      c += v[static_cast<std::size_t>(t)] * v[static_cast<std::size_t>(t - lag)];
    }
    return c / c0;
  };
  EXPECT_NEAR(acf(300), 0.5, 0.02);
  EXPECT_NEAR(acf(299), 0.0, 0.02);
  EXPECT_NEAR(acf(1), 0.0, 0.02);
  EXPECT_NEAR(p.StationarySd(), 0.1 / std::sqrt(1 - 0.25), 1e-9);
}

TEST(MotorNoise, WhiteWithoutCoefficients) {
  MotorNoiseParams p;
  p.innovation_sd = 0.3;
  p.seed = 5;
  MotorNoise noise(p, 2);
  const Moments got = Measure(noise, 1, 200000);
  EXPECT_NEAR(got.sd, 0.3, 0.006);
  EXPECT_NEAR(got.rho1, 0.0, 0.01);
  EXPECT_NEAR(got.mean, 0.0, 0.005);
  EXPECT_DOUBLE_EQ(p.StationarySd(), 0.3);
}

TEST(MotorNoise, ClampedToTheMotorRange) {
  MotorNoiseParams p;
  p.innovation_sd = 5.0;
  MotorNoise noise(p, 3);
  Eigen::VectorXd y(3);
  bool hit = false;
  for (int t = 0; t < 1000; ++t) {
    noise.Next(y);
    EXPECT_LE(y.cwiseAbs().maxCoeff(), 1.0);
    hit = hit || y.cwiseAbs().maxCoeff() == 1.0;
  }
  EXPECT_TRUE(hit);
}

TEST(MotorNoise, SeededAndReproducible) {
  MotorNoiseParams p;
  p.ar = {0.9};
  p.innovation_sd = 0.1;
  p.seed = 7;
  MotorNoise a(p, 3), b(p, 3);
  Eigen::VectorXd ya(3), yb(3);
  for (int t = 0; t < 50; ++t) {
    a.Next(ya);
    b.Next(yb);
  }
  EXPECT_EQ(ya, yb);
  p.seed = 8;
  MotorNoise c(p, 3);
  Eigen::VectorXd yc(3);
  for (int t = 0; t < 50; ++t) c.Next(yc);
  EXPECT_NE(ya, yc);
}

TEST(MotorNoise, RefusesBadParameters) {
  MotorNoiseParams p;
  p.innovation_sd = 0.1;
  p.ar = {1.0};  // a unit root
  EXPECT_THAT([&] { MotorNoise(p, 2); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("not a stationary")));
  p.ar = {0.5, 0.6};  // a1 + a2 > 1
  EXPECT_FALSE(IsStationary(p.ar));
  p.ar = {1.8, -0.9};
  EXPECT_TRUE(IsStationary(p.ar));
  p.ar.assign(MotorNoiseParams::kMaxOrder + 1, 0.0);
  EXPECT_THAT([&] { MotorNoise(p, 2); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("at most 1024")));
  p.ar = {};
  p.mean = {0.1};
  EXPECT_THAT([&] { MotorNoise(p, 2); }, ::testing::ThrowsMessage<std::invalid_argument>(
                                             HasSubstr("'mean' has 1 values for 2")));
  p.mean = {0.1, 1.5};
  EXPECT_THAT([&] { MotorNoise(p, 2); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("mean[1]")));
  p.mean = {};
  p.innovation_sd = std::nan("");
  EXPECT_THAT([&] { MotorNoise(p, 2); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("innovation_sd")));
}

}  // namespace
}  // namespace direx::controller
