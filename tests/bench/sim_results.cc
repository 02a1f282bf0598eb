// Reproduces the numbers of docs/results/sim.md: behaviour of the default
// models over seeds 1..N (random starts), and the default fixed steps against
// RungeKuttaMerson references.   build-sim/bin/sim_results [N]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "sim_server/world.h"
#include "tests/sim_server/sim_test_util.h"

using namespace direx::sim;

namespace {

struct Stat {
  std::vector<double> v;
  void add(double x) { v.push_back(x); }
  std::string str() const {
    std::vector<double> s = v;
    std::sort(s.begin(), s.end());
    const std::size_t n = s.size();
    const double median = n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.4g (%.4g .. %.4g)", median, s.front(), s.back());
    return buf;
  }
};

WorldParams reference(WorldParams p, double accuracy) {
  p.integrator.kind = IntegratorKind::kRungeKuttaMerson;
  p.integrator.accuracy = accuracy;
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 5;
  Stat roll, roll_err, rest_drift, stand_lo, stand_hi, stand_up, walk, walk_fwd, walk_up,
      gentle_err;
  for (int seed = 1; seed <= seeds; ++seed) {
    // Sphere: rest under zero commands (5 s after settling), then the pattern.
    {
      World w(defaultParams(RobotKind::kSphere), static_cast<uint64_t>(seed));
      const std::vector<double> zero(3, 0.0);
      for (int k = 0; k < 50; ++k) w.step(zero);
      const Vec3d p0 = w.task().position;
      for (int k = 0; k < 500; ++k) w.step(zero);
      rest_drift.add(testing::planarDistance(w.task().position, p0));
      World r(defaultParams(RobotKind::kSphere), static_cast<uint64_t>(seed));
      World ref(reference(defaultParams(RobotKind::kSphere), 1e-5), static_cast<uint64_t>(seed));
      const double d = testing::rollSphere(r, 20.0), dref = testing::rollSphere(ref, 20.0);
      roll.add(d);
      roll_err.add(100.0 * (d - dref) / dref);
    }
    // Hexapod: 10 s standing, then 2 s + 18 s tripod gait.
    {
      World w(defaultParams(RobotKind::kHexapod), static_cast<uint64_t>(seed));
      const std::vector<double> zero(12, 0.0);
      double lo = 1, hi = 0, up = 1;
      for (int k = 0; k < 1000; ++k) {
        w.step(zero);
        lo = std::min(lo, w.task().body_height);
        hi = std::max(hi, w.task().body_height);
        up = std::min(up, w.task().up.z);
      }
      stand_lo.add(lo);
      stand_hi.add(hi);
      stand_up.add(up);
      World g(defaultParams(RobotKind::kHexapod), static_cast<uint64_t>(seed));
      const testing::WalkResult r = testing::walkHexapod(g, 20.0);
      walk.add(r.distance);
      walk_fwd.add(r.forward);
      walk_up.add(r.min_up_z);
    }
    // Hexapod: gentle gait (amplitude 0.5), distance against RKM 1e-4 after 6 s.
    {
      WorldParams p = defaultParams(RobotKind::kHexapod);
      World a(p, static_cast<uint64_t>(seed)), b(reference(p, 1e-4), static_cast<uint64_t>(seed));
      std::vector<double> m(12);
      for (int k = 0; k < 600; ++k) {
        testing::tripodPattern(a.time(), 2, m, 2.0, 0.5);
        a.step(m);
        b.step(m);
      }
      const double da = std::hypot(a.task().position.x, a.task().position.y);
      const double db = std::hypot(b.task().position.x, b.task().position.y);
      gentle_err.add(100.0 * (da - db) / db);
    }
  }
  std::printf("seeds 1..%d, median (min .. max)\n", seeds);
  std::printf("sphere rest drift over 5 s, m            %s\n", rest_drift.str().c_str());
  std::printf("sphere roll in 20 s (pattern), m         %s\n", roll.str().c_str());
  std::printf("sphere roll vs RKM 1e-5, %%               %s\n", roll_err.str().c_str());
  std::printf("hexapod standing 10 s: min height, m     %s\n", stand_lo.str().c_str());
  std::printf("hexapod standing 10 s: max height, m     %s\n", stand_hi.str().c_str());
  std::printf("hexapod standing 10 s: min up.z          %s\n", stand_up.str().c_str());
  std::printf("hexapod tripod 18 s: distance, m         %s\n", walk.str().c_str());
  std::printf("hexapod tripod 18 s: along heading, m    %s\n", walk_fwd.str().c_str());
  std::printf("hexapod tripod 18 s: min up.z            %s\n", walk_up.str().c_str());
  std::printf("hexapod gentle gait 6 s vs RKM 1e-4, %%   %s\n", gentle_err.str().c_str());
  return 0;
}
