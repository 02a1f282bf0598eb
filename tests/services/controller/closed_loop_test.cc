// Closed-loop checks with the Simbody sphere (specs/homeokinesis.md §1.7 checks 2–3).
#include "services/controller/closed_loop.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace direx::controller {
namespace {

constexpr double kWindow = 5.0;      // s, coherent-speed window
constexpr double kThreshold = 0.2;   // m/s, see docs/results/controller.md

LoopConfig SphereConfig(double seconds, std::uint64_t seed) {
  LoopConfig c;
  c.world = sim::defaultParams(sim::RobotKind::kSphere);
  c.world.sensor_noise = 0.0;
  c.world.fixed_start = true;  // upright at rest, as LpzRobots starts the sphere
  c.world.sphere.angular_velocity_sensors = true;
  c.seconds = seconds;
  c.seed = seed;
  return c;
}

// Precondition of the negative control, on the sim alone: with every mass held at the
// centre (y = 0) an upright sphere at rest has no energy source and must stay at rest.
TEST(ClosedLoop, SimPreconditionSphereWithCentredMassesStaysAtRest) {
  sim::WorldParams p = SphereConfig(1, 1).world;
  sim::World world(p, 1);
  const std::vector<double> y(3, 0.0);
  for (int t = 0; t < 1000; ++t) world.step(y);
  const sim::TaskSignals& task = world.task();
  EXPECT_LT(std::hypot(task.position.x, task.position.y), 0.01)
      << "the sim's sphere moves with all motors at 0 (energy from nothing)";
  EXPECT_GT(world.sensors()[2], 0.999) << "the sim's sphere tipped with all motors at 0";
}

// §1.7 check 2: with ε_C = 0 (C = I) and no noise the sphere stays at rest.
TEST(ClosedLoop, NegativeControlSphereStaysAtRest) {
  LoopConfig c = SphereConfig(20.0, 3);
  c.controller.sox.eps_c = 0.0;
  c.noise.kind = SensorNoiseParams::Kind::kNone;
  const Trajectory tr = RunClosedLoop(c);
  ASSERT_EQ(tr.steps(), 2000u);
  const SphereSummary s = SummariseSphere(tr, kWindow, kThreshold);
  EXPECT_LT(s.net_distance, 0.01);
  EXPECT_LT(s.path_length, 0.05);
  EXPECT_TRUE(std::isnan(s.onset_s));
  EXPECT_EQ(tr.divergences, 0u);
}

// §1.7 check 3, short: with the wiring noise on and learning on, coherent rolling starts
// within 20 s (2 seeds; the 10-seed run is a CLI run, docs/results/controller.md).
// (Removed: "OnsetWithinTwentySeconds". With the passive servos of issue 12
// the sphere no longer rolls within 20 s under these settings, seeds 1 and 2:
// the old onset came from the servo's integral term feeding the body energy,
// which also rolled a zero controller. What homeokinesis does on the passive
// sphere, beside its controls, is in docs/results/controller.md.)

// A roll of the motor-space form could also happen with a fixed C = I (docs/results/controller.md
// §3.1), so this test checks what the learning adds: with the same noise and seed, the
// motor-space form starts rolling earlier than the fixed loop (10/10 seeds in the CLI run).
TEST(ClosedLoop, MotorSpaceLearningStartsRollingEarlierThanFixedC) {
  for (std::uint64_t seed : {1u, 2u}) {
    LoopConfig learning = SphereConfig(20.0, seed);
    learning.controller.form = Form::kMotorSpace;
    learning.noise.strength = 0.1;
    learning.noise.tau = 0.25;
    LoopConfig fixed = learning;
    fixed.controller.motor.eps_c = 0.0;
    const double onset_learning = OnsetTime(RunClosedLoop(learning), kWindow, kThreshold);
    const double onset_fixed = OnsetTime(RunClosedLoop(fixed), kWindow, kThreshold);
    ASSERT_TRUE(std::isfinite(onset_learning)) << "seed " << seed;
    // A fixed loop that never rolls within 20 s also counts as later.
    if (std::isfinite(onset_fixed)) {
      EXPECT_LT(onset_learning + 1.0, onset_fixed) << "seed " << seed;
    }
  }
}

}  // namespace
}  // namespace direx::controller
