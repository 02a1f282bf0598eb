// The primitives experiment end to end (docs/primitives.md): explore, train, tour, in
// one process and over DDS; the trainer on the recording gives the model the live run
// saved, byte for byte. Short settings: 20 s of exploration, 3 primitives x 5 s.
// In both placements the monitor records the NRMSE of every primitive from the trainer's
// `metrics` (metrics.csv, summary.json) and report.md shows it, equal to the model's.
// Each test takes its domain from tests/support/domain.h.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "direx/idl/model.pb.h"
#include "tests/support/domain.h"
#include "tests/support/process.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
namespace fs = std::filesystem;

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t.substr(t.find_last_of('\n') + 1);
}

// The report's number format (monitor/report.cc).
std::string Num(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

// Every primitive's NRMSE as the trainer published it on `metrics` (the model's value):
// in metrics.csv, in summary.json and in report.md's table.
void ExpectNrmseRecorded(const fs::path& run) {
  Model model;
  ASSERT_TRUE(model.ParseFromString(ReadFile(run / "model_0.pb"))) << run;
  ASSERT_GT(model.primitives_size(), 0);
  std::map<std::string, double> csv;  // primitive -> last value
  std::istringstream rows(ReadFile(run / "metrics.csv"));
  for (std::string line; std::getline(rows, line);) {
    std::vector<std::string> f;
    std::istringstream fields(line);
    for (std::string x; std::getline(fields, x, ',');) f.push_back(x);
    if (f.size() == 5 && f[1] == "0" && f[2] == "nrmse") csv[f[3]] = std::stod(f[4]);
  }
  std::ifstream summary_in(run / "summary.json");
  ASSERT_TRUE(summary_in) << "no summary.json in " << run;
  const auto summary = nlohmann::json::parse(summary_in);
  const std::string report = ReadFile(run / "report.md");
  const auto table = report.find("## NRMSE per primitive");
  ASSERT_NE(table, std::string::npos) << run;
  for (int k = 0; k < model.primitives_size(); ++k) {
    const std::string key = std::to_string(k);
    const double nrmse = model.primitives(k).nrmse();
    ASSERT_EQ(csv.count(key), 1u) << "metrics.csv has no nrmse of primitive " << k << " in " << run;
    EXPECT_NEAR(csv[key], nrmse, 1e-9 * std::max(1.0, nrmse)) << "primitive " << k;
    ASSERT_TRUE(summary["nrmse"]["0"].contains(key)) << summary["nrmse"].dump();
    EXPECT_DOUBLE_EQ(summary["nrmse"]["0"][key].get<double>(), nrmse) << "primitive " << k;
    EXPECT_NE(report.find("| 0 | " + key + " | " + Num(nrmse) + " |", table), std::string::npos)
        << "report.md shows no NRMSE " << Num(nrmse) << " for primitive " << k;
  }
  EXPECT_EQ(csv.size(), static_cast<std::size_t>(model.primitives_size()));
}

fs::path RunPrimitives(const std::string& runs, bool in_process) {
  std::vector<std::string> args = {
      "run",
      std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_primitives.pbtxt",
      "--runs-dir",
      runs,
      "--quiet",
      "--set",
      "domain_id=" + std::to_string(direx::testing::unique_domain_id()),
      "--set",
      "trainer.train_at_s=20",
      "--set",
      "trainer.max_primitives=3",
      "--set",
      "player.tour_play_s=5",
      "--set",
      "duration_s=40"};
  if (in_process) args.push_back("--in-process");
  Process direx(binary("direx"), args);
  const auto code = direx.wait_exit(300s);
  EXPECT_TRUE(code.has_value() && *code == 0) << direx.describe();
  return LastLine(direx.stdout_text());
}

TEST(Primitives, ExploresTrainsToursAndTheRecordingGivesTheSameModel) {
  const std::string runs = ::testing::TempDir() + "primitives_runs";
  fs::remove_all(runs);
  const fs::path in_process = RunPrimitives(runs, true);
  ASSERT_TRUE(fs::exists(in_process / "model_0.pb")) << in_process;
  const std::string model = ReadFile(in_process / "model_0.pb");
  ASSERT_FALSE(model.empty());

  // The tour: every primitive played in its own episode, analysed in the report.
  std::ifstream in(in_process / "primitives.json");
  ASSERT_TRUE(in) << "no primitives.json in " << in_process;
  const auto report = nlohmann::json::parse(in)["0"];
  const int k = static_cast<int>(report["primitives"].size());
  EXPECT_GE(k, 1);
  EXPECT_EQ(report["replayed"].get<int>(), k) << report.dump(2);
  EXPECT_NE(ReadFile(in_process / "report.md").find("## Primitives, robot 0"), std::string::npos);
  ExpectNrmseRecorded(in_process);

  // Offline, on the recording: the same bytes.
  Process offline(binary("direx-trainer"),
                  {"--from-recording", (in_process / "recording.mcap").string(), "--out",
                   (in_process / "offline").string()});
  const auto code = offline.wait_exit(120s);
  ASSERT_TRUE(code.has_value() && *code == 0) << offline.describe();
  EXPECT_TRUE(ReadFile(in_process / "offline" / "model_0.pb") == model)
      << "the trainer on the recording gave another model";

  // Over DDS, as separate processes: the same model and the same tour.
  const fs::path distributed = RunPrimitives(runs, false);
  EXPECT_TRUE(ReadFile(distributed / "model_0.pb") == model)
      << "the distributed run trained another model";
  std::ifstream din(distributed / "primitives.json");
  ASSERT_TRUE(din);
  EXPECT_EQ(nlohmann::json::parse(din)["0"], report);
  ExpectNrmseRecorded(distributed);
}

}  // namespace
}  // namespace direx
