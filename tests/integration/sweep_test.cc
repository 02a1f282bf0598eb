// `direx sweep`: a tiny sweep (2 values x 3 seeds of 1.5 simulated s, each
// run its own `direx run --in-process`) as real processes: one row per run,
// the same rows whatever --jobs, a sweep killed with SIGKILL halfway finishes
// only the missing runs when run again, a failed run is recorded and does not
// stop the others, a bad sweep exits 2 before any folder exists.
// Each test takes its domain from tests/support/domain.h.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "tests/support/domain.h"
#include "tests/support/process.h"
#include "tests/support/wait.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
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

// The sphere of deploy/experiments/sphere_homeokinesis.pbtxt, 1.5 s, two
// learning rates x three seeds.
std::string SweepSpec(const fs::path& dir) {
  const std::string path = (dir / "sweep.pbtxt").string();
  std::ofstream(path)
      << "name: \"tiny\"\n"
         "seed: 1\n"
         "duration_s: 1.5\n"
         "domain_id: "
      << direx::testing::unique_domain_id()
      << "\n"
         "robots { id: 0 kind: SPHERE }\n"
         "sim { sphere { angular_velocity_sensors: true } sensor_noise: 0 fixed_start: true }\n"
         "controller { form: MOTOR_SPACE drive_motors: true ownership_strength: 10\n"
         "  noise { kind: COLORED_UNIFORM strength: 0.1 tau: 0.25 } }\n"
         "sweep {\n"
         "  axes { path: \"controller.eps_c\" values: \"0.05\" values: \"0.3\" }\n"
         "  repeats: 3\n"
         "}\n";
  return path;
}

// Runs `direx sweep ARGS...` to its end; its exit status, stderr in `log`.
int Sweep(std::vector<std::string> args, std::string* log) {
  args.insert(args.begin(), "sweep");
  Process direx(binary("direx"), args);
  const auto code = direx.wait_exit(300s);
  *log = direx.stderr_text();
  EXPECT_TRUE(code.has_value()) << direx.describe();
  return code.value_or(-1);
}

// Finished runs: hash -> the text of their sweep_status.json.
std::map<std::string, std::string> Finished(const fs::path& out) {
  std::map<std::string, std::string> done;
  if (!fs::exists(out / "runs")) return done;
  for (const auto& run : fs::directory_iterator(out / "runs")) {
    const fs::path status = run.path() / "sweep_status.json";
    if (fs::exists(status)) done[run.path().filename().string()] = Read(status);
  }
  return done;
}

// Whether any process has `text` in its command line (a run of the sweep).
bool AnyProcessMentions(const std::string& text) {
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = Read(entry.path() / "cmdline");
    for (char& c : cmdline) c = c == '\0' ? ' ' : c;
    if (cmdline.find(text) != std::string::npos) return true;
  }
  return false;
}

TEST(Sweep, KilledHalfwayFinishesOnlyTheMissingRunsAndJobsGiveTheSameRows) {
  const fs::path dir = ::testing::TempDir() + "sweep_resume";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string spec = SweepSpec(dir);
  const fs::path out = dir / "one";

  // Killed (SIGKILL: no chance to clean up) once two runs have finished.
  {
    Process sweep(binary("direx"), {"sweep", spec, "--out", out.string(), "--jobs", "1"});
    ASSERT_TRUE(direx::testing::wait_until([&] { return Finished(out).size() >= 2; }, 180s))
        << sweep.describe();
    sweep.signal(SIGKILL);
    ASSERT_TRUE(sweep.wait_exit(10s).has_value());
  }
  // Its run in progress stops with it (the launcher gets SIGTERM when its parent dies).
  EXPECT_TRUE(direx::testing::wait_until(
      [&] { return !AnyProcessMentions(out.string() + "/specs"); }, 30s));
  const auto before = Finished(out);
  ASSERT_GE(before.size(), 2u);
  ASSERT_LT(before.size(), 6u);

  std::string log;
  ASSERT_EQ(Sweep({spec, "--out", out.string(), "--jobs", "1"}, &log), 0) << log;
  EXPECT_THAT(log, HasSubstr(std::to_string(before.size()) + " done earlier, " +
                             std::to_string(6 - before.size()) + " to run"));
  const auto after = Finished(out);
  ASSERT_EQ(after.size(), 6u);
  // The runs that had finished were not run again: their status is untouched.
  for (const auto& [hash, status] : before) EXPECT_EQ(after.at(hash), status) << hash;

  const auto rows = Lines(Read(out / "results.csv"));
  ASSERT_EQ(rows.size(), 7u);
  EXPECT_THAT(rows[0], ::testing::StartsWith("run,point,controller.eps_c,seed,status,exit_code,"));
  EXPECT_THAT(rows[0], HasSubstr("robot0.travel_L_per_s"));
  std::set<std::string> seeds;
  for (size_t i = 1; i < rows.size(); ++i) {
    EXPECT_THAT(rows[i], HasSubstr(",ok,,")) << rows[i];
    seeds.insert(rows[i].substr(0, rows[i].find(",ok,")));
  }
  EXPECT_EQ(seeds.size(), 6u);
  EXPECT_THAT(Lines(Read(out / "summary.csv")).front(),
              ::testing::StartsWith("point,controller.eps_c,metric,runs,n,median,iqm,"));
  EXPECT_TRUE(fs::exists(out / "plots" / "robot0_travel_L_per_s__vs__controller_eps_c.png"));

  // Run again: nothing to do.
  ASSERT_EQ(Sweep({spec, "--out", out.string()}, &log), 0) << log;
  EXPECT_THAT(log, HasSubstr("6 done earlier, 0 to run"));

  // Two at once, from scratch: the same rows (and the same summary).
  const fs::path two = dir / "two";
  ASSERT_EQ(Sweep({spec, "--out", two.string(), "--jobs", "2", "--quiet"}, &log), 0) << log;
  EXPECT_EQ(Read(two / "results.csv"), Read(out / "results.csv"));
  EXPECT_EQ(Read(two / "summary.csv"), Read(out / "summary.csv"));
}

TEST(Sweep, AFailedRunIsRecordedAndTheOthersFinish) {
  const fs::path dir = ::testing::TempDir() + "sweep_fail";
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Distributed, so that the recorder's arguments count: with the second
  // value it cannot create its file and exits 1.
  const std::string spec = (dir / "sweep.pbtxt").string();
  std::ofstream(spec)
      << "name: \"fails\"\n"
         "duration_s: 1\n"
         "domain_id: "
      << direx::testing::unique_domain_id()
      << "\n"
         "controller { drive_motors: true }\n"
         "services { name: \"recorder\" binary: \"direx-monitor\" args: \"record\" }\n"
         "services { name: \"controller\" binary: \"direx-controller\" }\n"
         "services { name: \"sim\" binary: \"direx-sim\" }\n"
         "sweep {\n"
         "  axes { path: \"services[0].args\" values: \"record,--out,/proc/direx/none.mcap\" "
         "values: \"record\" }\n"
         "  distributed: true\n"
         "}\n";
  std::string log;
  EXPECT_EQ(Sweep({spec, "--out", (dir / "out").string()}, &log), 1);
  EXPECT_THAT(log, HasSubstr("failed with exit status 1"));
  EXPECT_THAT(log, HasSubstr("/proc/direx/none.mcap"));
  EXPECT_THAT(log, HasSubstr("1 of 2 runs finished, 1 failed"));
  const auto rows = Lines(Read(dir / "out" / "results.csv"));
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_THAT(rows[1], HasSubstr(",failed,1"));
  EXPECT_THAT(rows[2], HasSubstr(",ok,,"));
  // The failure is kept with its log tail; running again does not retry it.
  const fs::path failed = dir / "out" / "runs" / rows[1].substr(0, 16) / "sweep_status.json";
  EXPECT_THAT(Read(failed), HasSubstr("none.mcap"));
  EXPECT_EQ(Sweep({spec, "--out", (dir / "out").string()}, &log), 1);
  EXPECT_THAT(
      log,
      HasSubstr("2 done earlier (1 of them failed; --retry-failed runs them again), 0 to run"));
}

TEST(Sweep, ABadSweepExitsTwoBeforeAnyFolderExists) {
  const fs::path dir = ::testing::TempDir() + "sweep_bad";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string spec = (dir / "bad.pbtxt").string();
  std::string log;
  // A value out of its field's range (idl/field_range.proto), refused before any run.
  std::ofstream(spec) << "name: \"bad\"\ncontroller { drive_motors: true }\nsweep {\n  axes {\n    "
                         "path: \"sim.control_dt\"\n"
                         "    values: \"0.01\"\n    values: \"-1\"\n  }\n}\n";
  EXPECT_EQ(Sweep({spec, "--out", (dir / "out").string()}, &log), 2);
  EXPECT_THAT(
      log,
      HasSubstr(spec + ":4:3: sweep.axes: the run with sim.control_dt=-1 is not a valid spec"));
  EXPECT_THAT(log, HasSubstr("sim.control_dt = -1: must be in (0, 10]"));
  // A path that is no field.
  std::ofstream(spec)
      << "name: \"bad\"\nsweep { axes { path: \"controller.epsc\" values: \"1\" } }\n";
  EXPECT_EQ(Sweep({spec, "--out", (dir / "out").string()}, &log), 2);
  EXPECT_THAT(log, HasSubstr(spec + ":2:16: sweep.axes[0].path"));
  EXPECT_FALSE(fs::exists(dir / "out"));
}

}  // namespace
}  // namespace direx
