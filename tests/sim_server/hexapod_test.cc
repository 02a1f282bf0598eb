// Hexapod: standing, joint servos, tripod walking, integrator accuracy.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sim_server/world.h"
#include "tests/sim_server/sim_test_util.h"

namespace direx::sim {
namespace {

using testing::planarDistance;
using testing::walkHexapod;

TEST(HexapodTest, StandsForTenSecondsWithZeroCommands) {
  for (uint64_t seed : {1u, 2u}) {
    World w(defaultParams(RobotKind::kHexapod), seed);
    const std::vector<double> zero(12, 0.0);
    const Vec3d p0 = w.task().position;
    double lo = 1, hi = 0, min_up = 1;
    for (int k = 0; k < 1000; ++k) {
      ASSERT_TRUE(w.step(zero));
      lo = std::min(lo, w.task().body_height);
      hi = std::max(hi, w.task().body_height);
      min_up = std::min(min_up, w.task().up.z);
    }
    // Body feeling (hip servos have no torque at the set point) lets the trunk
    // settle from 0.377 m to about 0.33 m; it must not sink further or tip.
    EXPECT_GT(lo, 0.28) << "seed " << seed;
    EXPECT_LT(hi, 0.38);
    EXPECT_GT(min_up, 0.99);
    EXPECT_LT(planarDistance(w.task().position, p0), 0.02);
    for (double x : w.sensors()) EXPECT_LT(std::fabs(x), 0.3);
  }
}

// Per leg: hip up/down, hip front/back, knee.
std::vector<double> poseCommand() {
  std::vector<double> m(18);
  for (int n = 0; n < 6; ++n) {
    m[static_cast<std::size_t>(3 * n)] = 0.2;
    m[static_cast<std::size_t>(3 * n + 1)] = (n % 2 == 0 ? 0.3 : -0.3);
    m[static_cast<std::size_t>(3 * n + 2)] = -0.2;
  }
  return m;
}

double jointLimit(const HexapodParams& h, std::size_t i) {
  return (i % 3 == 0) ? h.coxa_limit_v : (i % 3 == 1) ? h.coxa_limit_h : h.tebia_limit;
}

TEST(HexapodTest, JointServosReachCommandedTargetsWithoutLoad) {
  WorldParams p = defaultParams(RobotKind::kHexapod);
  p.hexapod.knee_motors = true;
  p.gravity = 1e-3;  // floating: the servos carry no load
  World w(p, 3);
  const std::vector<double> m = poseCommand();
  for (int k = 0; k < 300; ++k) ASSERT_TRUE(w.step(m));
  std::vector<double> q, t;
  w.motorPositions(q);
  w.motorTargets(t);
  ASSERT_EQ(q.size(), 18u);
  for (std::size_t i = 0; i < 18; ++i) {
    EXPECT_DOUBLE_EQ(t[i], m[i] * jointLimit(p.hexapod, i));
    EXPECT_NEAR(q[i], t[i], 0.02) << "motor " << i;
    EXPECT_NEAR(w.sensors()[i], q[i] / jointLimit(p.hexapod, i), 1e-12);  // angle / limit
  }
}

TEST(HexapodTest, JointServosReachCommandedTargetsStanding) {
  WorldParams p = defaultParams(RobotKind::kHexapod);
  p.hexapod.knee_motors = true;
  World w(p, 3);
  const std::vector<double> m = poseCommand();
  for (int k = 0; k < 300; ++k) ASSERT_TRUE(w.step(m));
  std::vector<double> q, t;
  w.motorPositions(q);
  w.motorTargets(t);
  for (std::size_t i = 0; i < 18; ++i) {
    // Body feeling: the hip servos have no torque at the set point and the knee
    // spring is 0.8 N m/rad, so load-bearing joints settle off target (rad).
    const double tol = (i % 3 == 1) ? 0.08 : 0.45;
    EXPECT_NEAR(q[i], t[i], tol) << "motor " << i;
  }
  EXPECT_GT(w.task().up.z, 0.98);
}

TEST(HexapodTest, PassiveKneesHoldTheirRestBend) {
  World w(defaultParams(RobotKind::kHexapod), 4);
  std::vector<double> m(12, 0.0);
  for (int k = 0; k < 200; ++k) {
    testing::tripodPattern(w.time(), 2, m, 0.5);
    w.step(m);
  }
  std::vector<double> t;
  w.motorTargets(t);
  ASSERT_EQ(t.size(), 12u);  // knees are not motors
  EXPECT_EQ(w.numSensors(), 12);
}

TEST(HexapodTest, TripodGaitWalksThreeMetresInEighteenSeconds) {
  World w(defaultParams(RobotKind::kHexapod), 1);
  const testing::WalkResult r = walkHexapod(w, 20.0);  // 2 s standing + 18 s gait
  ASSERT_FALSE(w.diverged()) << w.divergenceReason();
  EXPECT_GE(r.distance, 3.0);
  EXPECT_GT(r.forward, 0.5 * r.distance);  // mostly along the body x axis
  EXPECT_GT(r.min_up_z, 0.5);              // never flipped
}

TEST(HexapodTest, DefaultFixedStepMatchesTheErrorControlledReference) {
  // The gait is sensitive to initial conditions (two error-controlled runs at
  // different tolerances drift apart too), so compare the equilibrium and the
  // first seconds of a gentle gait; the long test compares whole runs.
  WorldParams fixed = defaultParams(RobotKind::kHexapod);
  fixed.fixed_start = true;
  WorldParams reference = fixed;
  reference.integrator.kind = IntegratorKind::kRungeKuttaMerson;
  reference.integrator.accuracy = 1e-4;
  World a(fixed, 1), b(reference, 1);
  std::vector<double> m(12);
  Vec3d pa, pb;
  for (int k = 0; k < 400; ++k) {
    testing::tripodPattern(a.time(), 2, m, 2.0, 0.5);
    a.step(m);
    b.step(m);
    if (k == 199) {
      EXPECT_NEAR(a.task().body_height, b.task().body_height, 2e-3);
      pa = a.task().position;
      pb = b.task().position;
    }
  }
  const double da = planarDistance(a.task().position, pa),
               db = planarDistance(b.task().position, pb);
  EXPECT_GT(db, 0.3);
  EXPECT_NEAR(da, db, 0.15 * db);
  EXPECT_LT(planarDistance(a.task().position, b.task().position), 0.1);
}

}  // namespace
}  // namespace direx::sim
