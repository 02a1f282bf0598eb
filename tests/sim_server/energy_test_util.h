// Tracks a World's energy audit tick by tick (energy_test, sim_accuracy_long_test).
#ifndef DIREX_TESTS_SIM_SERVER_ENERGY_TEST_UTIL_H_
#define DIREX_TESTS_SIM_SERVER_ENERGY_TEST_UTIL_H_

#include <algorithm>
#include <cmath>

#include "sim_server/world.h"
#include "tests/sim_server/sim_test_util.h"

namespace direx::sim::testing {

// "Energy" below is mechanical - setpoint_work: what the robot holds beyond the
// work of moving the set-points, so a held command cannot raise it. From a
// reset with zero commands setpoint_work stays 0.
struct EnergyWatch {
  explicit EnergyWatch(const World& w)
      : start(w.task().position),
        start_energy(held(w)),
        start_servo_elastic(w.energy().servo_elastic),
        lowest(held(w)),
        servo_loss(w.energy().servo_loss),
        passive_loss(w.energy().passive_loss) {}

  // Call after every step.
  void update(const World& w) {
    const EnergyAudit& a = w.energy();
    max_displacement = std::max(max_displacement, planarDistance(w.task().position, start));
    const double e = held(w);
    max_above_start = std::max(max_above_start, e - start_energy);
    max_rise = std::max(max_rise, e - lowest);
    lowest = std::min(lowest, e);
    min_loss_rate =
        std::min({min_loss_rate, a.servo_loss - servo_loss, a.passive_loss - passive_loss});
    servo_loss = a.servo_loss;
    passive_loss = a.passive_loss;
  }

  static double held(const World& w) { return w.energy().mechanical - w.energy().setpoint_work; }

  static double speed(const World& w) {
    const Vec3d& v = w.task().velocity;
    return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  }

  Vec3d start;
  double start_energy, start_servo_elastic;
  double max_displacement = 0;      // planar, m
  double max_above_start = -1e300;  // max of energy - energy(start), J
  double max_rise = 0;              // max of energy - (its lowest value so far), J
  double min_loss_rate = 0;         // lowest per-tick growth of servo_loss or passive_loss, J
  double lowest, servo_loss, passive_loss;
};

}  // namespace direx::sim::testing

#endif  // DIREX_TESTS_SIM_SERVER_ENERGY_TEST_UTIL_H_
