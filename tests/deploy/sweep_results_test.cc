// A sweep's result files: every number of run_summary.json flattened into
// results.csv (one row per run, plan order), summary.csv per point and
// metric, and the resume state read back from run folders.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "deploy/sweep/plots.h"
#include "deploy/sweep/results.h"
#include "deploy/sweep/runner.h"
#include "services/runtime/spec.h"

namespace direx::sweep {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Pair;

std::string Read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

const char* kSummary = R"({
  "seed": 4, "duration_s": 2.0,
  "motion": {"smoothing_s": 1.0},
  "robots": [{"robot": 0, "kind": "SPHERE", "onset_s": null, "steps": 200,
              "axis_switch_times_s": [0.5, 1.5],
              "rolling_modes": {"modes_visited": 2}, "travel_L_per_s": 0.015224222061173605}]
})";

TEST(SweepResults, FlattensEveryNumberOfARunSummary) {
  const auto numbers = FlattenSummary(nlohmann::json::parse(kSummary));
  EXPECT_THAT(numbers, ElementsAre(Pair("duration_s", "2.0"), Pair("motion.smoothing_s", "1.0"),
                                   Pair("robot0.onset_s", ""),
                                   Pair("robot0.rolling_modes.modes_visited", "2"),
                                   Pair("robot0.steps", "200"),
                                   // Written as run_summary.json has it: exact.
                                   Pair("robot0.travel_L_per_s", "0.015224222061173605")));
}

TEST(SweepResults, CsvFieldsAreQuotedOnlyWhenNeeded) {
  EXPECT_EQ(CsvField("0.1"), "0.1");
  EXPECT_EQ(CsvField("{diameter: 2, mass: 1}"), "\"{diameter: 2, mass: 1}\"");
  EXPECT_EQ(CsvField("say \"hi\""), "\"say \"\"hi\"\"\"");
}

SweepPlan TwoByTwo() {
  ExperimentSpec spec = default_spec();
  merge_spec_text(
      R"(sweep { axes { path: "controller.eps_c" values: "0.1" values: "0.2" } repeats: 3 })",
      "s.pbtxt", spec);
  spec.add_robots();
  return ExpandSweep(spec);
}

RunResult Ok(std::vector<std::pair<std::string, std::string>> numbers) {
  RunResult r;
  r.status = RunResult::Status::kOk;
  r.numbers = std::move(numbers);
  return r;
}

TEST(SweepResults, ResultsCsvHasOneRowPerRunInPlanOrder) {
  const SweepPlan plan = TwoByTwo();
  std::vector<RunResult> results(plan.runs.size());
  results[0] = Ok({{"robot0.onset_s", "1.5"}, {"robot0.steps", "200"}});
  results[1].status = RunResult::Status::kFailed;
  results[1].exit_code = 1;
  results[2] = Ok({{"robot0.onset_s", ""}, {"robot0.steps", "200"}, {"extra", "3"}});
  const std::string path = ::testing::TempDir() + "sweep_results.csv";
  WriteResultsCsv(path, plan, results);
  const auto lines = Lines(Read(path));
  ASSERT_EQ(lines.size(), 7u);
  EXPECT_EQ(lines[0],
            "run,point,controller.eps_c,seed,status,exit_code,robot0.onset_s,robot0.steps,extra");
  EXPECT_EQ(lines[1], plan.runs[0].hash + ",0,0.1,1,ok,,1.5,200,");
  EXPECT_EQ(lines[2], plan.runs[1].hash + ",0,0.1,2,failed,1,,,");
  EXPECT_EQ(lines[3], plan.runs[2].hash + ",0,0.1,3,ok,,,200,3");
  EXPECT_EQ(lines[4], plan.runs[3].hash + ",1,0.2,1,pending,,,,");
}

TEST(SweepResults, SummaryPerPointAndMetricOverFinishedRuns) {
  const SweepPlan plan = TwoByTwo();
  std::vector<RunResult> results(plan.runs.size());
  results[0] = Ok({{"m", "1"}, {"onset", ""}});
  results[1] = Ok({{"m", "2"}, {"onset", "4"}});
  results[2] = Ok({{"m", "9"}, {"onset", "6"}});
  results[3] = Ok({{"m", "5"}, {"onset", "1"}});
  results[4].status = RunResult::Status::kFailed;
  const auto cells = Summarise(plan, results, 500, 1);
  ASSERT_EQ(cells.size(), 4u);  // 2 points x 2 metrics
  EXPECT_EQ(cells[0].metric, "m");
  EXPECT_EQ(cells[0].runs, 3u);
  EXPECT_EQ(cells[0].n, 3u);
  EXPECT_DOUBLE_EQ(cells[0].median, 2);
  EXPECT_DOUBLE_EQ(cells[0].iqm, 4);
  EXPECT_GE(cells[0].median_low, 1);
  EXPECT_LE(cells[0].median_high, 9);
  // An onset that never came is no number: 2 of 3 runs have one.
  EXPECT_EQ(cells[1].metric, "onset");
  EXPECT_EQ(cells[1].n, 2u);
  EXPECT_DOUBLE_EQ(cells[1].median, 5);
  // Point 1: one finished run, the failed one is not counted.
  EXPECT_EQ(cells[2].runs, 1u);
  EXPECT_DOUBLE_EQ(cells[2].median, 5);
  EXPECT_EQ(cells[2].median_low, 5);
  // Seeded: the same numbers again.
  const auto again = Summarise(plan, results, 500, 1);
  EXPECT_EQ(again[0].median_low, cells[0].median_low);
  EXPECT_EQ(again[0].iqm_high, cells[0].iqm_high);

  const std::string path = ::testing::TempDir() + "sweep_summary.csv";
  WriteSummaryCsv(path, plan, PointValues(plan), cells);
  const auto lines = Lines(Read(path));
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_EQ(
      lines[0],
      "point,controller.eps_c,metric,runs,n,median,iqm,median_low,median_high,iqm_low,iqm_high");
  EXPECT_THAT(lines[1], ::testing::StartsWith("0,0.1,m,3,3,2,4,"));
  EXPECT_THAT(lines[3], ::testing::StartsWith("1,0.2,m,1,1,5,5,5,5,5,5"));
}

TEST(SweepResults, ARunFolderTellsWhetherItFinished) {
  const fs::path dir = ::testing::TempDir() + "sweep_load";
  fs::remove_all(dir);
  fs::create_directories(dir / "runs" / "a");
  fs::create_directories(dir / "runs" / "b");
  fs::create_directories(dir / "runs" / "c");
  std::ofstream(dir / "runs" / "a" / "sweep_status.json") << R"({"status": "ok", "exit_code": 0})";
  std::ofstream(dir / "runs" / "a" / "run_summary.json") << kSummary;
  std::ofstream(dir / "runs" / "b" / "sweep_status.json")
      << R"({"status": "failed", "exit_code": 3, "log_tail": "boom"})";
  // c: started, never finished (the sweep was killed).
  std::ofstream(dir / "runs" / "c" / "run_summary.json") << kSummary;
  const RunResult a = LoadResult(dir.string(), "a");
  EXPECT_EQ(a.status, RunResult::Status::kOk);
  EXPECT_EQ(a.numbers.size(), 6u);
  const RunResult b = LoadResult(dir.string(), "b");
  EXPECT_EQ(b.status, RunResult::Status::kFailed);
  EXPECT_EQ(b.exit_code, 3);
  EXPECT_EQ(b.log_tail, "boom");
  EXPECT_EQ(LoadResult(dir.string(), "c").status, RunResult::Status::kPending);
  EXPECT_EQ(LoadResult(dir.string(), "none").status, RunResult::Status::kPending);
}

TEST(SweepResults, PlotsEachVaryingMetricAgainstEachAxis) {
  const SweepPlan plan = TwoByTwo();
  std::vector<RunResult> results(plan.runs.size());
  for (size_t i = 0; i < results.size(); ++i) {
    results[i] = Ok({{"varies", std::to_string(i)}, {"constant", "1"}});
  }
  const auto cells = Summarise(plan, results, 100, 1);
  const fs::path dir = ::testing::TempDir() + "sweep_plots";
  fs::remove_all(dir);
  ExperimentSpec spec = default_spec();
  spec.set_name("plots");
  const auto pngs = WritePlots(dir.string(), spec, plan, results, cells, {});
  EXPECT_THAT(pngs, ElementsAre("plots/varies__vs__controller_eps_c.png"));
  EXPECT_GT(fs::file_size(dir / pngs[0]), 1000u);
  EXPECT_THAT(Read(dir / "report.md"), HasSubstr("![plots/varies__vs__controller_eps_c.png]"));
  EXPECT_THAT(Read(dir / "report.md"),
              HasSubstr("6 runs (2 points x seeds): 6 finished, 0 failed"));
}

TEST(SweepResults, DurationsReadAsAPersonWouldSayThem) {
  EXPECT_EQ(FormatDuration(45.2), "45s");
  EXPECT_EQ(FormatDuration(200), "3m20s");
  EXPECT_EQ(FormatDuration(3720), "1h02m");
}

}  // namespace
}  // namespace direx::sweep
