// The physics alone of a run's robots: one World per robot of the spec, built
// as direx-sim builds them, stepped one control period after another on one
// thread with the periodic slider pattern (hexapods: the tripod gait), no bus.
// The limit of the fleet loop on this machine (docs/BENCHMARKS.md "Fleet
// speed"; tests/bench/fleet_bench.sh runs it beside each loop run).
//   build/bench/fleet_physics_bench --spec RUN/spec.pbtxt --steps 1000
// Prints: robots, steps, wall seconds, steps per second (all robots a step).
#include <CLI/CLI.hpp>
#include <chrono>
#include <iostream>
#include <memory>
#include <vector>

#include "services/runtime/seed.h"
#include "services/runtime/spec.h"
#include "sim_server/world.h"
#include "tests/sim_server/sim_test_util.h"

int main(int argc, char** argv) {
  CLI::App app("The physics alone of a spec's robots, on one thread");
  std::string spec_path;
  uint64_t steps = 1000;
  app.add_option("--spec", spec_path, "Resolved spec (a run folder's spec.pbtxt)")->required();
  app.add_option("--steps", steps, "Control steps of every robot");
  CLI11_PARSE(app, argc, argv);
  const direx::ExperimentSpec spec = direx::load_spec(spec_path, {});
  std::vector<std::unique_ptr<direx::sim::World>> worlds;
  for (const direx::RobotSpec& r : spec.robots()) {
    const uint64_t seed = r.seed() != 0 ? r.seed() : direx::derive_seed(spec.seed(), "sim", r.id());
    worlds.push_back(std::make_unique<direx::sim::World>(spec.sim(),
                                                         r.kind() == direx::HEXAPOD
                                                             ? direx::sim::RobotKind::kHexapod
                                                             : direx::sim::RobotKind::kSphere,
                                                         seed));
  }
  std::vector<std::vector<double>> m;
  for (const auto& w : worlds) m.emplace_back(static_cast<std::size_t>(w->numMotors()), 0.0);
  const auto t0 = std::chrono::steady_clock::now();
  for (uint64_t s = 0; s < steps; ++s) {
    for (std::size_t i = 0; i < worlds.size(); ++i) {
      direx::sim::World& w = *worlds[i];
      if (w.numMotors() == 3) {
        direx::sim::testing::spherePattern(w.time(), m[i]);
      } else {
        direx::sim::testing::tripodPattern(w.time(), w.numMotors() / 6, m[i]);
      }
      if (!w.step(m[i])) w.reset(1);
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "robots " << worlds.size() << " steps " << steps << " wall_s " << wall
            << " steps_per_s " << static_cast<double>(steps) / wall << std::endl;
  return 0;
}
