// Ground truth first (issue 12): the servos are passive, a robot left alone stays
// put or slows down, held commands settle, and World's energy audit balances.
// The long variants (600 s, 11 starts) are in sim_accuracy_long_test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "sim_server/model.h"
#include "sim_server/world.h"
#include "tests/sim_server/energy_test_util.h"
#include "tests/sim_server/sim_test_util.h"

namespace direx::sim {
namespace {

using testing::EnergyWatch;
using testing::kPi;
using testing::planarDistance;

// ---------------------------------------------------------------- servo laws

// f = spring(e) + damper with damper * u <= 0 and |f| <= bound, and Phi' = spring.
void expectPassive(const detail::ServoSpec& sv, double bound, double e_max, double u_max) {
  for (int a = -40; a <= 40; ++a) {
    const double e = e_max * a / 40.0;
    for (int b = -40; b <= 40; ++b) {
      const double u = u_max * b / 40.0;
      const detail::ServoForce f = detail::servoForce(sv, e, u, 0.0);
      EXPECT_LE(f.damper * u, 0.0) << "e " << e << " u " << u;
      EXPECT_LE(std::fabs(f.spring + f.damper), bound + 1e-12) << "e " << e << " u " << u;
    }
    const double h = 1e-6;
    const double dphi =
        (detail::servoPotential(sv, e + h) - detail::servoPotential(sv, e - h)) / (2 * h);
    EXPECT_NEAR(dphi, detail::servoForce(sv, e, 0.0, 0.0).spring, 1e-6) << "e " << e;
  }
}

TEST(EnergyTest, ServoLawsAreASpringOfPotentialPhiPlusADamperThatOnlyRemovesEnergy) {
  detail::ServoSpec slider;  // the sphere's (model.cc)
  slider.kp = 100;
  slider.kd = 0.1;
  slider.d_clip = 0.9;
  slider.force_limit = 100;
  expectPassive(slider, 100, 2.05, 50.0);  // e beyond 1 m: the spring saturates

  for (double damp : {0.0, 0.3}) {  // hexapod hips, with and without LpzRobots' "damp"
    detail::ServoSpec hip;
    hip.law = detail::ServoSpec::Law::kVelocity;
    hip.speed = 15;
    hip.gain = 0.5;
    hip.power = 1.5;
    hip.damp = damp;
    hip.limit = 0.9;
    detail::finishServo(hip);
    expectPassive(hip, 1.5, 3.0, 30.0);
  }
  detail::ServoSpec weak_hip;  // spring below the bound near e = 0: cross > 0
  weak_hip.law = detail::ServoSpec::Law::kVelocity;
  weak_hip.speed = 1;
  weak_hip.gain = 0.5;
  weak_hip.power = 1.5;
  weak_hip.limit = 0.9;
  detail::finishServo(weak_hip);
  EXPECT_GT(weak_hip.cross, 0.1);
  expectPassive(weak_hip, 1.5, 3.0, 30.0);

  // The check bites: LpzRobots' integral term pushes along u (here e = 0, I = 0.1).
  const detail::ServoForce f = detail::servoForce(slider, 0.0, 0.05, 0.1);
  EXPECT_GT(f.damper * 0.05, 0.0);
}

// ------------------------------------------------------------------- sphere

WorldParams sphere(bool fixed_start) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.fixed_start = fixed_start;
  return p;
}

TEST(EnergyTest, TheSphereAtRestStaysAtRestAndItsEnergyNeverRises) {
  struct Start {
    uint64_t seed;
    bool fixed;
    double seconds;
  };
  for (const Start& start : {Start{1, true, 120}, Start{1, false, 60}, Start{2, false, 60}}) {
    WorldParams p = sphere(start.fixed);
    p.sphere.motor_sensors = true;
    World w(p, start.seed);
    const std::vector<double> zero(3, 0.0);
    const std::vector<double> x0 = w.sensors();
    EnergyWatch watch(w);
    for (int k = 0; k < static_cast<int>(start.seconds * 100); ++k) {
      ASSERT_TRUE(w.step(zero));
      watch.update(w);
    }
    const std::string where = "seed " + std::to_string(start.seed);
    EXPECT_LT(watch.max_displacement, 1e-3) << where;
    // Round-off: the measured rise is ~1e-14 J of 16 J; 1e-9 J is the bound.
    EXPECT_LE(watch.max_above_start, 1e-9) << where;
    EXPECT_LE(watch.max_rise, 1e-9) << where;
    EXPECT_GE(watch.min_loss_rate, -1e-12) << where;
    EXPECT_LT(watch.speed(w), 1e-6) << where;
    // Orientation sensors keep the start; the sliders sag m g / KP = 9.81 cm along
    // gravity: sensor 0.5 q / travel = -0.5 * 0.0981 / 0.2 * (world-z of the axis).
    const double sag =
        p.sphere.pendular_mass * p.gravity / (p.sphere.pendular_mass * p.sphere.motor_power_factor);
    const double travel = p.sphere.pendular_range * p.sphere.diameter;
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_NEAR(w.sensors()[i], x0[i], 1e-9) << where;
      EXPECT_NEAR(w.sensors()[3 + i], -0.5 * sag * x0[i] / travel, 1e-6) << where;
    }
  }
}

TEST(EnergyTest, WithLpzRobotsIntegralTheRestingSphereGainsEnergyAndRollsAway) {
  // The opt-in PID (sim.sphere.servo_integral = 0.5): the audit shows the servo
  // feeding energy in. The default law keeps this start within 1e-13 m.
  WorldParams p = sphere(true);
  p.sphere.servo_integral = 0.5;
  World w(p, 1);
  const std::vector<double> zero(3, 0.0);
  EnergyWatch watch(w);
  for (int k = 0; k < 6000; ++k) {
    w.step(zero);
    watch.update(w);
  }
  EXPECT_GT(watch.max_displacement, 1.0);
  EXPECT_GT(watch.max_above_start, 0.1);  // J
  EXPECT_LT(watch.min_loss_rate, 0.0);    // the "damper" pushes along u
}

TEST(EnergyTest, AfterTheDriveStopsTheSphereCoastsToRest) {
  World w(sphere(true), 1);
  std::vector<double> m(3);
  for (int k = 0; k < 2000; ++k) {
    testing::spherePattern(w.time(), m);
    w.step(m);
  }
  const double v20 = EnergyWatch::speed(w);
  ASSERT_GT(v20, 0.5);  // it was rolling
  std::fill(m.begin(), m.end(), 0.0);
  EnergyWatch watch(w);
  double v30 = 0;
  for (int k = 0; k < 4000; ++k) {
    w.step(m);
    watch.update(w);
    if (k == 999) v30 = EnergyWatch::speed(w);
  }
  // Rolling resistance (contact damping and bristles) takes ~8 s per e-fold.
  EXPECT_LT(v30, 0.6 * v20);
  EXPECT_LT(EnergyWatch::speed(w), 0.05);  // the old PID kept rolling at 1.12 m/s
  EXPECT_LE(watch.max_rise, 1e-9);         // J; measured 0: it only falls
  EXPECT_LT(EnergyWatch::held(w), watch.start_energy - 1.0);  // J lost while coasting
}

// World-z component of the unit body vector t (ZProjection sensors are row 2 of R_GB).
double worldZ(const World& w, const std::vector<double>& t) {
  const double n = std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
  return (w.sensors()[0] * t[0] + w.sensors()[1] * t[1] + w.sensors()[2] * t[2]) / n;
}

TEST(EnergyTest, HeldCommandsSettleInTheTiltEquilibrium) {
  // A held mass offset T (body frame) is a pendulum: the sphere rolls until T
  // hangs straight down (the sags add up to a vertical offset, so they tilt
  // nothing) and stays; the constant-command speed is 0. From upright, T along
  // body x: a quarter turn, pi/2 times the rolling radius R - depth. The rocking
  // decays by e in about 13 s (rolling resistance only: the sliders are still).
  World w(sphere(true), 1);
  const std::vector<double> m{0.5, 0.0, 0.0};
  const Vec3d p0 = w.task().position;
  double peak[6] = {0, 0, 0, 0, 0, 0};  // peak speed in each 10 s window
  for (int k = 0; k < 6000; ++k) {
    ASSERT_TRUE(w.step(m));
    double& p = peak[k / 1000];
    p = std::max(p, EnergyWatch::speed(w));
  }
  for (int i = 2; i < 6; ++i) EXPECT_LT(peak[i], peak[i - 1]) << "window " << i;
  EXPECT_LT(peak[5], 0.05);
  const double quarter_turn = 0.5 * kPi * w.task().body_height;
  EXPECT_NEAR(planarDistance(w.task().position, p0), quarter_turn, 0.02 * quarter_turn);
  EXPECT_LT(worldZ(w, m), -std::cos(2.0 * kPi / 180));  // within 2 degrees of down

  // A random start and a general offset.
  World r(sphere(false), 3);
  const std::vector<double> g{0.5, -0.5, 0.25};
  for (int k = 0; k < 6000; ++k) ASSERT_TRUE(r.step(g));
  EXPECT_LT(worldZ(r, g), -std::cos(1.0 * kPi / 180));
  EXPECT_LT(EnergyWatch::speed(r), 0.01);
}

TEST(EnergyTest, TheSineDriveRollsAtOmegaTimesTheRadius) {
  // m_j = sin(w t + 2 pi j / 3) turns the target offset about body (1, 1, 1) at
  // w = pi rad/s; phase-locked, the shell turns with it: speed w (R - depth).
  // From the upright start it locks within 20 s (other starts may settle on a
  // slower, unlocked mode; docs/results/sim.md).
  World w(sphere(true), 1);
  std::vector<double> m(3);
  Vec3d p20;
  for (int k = 0; k < 3000; ++k) {
    if (k == 2000) p20 = w.task().position;
    testing::spherePattern(w.time(), m);
    w.step(m);
  }
  const double expected = kPi * w.task().body_height;
  EXPECT_NEAR(planarDistance(w.task().position, p20) / 10.0, expected, 0.1 * expected);
}

TEST(EnergyTest, TheAuditBalancesUnderTheDrive) {
  // mechanical - mechanical(0) = setpoint_work - servo_loss - passive_loss, and
  // sum(actuator_work) = -(change of servo_elastic) + setpoint_work - servo_loss:
  // exact in continuous time, so the residual is the integrator's energy error.
  struct Case {
    IntegratorKind kind;
    double accuracy, tolerance;  // tolerance relative to the set-point work
  };
  for (const Case& c : {Case{IntegratorKind::kRungeKuttaMerson, 1e-6, 1e-5},
                        Case{IntegratorKind::kSemiExplicitEuler, 0, 0.03}}) {
    WorldParams p = sphere(true);
    p.integrator.kind = c.kind;
    if (c.accuracy > 0) p.integrator.accuracy = c.accuracy;
    World w(p, 1);
    EnergyWatch watch(w);
    std::vector<double> m(3);
    for (int k = 0; k < 2000; ++k) {
      testing::spherePattern(w.time(), m);
      w.step(m);
      watch.update(w);
    }
    const EnergyAudit& a = w.energy();
    const double input = a.setpoint_work;
    EXPECT_GT(input, 10.0);  // J: the drive did real work
    EXPECT_NEAR(a.mechanical - watch.start_energy, a.setpoint_work - a.servo_loss - a.passive_loss,
                c.tolerance * input);
    double work = 0;
    for (double x : a.actuator_work) work += x;
    EXPECT_NEAR(work, watch.start_servo_elastic - a.servo_elastic + a.setpoint_work - a.servo_loss,
                c.tolerance * input);
    EXPECT_GE(watch.min_loss_rate, -1e-9) << "losses only grow";
    EXPECT_GT(a.passive_loss, 0.0);
  }
}

// ------------------------------------------------------------------ hexapod

TEST(EnergyTest, TheHexapodLeftAloneStandsStillAndItsEnergyNeverRises) {
  World w(defaultParams(RobotKind::kHexapod), 1);
  const std::vector<double> zero(12, 0.0);
  EnergyWatch watch(w);
  double lo = 1, hi = 0, min_up = 1;
  for (int k = 0; k < 6000; ++k) {
    ASSERT_TRUE(w.step(zero));
    watch.update(w);
    lo = std::min(lo, w.task().body_height);
    hi = std::max(hi, w.task().body_height);
    min_up = std::min(min_up, w.task().up.z);
  }
  EXPECT_GT(lo, 0.28);
  EXPECT_LT(hi, 0.38);
  EXPECT_GT(min_up, 0.99);
  EXPECT_LT(watch.max_displacement, 0.02);
  EXPECT_LE(watch.max_above_start, 1e-9);
  EXPECT_LE(watch.max_rise, 1e-8);  // J; measured 3e-10 (contact springs, fixed step)
  EXPECT_GE(watch.min_loss_rate, -1e-9);
  EXPECT_LT(watch.speed(w), 1e-3);
}

}  // namespace
}  // namespace direx::sim
