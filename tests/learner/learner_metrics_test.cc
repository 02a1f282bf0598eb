#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "learner/metrics.h"
#include "learner/signals.h"

namespace direx::learner {
namespace {

TEST(Metrics, NrmseOfTheMeanIsOneAndOfAShiftedCopyAboutSqrt2) {
  const Eigen::RowVectorXd s = Sine(1000, 20.0);
  EXPECT_NEAR(Nrmse(s, Eigen::RowVectorXd::Constant(1000, s.mean())), 1.0, 1e-12);
  EXPECT_NEAR(Nrmse(s, -s), 2.0, 1e-9);
  EXPECT_NEAR(Nrmse(s, Sine(1000, 20.0, M_PI / 2)), std::sqrt(2.0), 1e-3);
  EXPECT_EQ(Nrmse(s, s), 0.0);
}

TEST(Metrics, NrmseIsPerDimensionAveraged) {
  Eigen::MatrixXd t(2, 4), y(2, 4);
  t << 1, -1, 1, -1, 10, -10, 10, -10;
  y = t;
  y(0, 0) += 1.0;  // error only in row 0: rmse 0.5, std 1
  EXPECT_NEAR(Nrmse(t, y), 0.25, 1e-12);
}

TEST(Metrics, JaegerFormDiffers) {
  const Eigen::RowVectorXd s = Sine(500, 20.0);
  const Eigen::RowVectorXd y = 0.5 * s;
  EXPECT_NEAR(Nrmse(s, y), 0.5, 1e-9);
  EXPECT_LT(NrmseJaeger(s, y), Nrmse(s, y) * 1.3);
  EXPECT_GT(NrmseJaeger(s, y), Nrmse(s, y));
}

TEST(Metrics, PhaseAlignmentRecoversASubSampleShift) {
  const Eigen::RowVectorXd templ = Sine(40, 8.8342522);
  const Eigen::RowVectorXd out = Sine(200, 8.8342522, -2 * M_PI * 13.35 / 8.8342522);
  const PhaseAlignment a = PhaseAlignedNrmse(templ, out);
  EXPECT_LT(a.nrmse, 1e-3);
  EXPECT_NEAR(std::fmod(a.shift, 8.8342522), std::fmod(13.35, 8.8342522), 0.051);
}

TEST(Metrics, PhaseAlignedPeriod5IsNotInflatedByTheEdge) {
  const Eigen::RowVectorXd p = Periodic5(200, 4, false);
  EXPECT_LT(PhaseAlignedNrmse(p.head(20), p.tail(100)).nrmse, 1e-12);
}

TEST(Metrics, ValidStepsAndPeriod) {
  const Eigen::RowVectorXd s = Sine(100, 10.0);
  Eigen::RowVectorXd y = s;
  y.tail(40).array() += 1.0;
  EXPECT_EQ(ValidSteps(s, y, 0.4), 60);
  EXPECT_NEAR(MeanPeriod(Sine(1000, 9.3)), 9.3, 1e-3);
}

TEST(Metrics, BadInputNamesTheParameter) {
  try {
    Nrmse(Eigen::MatrixXd(1, 3), Eigen::MatrixXd(1, 4));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("output"), std::string::npos);
  }
  EXPECT_THROW(Nrmse(Eigen::MatrixXd(0, 0), Eigen::MatrixXd(0, 0)), std::invalid_argument);
  EXPECT_THROW(PhaseAlignedNrmse(Sine(30, 9.0), Sine(20, 9.0)), std::invalid_argument);
}

TEST(Signals, MackeyGlassHasTheSquashedRangeAndDependsOnTheSeed) {
  const Eigen::RowVectorXd a = MackeyGlass(3000, 1), b = MackeyGlass(3000, 2);
  EXPECT_GT(a.minCoeff(), -0.6);
  EXPECT_LT(a.minCoeff(), -0.4);
  EXPECT_GT(a.maxCoeff(), 0.25);
  EXPECT_LT(a.maxCoeff(), 0.35);
  EXPECT_NE(a, b);
  EXPECT_EQ(a, MackeyGlass(3000, 1));
  MackeyGlassParams bad;
  bad.dt = 0.3;
  EXPECT_THROW(MackeyGlass(10, 1, bad), std::invalid_argument);
}

}  // namespace
}  // namespace direx::learner
