// The run report: report.md with PNG plots drawn by gnuplot, from a run
// folder's recording.mcap (preferred; a truncated recording is read up to its
// last complete record) or, without a recording, from its metrics.csv.
//
// Plots: TLE over time with its running mean (per robot), motor traces (per
// robot), NRMSE per primitive over time, and the robot's trajectory seen from
// above (x-y of SensorSample.task.position).
#pragma once

#include <string>
#include <vector>

#include "monitor/metrics.h"

namespace direx::monitor {

struct ReportOptions {
  std::string gnuplot = "gnuplot";  // the executable
  MetricsParams metrics;            // used when the report recomputes metrics
  // Motor traces show at most this many motors per robot.
  int max_motors = 8;
};

struct ReportResult {
  std::string report_path;         // RUN_DIR/report.md
  std::vector<std::string> plots;  // PNG paths, relative to RUN_DIR
  std::string source;              // "recording.mcap" or "metrics.csv"
  bool recording_truncated = false;
  std::uint64_t messages = 0;
};

// Writes RUN_DIR/report.md and RUN_DIR/plots/*.png (with the .dat and .gp
// files gnuplot read). When the recording exists, metrics.csv and
// summary.json are also written if the run folder does not have them yet.
// Throws std::runtime_error naming the file when RUN_DIR has neither input,
// or naming the plot when gnuplot fails.
ReportResult WriteReport(const std::string& run_dir, const ReportOptions& options = {});

}  // namespace direx::monitor
