// `direx run`: the launcher starts the services of a spec, waits for their
// health, runs to the end time and leaves a run folder; a service that dies is
// reported with its name, exit status and last log lines.
// Domain ids 47..48 belong to this file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

#include "tests/support/process.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string last_line(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t.substr(t.find_last_of('\n') + 1);
}

TEST(Launcher, RunsTheSphereExperimentAndLeavesARunFolder) {
  const std::string runs = ::testing::TempDir() + "launcher_runs";
  fs::remove_all(runs);
  Process direx(binary("direx"),
                {"run", std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt",
                 "--runs-dir", runs, "--duration", "3", "--set", "domain_id=47", "--quiet"});
  const auto code = direx.wait_exit(180s);
  ASSERT_TRUE(code.has_value()) << direx.describe();
  ASSERT_EQ(*code, 0) << direx.describe();
  const fs::path run_dir = last_line(direx.stdout_text());
  ASSERT_TRUE(fs::is_directory(run_dir)) << run_dir;
  EXPECT_TRUE(fs::exists(run_dir / "spec.pbtxt"));
  EXPECT_TRUE(fs::exists(run_dir / "logs" / "sim.log"));
  EXPECT_TRUE(fs::exists(run_dir / "logs" / "controller.log"));
  std::ifstream in(run_dir / "run_summary.json");
  const auto summary = nlohmann::json::parse(in);
  ASSERT_EQ(summary["robots"].size(), 1u);
  // 3 s at 100 Hz, minus the last ticks in flight at the stop.
  EXPECT_GE(summary["robots"][0]["steps"].get<int>(), 250) << summary.dump(2);
  EXPECT_TRUE(fs::exists(run_dir / "timeline_0.csv"));
  std::ifstream spec(run_dir / "spec.pbtxt");
  std::stringstream text;
  text << spec.rdbuf();
  EXPECT_THAT(text.str(), HasSubstr("partition: \"" + run_dir.filename().string() + "\""));
}

TEST(Launcher, ReportsAServiceThatDiesWithItsStatusAndLog) {
  const std::string dir = ::testing::TempDir() + "launcher_fail";
  fs::remove_all(dir);
  fs::create_directories(dir);
  // A ping without a responder gives up after its discovery deadline (exit 1).
  std::ofstream(dir + "/spec.pbtxt") << "name: \"fails\"\n"
                                        "services { name: \"lonely\" binary: \"direx-demo-ping\" }\n"
                                        "demo { discovery_timeout_s: 0.5 }\n";
  Process direx(binary("direx"), {"run", dir + "/spec.pbtxt", "--runs-dir", dir, "--set", "domain_id=48"});
  const auto code = direx.wait_exit(60s);
  ASSERT_TRUE(code.has_value()) << direx.describe();
  EXPECT_EQ(*code, 1);
  EXPECT_THAT(direx.stderr_text(), HasSubstr("lonely exited during start-up with 1"));
  EXPECT_THAT(direx.stderr_text(), HasSubstr("no direx-demo-pong answered"));
}

TEST(Launcher, BadSpecExitsTwoNamingTheField) {
  const std::string path = ::testing::TempDir() + "launcher_bad.pbtxt";
  std::ofstream(path) << "controller { eps_cc: 0.1 }\n";
  Process direx(binary("direx"), {"run", path});
  EXPECT_EQ(direx.wait_exit(20s).value_or(-1), 2);
  EXPECT_THAT(direx.stderr_text(), HasSubstr(path + ":1:14"));
  EXPECT_THAT(direx.stderr_text(), HasSubstr("eps_cc"));
}

}  // namespace
}  // namespace direx
