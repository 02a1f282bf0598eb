// Long checks (LABELS long, excluded from the default run): whole-run agreement
// of the default fixed steps with tight error-controlled references, and
// robustness under random commands. ctest -L long
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sim_server/random.h"
#include "sim_server/world.h"
#include "tests/sim_server/sim_test_util.h"

namespace direx::sim {
namespace {

WorldParams reference(WorldParams p, double accuracy) {
  p.integrator.kind = IntegratorKind::kRungeKuttaMerson;
  p.integrator.accuracy = accuracy;
  return p;
}

TEST(SimAccuracyLongTest, SphereDefaultStepMatchesATightReference) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.fixed_start = true;
  World a(p, 1), b(reference(p, 1e-6), 1);
  const double da = testing::rollSphere(a, 20.0), db = testing::rollSphere(b, 20.0);
  EXPECT_NEAR(da, db, 0.005 * db);
  // Heading drifts (neutral, and the locked roll wobbles): 0.67 m of 24.7 m.
  EXPECT_LT(testing::planarDistance(a.task().position, b.task().position), 0.04 * db);
}

TEST(SimAccuracyLongTest, HexapodDefaultStepMatchesATightReferenceOverAWholeGait) {
  WorldParams p = defaultParams(RobotKind::kHexapod);
  p.fixed_start = true;
  World a(p, 1), b(reference(p, 1e-5), 1);
  std::vector<double> m(12);
  double speed_a = 0, speed_b = 0;
  for (int k = 0; k < 2000; ++k) {
    testing::tripodPattern(a.time(), 2, m, 2.0, 0.5);
    a.step(m);
    b.step(m);
    if (k == 199) {
      EXPECT_NEAR(a.task().body_height, b.task().body_height, 1e-3);
    }
    if (k >= 200) {
      speed_a += std::hypot(a.task().velocity.x, a.task().velocity.y) / 1800.0;
      speed_b += std::hypot(b.task().velocity.x, b.task().velocity.y) / 1800.0;
    }
  }
  ASSERT_FALSE(a.diverged());
  EXPECT_NEAR(speed_a, speed_b, 0.15 * speed_b);
}

// Random set-points held for 1..30 ticks: far wilder than any gait.
void randomCommands(World& w, uint64_t seed, double seconds) {
  detail::SplitMix64 g(seed);
  std::vector<double> m(static_cast<std::size_t>(w.numMotors()));
  int hold = 0;
  const int ticks = static_cast<int>(seconds / w.params().control_dt);
  for (int k = 0; k < ticks && !w.diverged(); ++k) {
    if (--hold <= 0) {
      for (double& x : m) x = g.uniformSymmetric();
      hold = 1 + static_cast<int>(g.next() % 30);
    }
    w.step(m);
  }
}

TEST(SimAccuracyLongTest, RandomCommandsNeverDivergeAtTheDefaultSteps) {
  for (RobotKind kind : {RobotKind::kSphere, RobotKind::kHexapod}) {
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      World w(defaultParams(kind), seed);
      randomCommands(w, seed, 60.0);
      EXPECT_FALSE(w.diverged()) << "robot " << static_cast<int>(kind) << " seed " << seed << ": "
                                 << w.divergenceReason();
    }
  }
  WorldParams knees = defaultParams(RobotKind::kHexapod);
  knees.hexapod.knee_motors = true;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    World w(knees, seed);
    randomCommands(w, seed, 60.0);
    EXPECT_FALSE(w.diverged()) << "18 motors, seed " << seed << ": " << w.divergenceReason();
  }
}

}  // namespace
}  // namespace direx::sim
