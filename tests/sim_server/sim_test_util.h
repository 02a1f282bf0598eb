// Shared helpers of the sim_server tests: fixed motor patterns and distances.
#ifndef DIREX_TESTS_SIM_SERVER_SIM_TEST_UTIL_H_
#define DIREX_TESTS_SIM_SERVER_SIM_TEST_UTIL_H_

#include <cmath>
#include <vector>

#include "sim_server/world.h"

namespace direx::sim::testing {

constexpr double kPi = 3.14159265358979323846;

// Sphere: m_j(t) = sin(2 pi f t + j 2 pi / 3) (specs/simbody.md 4.2).
inline void spherePattern(double t, std::vector<double>& m, double frequency = 0.5) {
  for (std::size_t j = 0; j < m.size() && j < 3; ++j)
    m[j] = std::sin(2 * kPi * frequency * t + static_cast<double>(j) * 2 * kPi / 3);
}

// Hexapod tripod gait (specs/simbody.md 4.3): legs {0, 3, 4} and {1, 2, 5} in
// anti-phase at 1 Hz; lift = -a max(0, sin phi), swing = -a cos phi. Zero before
// `start` seconds. Knees (if motorised) stay at 0.
inline void tripodPattern(double t, int motors_per_leg, std::vector<double>& m, double start = 2.0,
                          double amplitude = 0.8, double frequency = 1.0) {
  for (double& v : m) v = 0;
  if (t < start) return;
  for (int n = 0; n < 6; ++n) {
    const bool group_a = (n == 0 || n == 3 || n == 4);
    const double phi = 2 * kPi * frequency * (t - start) + (group_a ? 0.0 : kPi);
    m[static_cast<std::size_t>(motors_per_leg * n)] = -amplitude * std::max(0.0, std::sin(phi));
    m[static_cast<std::size_t>(motors_per_leg * n + 1)] = -amplitude * std::cos(phi);
  }
}

inline double planarDistance(const Vec3d& a, const Vec3d& b) {
  return std::hypot(a.x - b.x, a.y - b.y);
}

// Runs the sphere pattern for `seconds` and returns the planar displacement.
inline double rollSphere(World& w, double seconds) {
  std::vector<double> m(static_cast<std::size_t>(w.numMotors()), 0.0);
  const Vec3d start = w.task().position;
  const int steps = static_cast<int>(std::lround(seconds / w.params().control_dt));
  for (int k = 0; k < steps; ++k) {
    spherePattern(w.time(), m);
    w.step(m);
  }
  return planarDistance(w.task().position, start);
}

struct WalkResult {
  double distance = 0;      // planar displacement during the gait, m
  double forward = 0;       // along the initial body x, m
  double stand_height = 0;  // trunk height at the gait start, m
  double min_up_z = 1;      // lowest up-vector z
};

inline WalkResult walkHexapod(World& w, double seconds, double start = 2.0) {
  const int per_leg = w.numMotors() / 6;
  std::vector<double> m(static_cast<std::size_t>(w.numMotors()), 0.0);
  WalkResult r;
  Vec3d p0;
  double heading0 = 0;
  const int steps = static_cast<int>(std::lround(seconds / w.params().control_dt));
  for (int k = 0; k < steps; ++k) {
    if (k == static_cast<int>(std::lround(start / w.params().control_dt))) {
      p0 = w.task().position;
      heading0 = w.task().heading;
      r.stand_height = w.task().body_height;
    }
    tripodPattern(w.time(), per_leg, m, start);
    w.step(m);
    r.min_up_z = std::min(r.min_up_z, w.task().up.z);
  }
  const Vec3d& p = w.task().position;
  r.distance = planarDistance(p, p0);
  r.forward = (p.x - p0.x) * std::cos(heading0) + (p.y - p0.y) * std::sin(heading0);
  return r;
}

}  // namespace direx::sim::testing

#endif  // DIREX_TESTS_SIM_SERVER_SIM_TEST_UTIL_H_
