// Sphererobot3Masses: rest, sensors, rolling, servo tracking, integrator accuracy.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sim_server/world.h"
#include "tests/sim_server/sim_test_util.h"

namespace direx::sim {
namespace {

using testing::planarDistance;
using testing::rollSphere;

TEST(SphereTest, AtRestStaysAtRestUnderZeroCommands) {
  for (uint64_t seed : {1u, 2u, 3u}) {  // random start orientations
    World w(defaultParams(RobotKind::kSphere), seed);
    const std::vector<double> zero(3, 0.0);
    for (int k = 0; k < 50; ++k) w.step(zero);  // settle the contact
    const Vec3d p0 = w.task().position;
    const std::vector<double> x0 = w.sensors();
    for (int k = 0; k < 500; ++k) w.step(zero);
    EXPECT_LT(planarDistance(w.task().position, p0), 1e-3) << "seed " << seed;
    const Vec3d& v = w.task().velocity;
    EXPECT_LT(std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z), 1e-3);
    for (std::size_t i = 0; i < x0.size(); ++i) EXPECT_NEAR(w.sensors()[i], x0[i], 1e-3);
    EXPECT_NEAR(w.task().body_height, 0.5, 0.01);
  }
}

TEST(SphereTest, OrientationSensorsAreRowTwoOfTheBodyRotation) {
  World w(defaultParams(RobotKind::kSphere), 9);
  std::vector<double> m(3);
  std::vector<Pose> poses;
  for (int k = 0; k < 150; ++k) {
    testing::spherePattern(w.time(), m);
    w.step(m);
  }
  w.poses(poses);
  const Quatd& q = poses[0].q;
  // Row 2 of R_GB from the quaternion [w, x, y, z].
  EXPECT_NEAR(w.sensors()[0], 2 * (q.x * q.z - q.w * q.y), 1e-12);
  EXPECT_NEAR(w.sensors()[1], 2 * (q.y * q.z + q.w * q.x), 1e-12);
  EXPECT_NEAR(w.sensors()[2], 1 - 2 * (q.x * q.x + q.y * q.y), 1e-12);
}

TEST(SphereTest, PeriodicSliderPatternRollsTwentyMetresInTwentySecondsFromUpright) {
  // From upright the pattern phase-locks (24.6 m); from random starts the passive
  // servos often settle on a slow unlocked mode instead (seed 4: 8.3 m; the old
  // PID rolled 20.8-31.0 m from any start, docs/results/sim.md).
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.fixed_start = true;
  World w(p, 4);
  EXPECT_GE(rollSphere(w, 20.0), 20.0);
  EXPECT_FALSE(w.diverged());
  EXPECT_EQ(w.tick(), 2000u);
  World random_start(defaultParams(RobotKind::kSphere), 4);
  EXPECT_GE(rollSphere(random_start, 20.0), 5.0);
}

TEST(SphereTest, SliderServosHoldTheirTargetsLessTheGravitySag) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.sphere.motor_sensors = true;
  p.sphere.angular_velocity_sensors = true;
  World w(p, 2);
  const std::vector<double> m{0.5, -0.5, 0.25};
  for (int k = 0; k < 6000; ++k) w.step(m);  // the rocking has decayed to ~1 cm/s
  std::vector<double> q, t;
  w.motorPositions(q);
  w.motorTargets(t);
  const double travel = p.sphere.pendular_range * p.sphere.diameter;
  // A passive spring (KP = 100 N/m, no integral) holds a slider short of its
  // target by the weight along its axis: m g / KP times the axis' world z, which
  // is the orientation sensor i (row 2 of R_GB).
  const double sag = p.gravity / p.sphere.motor_power_factor;
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(q[i], t[i] - sag * w.sensors()[i], 2e-3) << "slider " << i;
    // Motor sensors: 0.5 * q / travel.
    EXPECT_NEAR(w.sensors()[3 + i], 0.5 * q[i] / travel, 1e-12);
  }
  // Angular velocity sensors: body rates / 5, bounded for a rolling sphere.
  for (int i = 6; i < 9; ++i) EXPECT_LT(std::fabs(w.sensors()[static_cast<std::size_t>(i)]), 2.0);
}

TEST(SphereTest, DefaultFixedStepMatchesTheErrorControlledReference) {
  WorldParams fixed = defaultParams(RobotKind::kSphere);
  fixed.fixed_start = true;
  WorldParams reference = fixed;
  reference.integrator.kind = IntegratorKind::kRungeKuttaMerson;
  reference.integrator.accuracy = 1e-5;
  World a(fixed, 1), b(reference, 1);
  const double da = rollSphere(a, 20.0);
  const double db = rollSphere(b, 20.0);
  EXPECT_NEAR(da, db, 0.01 * db);
  // The heading is neutral (every heading rolls alike) and the locked roll
  // wobbles, so runs drift apart in heading: fixed steps of 0.5..2.5 ms all end
  // 0.3-0.7 m (up to 1.6 degrees) from the reference after 24.7 m.
  EXPECT_LT(planarDistance(a.task().position, b.task().position), 0.04 * db);
  // The reference really is the finer computation.
  EXPECT_GT(b.stats().realizations, 3 * a.stats().realizations);
}

}  // namespace
}  // namespace direx::sim
