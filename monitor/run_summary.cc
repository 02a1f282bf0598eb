#include "monitor/run_summary.h"

#include <cmath>
#include <fstream>

#include "monitor/mcap_reader.h"
#include "services/runtime/spec.h"

namespace direx::monitor {
namespace {

// Coherent rolling: net displacement over a 5 s window of at least 0.2 m/s.
// The sphere is 1 m across: 0.2 m/s is one body length in 5 s, well above the
// sub-centimetre wobble of a sphere at rest under sensor noise, and below the
// 1-2 m/s of a fully developed roll (docs/results/controller.md).
constexpr double kWindowS = 5.0;
constexpr double kThreshold = 0.2;

double or_null(double v) { return std::isfinite(v) ? v : std::nan(""); }

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

void RunObserver::on_sensors(const SensorSample& s) {
  std::lock_guard<std::mutex> lock(mutex_);
  Row& row = rows_[s.robot_id()][s.tick()];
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
  Row& row = rows_[s.robot_id()][s.tick()];
  row.tle = s.tle();
  row.xi_sq = s.xi_norm2();
  row.tle_mean = s.tle_mean();
  row.xi_sq_mean = s.xi_norm2_mean();
  row.has_state = true;
}

void RunObserver::on_motors(const MotorCommand& m) {
  std::lock_guard<std::mutex> lock(mutex_);
  Row& row = rows_[m.robot_id()][m.tick()];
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
      if (std::isnan(speed) && it->second.has_sensors) speed = std::hypot(it->second.vx, it->second.vy);
      if (!std::isnan(tle_mean) && !std::isnan(speed)) break;
    }
    out[robot] = {tle_mean, speed};
  }
  return out;
}

std::map<uint32_t, Trajectory> RunObserver::trajectories(double control_dt) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<uint32_t, Trajectory> out;
  for (const auto& [robot, rows] : rows_) {
    Trajectory& tr = out[robot];
    tr.control_dt = control_dt;
    for (const auto& [tick, row] : rows) {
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
  reader.Scan([&](const mcap::Channel& channel, const mcap::Schema*,
                  const mcap::MessageView& message) {
    const auto size = static_cast<int>(message.data.size());
    if (channel.topic == "sensors" && sensors.ParseFromArray(message.data.data(), size)) {
      observer.on_sensors(sensors);
    } else if (channel.topic == "controller_state" && state.ParseFromArray(message.data.data(), size)) {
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
                             const std::map<uint32_t, Trajectory>& trajectories) {
  nlohmann::json robots = nlohmann::json::array();
  std::ofstream md(run_dir + "/report.md", std::ios::app);
  md << "\n## Behaviour (direx launcher)\n\n"
     << "Coherent motion: net planar displacement over a " << kWindowS << " s window of at least "
     << kThreshold << " m/s.\n\n"
     << "| robot | kind | steps | onset of rolling (s) | mean speed (m/s) | net distance (m) | "
        "behaviour switches | TLE median |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& [robot, tr] : trajectories) {
    RobotKind kind = SPHERE;
    for (const auto& r : spec.robots()) {
      if (r.id() == robot) kind = r.kind();
    }
    const std::string csv = run_dir + "/timeline_" + std::to_string(robot) + ".csv";
    nlohmann::json entry = {{"robot", robot}, {"kind", RobotKind_Name(kind)}, {"steps", tr.steps()},
                            {"timeline", "timeline_" + std::to_string(robot) + ".csv"}};
    if (tr.steps() == 0) {
      robots.push_back(entry);
      continue;
    }
    WriteCsv(tr, kWindowS, csv);
    if (kind == SPHERE) {
      const auto s = SummariseSphere(tr, kWindowS, kThreshold);
      entry.update({{"onset_s", number(s.onset_s)},
                    {"rolling_fraction", number(s.rolling_fraction)},
                    {"mean_speed", number(s.mean_speed)},
                    {"net_distance", number(s.net_distance)},
                    {"path_length", number(s.path_length)},
                    {"behaviour_switches", s.axis_switches},
                    {"switch_times_s", s.switch_times},
                    {"tle_median", number(s.tle_median)},
                    {"tle_median_rolling", number(s.tle_rolling_median)},
                    {"tle_median_at_switches", number(s.tle_switch_median)}});
      md << "| " << robot << " | sphere | " << tr.steps() << " | " << or_null(s.onset_s) << " | " << s.mean_speed
         << " | " << s.net_distance << " | " << s.axis_switches << " | " << s.tle_median << " |\n";
    } else {
      const auto h = SummariseHexapod(tr);
      entry.update({{"mean_joint_amplitude", number(h.mean_amplitude)},
                    {"mean_abs_joint_correlation", number(h.mean_abs_correlation)},
                    {"net_distance", number(h.net_distance)},
                    {"mean_speed", number(h.mean_speed)},
                    {"upright_fraction", number(h.upright_fraction)},
                    {"dominant_freq_hz", number(h.dominant_freq_hz)}});
      md << "| " << robot << " | hexapod | " << tr.steps() << " | – | " << h.mean_speed << " | " << h.net_distance
         << " | – | – |\n";
    }
    robots.push_back(entry);
  }
  // Nothing here depends on the wall clock or the run folder: the same seed
  // gives the same file, whatever the placement.
  const nlohmann::json summary = {{"seed", spec.seed()},
                                  {"duration_s", spec.duration_s()},
                                  {"window_s", kWindowS},
                                  {"threshold_m_per_s", kThreshold},
                                  {"robots", robots}};
  std::ofstream(run_dir + "/run_summary.json") << summary.dump(2) << std::endl;
  return summary;
}

nlohmann::json summarize_run_dir(const std::string& run_dir) {
  const ExperimentSpec spec = load_spec(run_dir + "/spec.pbtxt", {});
  const double dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
  RunObserver recorded;
  observe_recording(run_dir + "/recording.mcap", recorded);
  return summarize_run(run_dir, spec, recorded.trajectories(dt));
}

}  // namespace direx::monitor
