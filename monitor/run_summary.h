// The behaviour summary of a run folder: its recording's sensors, controller
// state and motors assembled per robot into a Trajectory (monitor/behaviour.h),
// written as timeline_<robot>.csv and run_summary.json, and appended to
// report.md. `direx-monitor report RUN_DIR` runs it after the plots.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "direx/idl/controller.pb.h"
#include "direx/idl/experiment.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "monitor/behaviour.h"

namespace direx::monitor {

// Thread-safe: the three topics arrive on different DDS threads.
class RunObserver {
 public:
  void on_sensors(const SensorSample& s);
  void on_state(const ControllerState& s);
  void on_motors(const MotorCommand& m);

  double sim_time() const;
  // Latest TLE running mean and speed per robot, for the progress line.
  std::map<uint32_t, std::pair<double, double>> latest() const;

  // Ticks of one episode (0 = each robot's first) for which sensors, controller state and
  // motors all arrived, in order. Commands and controller state name the episode they
  // answer; from writers that do not (episode 0) they belong to the robot's latest
  // episode seen on sensors.
  std::map<uint32_t, Trajectory> trajectories(double control_dt, uint64_t episode = 0) const;
  // The episodes recorded for `robot`, ascending.
  std::vector<uint64_t> episodes(uint32_t robot) const;

 private:
  struct Row {
    double t = 0;
    std::vector<double> sensors;
    double px = 0, py = 0, pz = 0, vx = 0, vy = 0, up_z = 1;
    bool has_sensors = false, has_state = false, has_motors = false;
    double tle = 0, xi_sq = 0, tle_mean = 0, xi_sq_mean = 0;
    std::vector<double> motors;
  };
  static uint64_t Key(uint64_t episode, uint64_t tick) { return episode << 32 | tick; }
  mutable std::mutex mutex_;
  std::map<uint32_t, std::map<uint64_t, Row>> rows_;  // key: episode << 32 | tick
  std::map<uint32_t, uint64_t> episode_;              // latest episode on sensors
  double sim_time_ = 0;
};

// Feeds every sensors, controller_state and motors message of an MCAP
// recording into `observer`. Returns the number of messages used; throws
// std::runtime_error naming the file if it is not a readable recording.
uint64_t observe_recording(const std::string& path, RunObserver& observer);

// Writes RUN_DIR/timeline_<robot>.csv and RUN_DIR/run_summary.json (rolling
// onset, mean speed, behaviour switches per robot; the thresholds used), and
// appends a "Behaviour" section to RUN_DIR/report.md.
// The summary of `trajectories` (no wall-clock or path in it: a seed gives the
// same file in any placement). Returns it.
// `recording`, if not null, goes in as "recording": the segments and gaps of
// the recording set (monitor/gaps.h), with a "Gaps" section in report.md.
nlohmann::json summarize_run(const std::string& run_dir, const ExperimentSpec& spec,
                             const std::map<uint32_t, Trajectory>& trajectories,
                             const nlohmann::json& recording = nullptr);

// Feeds every segment of RUN_DIR's recording set (monitor/segments.h) into
// `observer`; a sample in two segments (a restarted recorder receives the
// writers' recent history again) counts once per (episode, tick).
uint64_t observe_recording_set(const std::string& run_dir, RunObserver& observer);

// summarize_run of RUN_DIR's recording set with RUN_DIR/spec.pbtxt and its
// gaps; throws std::runtime_error / SpecError naming the file that is missing
// or bad.
nlohmann::json summarize_run_dir(const std::string& run_dir);

}  // namespace direx::monitor
