// Supervision (docs/runtime.md): the launcher's restart policy. kill -9 of
// the controller of a lock-step run: the launcher restarts it, the sim holds
// meanwhile, and the run ends complete with the hold stated in its summary;
// a NEVER policy or a spent budget ends the run; a time driver with a
// restart policy is refused before anything starts. Each test takes its
// domain from tests/support/domain.h.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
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
using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string Domain() { return "domain_id=" + std::to_string(direx::testing::unique_domain_id()); }

fs::path Dir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A lock-step sphere run: recorder, controller, sim; `restart` is the
// controller's policy.
fs::path WriteSpec(const fs::path& dir, double duration_s, const std::string& restart) {
  std::ofstream(dir / "spec.pbtxt")
      << "name: \"supervised\"\n"
         "seed: 3\n"
         "time_mode: LOCK_STEP\n"
         "duration_s: "
      << duration_s
      << "\n"
         "robots { id: 0 kind: SPHERE }\n"
         // The primitives experiment's timeout: the dead writer's loss must end the
         // sim's wait, also when the restarted one matched first (docs/runtime.md,
         // Supervision); a wait that ran to it would outlast the test.
         "sim { lockstep_timeout_s: 300 }\n"
         "controller { form: MOTOR_SPACE drive_motors: true }\n"
         "network { participant_lease_s: 2 }\n"
         "services { name: \"monitor\" binary: \"direx-monitor\" args: \"record\" }\n"
         "services { name: \"controller\" binary: \"direx-controller\" restart { "
      << restart
      << " } }\n"
         "services { name: \"sim\" binary: \"direx-sim\" }\n";
  return dir / "spec.pbtxt";
}

// The pid of the launcher's child whose command line holds `what`, or 0.
int ChildPid(int launcher, const std::string& what) {
  std::error_code ec;
  for (const auto& task :
       fs::directory_iterator("/proc/" + std::to_string(launcher) + "/task", ec)) {
    std::istringstream list(ReadFile(task.path() / "children"));
    for (int child; list >> child;) {
      std::string cmd = ReadFile("/proc/" + std::to_string(child) + "/cmdline");
      if (cmd.find(what) != std::string::npos) return child;
    }
  }
  return 0;
}

fs::path RunDir(Process& direx) {
  std::string out = direx.stdout_text();
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out.substr(out.find_last_of('\n') + 1);
}

// Waits until the recorder has written something: the run is under way.
bool Recording(const fs::path& runs) {
  std::error_code ec;
  for (const auto& run : fs::directory_iterator(runs, ec)) {
    const fs::path f = run.path() / "recording.mcap";
    if (fs::exists(f) && fs::file_size(f, ec) > 200'000) return true;
  }
  return false;
}

TEST(Supervision, LockStepSimHoldsWhileItsKilledControllerRestarts) {
  const fs::path dir = Dir("supervise_lockstep");
  // Long enough in simulated time that the kill lands mid-run on a fast machine.
  const double duration = 600;
  Process direx(binary("direx"),
                {"run", WriteSpec(dir, duration, "mode: ON_FAILURE backoff_s: 0.2").string(),
                 "--runs-dir", (dir / "runs").string(), "--set", Domain(), "--quiet"});
  ASSERT_TRUE(direx.wait_for_stderr("services ready", 120s)) << direx.describe();
  ASSERT_TRUE(direx::testing::wait_until([&] { return Recording(dir / "runs"); }, 120s))
      << direx.describe();
  const int controller = ChildPid(direx.pid(), "direx-controller");
  ASSERT_GT(controller, 0);
  ASSERT_EQ(kill(controller, SIGKILL), 0);
  const auto code = direx.wait_exit(600s);
  ASSERT_TRUE(code.has_value()) << direx.describe();
  const std::string log = direx.stderr_text();
  ASSERT_EQ(*code, 0) << log;
  EXPECT_THAT(log, HasSubstr("direx: restart: controller (pid " + std::to_string(controller) +
                             ") ended with signal 9 (SIGKILL)"));
  EXPECT_THAT(log, HasSubstr("the sim holds (lock-step) until controller is back"));
  EXPECT_THAT(log, HasSubstr("the sim goes on"));
  const fs::path run = RunDir(direx);
  json services = json::parse(ReadFile(run / "services.json"));
  ASSERT_EQ(services["restarts"].size(), 1u) << services.dump(2);
  EXPECT_GE(services["restarts"][0]["ready_s"].get<double>(),
            services["restarts"][0]["died_s"].get<double>());
  // Every step was taken: the sim did not run on without its driver.
  const uint64_t steps = services["sim_steps"].get<uint64_t>();
  EXPECT_EQ(steps, static_cast<uint64_t>(duration * 100));
  json summary = json::parse(ReadFile(run / "run_summary.json"));
  json& recording = summary["recording"];
  EXPECT_EQ(recording["segments"], 1);
  EXPECT_TRUE(recording["gaps"].empty()) << recording.dump(2);
  // The sim held the steps its waits ended on (the writer's loss, the ownership's
  // hand-over), not the outage.
  EXPECT_LE(recording["held_steps"]["0"].get<int>(), 3) << recording.dump(2);
  EXPECT_LE(services["services"]["sim"].value("lockstep_miss", 0), 3);
  EXPECT_THAT(ReadFile(run / "logs" / "controller.log"),
              HasSubstr("--- direx: restart 1 of controller ---"));
}

TEST(Supervision, NeverPolicyEndsTheRunAndASpentBudgetToo) {
  const fs::path dir = Dir("supervise_budget");
  Process direx(
      binary("direx"),
      {"run", WriteSpec(dir, 600, "mode: ON_FAILURE max_restarts: 1 backoff_s: 0.1").string(),
       "--runs-dir", (dir / "runs").string(), "--set", Domain(), "--quiet"});
  ASSERT_TRUE(direx.wait_for_stderr("services ready", 120s)) << direx.describe();
  const int first = ChildPid(direx.pid(), "direx-controller");
  ASSERT_GT(first, 0);
  ASSERT_EQ(kill(first, SIGKILL), 0);
  ASSERT_TRUE(direx.wait_for_stderr("controller is READY again", 120s)) << direx.describe();
  const int second = ChildPid(direx.pid(), "direx-controller");
  ASSERT_GT(second, 0);
  ASSERT_NE(second, first);
  ASSERT_EQ(kill(second, SIGKILL), 0);
  const auto code = direx.wait_exit(120s);
  ASSERT_TRUE(code.has_value()) << direx.describe();
  EXPECT_EQ(*code, 1) << direx.stderr_text();
  EXPECT_THAT(direx.stderr_text(),
              HasSubstr("controller failed again after 1 restart(s) (restart.max_restarts)"));
  EXPECT_THAT(direx.stderr_text(), HasSubstr("controller exited with status 137"));
}

TEST(Supervision, TheTimeDriverIsNeverRestarted) {
  const fs::path dir = Dir("supervise_sim");
  std::ofstream(dir / "spec.pbtxt")
      << "controller { drive_motors: true }\n"
         "services { name: \"controller\" binary: \"direx-controller\" }\n"
         "services { name: \"sim\" binary: \"direx-sim\" restart { mode: ON_FAILURE } }\n";
  Process direx(binary("direx"), {"run", (dir / "spec.pbtxt").string(), "--runs-dir",
                                  (dir / "runs").string(), "--set", Domain()});
  EXPECT_EQ(direx.wait_exit(60s).value_or(-1), 2) << direx.describe();
  EXPECT_THAT(direx.stderr_text(), HasSubstr("service 'sim': restart.mode = ON_FAILURE"));
  EXPECT_FALSE(fs::exists(dir / "runs"));
  Process bad(binary("direx"), {"run", "--check", "--set", "controller.drive_motors=true", "--set",
                                "restart.backoff_s=3", "--set", "restart.backoff_max_s=1"});
  EXPECT_EQ(bad.wait_exit(60s).value_or(-1), 2) << bad.describe();
  EXPECT_THAT(bad.stderr_text(), HasSubstr("restart.backoff_max_s = 1: must be >= restart"));
}

}  // namespace
}  // namespace direx
