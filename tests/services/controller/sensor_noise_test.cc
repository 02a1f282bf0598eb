#include "services/controller/sensor_noise.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace direx::controller {
namespace {

using ::testing::HasSubstr;

// Colored uniform noise: s.d. σ/sqrt(3(2−τ)) and lag-1 autocorrelation 1 − τ (spec §2).
TEST(SensorNoise, ColoredUniformStatistics) {
  SensorNoiseParams p;
  p.strength = 0.1;
  p.tau = 0.25;
  p.seed = 4;
  SensorNoise noise(p, 1);
  const int kSteps = 200000;
  double sum = 0, sum2 = 0, lag = 0, prev = 0;
  for (int t = 0; t < kSteps; ++t) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(1);
    noise.Apply(x);
    sum += x[0];
    sum2 += x[0] * x[0];
    lag += x[0] * prev;
    prev = x[0];
  }
  const double mean = sum / kSteps;
  const double var = sum2 / kSteps - mean * mean;
  const double expected_sd = 0.1 / std::sqrt(3 * (2 - 0.25));
  EXPECT_NEAR(std::sqrt(var), expected_sd, 0.02 * expected_sd);
  EXPECT_NEAR(lag / kSteps / var, 1 - 0.25, 0.01);
  EXPECT_NEAR(mean, 0.0, 0.005);
}

TEST(SensorNoise, SeededAndReproducible) {
  SensorNoiseParams p;
  p.seed = 9;
  SensorNoise a(p, 3), b(p, 3);
  Eigen::VectorXd xa = Eigen::VectorXd::Zero(3), xb = xa;
  for (int t = 0; t < 100; ++t) {
    a.Apply(xa);
    b.Apply(xb);
  }
  EXPECT_EQ(xa, xb);
  p.seed = 10;
  SensorNoise c(p, 3);
  Eigen::VectorXd xc = Eigen::VectorXd::Zero(3);
  for (int t = 0; t < 100; ++t) c.Apply(xc);
  EXPECT_NE(xa, xc);
}

TEST(SensorNoise, OffMeansOff) {
  SensorNoiseParams p;
  p.strength = 0.0;
  SensorNoise noise(p, 2);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(2, 0.3);
  noise.Apply(x);
  EXPECT_EQ(x, Eigen::VectorXd::Constant(2, 0.3));
}

TEST(SensorNoise, ValidationNamesParameter) {
  SensorNoiseParams p;
  p.tau = 0.0;
  EXPECT_THROW(
      {
        try {
          SensorNoise n(p, 2);
        } catch (const std::invalid_argument& e) {
          EXPECT_THAT(e.what(), HasSubstr("'tau'"));
          throw;
        }
      },
      std::invalid_argument);
  p.tau = 0.1;
  p.strength = -1;
  try {
    SensorNoise n(p, 2);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("'strength'"));
  }
}

}  // namespace
}  // namespace direx::controller
