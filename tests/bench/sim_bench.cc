// Real-time factor of the robot models, in-process, 100 Hz control.
// One benchmark iteration = one control step of a fixed pattern (sphere: the
// periodic slider pattern; hexapod: 2 s standing then the tripod gait), with a
// reset every 20 simulated seconds. The RTF counter is simulated seconds per
// wall-clock second. Results: docs/benchmarks/sim.md.
//   build-sim/bin/sim_bench --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <functional>
#include <string>
#include <vector>

#include "sim_server/world.h"
#include "tests/sim_server/sim_test_util.h"

namespace direx::sim {
namespace {

void run(benchmark::State& state, const WorldParams& p) {
  World w(p, 1);
  std::vector<double> m(static_cast<std::size_t>(w.numMotors()));
  const int per_leg = w.numMotors() / 6;
  const uint64_t realizations0 = w.stats().realizations;
  int64_t ticks = 0;
  for (auto _ : state) {
    if (p.robot == RobotKind::kSphere) {
      testing::spherePattern(w.time(), m);
    } else {
      testing::tripodPattern(w.time(), per_leg, m);
    }
    if (!w.step(m) || w.tick() == 2000) w.reset(1);
    ++ticks;
  }
  const double sim_seconds = static_cast<double>(ticks) * p.control_dt;
  state.counters["RTF"] = benchmark::Counter(sim_seconds, benchmark::Counter::kIsRate);
  state.counters["realizations_per_sim_s"] =
      static_cast<double>(w.stats().realizations - realizations0) / sim_seconds;
  state.counters["diverged"] = static_cast<double>(w.stats().divergences);
}

WorldParams with(RobotKind robot, const std::function<void(WorldParams&)>& edit) {
  WorldParams p = defaultParams(robot);
  edit(p);
  return p;
}

void fixedStep(WorldParams& p, double h) {
  p.integrator.kind = IntegratorKind::kSemiExplicitEuler;
  p.integrator.fixed_step = h;
}
void errorControlled(WorldParams& p, IntegratorKind kind, double accuracy) {
  p.integrator.kind = kind;
  p.integrator.accuracy = accuracy;
}
// The spike's friction: regularised Coulomb, vt = 0.05 m/s, no bristle.
void vtLaw(ContactParams& c) { c.tangential_stiffness = 0; }

void registerAll() {
  const RobotKind S = RobotKind::kSphere, H = RobotKind::kHexapod;
  const std::vector<std::pair<std::string, WorldParams>> cases = {
      {"sphere/default_fixed_h5e-3", defaultParams(S)},
      {"sphere/simbody_integrator_fixed_h5e-3",
       with(S,
            [](WorldParams& p) { p.integrator.kind = IntegratorKind::kSimbodySemiExplicitEuler; })},
      {"sphere/fixed_h2e-3", with(S, [](WorldParams& p) { fixedStep(p, 2e-3); })},
      {"sphere/see2_1e-3",
       with(S,
            [](WorldParams& p) { errorControlled(p, IntegratorKind::kSemiExplicitEuler2, 1e-3); })},
      {"sphere/rkm_1e-3",
       with(S,
            [](WorldParams& p) { errorControlled(p, IntegratorKind::kRungeKuttaMerson, 1e-3); })},
      {"sphere/vt_law_fixed_h2e-3", with(S,
                                         [](WorldParams& p) {
                                           fixedStep(p, 2e-3);
                                           vtLaw(p.sphere.contact);
                                         })},
      {"hexapod/default_fixed_h1e-3", defaultParams(H)},
      {"hexapod/simbody_integrator_fixed_h1e-3",
       with(H,
            [](WorldParams& p) { p.integrator.kind = IntegratorKind::kSimbodySemiExplicitEuler; })},
      {"hexapod/18_motors_fixed_h1e-3",
       with(H, [](WorldParams& p) { p.hexapod.knee_motors = true; })},
      {"hexapod/fixed_h2e-3_armature2e-3", with(H,
                                                [](WorldParams& p) {
                                                  fixedStep(p, 2e-3);
                                                  p.hexapod.joint_armature = 2e-3;
                                                })},
      {"hexapod/see2_1e-3",
       with(H,
            [](WorldParams& p) { errorControlled(p, IntegratorKind::kSemiExplicitEuler2, 1e-3); })},
      {"hexapod/rkm_1e-3",
       with(H,
            [](WorldParams& p) { errorControlled(p, IntegratorKind::kRungeKuttaMerson, 1e-3); })},
      {"hexapod/vt_law_fixed_h2.5e-4", with(H,
                                            [](WorldParams& p) {
                                              fixedStep(p, 2.5e-4);
                                              vtLaw(p.hexapod.contact);
                                            })},
  };
  for (const auto& c : cases) {
    const WorldParams p = c.second;
    benchmark::RegisterBenchmark(c.first.c_str(), [p](benchmark::State& s) { run(s, p); })
        ->Unit(benchmark::kMicrosecond)
        ->MinTime(1.0);
  }
}

}  // namespace
}  // namespace direx::sim

int main(int argc, char** argv) {
  direx::sim::registerAll();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
