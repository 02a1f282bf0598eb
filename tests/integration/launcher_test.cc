// `direx run`: the launcher starts the services of a spec, waits for their
// health, runs to the end time and leaves a run folder; a service that dies is
// reported with its name, exit status and last log lines.
// Each test takes its domain from tests/support/domain.h.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "direx/idl/controller.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "monitor/mcap_reader.h"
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

std::string Domain() { return "domain_id=" + std::to_string(direx::testing::unique_domain_id()); }

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string last_line(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t.substr(t.find_last_of('\n') + 1);
}

TEST(Launcher, RunsTheSphereExperimentAndLeavesARunFolder) {
  const std::string runs = ::testing::TempDir() + "launcher_runs";
  fs::remove_all(runs);
  Process direx(
      binary("direx"),
      {"run", std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt",
       "--runs-dir", runs, "--duration", "3", "--set", Domain(), "--quiet"});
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
  // The wiring is right, but the recorder cannot create its file (exit 1).
  std::ofstream(dir + "/spec.pbtxt")
      << "name: \"fails\"\n"
         "services { name: \"recorder\" binary: \"direx-monitor\" "
         "args: \"record\" args: \"--out\" args: \"/proc/direx/none.mcap\" }\n";
  Process direx(binary("direx"),
                {"run", dir + "/spec.pbtxt", "--runs-dir", dir, "--set", Domain()});
  const auto code = direx.wait_exit(60s);
  ASSERT_TRUE(code.has_value()) << direx.describe();
  EXPECT_EQ(*code, 1);
  EXPECT_THAT(direx.stderr_text(), HasSubstr("recorder exited during start-up with 1"));
  EXPECT_THAT(direx.stderr_text(), HasSubstr("/proc/direx/none.mcap"));
}

TEST(Launcher, BadSpecExitsTwoNamingTheField) {
  const std::string path = ::testing::TempDir() + "launcher_bad.pbtxt";
  std::ofstream(path) << "controller { eps_cc: 0.1 }\n";
  Process direx(binary("direx"), {"run", path});
  EXPECT_EQ(direx.wait_exit(20s).value_or(-1), 2);
  EXPECT_THAT(direx.stderr_text(), HasSubstr(path + ":1:14"));
  EXPECT_THAT(direx.stderr_text(), HasSubstr("eps_cc"));
}

// Runs `direx run SPEC ARGS...` to its end and returns the run folder.
fs::path RunToEnd(const std::string& spec, std::vector<std::string> args,
                  std::string* log = nullptr) {
  args.insert(args.begin(), {"run", spec});
  Process direx(binary("direx"), args);
  const auto code = direx.wait_exit(240s);
  if (log != nullptr) *log = direx.stderr_text();
  EXPECT_TRUE(code.has_value()) << direx.describe();
  EXPECT_EQ(code.value_or(-1), 0) << direx.describe();
  return last_line(direx.stdout_text());
}

// Every payload of the per-step topics, in recorded order per topic, with the
// writer's wall-clock fields cleared (they differ between any two runs).
std::map<std::string, std::vector<std::string>> Payloads(const fs::path& recording) {
  std::map<std::string, std::vector<std::string>> out;
  monitor::mcap::Reader reader(recording.string());
  reader.Scan([&](const monitor::mcap::Channel& channel, const monitor::mcap::Schema*,
                  const monitor::mcap::MessageView& m) {
    const int size = static_cast<int>(m.data.size());
    if (channel.topic == "sensors") {
      SensorSample s;
      EXPECT_TRUE(s.ParseFromArray(m.data.data(), size));
      s.clear_publish_time_ns();
      s.clear_achieved_rtf();
      s.clear_lag_s();
      out[channel.topic].push_back(s.SerializeAsString());
    } else if (channel.topic == "motors" || channel.topic == "exploration") {
      MotorCommand c;
      EXPECT_TRUE(c.ParseFromArray(m.data.data(), size));
      c.clear_publish_time_ns();
      out[channel.topic].push_back(c.SerializeAsString());
    } else if (channel.topic == "controller_state") {
      out[channel.topic].push_back(std::string(m.data));
    }
  });
  return out;
}

// The same spec and seed give the same messages and the same timeline, byte
// for byte, whether the components run as processes over DDS or in one
// process on the in-memory bus.
TEST(Launcher, InProcessAndDistributedRunsGiveTheSameMessages) {
  const std::string spec =
      std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt";
  for (const std::string kind : {"SPHERE", "HEXAPOD"}) {
    const std::string runs = ::testing::TempDir() + "launcher_placements_" + kind;
    fs::remove_all(runs);
    // A lock-step miss (a command later than the timeout) holds the last
    // command and so changes the run: on a loaded machine give it room.
    const std::vector<std::string> common = {"--runs-dir", runs,
                                             "--duration", "3",
                                             "--set",      Domain(),
                                             "--set",      "robots[0].kind=" + kind,
                                             "--set",      "sim.lockstep_timeout_s=60",
                                             "--quiet"};
    std::vector<std::string> in_process = common;
    in_process.push_back("--in-process");
    const fs::path a = RunToEnd(spec, in_process);
    const fs::path b = RunToEnd(spec, common);
    ASSERT_NE(a, b);
    const auto services = nlohmann::json::parse(ReadFile(b / "services.json"));
    const auto& sim = services.at("services").at("sim");
    EXPECT_FALSE(sim.contains("lockstep_miss") && sim.at("lockstep_miss") != 0) << sim.dump();
    ASSERT_TRUE(fs::exists(a / "timeline_0.csv")) << a;
    ASSERT_TRUE(fs::exists(b / "timeline_0.csv")) << b;
    EXPECT_TRUE(fs::exists(a / "logs" / "node.log"));
    EXPECT_TRUE(fs::exists(b / "logs" / "sim.log"));
    EXPECT_EQ(ReadFile(a / "timeline_0.csv"), ReadFile(b / "timeline_0.csv")) << kind;
    EXPECT_EQ(ReadFile(a / "run_summary.json"), ReadFile(b / "run_summary.json")) << kind;
    const auto pa = Payloads(a / "recording.mcap");
    const auto pb = Payloads(b / "recording.mcap");
    for (const char* topic : {"sensors", "motors", "exploration", "controller_state"}) {
      ASSERT_EQ(pa.count(topic), 1u) << kind << " " << topic;
      EXPECT_EQ(pa.at(topic).size(), 300u) << kind << " " << topic;
      EXPECT_TRUE(pa.at(topic) == pb.at(topic))
          << kind << " " << topic << ": " << pa.at(topic).size() << " vs " << pb.at(topic).size()
          << " messages";
    }
  }
}

// A reader that joins 3 s late holds the sim until it has matched: it gets
// every tick, though 2,000 lock-step ticks take well under 3 s and the
// sensors history (1,024 per robot) could not have kept them all.
TEST(Launcher, StartBarrierWaitsForASlowReader) {
  const std::string dir = ::testing::TempDir() + "launcher_barrier";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir + "/spec.pbtxt")
      << "name: \"barrier\"\n"
         "duration_s: 20\n"
         "robots { id: 0 }\n"
         "controller { drive_motors: true ownership_strength: 10 }\n"
         "services { name: \"monitor\" binary: \"direx-monitor\" args: \"record\" }\n"
         "services { name: \"controller\" binary: \"direx-controller\" }\n"
         "services { name: \"slow\" binary: \"direx-test-slow-reader\" }\n"
         "services { name: \"sim\" binary: \"direx-sim\" }\n";
  std::string log;
  const fs::path run =
      RunToEnd(dir + "/spec.pbtxt", {"--runs-dir", dir, "--set", Domain(), "--quiet"}, &log);
  EXPECT_THAT(ReadFile(run / "logs" / "slow.log"), HasSubstr("ticks 2000 first 0 last 1999"))
      << log;
  std::ifstream in(run / "summary.json");
  const auto summary = nlohmann::json::parse(in);
  for (const char* topic : {"sensors", "motors", "exploration", "controller_state"}) {
    EXPECT_EQ(summary["topics"][topic]["count"], 2000) << topic;
    EXPECT_EQ(summary["topics"][topic]["dropped"], 0) << topic;
  }
}

// A subscription that no service publishes refuses the run before any
// process starts or any folder exists.
TEST(Launcher, RefusesAnUnpublishedSubscriptionBeforeMakingAFolder) {
  const std::string dir = ::testing::TempDir() + "launcher_wiring";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir + "/spec.pbtxt") << "robots { id: 0 }\n"
                                        "services { name: \"sim\" binary: \"direx-sim\" }\n";
  Process direx(binary("direx"), {"run", dir + "/spec.pbtxt", "--runs-dir", dir + "/runs"});
  EXPECT_EQ(direx.wait_exit(60s).value_or(-1), 2) << direx.describe();
  EXPECT_THAT(
      direx.stderr_text(),
      HasSubstr("sim subscribes to 'motors' (direx.MotorCommand, command, exclusive ownership), "
                "which no service of this run publishes"));
  EXPECT_FALSE(fs::exists(dir + "/runs"));
}

TEST(Launcher, RefusesNamesThatWouldEscapeTheRunsAndBinaryFolders) {
  const std::string dir = ::testing::TempDir() + "launcher_names";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"name: \"../escape\"\n", "name = \"../escape\": must be one path component"},
      {"services { name: \"sh\" binary: \"../../../../bin/sh\" args: \"-c\" args: \"touch /tmp/x\" "
       "}\n",
       "services[0].binary"},
      {"services { name: \"../log\" binary: \"direx-sim\" }\n", "services[0].name"}};
  for (const auto& [text, expected] : cases) {
    std::ofstream(dir + "/spec.pbtxt") << text;
    Process direx(binary("direx"), {"run", dir + "/spec.pbtxt", "--runs-dir", dir + "/runs"});
    EXPECT_EQ(direx.wait_exit(20s).value_or(-1), 2) << text << direx.describe();
    EXPECT_THAT(direx.stderr_text(), HasSubstr(expected)) << text;
    EXPECT_FALSE(fs::exists(dir + "/runs")) << text;
  }
}

TEST(Launcher, ARunsDirThatCannotBeCreatedIsAClearError) {
  const std::string file = ::testing::TempDir() + "launcher_runs_is_a_file";
  std::ofstream(file) << "not a folder\n";
  Process direx(binary("direx"), {"run", "--runs-dir", file + "/runs", "--set", Domain(), "--set",
                                  "controller.drive_motors=true"});
  EXPECT_EQ(direx.wait_exit(60s).value_or(-1), 2) << direx.describe();
  EXPECT_THAT(direx.stderr_text(), HasSubstr("cannot create the run folder " + file + "/runs/"));
}

// The pids of live processes whose command line contains `text`.
std::vector<int> ProcessesWith(const std::string& text) {
  std::vector<int> pids;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = ReadFile(entry.path() / "cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find(text) != std::string::npos) pids.push_back(std::stoi(name));
  }
  return pids;
}

TEST(Launcher, ServicesStopWhenTheLauncherIsKilled) {
  const std::string runs = ::testing::TempDir() + "launcher_killed";
  fs::remove_all(runs);
  Process direx(
      binary("direx"),
      {"run", std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt",
       "--runs-dir", runs, "--duration", "100000", "--set", Domain(), "--quiet"});
  ASSERT_TRUE(direx.wait_for_stderr("services ready", 120s)) << direx.describe();
  ASSERT_EQ(ProcessesWith(runs + "/").size(), 3u);  // recorder, controller, sim
  direx.signal(SIGKILL);
  direx.wait_exit(10s);
  EXPECT_TRUE(direx::testing::wait_until([&] { return ProcessesWith(runs + "/").empty(); }, 30s))
      << ProcessesWith(runs + "/").size() << " services still running";
}

// Issue 15's spec rows: each exits 2 naming the --set, the field, the value and
// the range, before any folder or process exists.
TEST(Launcher, RefusesOutOfRangeSpecValuesBeforeAnythingStarts) {
  const std::string runs = ::testing::TempDir() + "launcher_ranges";
  fs::remove_all(runs);
  for (const char* set :
       {"sim.control_dt=-0.01", "sim.control_dt=1e6", "sim.gravity=inf", "sim.sphere.diameter=nan",
        "controller.eps_c=nan", "controller.noise.strength=nan", "sim.real_time_factor=nan",
        "sim.real_time_factor=-1", "log_level=loud"}) {
    Process direx(binary("direx"), {"run", "--runs-dir", runs, "--set", Domain(), "--set", set});
    EXPECT_EQ(direx.wait_exit(20s).value_or(-1), 2) << set << ": " << direx.describe();
    const std::string field = std::string(set).substr(0, std::string(set).find('='));
    EXPECT_THAT(direx.stderr_text(), HasSubstr("--set " + std::string(set) + ": " + field + " = "))
        << set;
    EXPECT_FALSE(fs::exists(runs)) << set;
  }
}

// `direx run` with the built-in defaults says what it needs.
TEST(Launcher, ABareRunSaysWhatDrivesTheRobot) {
  const std::string runs = ::testing::TempDir() + "launcher_bare";
  fs::remove_all(runs);
  Process direx(binary("direx"), {"run", "--runs-dir", runs, "--set", Domain()});
  EXPECT_EQ(direx.wait_exit(60s).value_or(-1), 2) << direx.describe();
  EXPECT_THAT(direx.stderr_text(), HasSubstr("set controller.drive_motors: true, or run a spec"));
  EXPECT_FALSE(fs::exists(runs));
}

// Whether a child of `parent` runs `--describe` (the launcher reads the wiring).
bool DescribingChildOf(int parent) {
  for (const int pid : ProcessesWith("--describe")) {
    const std::string stat = ReadFile("/proc/" + std::to_string(pid) + "/stat");
    // pid (comm) state ppid ...: comm may hold spaces, so read after the last ')'.
    const size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 1));
    std::string state;
    int ppid = 0;
    rest >> state >> ppid;
    if (ppid == parent) return true;
  }
  return false;
}

bool AnyRunHas(const std::string& runs, const std::string& file) {
  std::error_code ec;
  for (const auto& r : fs::directory_iterator(runs, ec))
    if (fs::exists(r.path() / file)) return true;
  return false;
}

// A run folder is consistent: the resolved spec, and services.json saying how it ended.
void ExpectConsistentFolder(const std::string& runs, const std::string& when) {
  if (!fs::exists(runs)) return;  // stopped before anything existed
  for (const auto& run : fs::directory_iterator(runs)) {
    EXPECT_TRUE(fs::exists(run.path() / "spec.pbtxt")) << when;
    std::ifstream in(run.path() / "services.json");
    ASSERT_TRUE(in) << when << ": no services.json in " << run.path();
    const auto services = nlohmann::json::parse(in);
    EXPECT_TRUE(services.contains("outcome")) << when;
  }
}

// Issue 15: a SIGTERM 3.5 s after start left the sim running and half a
// folder. At each point of start-up: exit 130, every service stopped by
// itself (none killed), no process left, the folder consistent.
TEST(Launcher, SigtermAtAnyPointOfStartUpStopsCleanly) {
  const std::string spec =
      std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt";
  const std::vector<std::pair<std::string, std::function<bool(const std::string&, Process&)>>>
      points = {
          {"describing", [](const std::string&, Process& p) { return DescribingChildOf(p.pid()); }},
          {"folder made",
           [](const std::string&, Process& p) {
             return p.stderr_text().find("direx: run ") != std::string::npos;
           }},
          {"controller starting", [](const std::string& runs,
                                     Process&) { return AnyRunHas(runs, "logs/controller.log"); }},
          {"sim starting",
           [](const std::string& runs, Process&) { return AnyRunHas(runs, "logs/sim.log"); }},
          {"running",
           [](const std::string&, Process& p) {
             return p.stderr_text().find("services ready") != std::string::npos;
           }},
      };
  int n = 0;
  for (const auto& [when, reached] : points) {
    const std::string runs = ::testing::TempDir() + "launcher_sigterm_" + std::to_string(n++);
    fs::remove_all(runs);
    Process direx(binary("direx"), {"run", spec, "--runs-dir", runs, "--duration", "100000",
                                    "--set", Domain(), "--quiet"});
    ASSERT_TRUE(
        direx::testing::wait_until([&, &reached = reached] { return reached(runs, direx); }, 120s))
        << when << ": " << direx.describe();
    direx.signal(SIGTERM);
    EXPECT_EQ(direx.wait_exit(60s).value_or(-1), 130) << when << ": " << direx.describe();
    EXPECT_THAT(direx.stderr_text(), ::testing::Not(HasSubstr("killing it"))) << when;
    EXPECT_TRUE(direx::testing::wait_until([&] { return ProcessesWith(runs + "/").empty(); }, 10s))
        << when << ": " << ProcessesWith(runs + "/").size() << " services still running";
    ExpectConsistentFolder(runs, when);
  }
}

// Issue 15: a second run on the same domain and partition read the first
// one's data. It is refused before it makes a folder.
TEST(Launcher, RefusesASecondRunOnTheSameDomainAndPartition) {
  const std::string spec =
      std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt";
  const std::string domain = Domain();
  const std::string partition = "partition=clash-" + std::to_string(::getpid());
  const std::string runs = ::testing::TempDir() + "launcher_clash";
  fs::remove_all(runs);
  Process first(binary("direx"), {"run", spec, "--runs-dir", runs + "/a", "--duration", "100000",
                                  "--set", domain, "--set", partition, "--quiet"});
  ASSERT_TRUE(first.wait_for_stderr("services ready", 120s)) << first.describe();
  Process second(binary("direx"), {"run", spec, "--runs-dir", runs + "/b", "--duration", "5",
                                   "--set", domain, "--set", partition, "--quiet"});
  EXPECT_EQ(second.wait_exit(60s).value_or(-1), 2) << second.describe();
  EXPECT_THAT(second.stderr_text(), HasSubstr("of another run already drive robots on domain"));
  EXPECT_FALSE(fs::exists(runs + "/b"));
  EXPECT_EQ(ProcessesWith(runs + "/b").size(), 0u);
  first.signal(SIGTERM);
  EXPECT_EQ(first.wait_exit(60s).value_or(-1), 130) << first.describe();
}

TEST(Launcher, RefusesANonPositiveDuration) {
  for (const char* bad : {"0", "-1", "nan", "inf"}) {
    Process direx(binary("direx"), {"run", "--duration", bad});
    EXPECT_EQ(direx.wait_exit(20s).value_or(-1), 2) << bad << ": " << direx.describe();
    EXPECT_THAT(direx.stderr_text(), HasSubstr("--duration")) << bad;
  }
}

}  // namespace
}  // namespace direx
