// The orientation limiter (LpzRobots' LimitOrientationOperator, OrientationLimitParams in
// sim_server/world.h): it holds the tilt near its limit, it is off by default, and its
// spring and damper are in the energy audit, so the audit still balances with it on.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "direx/idl/sim_config.pb.h"
#include "sim_server/world.h"
#include "tests/sim_server/energy_test_util.h"
#include "tests/sim_server/sim_test_util.h"

namespace direx::sim {
namespace {

using testing::EnergyWatch;

// The upright sphere under the sine drive: it rolls, so its z axis turns over.
WorldParams DrivenSphere(double max_tilt) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.fixed_start = true;
  p.orientation_limit.max_tilt = max_tilt;
  return p;
}

double MaxTilt(World& w, int steps) {
  std::vector<double> m(3);
  double worst = 0;
  for (int k = 0; k < steps; ++k) {
    testing::spherePattern(w.time(), m);
    w.step(m);
    worst = std::max(worst, std::acos(std::clamp(w.task().up.z, -1.0, 1.0)));
  }
  return worst;
}

TEST(OrientationLimit, IsOffByDefaultAndTheDrivenSphereTurnsOver) {
  EXPECT_EQ(defaultParams(RobotKind::kSphere).orientation_limit.max_tilt, 0.0);
  EXPECT_EQ(defaultParams(RobotKind::kHexapod).orientation_limit.max_tilt, 0.0);
  World w(DrivenSphere(0.0), 1);
  EXPECT_GT(MaxTilt(w, 1000), 2.0);  // rad: rolling turns the shell's z axis over
  EXPECT_EQ(w.energy().limiter_work, 0.0);
}

TEST(OrientationLimit, HoldsTheTiltNearTheLimit) {
  World w(DrivenSphere(0.5), 1);
  const double worst = MaxTilt(w, 1000);
  EXPECT_GT(worst, 0.5);        // the drive pushes against the limit ...
  EXPECT_LT(worst, 0.5 + 0.5);  // ... which holds it within 0.5 rad of it (0.39 measured;
                                // 2.7 rad without the limiter)
  EXPECT_NE(w.energy().limiter_work, 0.0);
}

TEST(OrientationLimit, TheAuditBalancesWithTheLimiterOn) {
  // As EnergyTest.TheAuditBalancesUnderTheDrive, with the limiter's spring in `elastic`
  // and its damper in `passive_loss`: without them the balance would be off by the
  // limiter's work.
  WorldParams p = DrivenSphere(0.5);
  p.integrator.kind = IntegratorKind::kRungeKuttaMerson;
  p.integrator.accuracy = 1e-6;
  World w(p, 1);
  EnergyWatch watch(w);
  std::vector<double> m(3);
  for (int k = 0; k < 1000; ++k) {
    testing::spherePattern(w.time(), m);
    w.step(m);
    watch.update(w);
  }
  const EnergyAudit& a = w.energy();
  EXPECT_GT(std::fabs(a.limiter_work), 0.1);  // J: the limiter did real work
  EXPECT_NEAR(a.mechanical - watch.start_energy, a.setpoint_work - a.servo_loss - a.passive_loss,
              1e-5 * a.setpoint_work);
  EXPECT_GE(watch.min_loss_rate, -1e-9) << "losses only grow";
}

TEST(OrientationLimit, ConfigFieldsResolveAndBadOnesAreNamed) {
  direx::SimConfig c;
  c.mutable_orientation_limit()->set_max_tilt(0.7);
  const WorldParams p = resolveParams(c, RobotKind::kHexapod);
  EXPECT_EQ(p.orientation_limit.max_tilt, 0.7);
  EXPECT_EQ(p.orientation_limit.stiffness, 30.0);
  c.mutable_orientation_limit()->set_max_tilt(-1);
  try {
    resolveParams(c, RobotKind::kHexapod);
    FAIL() << "a negative max_tilt was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("orientation_limit.max_tilt"), std::string::npos);
  }
}

}  // namespace
}  // namespace direx::sim
