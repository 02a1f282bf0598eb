// Long checks (LABELS long, excluded from the default run): whole-run agreement
// of the default fixed steps with tight error-controlled references, robustness
// under random commands, and the robots left alone for 600 s. ctest -L long
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sim_server/random.h"
#include "sim_server/world.h"
#include "tests/sim_server/energy_test_util.h"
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

// The short variants are in energy_test (120 s upright, 2 x 60 s random).
TEST(SimAccuracyLongTest, TheSphereAtRestStaysAtRestFor600SecondsFromElevenStarts) {
  for (uint64_t seed = 0; seed <= 10; ++seed) {  // 0: upright; 1..10: random orientations
    WorldParams p = defaultParams(RobotKind::kSphere);
    p.fixed_start = seed == 0;
    World w(p, seed);
    const std::vector<double> zero(3, 0.0);
    testing::EnergyWatch watch(w);
    for (int k = 0; k < 60000; ++k) {
      ASSERT_TRUE(w.step(zero));
      watch.update(w);
    }
    EXPECT_LT(watch.max_displacement, 1e-3) << "seed " << seed;
    EXPECT_LE(watch.max_above_start, 1e-9) << "seed " << seed;  // J, round-off bound
    EXPECT_LE(watch.max_rise, 1e-9) << "seed " << seed;
    EXPECT_GE(watch.min_loss_rate, -1e-12) << "seed " << seed;
  }
}

TEST(SimAccuracyLongTest, TheHexapodLeftAloneStandsFor600Seconds) {
  World w(defaultParams(RobotKind::kHexapod), 2);
  const std::vector<double> zero(12, 0.0);
  testing::EnergyWatch watch(w);
  double lo = 1, min_up = 1;
  for (int k = 0; k < 60000; ++k) {
    ASSERT_TRUE(w.step(zero));
    watch.update(w);
    lo = std::min(lo, w.task().body_height);
    min_up = std::min(min_up, w.task().up.z);
  }
  EXPECT_GT(lo, 0.28);
  EXPECT_GT(min_up, 0.99);
  EXPECT_LT(watch.max_displacement, 0.02);
  EXPECT_LE(watch.max_above_start, 1e-9);
  EXPECT_LE(watch.max_rise, 1e-8);
  EXPECT_GE(watch.min_loss_rate, -1e-9);
}

}  // namespace
}  // namespace direx::sim
