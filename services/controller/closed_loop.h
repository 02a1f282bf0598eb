// In-process closed loop: a Simbody robot (sim_server/world.h) driven by the homeokinetic
// controller, with LpzRobots' sensor noise in the wiring (specs/homeokinesis.md §2).
// No DDS: this is the baseline the distributed loop is compared against, and the engine of
// the direx-hk-experiment CLI and of the closed-loop tests.
#ifndef DIREX_SERVICES_CONTROLLER_CLOSED_LOOP_H_
#define DIREX_SERVICES_CONTROLLER_CLOSED_LOOP_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "monitor/behaviour.h"
#include "services/controller/homeokinesis.h"
#include "services/controller/sensor_noise.h"
#include "sim_server/world.h"

namespace direx::controller {

// The analysis lives in monitor/behaviour.h; the loop fills its Trajectory.
using monitor::HexapodSummary;
using monitor::OnsetTime;
using monitor::SphereSummary;
using monitor::SummariseHexapod;
using monitor::SummariseSphere;
using monitor::Trajectory;
using monitor::WindowSpeed;
using monitor::WriteCsv;

struct LoopConfig {
  sim::WorldParams world;       // the sim's own sensor noise should be 0: noise is ours
  Params controller;            // sizes are filled in from the world
  SensorNoiseParams noise;      // seed is derived from the run seed
  double seconds = 60.0;        // simulated time
  std::uint64_t seed = 1;
};

// Called every `progress_every` simulated steps with (step, total steps, trajectory so far).
using ProgressFn = std::function<void(std::size_t, std::size_t, const Trajectory&)>;

// Runs one seed. The world is reset with `seed`, the noise seeded with seed ^ constant, the
// controller with seed + 1. A diverged world is reset (counted) and the run goes on.
Trajectory RunClosedLoop(const LoopConfig& config, const ProgressFn& progress = nullptr,
                         std::size_t progress_every = 100);

}  // namespace direx::controller

#endif  // DIREX_SERVICES_CONTROLLER_CLOSED_LOOP_H_
