#include "monitor/run_summary.h"

#include <cmath>
#include <fstream>

#include "monitor/gaps.h"
#include "monitor/mcap_reader.h"
#include "monitor/segments.h"
#include "services/runtime/spec.h"

namespace direx::monitor {
namespace {

// Motion in body lengths L (monitor/behaviour.h MotionParams): a smoothed speed of
// 0.2 L/s is one body length in 5 s, far above the sub-millimetre wobble of a body at rest
// under sensor noise and below the 1-2 L/s of a developed roll. The 5 s window only
// serves the old window_speed column of the timeline and the axis-switch labels.
constexpr double kWindowS = 5.0;
constexpr double kThresholdLPerS = 0.2;
constexpr double kSmoothingS = 1.0;
constexpr double kTravelWindowS = 10.0;

// Body length: the sphere's diameter (SphereParams default 1 m, sim_server/world.h), the
// hexapod's trunk length (1 m, sim_server/model.cc buildHexapod).
double BodyLength(const ExperimentSpec& spec, RobotKind kind) {
  if (kind == SPHERE && spec.sim().sphere().diameter() > 0) return spec.sim().sphere().diameter();
  return 1.0;
}

double or_null(double v) { return std::isfinite(v) ? v : std::nan(""); }

nlohmann::json number(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

}  // namespace

void RunObserver::on_sensors(const SensorSample& s) {
  // A sample with a NaN or infinite value is no sim's (its divergence resets
  // the episode): one would poison the robot's travel and speed (issue 15).
  const auto& p = s.task().position();
  if (!std::isfinite(s.sim_time()) || !std::isfinite(p.x()) || !std::isfinite(p.y()) ||
      !std::isfinite(p.z()))
    return;
  for (const double v : s.values())
    if (!std::isfinite(v)) return;
  std::lock_guard<std::mutex> lock(mutex_);
  uint64_t& episode = episode_[s.robot_id()];
  episode = std::max(episode, s.episode());
  Row& row = rows_[s.robot_id()][Key(s.episode(), s.tick())];
  row.t = s.sim_time();
  row.sensors.assign(s.values().begin(), s.values().end());
  row.px = s.task().position().x();
  row.py = s.task().position().y();
  row.pz = s.task().position().z();
  row.vx = s.task().velocity().x();
  row.vy = s.task().velocity().y();
  row.up_z = s.task().has_up() ? s.task().up().z() : 1.0;
  row.has_sensors = true;
  sim_time_ = std::max(sim_time_, s.sim_time());
}

void RunObserver::on_state(const ControllerState& s) {
  std::lock_guard<std::mutex> lock(mutex_);
  Row& row =
      rows_[s.robot_id()][Key(s.episode() != 0 ? s.episode() : episode_[s.robot_id()], s.tick())];
  row.tle = s.tle();
  row.xi_sq = s.xi_norm2();
  row.tle_mean = s.tle_mean();
  row.xi_sq_mean = s.xi_norm2_mean();
  row.has_state = true;
}

void RunObserver::on_motors(const MotorCommand& m) {
  std::lock_guard<std::mutex> lock(mutex_);
  Row& row =
      rows_[m.robot_id()][Key(m.episode() != 0 ? m.episode() : episode_[m.robot_id()], m.tick())];
  row.motors.assign(m.values().begin(), m.values().end());
  row.has_motors = true;
}

double RunObserver::sim_time() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return sim_time_;
}

std::map<uint32_t, std::pair<double, double>> RunObserver::latest() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<uint32_t, std::pair<double, double>> out;
  for (const auto& [robot, rows] : rows_) {
    double tle_mean = std::nan(""), speed = std::nan("");
    for (auto it = rows.rbegin(); it != rows.rend(); ++it) {
      if (std::isnan(tle_mean) && it->second.has_state) tle_mean = it->second.tle_mean;
      if (std::isnan(speed) && it->second.has_sensors)
        speed = std::hypot(it->second.vx, it->second.vy);
      if (!std::isnan(tle_mean) && !std::isnan(speed)) break;
    }
    out[robot] = {tle_mean, speed};
  }
  return out;
}

std::vector<uint64_t> RunObserver::episodes(uint32_t robot) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<uint64_t> out;
  const auto it = rows_.find(robot);
  if (it == rows_.end()) return out;
  for (const auto& [key, row] : it->second) {
    const uint64_t e = key >> 32;
    if (out.empty() || out.back() != e) out.push_back(e);
  }
  return out;
}

std::map<uint32_t, Trajectory> RunObserver::trajectories(double control_dt,
                                                         uint64_t episode) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<uint32_t, Trajectory> out;
  for (const auto& [robot, rows] : rows_) {
    Trajectory& tr = out[robot];
    tr.control_dt = control_dt;
    if (rows.empty()) continue;
    const uint64_t wanted = episode != 0 ? episode : rows.begin()->first >> 32;
    for (auto it = rows.lower_bound(Key(wanted, 0));
         it != rows.end() && (it->first >> 32) == wanted; ++it) {
      const Row& row = it->second;
      if (!row.has_sensors || !row.has_state || !row.has_motors) continue;
      tr.num_sensors = static_cast<int>(row.sensors.size());
      tr.num_motors = static_cast<int>(row.motors.size());
      tr.t.push_back(row.t);
      tr.tle.push_back(row.tle);
      tr.xi_sq.push_back(row.xi_sq);
      tr.tle_mean.push_back(row.tle_mean);
      tr.xi_sq_mean.push_back(row.xi_sq_mean);
      tr.motors.insert(tr.motors.end(), row.motors.begin(), row.motors.end());
      tr.sensors.insert(tr.sensors.end(), row.sensors.begin(), row.sensors.end());
      tr.clean.insert(tr.clean.end(), row.sensors.begin(), row.sensors.end());
      tr.px.push_back(row.px);
      tr.py.push_back(row.py);
      tr.pz.push_back(row.pz);
      tr.vx.push_back(row.vx);
      tr.vy.push_back(row.vy);
      tr.speed.push_back(std::hypot(row.vx, row.vy));
      tr.up_z.push_back(row.up_z);
    }
  }
  return out;
}

uint64_t observe_recording(const std::string& path, RunObserver& observer) {
  mcap::Reader reader(path);
  uint64_t used = 0;
  SensorSample sensors;
  ControllerState state;
  MotorCommand motors;
  // A killed recorder leaves a truncated file: the scan reads up to its last
  // complete record.
  reader.Scan(
      [&](const mcap::Channel& channel, const mcap::Schema*, const mcap::MessageView& message) {
        const auto size = static_cast<int>(message.data.size());
        if (channel.topic == "sensors" && sensors.ParseFromArray(message.data.data(), size)) {
          observer.on_sensors(sensors);
        } else if (channel.topic == "controller_state" &&
                   state.ParseFromArray(message.data.data(), size)) {
          observer.on_state(state);
        } else if (channel.topic == "motors" && motors.ParseFromArray(message.data.data(), size)) {
          observer.on_motors(motors);
        } else {
          return;
        }
        ++used;
      });
  return used;
}

nlohmann::json summarize_run(const std::string& run_dir, const ExperimentSpec& spec,
                             const std::map<uint32_t, Trajectory>& trajectories,
                             const nlohmann::json& recording) {
  nlohmann::json robots = nlohmann::json::array();
  std::ofstream md(run_dir + "/report.md", std::ios::app);
  md << "\n## Behaviour (direx launcher)\n\n"
     << "Lengths in body lengths L (sphere: diameter; hexapod: trunk length). Onset: first "
        "passage of the smoothed speed (exponential average of the planar velocity, time "
        "constant "
     << kSmoothingS << " s) through " << kThresholdLPerS
     << " L/s. Travel: |p_end - p_start| / T; sway: RMS of the velocity about its smoothed "
        "value.\n\n"
     << "| robot | kind | steps | onset (s) | travel (L/s) | travel per " << kTravelWindowS
     << " s (L/s) | path rate (L/s) | sway (L/s) | rolling modes |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [robot, tr] : trajectories) {
    RobotKind kind = SPHERE;
    for (const auto& r : spec.robots()) {
      if (r.id() == robot) kind = r.kind();
    }
    const std::string csv = run_dir + "/timeline_" + std::to_string(robot) + ".csv";
    nlohmann::json entry = {{"robot", robot},
                            {"kind", RobotKind_Name(kind)},
                            {"steps", tr.steps()},
                            {"timeline", "timeline_" + std::to_string(robot) + ".csv"}};
    if (tr.steps() == 0) {
      robots.push_back(entry);
      continue;
    }
    MotionParams motion;
    motion.body_length_m = BodyLength(spec, kind);
    motion.smoothing_s = kSmoothingS;
    motion.onset_threshold = kThresholdLPerS;
    motion.travel_window_s = kTravelWindowS;
    WriteCsv(tr, kWindowS, csv, 1, &motion);
    const MotionSummary m = SummariseMotion(tr, motion);
    double mean_instant_speed = 0;
    for (double v : tr.speed) mean_instant_speed += v;
    mean_instant_speed /= static_cast<double>(tr.steps()) * motion.body_length_m;
    entry.update({{"body_length_m", motion.body_length_m},
                  {"onset_s", number(m.onset_s)},
                  {"moving_fraction", number(m.moving_fraction)},
                  {"travel_L_per_s", number(m.travel_rate)},
                  {"travel_windowed_L_per_s", number(m.windowed_travel_rate)},
                  {"path_rate_L_per_s", number(m.path_rate)},
                  {"sway_rms_L_per_s", number(m.sway_rms)},
                  {"smoothed_speed_median_L_per_s", number(m.smoothed_speed_median)},
                  {"mean_instant_speed_L_per_s", number(mean_instant_speed)},
                  {"net_distance_m", number(m.travel_rate * motion.body_length_m *
                                            static_cast<double>(tr.steps() - 1) * tr.control_dt)}});
    std::string modes_cell = "–";
    if (kind == SPHERE) {
      const auto s = SummariseSphere(tr, kWindowS, kThresholdLPerS * motion.body_length_m);
      entry.update({{"axis_switches", s.axis_switches},
                    {"axis_switch_times_s", s.switch_times},
                    {"tle_median", number(s.tle_median)},
                    {"tle_median_rolling", number(s.tle_rolling_median)},
                    {"tle_median_at_switches", number(s.tle_switch_median)}});
      if (spec.sim().sphere().angular_velocity_sensors()) {
        RollingModeParams rp;
        rp.omega_offset = 3 + (spec.sim().sphere().motor_sensors() ? 3 : 0);
        const RollingModes r = SummariseRollingModes(tr, motion, rp);
        entry["rolling_modes"] = {{"modes_visited", r.modes_visited},
                                  {"directions_visited", r.directions_visited},
                                  {"mode_changes", r.mode_changes},
                                  {"labelled_fraction", number(r.labelled_fraction)},
                                  {"occupancy_entropy_bits", number(r.occupancy_entropy_bits)}};
        modes_cell = std::to_string(r.modes_visited);
      }
    } else {
      const auto h = SummariseHexapod(tr);
      entry.update({{"mean_joint_amplitude", number(h.mean_amplitude)},
                    {"mean_abs_joint_correlation", number(h.mean_abs_correlation)},
                    {"upright_fraction", number(h.upright_fraction)},
                    {"dominant_freq_hz", number(h.dominant_freq_hz)}});
    }
    md << "| " << robot << " | " << (kind == SPHERE ? "sphere" : "hexapod") << " | " << tr.steps()
       << " | " << or_null(m.onset_s) << " | " << m.travel_rate << " | " << m.windowed_travel_rate
       << " | " << m.path_rate << " | " << m.sway_rms << " | " << modes_cell << " |\n";
    robots.push_back(entry);
  }
  // Nothing here depends on the wall clock or the run folder: the same seed
  // gives the same file, whatever the placement.
  nlohmann::json summary = {{"seed", spec.seed()},
                            {"duration_s", spec.duration_s()},
                            {"motion",
                             {{"smoothing_s", kSmoothingS},
                              {"onset_threshold_L_per_s", kThresholdLPerS},
                              {"travel_window_s", kTravelWindowS}}},
                            {"robots", robots}};
  if (!recording.is_null()) {
    summary["recording"] = recording;
    // A field as text ("" if absent); dump(), not get<>(): GCC 12 sees a null
    // pointer in nlohmann's inlined arithmetic conversions.
    auto text = [](const nlohmann::json& j, const char* key) -> std::string {
      const auto it = j.find(key);
      if (it == j.end()) return "";
      return it->is_string() ? it->get_ref<const std::string&>() : it->dump();
    };
    md << "\n## Gaps (recording set)\n\n"
       << text(recording, "segments")
       << " segment(s). Samples the sim published that no segment holds, and runs of at least "
       << text(recording, "held_min_run")
       << " steps the sim took with the last command held (its driver was down), by the "
          "sim's step (monitor/gaps.h).\n\n";
    const auto gaps = recording.find("gaps");
    const auto held = recording.find("held");
    if ((gaps == recording.end() || gaps->empty()) && (held == recording.end() || held->empty())) {
      md << "None.\n";
    } else {
      md << "| kind | topic | robot | from step | to step | samples | from t (s) | to t (s) |\n"
            "|---|---|---|---|---|---|---|---|\n";
      for (const auto& [kind, list] : {std::pair{"missing", gaps}, std::pair{"held", held}}) {
        if (list == recording.end()) continue;
        for (const auto& g : *list) {
          md << "| " << kind << " | " << text(g, "topic") << " | " << text(g, "robot") << " | "
             << text(g, "from_step") << " | " << text(g, "to_step") << " | " << text(g, "samples")
             << " | " << text(g, "from_t") << " | " << text(g, "to_t") << " |\n";
        }
      }
    }
  }
  std::ofstream(run_dir + "/run_summary.json") << summary.dump(2) << std::endl;
  return summary;
}

uint64_t observe_recording_set(const std::string& run_dir, RunObserver& observer) {
  const std::vector<std::string> segments = recording_segments(run_dir);
  if (segments.empty()) throw std::runtime_error(run_dir + ": no recording.mcap");
  uint64_t used = 0;
  for (const std::string& path : segments) used += observe_recording(path, observer);
  return used;
}

nlohmann::json summarize_run_dir(const std::string& run_dir) {
  const ExperimentSpec spec = load_spec(run_dir + "/spec.pbtxt", {});
  const double dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
  RunObserver recorded;
  observe_recording_set(run_dir, recorded);
  return summarize_run(run_dir, spec, recorded.trajectories(dt),
                       find_gaps(run_dir, dt, spec.sim().pose_decimation()));
}

}  // namespace direx::monitor
