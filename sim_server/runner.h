// The loop of direx-sim over a Bus: N robots (one World each) keyed by robot_id.
//
// Topics (simTopics() is the table the service declares):
//   publishes   sensors      SensorSample  stream   x_t of every robot, every control step
//               poses        PoseFrame     stream   body poses every pose_decimation steps
//               episodes     Episode       latched  START / END events
//   subscribes  motors       MotorCommand  command  exclusive ownership: the strongest live
//                                                   writer drives the robot (DDS failover)
//               sim_control  SimControl    command  RESET (one robot), PAUSE, RESUME,
//                                                   STEP, SET_RTF (the whole process),
//                                                   PUSH (one robot, at a tick)
//
// One iteration: publish x_t of every robot, collect the commands, step every
// robot one control period.
// * Lock-step: wait for the MotorCommand with tick == t of every robot, up to
//   lockstep_timeout_s (one deadline per iteration); on a timeout hold the last
//   command and count `lockstep_miss`. A writer of `motors` lost during the wait
//   (its participant's lease expired) ends the wait at once (`lockstep_writer_lost`):
//   the next strongest writer answers the next tick, so ownership passes within the
//   lease. Each robot steps as soon as its command is in (on two threads for a
//   fleet of 8 robots or more, services/runtime/fleet.h), so its physics overlaps
//   the driver's work on the others; `physics_us` counts the wall time in
//   World::step, summed over robots. With the same spec, seeds and commands the
//   sensor stream is bit-identical across runs.
// Every sample names the writer whose command the step before it applied
// (SensorSample.command_source; empty when the last command was held).
// * Free-running: use the latest command of each robot whatever its tick (count
//   `stale_ticks` when none arrived, `lagging_commands` when it answered an older
//   sample), pace to real_time_factor (0 = as fast as possible) and report the
//   achieved factor and the lag in every sample. Paced, with a writer of `motors`
//   matched, the sim waits for the answers to x_t until the step is due, at least
//   one control period or command_grace_s (and up to start_timeout_s for the
//   first sample): a driver that keeps up drives every step with its answer to
//   the sample just published.
// * real_time_factor > 0 paces lock-step as well: a step waits for its commands and
//   for its time (a run watched live, docs/liveview.md).
// A diverged robot ends its episode (END, DIVERGED) and restarts from a derived
// seed. Commands are repaired by World (clip, NaN, length) and counted:
// bad_command_length, bad_command_nonfinite, bad_command_clipped.
// A PUSH (a perturbation, idl/sim_control.proto) is validated when it arrives (bad_pushes:
// unknown robot, non-finite, |dv| > 10 m/s or |dw| > 50 rad/s; ignored) and applied by
// World::push when the robot's world reaches its tick of its episode, before x_tick is
// published (pushes; pushes_late if it came after its tick, pushes_dropped if its episode
// ended first).
#ifndef DIREX_SIM_SERVER_RUNNER_H_
#define DIREX_SIM_SERVER_RUNNER_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "direx/idl/experiment.pb.h"
#include "services/runtime/bus.h"
#include "services/runtime/component.h"
#include "services/runtime/counters.h"
#include "services/runtime/service.h"
#include "sim_server/world.h"

namespace direx::sim {

std::vector<TopicDecl> simTopics();

// The sim as a component (services/runtime/component.h): SimRunner over the
// context's bus, serving the context's robots, until its end time or a stop.
const ComponentKind& SimKind();

struct RunnerOptions {
  TimeMode mode = LOCK_STEP;
  double lockstep_timeout_s = 1.0;
  double real_time_factor = 0;   // pace, lock-step too; 0 = as fast as possible
  uint32_t pose_decimation = 4;  // 25 Hz at 100 Hz control; 0 = no poses
  uint64_t max_ticks = 0;        // iterations before run() returns; 0 = until stopped
  double start_timeout_s =
      10;  // lock-step: wait this long for a motors writer and a sensors reader
  // Start paused (no sample published) until a SimControl RESUME: the
  // launcher's start barrier sends it once every reader has matched.
  bool start_paused = false;
  // Free-running and paced: how long the sim waits at least, after publishing
  // x_t, for the driver's answer to it (or one control period if longer),
  // while a writer of `motors` is matched. On a busy machine a process can
  // wait tens of ms for a core; within this grace the step is still driven by
  // the answer to x_t, and the schedule catches up over the next steps.
  double command_grace_s = 0.05;
};

// From the spec: time_mode, sim.lockstep_timeout_s, sim.real_time_factor,
// sim.pose_decimation and duration_s (simulated seconds -> max_ticks).
RunnerOptions optionsFromSpec(const ExperimentSpec& spec);

class SimRunner {
 public:
  // `robots` selects ids of spec.robots() (empty = all). Throws
  // std::invalid_argument for an unknown id or a bad sim config.
  SimRunner(Bus& bus, const ExperimentSpec& spec, const std::vector<uint32_t>& robots,
            const RunnerOptions& options, direx::Counters& counters);
  ~SimRunner();
  SimRunner(const SimRunner&) = delete;
  SimRunner& operator=(const SimRunner&) = delete;

  // Runs until `stop()` returns true or max_ticks iterations are done; then
  // publishes END (STOPPED) for every robot.
  void run(const std::function<bool()>& stop);

  const World& world(uint32_t robot_id) const;
  uint64_t iterations() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace direx::sim

#endif  // DIREX_SIM_SERVER_RUNNER_H_
