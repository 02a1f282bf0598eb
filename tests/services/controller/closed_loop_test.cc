// Closed-loop checks with the Simbody sphere (specs/homeokinesis.md §1.7 checks 2–3).
#include "services/controller/closed_loop.h"

#include <cmath>

#include <gtest/gtest.h>

namespace direx::controller {
namespace {

LoopConfig SphereConfig(double seconds, std::uint64_t seed) {
  LoopConfig c;
  c.world = sim::defaultParams(sim::RobotKind::kSphere);
  c.world.sensor_noise = 0.0;
  c.world.sphere.angular_velocity_sensors = true;
  c.seconds = seconds;
  c.seed = seed;
  return c;
}

// §1.7 check 2: with ε_C = 0 and no noise the sphere stays at rest.
TEST(ClosedLoop, NegativeControlSphereStaysAtRest) {
  LoopConfig c = SphereConfig(20.0, 3);
  c.controller.sox.eps_c = 0.0;
  c.noise.kind = SensorNoiseParams::Kind::kNone;
  const Trajectory tr = RunClosedLoop(c);
  ASSERT_EQ(tr.steps(), 2000u);
  const SphereSummary s = SummariseSphere(tr, 5.0, 0.2);
  EXPECT_LT(s.net_distance, 0.01);
  EXPECT_LT(s.path_length, 0.05);
  EXPECT_TRUE(std::isnan(s.onset_s));
  EXPECT_EQ(tr.divergences, 0u);
}
}  // namespace
}  // namespace direx::controller
