// World API: sizes, parameter resolution, reset, bad commands, divergence, noise,
// poses and allocations. Robot behaviour is in sphere_test and hexapod_test.
#include "sim_server/world.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <vector>

#include "direx/idl/sim_config.pb.h"
#include "tests/sim_server/sim_test_util.h"
#include "tests/support/alloc_counter.h"

namespace direx::sim {
namespace {

using ::testing::HasSubstr;

TEST(WorldTest, MotorAndSensorCountsFollowTheVariant) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  EXPECT_EQ(World(p).numMotors(), 3);
  EXPECT_EQ(World(p).numSensors(), 3);
  p.sphere.motor_sensors = true;
  EXPECT_EQ(World(p).numSensors(), 6);
  p.sphere.angular_velocity_sensors = true;
  EXPECT_EQ(World(p).numSensors(), 9);

  WorldParams h = defaultParams(RobotKind::kHexapod);
  World passive(h);
  EXPECT_EQ(passive.numMotors(), 12);
  EXPECT_EQ(passive.numSensors(), 12);
  EXPECT_EQ(passive.sensors().size(), 12u);
  h.hexapod.knee_motors = true;
  World motorised(h);
  EXPECT_EQ(motorised.numMotors(), 18);
  EXPECT_EQ(motorised.numSensors(), 18);
}

TEST(WorldTest, ResolveParamsKeepsDefaultsAndNamesBadFields) {
  direx::SimConfig c;
  const WorldParams d = resolveParams(c, RobotKind::kHexapod);
  EXPECT_EQ(d.integrator.fixed_step, defaultParams(RobotKind::kHexapod).integrator.fixed_step);
  EXPECT_EQ(d.hexapod.contact.dissipation, 0.2);
  EXPECT_EQ(d.sphere.servo_integral, 0.0);  // LpzRobots' PID integral is opt-in (issue 12)

  c.mutable_sphere()->set_motor_sensors(true);
  c.set_sensor_noise(0.05);
  c.mutable_contact()->set_friction(0.5);
  const WorldParams s = resolveParams(c, RobotKind::kSphere);
  EXPECT_TRUE(s.sphere.motor_sensors);
  EXPECT_EQ(s.sensor_noise, 0.05);
  EXPECT_EQ(s.sphere.contact.friction, 0.5);

  auto message = [](const direx::SimConfig& bad) {
    try {
      resolveParams(bad, RobotKind::kSphere);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  direx::SimConfig bad;
  bad.set_integrator("leapfrog");
  EXPECT_THAT(message(bad), HasSubstr("integrator"));
  bad = direx::SimConfig();
  bad.set_fixed_step(0.003);  // does not tile 10 ms
  EXPECT_THAT(message(bad), HasSubstr("fixed_step"));
  bad = direx::SimConfig();
  bad.mutable_sphere()->set_diameter(-1);
  EXPECT_THAT(message(bad), HasSubstr("sphere.diameter"));
  bad = direx::SimConfig();
  bad.mutable_sphere()->set_servo_integral(-0.5);
  EXPECT_THAT(message(bad), HasSubstr("sphere.servo_integral"));
  bad = direx::SimConfig();
  bad.mutable_hexapod()->mutable_contact()->set_friction(-0.1);
  EXPECT_THAT(message(bad), HasSubstr("hexapod.contact.friction"));
}

// Runs a fixed pattern and returns the state hash after every tick.
std::vector<uint64_t> hashRun(World& w, int ticks) {
  std::vector<double> m(static_cast<std::size_t>(w.numMotors()));
  std::vector<uint64_t> hashes;
  for (int k = 0; k < ticks; ++k) {
    for (std::size_t i = 0; i < m.size(); ++i) m[i] = std::sin(0.05 * k + static_cast<double>(i));
    w.step(m);
    hashes.push_back(w.stateHash());
  }
  return hashes;
}

TEST(WorldTest, ResetRestoresTheInitialStateBitExactly) {
  for (RobotKind kind : {RobotKind::kSphere, RobotKind::kHexapod}) {
    WorldParams p = defaultParams(kind);
    p.sensor_noise = 0.1;
    World w(p, 7);
    const uint64_t start = w.stateHash();
    const std::vector<double> x0 = w.sensors();
    const std::vector<uint64_t> first = hashRun(w, 60);
    EXPECT_NE(w.stateHash(), start);

    w.reset(7);
    EXPECT_EQ(w.stateHash(), start);
    EXPECT_EQ(w.sensors(), x0);
    EXPECT_EQ(w.tick(), 0u);
    EXPECT_EQ(hashRun(w, 60), first);

    World twin(p, 7);  // a fresh world with the same seed: same stream
    EXPECT_EQ(twin.stateHash(), start);
    EXPECT_EQ(hashRun(twin, 60), first);

    w.reset(8);  // another seed: another random start
    EXPECT_NE(w.stateHash(), start);
  }
}

TEST(WorldTest, BadCommandsAreRepairedCountedAndNeverThrow) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  World w(p, 1);
  const double travel = p.sphere.pendular_range * p.sphere.diameter;
  std::vector<double> t;

  ASSERT_TRUE(w.step(std::vector<double>{0.5, 0.5, 0.5}));
  w.motorTargets(t);
  EXPECT_THAT(t, ::testing::ElementsAre(0.5 * travel, 0.5 * travel, 0.5 * travel));

  EXPECT_TRUE(w.step(std::vector<double>{0.1, 0.2}));  // wrong length: held
  EXPECT_TRUE(w.step(nullptr, 3));
  EXPECT_TRUE(w.step(std::vector<double>{0.1, 0.2, 0.3, 0.4}));
  EXPECT_EQ(w.stats().bad_length, 3u);
  w.motorTargets(t);
  EXPECT_THAT(t, ::testing::ElementsAre(0.5 * travel, 0.5 * travel, 0.5 * travel));

  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(w.step(std::vector<double>{nan, -inf, -0.25}));  // non-finite: that entry held
  EXPECT_EQ(w.stats().non_finite, 2u);
  w.motorTargets(t);
  EXPECT_THAT(t, ::testing::ElementsAre(0.5 * travel, 0.5 * travel, -0.25 * travel));

  EXPECT_TRUE(w.step(std::vector<double>{5.0, -7.0, 1.0}));  // out of range: clipped
  EXPECT_EQ(w.stats().clipped, 2u);
  w.motorTargets(t);
  EXPECT_THAT(t, ::testing::ElementsAre(travel, -travel, travel));

  EXPECT_EQ(w.stats().steps, 6u);
  EXPECT_EQ(w.tick(), 6u);
  EXPECT_FALSE(w.diverged());
  for (double x : w.sensors()) EXPECT_TRUE(std::isfinite(x));
}

TEST(WorldTest, BadCommandsToTheHexapodAreClippedToTheJointLimits) {
  WorldParams p = defaultParams(RobotKind::kHexapod);
  World w(p, 1);
  std::vector<double> m(12, 3.0);
  m[5] = std::numeric_limits<double>::quiet_NaN();
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(w.step(m));
  EXPECT_EQ(w.stats().clipped, 20u * 11u);
  EXPECT_EQ(w.stats().non_finite, 20u);
  std::vector<double> t;
  w.motorTargets(t);
  EXPECT_DOUBLE_EQ(t[0], p.hexapod.coxa_limit_v);
  EXPECT_DOUBLE_EQ(t[1], p.hexapod.coxa_limit_h);
  EXPECT_DOUBLE_EQ(t[5], 0.0);  // never set: the start value is held
}

TEST(WorldTest, DivergenceIsFlaggedAndNeedsAReset) {
  // A speed bound the pattern must exceed: the watchdog path.
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.max_speed = 0.5;
  World w(p, 3);
  std::vector<double> m{1.0, -1.0, 1.0};
  int k = 0;
  while (k < 200 && w.step(m)) ++k;
  ASSERT_TRUE(w.diverged());
  EXPECT_THAT(w.divergenceReason(), HasSubstr("max_speed"));
  EXPECT_EQ(w.stats().divergences, 1u);
  const uint64_t tick = w.tick();
  EXPECT_FALSE(w.step(m));  // frozen until reset
  EXPECT_EQ(w.tick(), tick);
  EXPECT_EQ(w.stats().steps_while_diverged, 1u);
  for (double x : w.sensors()) EXPECT_TRUE(std::isfinite(x));
  w.reset(3);
  EXPECT_FALSE(w.diverged());
  EXPECT_TRUE(w.step(std::vector<double>{0, 0, 0}));

  // A real blow-up: a contact 200 times too stiff for one explicit step per
  // control period, and no speed bound: the state runs to Inf/NaN or Simbody
  // throws; either way the world is flagged, never crashes.
  WorldParams coarse = defaultParams(RobotKind::kHexapod);
  coarse.integrator.fixed_step = 1e-2;
  coarse.hexapod.contact.stiffness = 1e8;
  coarse.max_speed = 1e300;
  World c(coarse, 3);
  const std::vector<double> zero(12, 0.0);
  for (int i = 0; i < 500 && !c.diverged(); ++i) c.step(zero);
  EXPECT_TRUE(c.diverged());
  EXPECT_FALSE(c.divergenceReason().empty());
  for (double x : c.sensors()) EXPECT_TRUE(std::isfinite(x));
  c.reset(4);
  EXPECT_FALSE(c.diverged());
}

TEST(WorldTest, SensorNoiseIsSeededColouredAndOfTheConfiguredSize) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.sensor_noise = 0.1;
  p.noise_tau = 0.05;
  World w(p, 11);
  const std::vector<double> zero(3, 0.0);
  std::vector<double> n;  // noise of channel 0
  for (int k = 0; k < 4000; ++k) {
    w.step(zero);
    n.push_back(w.sensors()[0] - w.cleanSensors()[0]);
  }
  double mean = 0, var = 0, lag1 = 0;
  for (double v : n) mean += v;
  mean /= static_cast<double>(n.size());
  for (std::size_t i = 0; i < n.size(); ++i) {
    var += (n[i] - mean) * (n[i] - mean);
    if (i > 0) lag1 += (n[i] - mean) * (n[i - 1] - mean);
  }
  const double sd = std::sqrt(var / static_cast<double>(n.size()));
  // AR(1): s.d. sigma / sqrt(3 (2 - tau)), lag-1 correlation 1 - tau.
  EXPECT_NEAR(sd, 0.1 / std::sqrt(3 * (2 - 0.05)), 0.25 * 0.041);
  EXPECT_GT(lag1 / var, 0.85);

  World again(p, 11);
  again.step(zero);
  World other(p, 12);
  other.step(zero);
  w.reset(11);
  w.step(zero);
  EXPECT_EQ(w.sensors(), again.sensors());
  EXPECT_NE(w.sensors()[0] - w.cleanSensors()[0], other.sensors()[0] - other.cleanSensors()[0]);

  p.sensor_noise = 0;
  World quiet(p, 11);
  quiet.step(zero);
  EXPECT_EQ(quiet.sensors(), quiet.cleanSensors());
}

TEST(WorldTest, PosesAndTaskSignalsDescribeTheBase) {
  for (RobotKind kind : {RobotKind::kSphere, RobotKind::kHexapod}) {
    WorldParams p = defaultParams(kind);
    World w(p, 5);
    const std::size_t bodies = kind == RobotKind::kSphere ? 4u : 13u;
    ASSERT_EQ(w.bodyNames().size(), bodies);
    std::vector<Pose> poses;
    w.poses(poses);
    ASSERT_EQ(poses.size(), bodies);
    for (const Pose& pose : poses) {
      const Quatd& q = pose.q;
      EXPECT_NEAR(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z, 1.0, 1e-12);
    }
    EXPECT_DOUBLE_EQ(poses[0].p.x, w.task().position.x);
    EXPECT_DOUBLE_EQ(poses[0].p.z, w.task().body_height);
    const Vec3d& up = w.task().up;
    EXPECT_NEAR(up.x * up.x + up.y * up.y + up.z * up.z, 1.0, 1e-12);
    // The up vector is the body z axis: rotate (0, 0, 1) by the base quaternion.
    const Quatd& q = poses[0].q;
    EXPECT_NEAR(up.z, 1 - 2 * (q.x * q.x + q.y * q.y), 1e-12);
    EXPECT_NEAR(up.x, 2 * (q.x * q.z + q.w * q.y), 1e-12);
  }
  // The hexapod starts upright with a seeded heading.
  World h(defaultParams(RobotKind::kHexapod), 5);
  EXPECT_NEAR(h.task().up.z, 1.0, 1e-12);
  World h2(defaultParams(RobotKind::kHexapod), 6);
  EXPECT_NE(h.task().heading, h2.task().heading);
}

// A push (SimControl PUSH) changes the base's velocity by exactly what it asks, carries the
// bodies on it along, accounts for its energy, and leaves the world alone for bad input.
TEST(WorldTest, APushChangesTheBaseVelocityAndNothingElse) {
  for (RobotKind kind : {RobotKind::kSphere, RobotKind::kHexapod}) {
    WorldParams p = defaultParams(kind);
    p.sphere.angular_velocity_sensors = true;
    World w(p, 3);
    std::vector<double> m(static_cast<std::size_t>(w.numMotors()), 0.2);
    for (int t = 0; t < 30; ++t) w.step(m);
    const TaskSignals before = w.task();
    const uint64_t tick = w.tick();
    const uint64_t hash = w.stateHash();
    const EnergyAudit e0 = w.energy();

    // Bad input: nothing changes.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    EXPECT_FALSE(w.push(Vec3d{nan, 0, 0}, Vec3d{}));
    EXPECT_FALSE(w.push(Vec3d{}, Vec3d{0, inf, 0}));
    EXPECT_EQ(w.stateHash(), hash);
    EXPECT_EQ(w.energy().external_work, 0.0);

    ASSERT_TRUE(w.push(Vec3d{0.5, -0.25, 0}, Vec3d{0, 0, 1.0}));
    const TaskSignals& after = w.task();
    EXPECT_EQ(w.tick(), tick);  // in place, no time passes
    EXPECT_NEAR(after.velocity.x - before.velocity.x, 0.5, 1e-12);
    EXPECT_NEAR(after.velocity.y - before.velocity.y, -0.25, 1e-12);
    EXPECT_NEAR(after.velocity.z - before.velocity.z, 0.0, 1e-12);
    EXPECT_NEAR(after.angular_velocity.x - before.angular_velocity.x, 0.0, 1e-12);
    EXPECT_NEAR(after.angular_velocity.z - before.angular_velocity.z, 1.0, 1e-12);
    EXPECT_DOUBLE_EQ(after.position.x, before.position.x);
    // The kinetic energy it added is the audit's external work.
    const EnergyAudit& e1 = w.energy();
    EXPECT_GT(e1.kinetic, e0.kinetic);
    EXPECT_NEAR(e1.external_work, e1.kinetic - e0.kinetic, 1e-9 * (1 + e1.kinetic));
    EXPECT_NEAR(e1.mechanical - e0.mechanical, e1.external_work, 1e-9 * (1 + e1.kinetic));
    if (kind == RobotKind::kSphere) {
      // The sensors of this tick are read again (omega_body / 5 at 3..5).
      const std::vector<double>& x = w.sensors();
      const Vec3d& om = after.angular_velocity;
      EXPECT_NEAR(std::hypot(x[3], x[4], x[5]) * 5, std::hypot(om.x, om.y, om.z), 1e-9);
    }
    // The push moves the robot afterwards: it goes the pushed way.
    const double x0 = after.position.x;
    for (int t = 0; t < 20; ++t) w.step(m);
    EXPECT_GT(w.task().position.x - x0, 0.02);
    EXPECT_FALSE(w.diverged());

    // Deterministic: the same push at the same tick gives the same state.
    World twin(p, 3);
    for (int t = 0; t < 30; ++t) twin.step(m);
    ASSERT_TRUE(twin.push(Vec3d{0.5, -0.25, 0}, Vec3d{0, 0, 1.0}));
    for (int t = 0; t < 20; ++t) twin.step(m);
    EXPECT_EQ(twin.stateHash(), w.stateHash());
    // reset() clears the external work.
    w.reset(3);
    EXPECT_EQ(w.energy().external_work, 0.0);
  }
}

TEST(WorldTest, StepAllocatesOnlyInsideSimbodysForwardDynamics) {
  if (!test::kCountsAllocations) GTEST_SKIP() << test::kNoCounter;
  // The default fixed-step path is ours and allocation-free; Simbody 3.7's
  // forward dynamics allocates two temporary vectors per realization
  // (calcTreeForwardDynamicsOperator; docs/benchmarks/sim.md). Simbody's own
  // SemiExplicitEulerIntegrator added ~55 more per step.
  for (RobotKind kind : {RobotKind::kSphere, RobotKind::kHexapod}) {
    World w(defaultParams(kind), 2);
    std::vector<double> m(static_cast<std::size_t>(w.numMotors()), 0.1);
    std::vector<Pose> poses;
    for (int k = 0; k < 20; ++k) w.step(m);
    w.poses(poses);
    const uint64_t steps0 = w.stats().integrator_steps;
    const long a0 = test::Allocations();
    for (int k = 0; k < 100; ++k) {
      w.step(m);
      w.poses(poses);
    }
    const double per_step = static_cast<double>(test::Allocations() - a0) /
                            static_cast<double>(w.stats().integrator_steps - steps0);
    EXPECT_LE(per_step, 2.0);
  }
}

}  // namespace
}  // namespace direx::sim
