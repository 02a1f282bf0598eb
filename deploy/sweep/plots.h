// A sweep's plots: each metric against each swept parameter, drawn by gnuplot
// into SWEEP_DIR/plots/ (as the run report does, monitor/report.cc), and
// SWEEP_DIR/report.md that shows them.
//
// Grid and list designs: one line per combination of the other axes' values,
// the median of each point's seeds with its 95 % bootstrap interval as a band
// and error bars; with more than 8 such combinations, one line of all runs
// at each value of the parameter pooled. Random design: every run as a point.
// A parameter whose values are not all numbers is drawn at equal spacing
// with its values as labels; positive values spanning 100x or more on a log
// axis. Metrics that are the same in every run are not drawn.
#pragma once

#include <string>
#include <vector>

#include "deploy/sweep/design.h"
#include "deploy/sweep/results.h"

namespace direx::sweep {

struct PlotOptions {
  std::string gnuplot = "gnuplot";
  std::vector<std::string> metrics;  // empty = every metric that varies
  int resamples = 2000;              // bootstrap of pooled lines
  uint64_t seed = 1;
};

// Writes SWEEP_DIR/plots/*.{dat,gp,png} and SWEEP_DIR/report.md; returns the
// PNG paths relative to SWEEP_DIR. Throws std::runtime_error naming gnuplot's
// complaint when it fails.
std::vector<std::string> WritePlots(const std::string& sweep_dir, const ExperimentSpec& spec,
                                    const SweepPlan& plan, const std::vector<RunResult>& results,
                                    const std::vector<CellSummary>& cells,
                                    const PlotOptions& options);

}  // namespace direx::sweep
