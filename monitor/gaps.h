// The gaps of a recording set (monitor/segments.h): which samples the sim
// published that no segment holds, and which steps it took without a fresh
// command, from the sim's own streams.
//
// Every SensorSample and PoseFrame carries the sim's step (0, 1, 2, ... for
// the whole run; the tick restarts with each episode). A recording gap is a
// run of steps of one robot on `sensors` (published every step) or `poses`
// (every sim.pose_decimation steps) that no segment holds; a gap at the end
// is known when the run's sim step count is (services.json `sim_steps`, which
// the launcher writes). A held run is a run of steps whose command was held
// (SensorSample.command_source empty: the driver was down, or late), and
// counts only from `kMinHeldRun` steps on; shorter ones are only counted.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "direx/idl/pose.pb.h"
#include "direx/idl/sensor.pb.h"

namespace direx::monitor {

// Held runs shorter than this (0.1 s at 100 Hz) are counted, not listed: a
// free-running sim holds now and then when a command is late.
constexpr uint64_t kMinHeldRun = 10;

// One run of missing (or held) steps of one robot, inclusive.
struct StepGap {
  std::string topic;  // "sensors", "poses"; "motors" for a held run
  uint32_t robot = 0;
  uint64_t from_step = 0;
  uint64_t to_step = 0;
  uint64_t samples = 0;  // the samples missing (held: the steps held)
};

class GapFinder {
 public:
  // `pose_decimation`: the sim's (0 = 4, its default).
  GapFinder(double control_dt, uint32_t pose_decimation);
  void on_sensors(const SensorSample& s);
  void on_poses(const PoseFrame& p);

  // The gaps, by topic, robot and step. `sim_steps` (0 = unknown): the steps
  // the sim took, so that steps after the last recorded one count too.
  std::vector<StepGap> recording_gaps(uint64_t sim_steps) const;
  std::vector<StepGap> held_runs() const;
  // {"segments", "gaps": [...], "held": [...], "held_steps": {robot: steps}}:
  // steps and simulated seconds (step x control_dt), no wall-clock time.
  nlohmann::json Report(uint64_t sim_steps, int segments) const;

 private:
  struct Steps {
    std::vector<uint64_t> recorded;  // unsorted, may repeat
    std::vector<uint64_t> held;      // steps whose command was held
  };
  double dt_;
  uint64_t pose_stride_;
  std::map<uint32_t, Steps> sensors_, poses_;
};

// The recording set of `run_dir` through a GapFinder, with the spec's control
// step and pose decimation and the sim_steps of services.json if there is one.
nlohmann::json find_gaps(const std::string& run_dir, double control_dt, uint32_t pose_decimation);

}  // namespace direx::monitor
