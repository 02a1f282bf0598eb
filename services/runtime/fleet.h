// How a component that serves many robots sends its per-step streams.
//
// A component serving kFleetRobots robots or more writes a burst of samples
// every step (one per robot and topic). Its per-step writers are then
// asynchronous (WriterOptions::asynchronous): Fast DDS's sending thread packs
// the burst into few datagrams, so the readers wake a few times per step
// instead of once per robot, at the cost of a thread hop of latency that a
// single robot's lock-step loop would feel (docs/runtime.md "Publish modes",
// docs/BENCHMARKS.md "Fleet speed"). The sim also steps its robots on two
// threads then (sim_server/runner.h).
//
// For benchmarks, the environment overrides both: DIREX_FLEET_ASYNC=0 or 1,
// DIREX_SIM_THREADS=1 or 2.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <string>

namespace direx {

constexpr std::size_t kFleetRobots = 8;

inline bool fleet_async(std::size_t robots) {
  if (const char* e = std::getenv("DIREX_FLEET_ASYNC")) return std::string(e) == "1";
  return robots >= kFleetRobots;
}

inline unsigned sim_physics_threads(std::size_t robots) {
  if (const char* e = std::getenv("DIREX_SIM_THREADS")) return std::string(e) == "2" ? 2 : 1;
  return robots >= kFleetRobots ? 2 : 1;
}

}  // namespace direx
