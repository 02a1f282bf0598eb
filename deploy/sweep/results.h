// A sweep's result files: results.csv (one row per run: run hash, point, the
// swept values, seed, status, then every number of the run's
// run_summary.json) and summary.csv (one row per design point and metric:
// median, interquartile mean and their 95 % bootstrap intervals over the
// point's seeds). Rows are in plan order, so the same sweep gives the same
// files whichever backend ran it.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "deploy/sweep/design.h"

namespace direx::sweep {

// The outcome of one run, as its run folder records it (sweep_status.json).
struct RunResult {
  enum class Status { kPending, kOk, kFailed };
  Status status = Status::kPending;
  int exit_code = 0;
  double wall_s = 0;
  std::string log_tail;  // failed runs: the last lines of the launcher's log
  // (column, number as run_summary.json writes it; "" for null)
  std::vector<std::pair<std::string, std::string>> numbers;
};

const char* to_string(RunResult::Status status);

// Every number of a run_summary.json, flattened: object keys joined with '.',
// an element of an array of objects named robot<id> when it has a "robot"
// field (which is then no column), else key[i]. Arrays of numbers (their length varies between
// runs), strings and the top-level seed (a column of its own) are left out. A null (an onset that
// never came) is "".
std::vector<std::pair<std::string, std::string>> FlattenSummary(const nlohmann::json& summary);

// A CSV field, quoted when it holds a comma, a quote or a line break.
std::string CsvField(const std::string& text);

// The metric columns of `results`: every flattened name, in order of first
// appearance along the plan.
std::vector<std::string> MetricColumns(const std::vector<RunResult>& results);

// results[i] belongs to plan.runs[i].
void WriteResultsCsv(const std::string& path, const SweepPlan& plan,
                     const std::vector<RunResult>& results);

// One row of summary.csv.
struct CellSummary {
  size_t point = 0;
  std::string metric;
  size_t runs = 0;  // finished runs of the point
  size_t n = 0;     // of them, with a number for this metric
  double median = 0, iqm = 0;
  double median_low = 0, median_high = 0, iqm_low = 0, iqm_high = 0;
};

// Per point and metric, over the point's finished runs. The bootstrap of
// point p and metric m is seeded with derive_seed(seed, "bootstrap:" + m, p).
std::vector<CellSummary> Summarise(const SweepPlan& plan, const std::vector<RunResult>& results,
                                   int resamples, uint64_t seed);

void WriteSummaryCsv(const std::string& path, const SweepPlan& plan,
                     const std::vector<std::vector<std::string>>& point_values,
                     const std::vector<CellSummary>& cells);

// The values of each design point, in point order.
std::vector<std::vector<std::string>> PointValues(const SweepPlan& plan);

}  // namespace direx::sweep
