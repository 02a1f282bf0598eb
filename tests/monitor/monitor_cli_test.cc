// Multi-process tests of direx-monitor on Fast DDS: a recorder and a
// publisher process; kill -9 of the recorder mid-run; topic echo on garbage;
// topic list / echo / hz; replay driving a second recorder. Each test uses
// its own DDS domain; traffic stays on loopback and shared memory.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "monitor/mcap_reader.h"
#include "tests/support/domain.h"

extern char** environ;

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

const std::string kBin = DIREX_MONITOR_BIN_DIR;
const std::string kTestDir = DIREX_MONITOR_TEST_DIR;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// A child process with stdout and stderr in files.
class Process {
 public:
  Process(const std::vector<std::string>& args, const fs::path& out, const fs::path& err)
      : out_(out), err_(err) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    const int rc = posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) {
      ADD_FAILURE() << "cannot start " << args[0];
      pid_ = -1;
    }
  }
  ~Process() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  void Signal(int sig) const { kill(pid_, sig); }
  // The exit status (or 128 + signal), or -1 when the timeout passes.
  int Wait(double timeout_s) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < deadline) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));  // polling, not synchronisation
    }
    return -1;
  }
  std::string out() const { return Slurp(out_); }
  std::string err() const { return Slurp(err_); }

 private:
  fs::path out_, err_;
  pid_t pid_ = -1;
  bool exited_ = false;
};

// Polls `condition` until it holds or the timeout passes.
bool WaitFor(const std::function<bool()>& condition, double timeout_s) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return condition();
}

std::map<std::string, int> CountTopics(const std::string& path, mcap::ScanResult* result) {
  std::map<std::string, int> counts;
  mcap::Reader reader(path);
  *result = reader.Scan([&](const mcap::Channel& c, const mcap::Schema*, const mcap::MessageView&) {
    ++counts[c.topic];
  });
  return counts;
}

json RunJson(const std::string& command) {
  std::string out;
  std::FILE* pipe = ::popen(command.c_str(), "r");
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) out.append(buf, n);
  EXPECT_EQ(::pclose(pipe), 0) << command;
  try {
    return json::parse(out);
  } catch (const json::exception&) {
    ADD_FAILURE() << command << ": " << out;
    return json::object();
  }
}

class MonitorCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("direx_monitor_cli_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // A domain per test process (tests/support/domain.h).
    static int next = 0;
    domain_ = std::to_string(direx::testing::unique_domain_id());
    // A DDS partition of its own too: other tests running at the same time on
    // the same domain (e.g. under ctest -j) never cross-talk with this one.
    partition_ = "direx-monitor-test-" + std::to_string(::getpid()) + "-" + std::to_string(next++);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path Path(const std::string& name) const { return dir_ / name; }
  std::unique_ptr<Process> Start(const std::string& name, std::vector<std::string> args) {
    args.push_back("--domain");
    args.push_back(domain_);
    args.push_back("--set");
    args.push_back("partition=" + partition_);
    return std::make_unique<Process>(args, Path(name + ".out"), Path(name + ".err"));
  }
  std::string Monitor() const { return kBin + "/direx-monitor"; }
  std::string Publisher() const { return kBin + "/direx-monitor-test-publisher"; }

  fs::path dir_;
  std::string domain_;
  std::string partition_;
};

TEST_F(MonitorCli, RecordsAPublisherAndClosesCleanlyOnSigterm) {
  const fs::path run = Path("run");
  auto recorder = Start("recorder", {Monitor(), "record", "--run-dir", run.string(), "--progress"});
  auto publisher = Start("publisher", {Publisher(), "--count", "2000", "--rate", "2000",
                                       "--wait-readers", "1", "--garbage", "4"});
  ASSERT_EQ(publisher->Wait(60), 0) << publisher->err();
  EXPECT_NE(publisher->out().find("\"sent\":2000"), std::string::npos) << publisher->out();
  recorder->Signal(SIGTERM);
  ASSERT_EQ(recorder->Wait(30), 0) << recorder->err();

  mcap::ScanResult result;
  const auto counts = CountTopics((run / "recording.mcap").string(), &result);
  EXPECT_TRUE(result.complete) << result.stop_reason;
  EXPECT_EQ(counts.at("sensors"), 2000);
  EXPECT_EQ(counts.at("controller_state"), 2000);
  // None of the garbage: two were no direx envelope, two no valid protobuf
  // (issue 15: those made the MCAP undecodable). They are in the side file.
  EXPECT_EQ(counts.count("garbage"), 0u);
  std::ifstream rejected(run / "rejected_samples.jsonl");
  int lines = 0;
  for (std::string line; std::getline(rejected, line);) {
    EXPECT_EQ(json::parse(line)["topic"], "garbage");
    ++lines;
  }
  EXPECT_EQ(lines, 4);
  EXPECT_GE(counts.at("schema"), 1);

  const json summary = json::parse(Slurp(run / "summary.json"));
  EXPECT_EQ(summary["topics"]["sensors"]["dropped"], 0);
  EXPECT_EQ(summary["topics"]["sensors"]["sequence_gaps"], 0);
  EXPECT_EQ(summary["topics"]["sensors"]["bad_payload"], 0);
  EXPECT_EQ(summary["topics"]["garbage"]["bad_payload"], 4);
  EXPECT_EQ(summary["recorder"]["rejected"], 4);
  EXPECT_EQ(summary["robots"]["0"]["tle_samples"], 2000);
  EXPECT_GT(fs::file_size(run / "metrics.csv"), 100u);

  // The independent reader agrees.
  const json node = RunJson("cd '" + kTestDir + "/js' && node read_mcap.mjs indexed '" +
                            (run / "recording.mcap").string() + "'");
  EXPECT_EQ(node["topics"]["sensors"]["decoded"], 2000);
  EXPECT_EQ(node["topics"]["controller_state"]["decoded"], 2000);
  EXPECT_TRUE(node["complete"].get<bool>());

  // And the report of the run has its plots.
  auto report =
      std::make_unique<Process>(std::vector<std::string>{Monitor(), "report", run.string()},
                                Path("report.out"), Path("report.err"));
  ASSERT_EQ(report->Wait(60), 0) << report->err();
  EXPECT_TRUE(fs::exists(run / "plots/tle_r0.png"));
  EXPECT_TRUE(fs::exists(run / "plots/trajectory_r0.png"));
}

TEST_F(MonitorCli, KillNineKeepsEverythingUpToTheLastFlush) {
  const fs::path run = Path("run");
  auto recorder = Start("recorder", {Monitor(), "record", "--run-dir", run.string(), "--progress",
                                     "--flush-period", "0.2"});
  auto publisher = Start("publisher", {Publisher(), "--count", "1000000", "--rate", "2000",
                                       "--wait-readers", "1", "--no-state"});
  // Let a few flushes with data happen, then kill the recorder mid-stream.
  std::uint64_t flushed = 0;
  ASSERT_TRUE(WaitFor(
      [&] {
        for (const auto& line : Lines(recorder->out())) {
          const json j = json::parse(line, nullptr, false);
          if (j.is_object() && j.contains("flushed_messages")) flushed = j["flushed_messages"];
        }
        return flushed >= 2000;
      },
      60))
      << recorder->err();
  recorder->Signal(SIGKILL);
  EXPECT_EQ(recorder->Wait(10), 128 + SIGKILL);
  // The last progress line printed before the kill is a lower bound.
  for (const auto& line : Lines(recorder->out())) {
    const json j = json::parse(line, nullptr, false);
    if (j.is_object() && j.contains("flushed_messages")) flushed = j["flushed_messages"];
  }
  publisher->Signal(SIGTERM);
  publisher->Wait(20);

  const std::string path = (run / "recording.mcap").string();
  mcap::ScanResult result;
  auto counts = CountTopics(path, &result);
  EXPECT_FALSE(result.complete);
  EXPECT_TRUE(result.truncated) << result.stop_reason;
  EXPECT_FALSE(result.corrupt) << result.stop_reason;
  EXPECT_GE(result.message_count, flushed);
  EXPECT_GT(counts["sensors"], 1000);

  // The independent readers read the same messages from the killed file.
  const json node = RunJson("cd '" + kTestDir + "/js' && node read_mcap.mjs stream '" + path + "'");
  EXPECT_TRUE(node["error"].is_null()) << node.dump();
  EXPECT_EQ(node["total"].get<std::uint64_t>(), result.message_count);
  EXPECT_EQ(node["topics"]["sensors"]["decode_errors"], 0);
  const json python = RunJson("/usr/bin/python3 '" + kTestDir + "/py/read_mcap.py' '" + path + "'");
  EXPECT_EQ(python["total"].get<std::uint64_t>(), result.message_count);
}

TEST_F(MonitorCli, TopicEchoReportsGarbageAndDoesNotCrash) {
  auto echo =
      Start("echo", {Monitor(), "topic", "echo", "garbage", "--count", "6", "--wait", "30"});
  auto publisher = Start("publisher", {Publisher(), "--count", "0", "--garbage", "6"});
  ASSERT_EQ(echo->Wait(60), 0) << echo->err();
  ASSERT_EQ(publisher->Wait(30), 0) << publisher->err();
  const std::string err = echo->err();
  int envelope = 0, invalid = 0;
  for (const auto& line : Lines(err)) {
    if (line.find("bad payload on 'garbage': not a direx envelope (12 bytes: de ad be ef") == 0)
      ++envelope;
    if (line.find("bad payload on 'garbage': payload is not a valid direx.SensorSample (4 bytes: "
                  "10 ff ff ff)") == 0) {
      ++invalid;
    }
  }
  EXPECT_EQ(envelope, 3) << err;
  EXPECT_EQ(invalid, 3) << err;
  EXPECT_EQ(echo->out(), "");  // nothing passed off as a message
}

TEST_F(MonitorCli, TopicListEchoAndHz) {
  auto publisher =
      Start("publisher", {Publisher(), "--count", "1000000", "--rate", "500", "--linger"});
  auto echo = Start("echo", {Monitor(), "topic", "echo", "sensors", "--count", "5"});
  ASSERT_EQ(echo->Wait(60), 0) << echo->err();
  const auto lines = Lines(echo->out());
  ASSERT_EQ(lines.size(), 5u) << echo->out() << echo->err();
  std::uint64_t previous = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const json m = json::parse(lines[i]);
    EXPECT_EQ(m["robot_id"], 0);
    EXPECT_EQ(m["values"].size(), 4u);
    const std::uint64_t tick =
        std::stoull(m["tick"].get<std::string>());  // uint64 is a JSON string
    if (i > 0) {
      EXPECT_GT(tick, previous);
    }
    previous = tick;
  }
  // Decoded through the schema topic, not the built-in descriptors.
  EXPECT_EQ(echo->err().find("decoding with the descriptors built in"), std::string::npos)
      << echo->err();

  auto hz = Start("hz", {Monitor(), "topic", "hz", "sensors", "--count", "2", "--json"});
  ASSERT_EQ(hz->Wait(60), 0) << hz->err();
  const auto reports = Lines(hz->out());
  ASSERT_EQ(reports.size(), 2u) << hz->out();
  const json last = json::parse(reports.back());
  EXPECT_GT(last["rate_hz"].get<double>(), 300);
  EXPECT_LT(last["rate_hz"].get<double>(), 700);

  // `topic list` lists what it discovered within --wait: on a busy machine
  // discovering the publisher's endpoints took longer than 1 s.
  auto list = Start("list", {Monitor(), "topic", "list", "--json", "--wait", "4"});
  ASSERT_EQ(list->Wait(60), 0) << list->err();
  const json topics = json::parse(list->out());
  bool found = false;
  for (const auto& t : topics) {
    if (t["topic"] != "sensors") continue;
    found = true;
    EXPECT_EQ(t["types"], json::array({"direx.SensorSample"}));
    EXPECT_EQ(t["writers"], 1);
    ASSERT_EQ(t["publishers"].size(), 1u);
    EXPECT_EQ(t["publishers"][0].get<std::string>().rfind("direx-monitor-test-publisher@", 0), 0u);
  }
  EXPECT_TRUE(found) << list->out();
  publisher->Signal(SIGTERM);
  EXPECT_EQ(publisher->Wait(20), 0);
}

TEST_F(MonitorCli, ReplayDrivesAnotherRecorder) {
  const fs::path first = Path("first"), second = Path("second");
  {
    auto recorder = Start(
        "recorder1", {Monitor(), "record", "--run-dir", first.string(), "--topics", "sensors"});
    auto publisher = Start("publisher", {Publisher(), "--count", "500", "--rate", "1000",
                                         "--wait-readers", "1", "--no-state"});
    ASSERT_EQ(publisher->Wait(60), 0) << publisher->err();
    recorder->Signal(SIGTERM);
    ASSERT_EQ(recorder->Wait(30), 0) << recorder->err();
  }
  auto recorder = Start("recorder2",
                        {Monitor(), "record", "--run-dir", second.string(), "--topics", "sensors"});
  auto replay = Start("replay", {Monitor(), "replay", (first / "recording.mcap").string(), "--fast",
                                 "--wait-readers", "1", "--reader-timeout", "30"});
  ASSERT_EQ(replay->Wait(60), 0) << replay->err();
  const json stats = json::parse(replay->out());
  EXPECT_EQ(stats["published"], 500);
  recorder->Signal(SIGTERM);
  ASSERT_EQ(recorder->Wait(30), 0) << recorder->err();
  mcap::ScanResult result;
  EXPECT_EQ(CountTopics((second / "recording.mcap").string(), &result).at("sensors"), 500);
  const json summary = json::parse(Slurp(second / "summary.json"));
  EXPECT_EQ(summary["topics"]["sensors"]["dropped"], 0);
}

}  // namespace
}  // namespace direx::monitor
