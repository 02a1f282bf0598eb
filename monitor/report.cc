#include "monitor/report.h"

#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <unordered_set>

#include "direx/idl/controller.pb.h"
#include "direx/idl/metric.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "monitor/mcap_reader.h"
#include "monitor/plot_text.h"
#include "monitor/segments.h"

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Data files of the plots, opened on first use, keyed by their file name.
class Series {
 public:
  explicit Series(fs::path dir) : dir_(std::move(dir)) {}
  std::ofstream& operator[](const std::string& name) {
    auto it = files_.find(name);
    if (it == files_.end()) {
      auto f = std::make_unique<std::ofstream>(dir_ / name);
      if (!*f) throw std::runtime_error("cannot write " + (dir_ / name).string());
      f->precision(10);
      it = files_.emplace(name, std::move(f)).first;
    }
    return *it->second;
  }
  bool has(const std::string& name) const { return files_.count(name) > 0; }
  void close() {
    for (auto& [name, f] : files_) f->close();
  }

 private:
  fs::path dir_;
  std::map<std::string, std::unique_ptr<std::ofstream>> files_;
};

// " every K " so that a plot of `file` draws at most about `max_points` of its rows: a
// 100 Hz run of 18 minutes has 108,000 rows per series, and drawing them all is most of a
// report's time (docs/BENCHMARKS.md). Empty when the file is short enough.
std::string Every(const fs::path& file, long max_points = 4000) {
  std::ifstream in(file, std::ios::binary);
  long rows = 0;
  char buffer[1 << 16];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
    rows += std::count(buffer, buffer + in.gcount(), '\n');
  }
  const long k = (rows + max_points - 1) / max_points;
  return k > 1 ? " every " + std::to_string(k) + " " : " ";
}

// What the scan found, for the plots and the text.
struct Collected {
  std::map<std::uint32_t, bool> tle_robots;
  // (topic, robot) -> number of motors
  std::map<std::pair<std::string, std::uint32_t>, int> motors;
  std::map<std::uint32_t, bool> trajectories;
  std::map<std::pair<std::uint32_t, std::string>, double> nrmse;  // (robot, primitive) -> last
  // Every TLE and motor point was placed at its simulated time (tick × the
  // robot's control period, learned from its sensor samples), not at the
  // wall-clock time it was logged.
  bool simulated_time = true;
};

void RunGnuplot(const ReportOptions& options, const fs::path& run_dir,
                const std::string& script_name, const std::string& script) {
  const fs::path script_path = run_dir / "plots" / (script_name + ".gp");
  {
    std::ofstream gp(script_path);
    gp << script;
  }
  const fs::path log = run_dir / "plots" / (script_name + ".log");
  const std::string command = "cd " + Quote(run_dir.string()) + " && " + Quote(options.gnuplot) +
                              " " + Quote("plots/" + script_name + ".gp") + " >" +
                              Quote("plots/" + script_name + ".log") + " 2>&1";  // after the cd
  const int status = std::system(command.c_str());
  if (status != 0 || !fs::exists(run_dir / "plots" / (script_name + ".png"))) {
    std::ifstream in(log);
    std::stringstream err;
    err << in.rdbuf();
    throw std::runtime_error("gnuplot failed on plot '" + script_name + "' (exit " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                             "): " + err.str());
  }
}

std::string Header(const std::string& png, const std::string& title, const std::string& xlabel,
                   const std::string& ylabel) {
  return "set terminal pngcairo size 1000,480 noenhanced font 'Sans,10'\n"
         "set output 'plots/" +
         png +
         "'\n"
         "set title " +
         GpQuote(title) +
         "\n"
         "set xlabel " +
         GpQuote(xlabel) + "\nset ylabel " + GpQuote(ylabel) +
         "\n"
         "set grid\nset key outside right top\n";
}

// Scans the recording: feeds the metrics collector and writes the series.
// One segment of the recording set; `t0` (0 = not yet) is the log time of the
// set's first message, so that the plots of later segments go on from it.
// With `seen` (a set of several segments), a message whose topic and bytes
// an earlier one held is skipped: a restarted recorder receives the writers'
// recent history again.
std::uint64_t ScanRecording(const fs::path& path, MetricsCollector* metrics, Series* series,
                            Collected* found, mcap::ScanResult* scan, std::uint64_t* t0_set,
                            std::unordered_set<std::size_t>* seen) {
  mcap::Reader reader(path.string());
  SensorSample sensor;
  MotorCommand motor;
  ControllerState state;
  Metric metric;
  std::uint64_t& t0 = *t0_set;
  bool first = t0 == 0;
  std::uint64_t messages = 0;
  std::map<std::uint32_t, double> control_dt;  // robot -> sim_time / tick of its samples
  // Simulated time of a robot's tick when its control period is known, else
  // the log time (and the plots say so).
  auto time_of = [&](std::uint32_t robot, std::uint64_t tick, double log_t) {
    const auto it = control_dt.find(robot);
    if (it == control_dt.end()) {
      // The first ticks may be logged before a sensor sample told the period:
      // they are at the start, within two periods of 0.
      if (tick <= 2) return 0.0;
      found->simulated_time = false;
      return log_t;
    }
    return static_cast<double>(tick) * it->second;
  };
  *scan = reader.Scan([&](const mcap::Channel& channel, const mcap::Schema* schema,
                          const mcap::MessageView& m) {
    if (seen != nullptr) {
      const std::size_t h = std::hash<std::string_view>()(m.data) ^
                            (std::hash<std::string>()(channel.topic) * 0x9e3779b97f4a7c15ULL);
      if (!seen->insert(h).second) return;
    }
    if (first) {
      t0 = m.log_time;
      first = false;
    }
    ++messages;
    const std::string type = schema ? schema->name : "";
    ReceivedMessage r;
    r.topic = channel.topic;
    r.type = type;
    r.log_time_ns = m.log_time;
    r.publish_time_ns = m.publish_time == m.log_time ? 0 : m.publish_time;
    r.payload = m.data;
    metrics->Add(r);
    const double t = m.log_time >= t0 ? static_cast<double>(m.log_time - t0) * 1e-9 : 0.0;
    const auto size = static_cast<int>(m.data.size());
    if (type == "direx.ControllerState" && state.ParseFromArray(m.data.data(), size)) {
      const auto& tle = metrics->tle();
      const auto it = tle.find(state.robot_id());
      if (it == tle.end() || !std::isfinite(state.tle())) return;
      series->operator[]("tle_r" + std::to_string(state.robot_id()) + ".dat")
          << time_of(state.robot_id(), state.tick(), t) << ' ' << state.tle() << ' '
          << it->second.running_mean() << '\n';
      found->tle_robots[state.robot_id()] = true;
    } else if (type == "direx.MotorCommand" && motor.ParseFromArray(m.data.data(), size)) {
      const auto key = std::make_pair(channel.topic, motor.robot_id());
      auto& out = (*series)["motors_" + Sanitize(channel.topic) + "_r" +
                            std::to_string(motor.robot_id()) + ".dat"];
      out << time_of(motor.robot_id(), motor.tick(), t);
      for (double v : motor.values()) out << ' ' << v;
      out << '\n';
      found->motors[key] = std::max(found->motors[key], motor.values_size());
    } else if (type == "direx.SensorSample" && sensor.ParseFromArray(m.data.data(), size)) {
      if (sensor.tick() > 0 && sensor.sim_time() > 0) {
        control_dt[sensor.robot_id()] = sensor.sim_time() / static_cast<double>(sensor.tick());
      }
      if (!sensor.has_task()) return;
      (*series)["trajectory_r" + std::to_string(sensor.robot_id()) + ".dat"]
          << sensor.task().position().x() << ' ' << sensor.task().position().y() << '\n';
      found->trajectories[sensor.robot_id()] = true;
    } else if (type == "direx.Metric" && metric.ParseFromArray(m.data.data(), size)) {
      if (metric.name() != "nrmse") return;
      const auto label = metric.labels().find("primitive");
      const std::string primitive = label == metric.labels().end() ? "" : label->second;
      (*series)["nrmse_r" + std::to_string(metric.robot_id()) + "_p" + Sanitize(primitive) + ".dat"]
          << t << ' ' << metric.value() << '\n';
      found->nrmse[{metric.robot_id(), primitive}] = metric.value();
    }
  });
  return messages;
}

// Without a recording: TLE and NRMSE series from metrics.csv.
void ReadMetricsCsv(const fs::path& path, Series* series, Collected* found) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  if (line != MetricsCollector::CsvHeader()) {
    throw std::runtime_error(path.string() + ": first line is not the metrics.csv header '" +
                             MetricsCollector::CsvHeader() + "'");
  }
  std::map<std::uint32_t, std::map<std::string, std::pair<double, double>>>
      tle;  // robot -> t -> (tle, mean)
  int row_number = 1;
  while (std::getline(in, line)) {
    ++row_number;
    std::istringstream row(line);
    std::string time, robot, metric, label, value;
    std::getline(row, time, ',');
    std::getline(row, robot, ',');
    std::getline(row, metric, ',');
    std::getline(row, label, ',');
    std::getline(row, value, ',');
    if (robot.empty()) continue;  // per-topic rows
    try {
      const auto id = static_cast<std::uint32_t>(std::stoul(robot));
      const double v = std::stod(value);
      if (metric == "tle") tle[id][time].first = v;
      if (metric == "tle_running_mean") tle[id][time].second = v;
      if (metric == "nrmse") {
        (*series)["nrmse_r" + robot + "_p" + Sanitize(label) + ".dat"] << time << ' ' << v << '\n';
        found->nrmse[{id, label}] = v;
      }
    } catch (const std::logic_error&) {
      throw std::runtime_error(path.string() + ":" + std::to_string(row_number) + ": bad row '" +
                               line + "'");
    }
  }
  for (const auto& [robot, rows] : tle) {
    // Rows by time: the map's string order is not numeric order.
    std::map<double, std::pair<double, double>> by_time;
    for (const auto& [time, v] : rows) by_time[std::stod(time)] = v;
    auto& out = (*series)["tle_r" + std::to_string(robot) + ".dat"];
    for (const auto& [time, v] : by_time) out << time << ' ' << v.first << ' ' << v.second << '\n';
    found->tle_robots[robot] = true;
  }
}

std::string Num(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

}  // namespace

ReportResult WriteReport(const std::string& run_dir_arg, const ReportOptions& options) {
  const fs::path run_dir(run_dir_arg);
  const fs::path recording = run_dir / "recording.mcap";
  const fs::path metrics_csv = run_dir / "metrics.csv";
  const fs::path summary_json = run_dir / "summary.json";
  const bool have_recording = fs::exists(recording);
  if (!have_recording && !fs::exists(metrics_csv)) {
    throw std::runtime_error("run folder '" + run_dir.string() +
                             "' has neither recording.mcap nor metrics.csv");
  }
  fs::create_directories(run_dir / "plots");
  ReportResult result;
  result.report_path = (run_dir / "report.md").string();
  Series series(run_dir / "plots");
  Collected found;
  json summary;
  std::string source_note;

  if (have_recording) {
    result.source = "recording.mcap";
    // Metrics are recomputed from the recording; the recorder's own files,
    // if any, are kept.
    const bool write_csv = !fs::exists(metrics_csv);
    std::ofstream csv;
    if (write_csv) csv.open(metrics_csv);
    MetricsCollector metrics(options.metrics, write_csv ? &csv : nullptr);
    // Every segment of the set (monitor/segments.h), in order.
    const std::vector<std::string> segments = recording_segments(run_dir.string());
    std::uint64_t t0 = 0;
    std::string truncated;
    std::unordered_set<std::size_t> seen;
    for (const std::string& segment : segments) {
      mcap::ScanResult scan;
      result.messages += ScanRecording(segment, &metrics, &series, &found, &scan, &t0,
                                       segments.size() > 1 ? &seen : nullptr);
      if (!scan.complete) {
        result.recording_truncated = true;
        truncated += (truncated.empty() ? "" : "; ") +
                     (segments.size() > 1 ? fs::path(segment).filename().string() + ": " : "") +
                     scan.stop_reason;
      }
    }
    metrics.Finish();
    summary = metrics.Summary();
    source_note = segments.size() == 1
                      ? "`recording.mcap`"
                      : "`recording.mcap` and " + std::to_string(segments.size() - 1) +
                            " later segment(s) (the recorder was restarted)";
    source_note += ", " + std::to_string(result.messages) + " messages over " +
                   Num(metrics.duration_s()) + " s";
    if (!truncated.empty())
      source_note += " (read up to the last complete record: " + truncated + ")";
    if (!fs::exists(summary_json)) std::ofstream(summary_json) << summary.dump(2) << '\n';
  } else {
    result.source = "metrics.csv";
    ReadMetricsCsv(metrics_csv, &series, &found);
    if (fs::exists(summary_json)) {
      std::ifstream in(summary_json);
      try {
        summary = json::parse(in);
      } catch (const json::exception& e) {
        throw std::runtime_error(summary_json.string() + ": " + e.what());
      }
    }
    source_note = "`metrics.csv` (no recording in the run folder)";
  }
  series.close();

  std::ostringstream md;
  md << "# Run report: " << fs::absolute(run_dir).filename().string() << "\n\n";
  md << "Source: " << source_note << ".\n\n";

  if (summary.contains("topics") && !summary["topics"].empty()) {
    md << "## Topics\n\n| topic | type | messages | rate (Hz) | dropped | late | bad payload | "
          "latency mean (ms) |\n|---|---|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& [topic, t] : summary["topics"].items()) {
      md << "| " << topic << " | " << t.value("type", "") << " | " << t.value("count", 0) << " | "
         << Num(t.value("rate_hz", 0.0)) << " | " << t.value("dropped", 0) << " | "
         << t.value("late", 0) << " | " << t.value("bad_payload", 0) << " | "
         << Num(t.value("latency_mean_ms", 0.0)) << " |\n";
    }
    md << "\n";
  }

  const int window =
      static_cast<int>(summary.contains("params") ? summary["params"].value("tle_window", 0)
                                                  : static_cast<int>(options.metrics.tle_window));
  md << "## Time-loop error (TLE)\n\n";
  if (found.tle_robots.empty()) md << "No controller state in this run.\n\n";
  if (summary.contains("robots") && !summary["robots"].empty()) {
    md << "| robot | samples | last | mean | running mean (last " << window
       << ") | min | max |\n|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& [robot, r] : summary["robots"].items()) {
      md << "| " << robot << " | " << r.value("tle_samples", 0) << " | "
         << Num(r.value("tle_last", 0.0)) << " | " << Num(r.value("tle_mean", 0.0)) << " | "
         << Num(r.value("tle_running_mean", 0.0)) << " | " << Num(r.value("tle_min", 0.0)) << " | "
         << Num(r.value("tle_max", 0.0)) << " |\n";
    }
    md << "\n";
  }
  for (const auto& [robot, unused] : found.tle_robots) {
    const std::string name = "tle_r" + std::to_string(robot);
    const std::string every = Every(run_dir / "plots" / (name + ".dat"));
    RunGnuplot(
        options, run_dir, name,
        Header(name + ".png", "Time-loop error, robot " + std::to_string(robot),
               found.simulated_time ? "simulated time (s)" : "time since the first message (s)",
               "TLE") +
            "plot 'plots/" + name + ".dat'" + every +
            "using 1:2 with lines lw 1 lc rgb '#9ecae1' title 'TLE', "
            "''" +
            every + "using 1:3 with lines lw 2 lc rgb '#08519c' title 'running mean (" +
            std::to_string(window) + " samples)'\n");
    result.plots.push_back("plots/" + name + ".png");
    md << "![TLE, robot " << robot << "](plots/" << name << ".png)\n\n";
  }

  if (!found.motors.empty()) {
    md << "## Motor traces\n\n";
    bool any_motors_topic = false;
    for (const auto& [key, n] : found.motors) any_motors_topic |= key.first == "motors";
    for (const auto& [key, n] : found.motors) {
      if (any_motors_topic && key.first != "motors") continue;
      const std::string name = "motors_" + Sanitize(key.first) + "_r" + std::to_string(key.second);
      std::string plot = "plot ";
      const int shown = std::min(n, options.max_motors);
      const std::string every = Every(run_dir / "plots" / (name + ".dat"));
      for (int i = 0; i < shown; ++i) {
        plot += std::string(i ? ", ''" : "'plots/" + name + ".dat'") + every +
                "using 1:" + std::to_string(i + 2) + " with lines title 'u" + std::to_string(i) +
                "'";
      }
      RunGnuplot(
          options, run_dir, name,
          Header(
              name + ".png",
              "Motor commands on '" + key.first + "', robot " + std::to_string(key.second) +
                  (shown < n ? " (first " + std::to_string(shown) + " of " + std::to_string(n) + ")"
                             : ""),
              found.simulated_time ? "simulated time (s)" : "time since the first message (s)",
              "set-point") +
              "set yrange [-1.1:1.1]\n" + plot + "\n");
      result.plots.push_back("plots/" + name + ".png");
      md << "![motors, robot " << key.second << "](plots/" << name << ".png)\n\n";
    }
  }

  if (!found.nrmse.empty()) {
    md << "## NRMSE per primitive\n\n| robot | primitive | last NRMSE |\n|---:|---:|---:|\n";
    for (const auto& [key, last] : found.nrmse) {
      md << "| " << key.first << " | " << key.second << " | " << Num(last) << " |\n";
    }
    md << "\n";
    std::map<std::uint32_t, std::string> plots;
    for (const auto& [key, unused] : found.nrmse) {
      std::string& plot = plots[key.first];
      plot += std::string(plot.empty() ? "plot " : ", ") + "'plots/nrmse_r" +
              std::to_string(key.first) + "_p" + Sanitize(key.second) +
              ".dat' using 1:2 with linespoints title 'primitive " + key.second + "'";
    }
    for (const auto& [robot, plot] : plots) {
      const std::string name = "nrmse_r" + std::to_string(robot);
      RunGnuplot(options, run_dir, name,
                 Header(name + ".png", "NRMSE per stored primitive, robot " + std::to_string(robot),
                        "time since the first message (s)", "NRMSE") +
                     plot + "\n");
      result.plots.push_back("plots/" + name + ".png");
      md << "![NRMSE, robot " << robot << "](plots/" << name << ".png)\n\n";
    }
  }

  if (!found.trajectories.empty()) {
    md << "## Trajectory (seen from above)\n\n";
    for (const auto& [robot, unused] : found.trajectories) {
      const std::string name = "trajectory_r" + std::to_string(robot);
      const std::string every = Every(run_dir / "plots" / (name + ".dat"));
      RunGnuplot(
          options, run_dir, name,
          Header(name + ".png", "Trajectory of robot " + std::to_string(robot) + " (x-y plane)",
                 "x (m)", "y (m)") +
              "set size ratio -1\n"
              "stats 'plots/" +
              name +
              ".dat' using 1:2 nooutput\n"
              "plot 'plots/" +
              name + ".dat'" + every +
              "using 1:2 with lines lc rgb '#08519c' title 'path', "
              "'' every ::0::0 using 1:2 with points pt 7 ps 1.5 lc rgb '#2ca02c' title 'start', "
              "'' every ::(STATS_records-1) using 1:2 with points pt 7 ps 1.5 lc rgb '#d62728' "
              "title 'end'\n");
      result.plots.push_back("plots/" + name + ".png");
      md << "![trajectory, robot " << robot << "](plots/" << name << ".png)\n\n";
    }
  }

  std::ofstream out(result.report_path);
  if (!out) throw std::runtime_error("cannot write " + result.report_path);
  out << md.str();
  return result;
}

}  // namespace direx::monitor
