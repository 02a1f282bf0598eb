// Reproduces the numbers of docs/results/sim.md: behaviour of the default
// models over seeds 1..N (random starts; "upright" rows use the fixed start),
// the energy audit, and the default fixed steps against RungeKuttaMerson
// references.   build/bin/sim_results [N]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "sim_server/world.h"
#include "tests/sim_server/energy_test_util.h"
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

WorldParams sphere(bool upright) {
  WorldParams p = defaultParams(RobotKind::kSphere);
  p.fixed_start = upright;
  return p;
}

double speed(const World& w) { return testing::EnergyWatch::speed(w); }

// Zero commands for `seconds`: max displacement, energy above start, energy rise.
testing::EnergyWatch leftAlone(World& w, double seconds) {
  const std::vector<double> zero(static_cast<std::size_t>(w.numMotors()), 0.0);
  testing::EnergyWatch watch(w);
  for (int k = 0; k < static_cast<int>(std::lround(seconds / w.params().control_dt)); ++k) {
    w.step(zero);
    watch.update(w);
  }
  return watch;
}

// Sine drive to `seconds`; returns the net planar speed over the last `window` s.
double drive(World& w, double seconds, double window) {
  std::vector<double> m(3);
  Vec3d p0;
  const int n = static_cast<int>(std::lround(seconds / 0.01));
  const int k0 = static_cast<int>(std::lround((seconds - window) / 0.01));
  for (int k = 0; k < n; ++k) {
    if (k == k0) p0 = w.task().position;
    testing::spherePattern(w.time(), m);
    w.step(m);
  }
  return testing::planarDistance(w.task().position, p0) / window;
}

// World-z of the unit body vector t.
double worldZ(const World& w, const std::vector<double>& t) {
  const double n = std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
  return (w.sensors()[0] * t[0] + w.sensors()[1] * t[1] + w.sensors()[2] * t[2]) / n;
}

void energyRows(int seeds) {
  // At rest: 600 s, upright and seeds 1..N.
  Stat disp, above, rise;
  for (int seed = 0; seed <= seeds; ++seed) {
    World w(sphere(seed == 0), static_cast<uint64_t>(seed));
    const testing::EnergyWatch r = leftAlone(w, 600.0);
    disp.add(r.max_displacement);
    above.add(r.max_above_start);
    rise.add(r.max_rise);
  }
  std::printf("sphere at rest 600 s (upright + %d): max displacement, m   %s\n", seeds,
              disp.str().c_str());
  std::printf("  max energy above start, J                       %s\n", above.str().c_str());
  std::printf("  max energy rise over its running minimum, J     %s\n", rise.str().c_str());
  {
    WorldParams p = sphere(true);
    p.sphere.servo_integral = 0.5;  // the superseded default
    World w(p, 0);
    const testing::EnergyWatch a = leftAlone(w, 60.0);
    const testing::EnergyWatch b = leftAlone(w, 60.0);
    std::printf(
        "  with KI 0.5 (old): displacement 60 s / 120 s, m  %.3g / %.3g, speed %.4f m/s, "
        "energy above start %.3g J\n",
        a.max_displacement, a.max_displacement + b.max_displacement, speed(w),
        std::max(a.max_above_start, b.max_above_start + b.start_energy - a.start_energy));
  }
  // Sine drive: random starts and upright.
  Stat d20, net, net_up;
  for (int seed = 1; seed <= seeds; ++seed) {
    World w(sphere(false), static_cast<uint64_t>(seed));
    net.add(drive(w, 60.0, 10.0));
  }
  for (int seed = 0; seed < 1; ++seed) {
    World w(sphere(true), 0);
    net_up.add(drive(w, 30.0, 10.0));
  }
  std::printf("sphere sine drive, net speed over 50..60 s, random starts, m/s   %s\n",
              net.str().c_str());
  std::printf("sphere sine drive, net speed over 20..30 s, upright, m/s  %s (omega R_eff %.4f)\n",
              net_up.str().c_str(), std::acos(-1.0) * World(sphere(true), 0).task().body_height);
  // Coasting: 20 s drive, then zero commands.
  Stat v20, v30, v60, lost, coast_rise;
  for (int seed = 0; seed <= seeds; ++seed) {
    World w(sphere(seed == 0), static_cast<uint64_t>(seed));
    drive(w, 20.0, 10.0);
    v20.add(speed(w));
    const double e20 = testing::EnergyWatch::held(w);
    const testing::EnergyWatch a = leftAlone(w, 10.0);
    v30.add(speed(w));
    const testing::EnergyWatch b = leftAlone(w, 30.0);
    v60.add(speed(w));
    lost.add(e20 - testing::EnergyWatch::held(w));
    coast_rise.add(std::max(a.max_rise, b.max_rise));
  }
  std::printf("sphere coasting (upright + %d): speed at 20 s (drive off), m/s   %s\n", seeds,
              v20.str().c_str());
  std::printf("  speed at 30 s, m/s                              %s\n", v30.str().c_str());
  std::printf("  speed at 60 s, m/s                              %s\n", v60.str().c_str());
  std::printf("  energy lost 20..60 s, J                         %s\n", lost.str().c_str());
  std::printf("  max energy rise while coasting, J               %s\n", coast_rise.str().c_str());
  // Held commands: tilt equilibrium.
  {
    World w(sphere(true), 0);
    const std::vector<double> m{0.5, 0.0, 0.0};
    const Vec3d p0 = w.task().position;
    double peak[6] = {0, 0, 0, 0, 0, 0};
    for (int k = 0; k < 6000; ++k) {
      w.step(m);
      peak[k / 1000] = std::max(peak[k / 1000], speed(w));
    }
    std::printf(
        "sphere held (0.5, 0, 0) upright, 60 s: distance %.4f m (pi/2 R_eff %.4f), "
        "T from down %.2f deg, peak speed per 10 s: %.3f %.3f %.3f %.3f %.3f %.3f\n",
        testing::planarDistance(w.task().position, p0),
        0.5 * std::acos(-1.0) * w.task().body_height,
        std::acos(-worldZ(w, m)) * 180 / std::acos(-1.0), peak[0], peak[1], peak[2], peak[3],
        peak[4], peak[5]);
    Stat angle, v;
    const std::vector<double> g{0.5, -0.5, 0.25};
    for (int seed = 1; seed <= seeds; ++seed) {
      World r(sphere(false), static_cast<uint64_t>(seed));
      for (int k = 0; k < 6000; ++k) r.step(g);
      angle.add(std::acos(std::min(1.0, -worldZ(r, g))) * 180 / std::acos(-1.0));
      v.add(speed(r));
    }
    std::printf(
        "sphere held (0.5, -0.5, 0.25), random starts, 60 s: T from down, deg  %s, "
        "speed m/s %s\n",
        angle.str().c_str(), v.str().c_str());
  }
  // Audit balance under the drive (upright, 20 s).
  for (const WorldParams& p : {sphere(true), reference(sphere(true), 1e-6)}) {
    World w(p, 0);
    const double e0 = w.energy().mechanical;
    drive(w, 20.0, 10.0);
    const EnergyAudit& a = w.energy();
    const double residual = (a.mechanical - e0) - (a.setpoint_work - a.servo_loss - a.passive_loss);
    std::printf(
        "audit, 20 s drive, %s: set-point work %.3f J, servo loss %.3f, passive loss "
        "%.3f, residual %.3g J (%.2g of the input)\n",
        p.integrator.kind == IntegratorKind::kRungeKuttaMerson ? "RKM 1e-6" : "fixed h",
        a.setpoint_work, a.servo_loss, a.passive_loss, residual, residual / a.setpoint_work);
  }
  // Hexapod left alone 60 s.
  Stat hdisp, habove, hrise;
  for (int seed = 1; seed <= seeds; ++seed) {
    World w(defaultParams(RobotKind::kHexapod), static_cast<uint64_t>(seed));
    const testing::EnergyWatch r = leftAlone(w, 60.0);
    hdisp.add(r.max_displacement);
    habove.add(r.max_above_start);
    hrise.add(r.max_rise);
  }
  std::printf("hexapod zero commands 60 s: max displacement, m   %s\n", hdisp.str().c_str());
  std::printf("  max energy above start, J                       %s\n", habove.str().c_str());
  std::printf("  max energy rise over its running minimum, J     %s\n", hrise.str().c_str());
}

}  // namespace

int main(int argc, char** argv) {
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 5;
  energyRows(seeds);
  Stat roll, roll_err, stand_lo, stand_hi, stand_up, walk, walk_fwd, walk_up, gentle_err;
  for (int seed = 1; seed <= seeds; ++seed) {
    // Sphere: the pattern for 20 s.
    {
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
