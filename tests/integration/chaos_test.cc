// Chaos (issue 15): a free-running run in which this test, as the supervisor
// from outside, kills a random non-sim component with SIGKILL at random
// intervals from a seeded schedule. No other component crashes, every kill
// is a restart in the launcher's log, the recording set reads back with the
// independent Python reader (tests/monitor/py/read_mcap.py), and every sample
// the sim published is either recorded or inside a gap that run_summary.json
// reports (monitor/gaps.h).
//
// chaos_test runs ~45 simulated seconds with kills every 3-8 s (the default
// suite); chaos_long_test (label `long`) the 10 minutes with kills
// every 5-20 s. DIREX_CHAOS_SEED=N repeats a schedule (the seed is printed).
// The test takes its domain from tests/support/domain.h.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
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
using nlohmann::json;
namespace fs = std::filesystem;

#ifdef DIREX_CHAOS_LONG
constexpr double kDurationS = 600;
constexpr double kMinIntervalS = 5, kMaxIntervalS = 20;
constexpr const char* kDir = "chaos_long";
#else
constexpr double kDurationS = 45;
constexpr double kMinIntervalS = 3, kMaxIntervalS = 8;
constexpr const char* kDir = "chaos_short";
#endif

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The command line of a process, its arguments separated by spaces.
std::string CommandLine(int pid) {
  std::string raw = ReadFile("/proc/" + std::to_string(pid) + "/cmdline");
  for (char& c : raw)
    if (c == '\0') c = ' ';
  return raw;
}

// The live children of `pid` (every thread's).
std::vector<int> Children(int pid) {
  std::vector<int> out;
  std::error_code ec;
  for (const auto& task : fs::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
    std::istringstream list(ReadFile(task.path() / "children"));
    for (int child; list >> child;) out.push_back(child);
  }
  return out;
}

// The components of the run this test may kill: every child of the launcher
// but the sim (the time driver is never restarted).
std::vector<std::pair<int, std::string>> Victims(int launcher) {
  std::vector<std::pair<int, std::string>> out;
  for (int pid : Children(launcher)) {
    const std::string cmd = CommandLine(pid);
    if (cmd.empty() || cmd.find("direx-sim") != std::string::npos) continue;
    out.emplace_back(pid, cmd);
  }
  return out;
}

// Inclusive step ranges of one robot on one topic, merged.
using Ranges = std::vector<std::pair<uint64_t, uint64_t>>;

Ranges Merged(Ranges r) {
  std::sort(r.begin(), r.end());
  Ranges out;
  for (const auto& [a, b] : r) {
    if (!out.empty() && a <= out.back().second + 1) {
      out.back().second = std::max(out.back().second, b);
    } else {
      out.emplace_back(a, b);
    }
  }
  return out;
}

uint64_t Count(const Ranges& r) {
  uint64_t n = 0;
  for (const auto& [a, b] : r) n += b - a + 1;
  return n;
}

struct Kill {
  double at_s;
  int pid;
  std::string command;
};

TEST(Chaos, FreeRunningRunSurvivesRandomKills) {
  const uint64_t seed = std::getenv("DIREX_CHAOS_SEED") != nullptr
                            ? std::strtoull(std::getenv("DIREX_CHAOS_SEED"), nullptr, 10)
                            : 15;
  std::cerr << "chaos seed " << seed << " (repeat with DIREX_CHAOS_SEED=" << seed << ")\n";
  const fs::path dir = fs::path(::testing::TempDir()) / kDir;
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Two robots, a controller for each, the recorder and the sim, at real time.
  std::ofstream(dir / "spec.pbtxt")
      << "name: \"chaos\"\n"
         "seed: 7\n"
         "time_mode: FREE_RUNNING\n"
         "duration_s: "
      << kDurationS
      << "\n"
         "robots { id: 0 kind: SPHERE }\n"
         "robots { id: 1 kind: SPHERE }\n"
         "sim { real_time_factor: 1 sphere { angular_velocity_sensors: true } }\n"
         "controller { form: MOTOR_SPACE drive_motors: true }\n"
         "restart { mode: ON_FAILURE max_restarts: 1000 backoff_s: 0.2 backoff_max_s: 2 "
         "stable_s: 3 }\n"
         "services { name: \"monitor\" binary: \"direx-monitor\" args: \"record\" }\n"
         "services { name: \"controller\" binary: \"direx-controller\" instances: 2 }\n"
         "services { name: \"sim\" binary: \"direx-sim\" }\n";
  Process direx(
      binary("direx"),
      {"run", (dir / "spec.pbtxt").string(), "--runs-dir", (dir / "runs").string(), "--set",
       "domain_id=" + std::to_string(direx::testing::unique_domain_id()), "--quiet"});
  ASSERT_TRUE(direx.wait_for_stderr("services ready", 120s)) << direx.describe();
  const auto started = std::chrono::steady_clock::now();
  auto since = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  };

  // The schedule: a seeded interval, then a seeded pick among the components alive then.
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> interval(kMinIntervalS, kMaxIntervalS);
  std::vector<Kill> kills;
  while (true) {
    const auto wait = std::chrono::milliseconds(static_cast<int64_t>(1000 * interval(rng)));
    // The interval is the schedule, not a synchronisation: the run ending stops it.
    if (direx::testing::wait_until([&] { return !direx.running(); }, wait)) break;
    std::vector<std::pair<int, std::string>> victims = Victims(direx.pid());
    std::sort(victims.begin(), victims.end(), [](const auto& a, const auto& b) {
      return a.second < b.second;  // by command line: the pick depends on the seed only
    });
    if (victims.empty()) continue;
    const auto& [pid, command] = victims[rng() % victims.size()];
    // Near the end the sim may stop first; a kill then is not a restart.
    if (since() > kDurationS * 0.95) break;
    if (kill(pid, SIGKILL) == 0) kills.push_back({since(), pid, command});
  }
  const auto code = direx.wait_exit(std::chrono::seconds(static_cast<int64_t>(kDurationS) + 300));
  std::ofstream(dir / "launcher.log") << direx.stderr_text();
  ASSERT_TRUE(code.has_value()) << "the launcher did not end; its log: " << dir / "launcher.log";
  const std::string log = direx.stderr_text();
  std::string out = direx.stdout_text();
  while (!out.empty() && out.back() == '\n') out.pop_back();
  const fs::path run = out.substr(out.find_last_of('\n') + 1);
  EXPECT_EQ(*code, 0) << log;
  ASSERT_GE(kills.size(), 2u) << "too few kills to test anything";

  // Every kill is a restart in the log, and nothing else failed.
  std::map<std::string, int> per_component;
  for (const Kill& k : kills) {
    EXPECT_THAT(log, ::testing::HasSubstr("(pid " + std::to_string(k.pid) +
                                          ") ended with signal 9 (SIGKILL)"))
        << k.command;
    for (const char* name :
         {"direx-monitor", "direx-controller --robots 0", "direx-controller --robots 1"})
      if (k.command.find(name) != std::string::npos) ++per_component[name];
  }
  const std::regex restart_line("direx: restart: .* ended with ([^\\n]*) at");
  int restarts = 0;
  for (auto it = std::sregex_iterator(log.begin(), log.end(), restart_line);
       it != std::sregex_iterator(); ++it) {
    ++restarts;
    EXPECT_THAT((*it)[1].str(), ::testing::StartsWith("signal 9")) << "a crash: " << (*it)[0];
  }
  EXPECT_EQ(restarts, static_cast<int>(kills.size())) << log;
  EXPECT_THAT(log, ::testing::Not(::testing::HasSubstr("direx: error")));

  json services = json::parse(ReadFile(run / "services.json"));
  EXPECT_EQ(services["restarts"].size(), kills.size());
  EXPECT_EQ(services["outcome"], "sim finished");
  const uint64_t sim_steps = services["sim_steps"].get<uint64_t>();
  EXPECT_EQ(sim_steps, static_cast<uint64_t>(kDurationS * 100));

  // The recording set reads back with the independent reader, every payload decodes.
  json summary = json::parse(ReadFile(run / "run_summary.json"));
  json& recording = summary["recording"];
  std::string files;
  int segments = 0;
  for (int i = 0;; ++i) {
    const fs::path f =
        run / (i == 0 ? "recording.mcap" : "recording-" + std::to_string(i) + ".mcap");
    if (!fs::exists(f)) break;
    files += " '" + f.string() + "'";
    ++segments;
  }
  EXPECT_EQ(recording["segments"].get<int>(), segments);
  EXPECT_EQ(segments, 1 + per_component["direx-monitor"]);
  const std::string command = "/usr/bin/python3 '" + std::string(DIREX_SOURCE_DIR) +
                              "/tests/monitor/py/read_mcap.py'" + files + " --steps";
  std::FILE* pipe = ::popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string printed;
  char buf[65536];
  for (size_t n; (n = std::fread(buf, 1, sizeof(buf), pipe)) > 0;) printed.append(buf, n);
  ASSERT_EQ(::pclose(pipe), 0) << printed;
  json python = json::parse(printed);
  EXPECT_TRUE(python["error"].is_null()) << python["error"];
  for (const auto& [topic, t] : python["topics"].items()) EXPECT_EQ(t["decode_errors"], 0) << topic;

  // Every sample the sim published: recorded, or inside a reported gap, never both.
  uint64_t gap_samples = 0, recorded_samples = 0;
  for (const auto& [topic, stride] :
       {std::pair<std::string, uint64_t>{"sensors", 1}, {"poses", 4}}) {
    for (const std::string robot : {"0", "1"}) {
      Ranges recorded, gaps;
      for (const auto& r : python["steps"][topic][robot])
        recorded.emplace_back(r[0].get<uint64_t>(), r[1].get<uint64_t>());
      for (const auto& g : recording["gaps"]) {
        if (g["topic"] != topic || std::to_string(g["robot"].get<int>()) != robot) continue;
        gaps.emplace_back(g["from_step"].get<uint64_t>(), g["to_step"].get<uint64_t>());
        gap_samples += g["samples"].get<uint64_t>();
      }
      const uint64_t expected = (sim_steps + stride - 1) / stride;
      uint64_t covered = 0;
      std::set<uint64_t> seen;
      for (const Ranges* part : {&recorded, &gaps}) {
        for (const auto& [a, b] : *part) {
          for (uint64_t s = a; s <= b; ++s) {
            if (s % stride != 0) continue;
            EXPECT_TRUE(seen.insert(s).second)
                << topic << " robot " << robot << " step " << s << " is recorded and in a gap";
            ++covered;
          }
        }
      }
      if (topic == "sensors") recorded_samples += Count(Merged(recorded));
      EXPECT_EQ(covered, expected) << topic << " robot " << robot;
      EXPECT_EQ(seen.empty() ? 0 : *seen.rbegin(), (expected - 1) * stride) << topic;
      // A gap needs a recorder that was down: at most one per recorder kill.
      EXPECT_LE(gaps.size(), static_cast<size_t>(per_component["direx-monitor"]))
          << topic << " robot " << robot;
    }
  }
  std::cerr << "chaos: " << kills.size() << " kills in " << since() << " s (monitor "
            << per_component["direx-monitor"] << ", controller-0 "
            << per_component["direx-controller --robots 0"] << ", controller-1 "
            << per_component["direx-controller --robots 1"] << "), " << segments << " segments, "
            << recorded_samples << " sensor samples recorded of " << 2 * sim_steps << ", "
            << recording["gaps"].size() << " gaps (" << gap_samples << " samples), "
            << recording["held"].size() << " held runs, held steps "
            << recording["held_steps"].dump() << "\n";
}

}  // namespace
}  // namespace direx
