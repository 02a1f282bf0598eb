// DDS Security (docs/security.md), as processes: `direx security init` makes
// the files; a secured direx-sim publishes its streams; participants in this
// test process try to see and drive it. Each test takes its domain from
// unique_domain_id() and a partition of its own.
//  - a participant without a certificate sees none of the run's topics (a
//    participant with a certificate, in the same window, does: the control);
//  - the monitor's certificate cannot publish motor commands, a driver's can
//    and its writer matches the sim's reader;
//  - a tampered permissions file stops the sim at start with exit 2 and a
//    message naming the file, and `direx run` with it starts nothing;
//  - a secured `direx run` (recorder, controller, sim) runs to the end;
//  - each component's declared publications are within its permissions;
//  - the replay identity republishes a recording only in partitions named
//    replay*: its grant refuses a writer in the run's partition, and
//    `direx-monitor replay` says so before it starts.
// Deadlines are long: on the shared 2-vCPU machine at load 24 the PKI-DH
// handshake and the first samples took up to 50 s.
#include "services/runtime/security.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/runtime/core_topics.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/topic.h"
#include "tests/support/domain.h"
#include "tests/support/process.h"
#include "tests/support/wait.h"

namespace direx {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
using direx::testing::wait_until;

uint32_t Domain() { return static_cast<uint32_t>(direx::testing::unique_domain_id()); }

class Security : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(::testing::TempDir() + "direx-security-" + std::to_string(getpid()));
    fs::remove_all(*dir_);
    Process init(binary("direx"), {"security", "init", *dir_});
    const auto code = init.wait_exit(300s);
    ASSERT_EQ(code.value_or(-1), 0) << init.describe();
    ASSERT_NE(init.stdout_text().find("monitor: publishes health, schema"), std::string::npos)
        << init.stdout_text();
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }

  static std::string Partition() {
    return "security-" + std::to_string(getpid()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
  }

  // A participant in this process; no identity = no security.
  static std::unique_ptr<Bus> Participant(const std::string& identity, const std::string& name,
                                          const std::string& partition = Partition()) {
    DdsOptions options;
    options.domain_id = Domain();
    options.partition = partition;
    options.participant_name = name;
    if (!identity.empty()) {
      options.security.set_enabled(true);
      options.security.set_dir(*dir_);
      options.security.set_identity(identity);
    }
    return make_dds_bus(options);
  }

  // A secured direx-sim, free-running at real time, with `dir` as its files.
  static std::unique_ptr<Process> SecureSim(const std::string& dir) {
    return std::make_unique<Process>(
        binary("direx-sim"),
        std::vector<std::string>{"--domain", std::to_string(Domain()), "--log-level", "warn",
                                 "--set", "partition=" + Partition(), "--set",
                                 "security.enabled=true", "--set", "security.dir=" + dir, "--set",
                                 "time_mode=FREE_RUNNING", "--set", "sim.real_time_factor=1",
                                 "--set", "duration_s=120"});
  }

  static std::string* dir_;
};
std::string* Security::dir_ = nullptr;

TEST_F(Security, AParticipantWithoutACertificateSeesNoneOfTheRunsTopics) {
  auto plain = Participant("", "no-certificate");
  std::atomic<uint64_t> plain_samples{0}, control_samples{0};
  Subscriber<SensorSample> plain_sensors(
      *plain, core_topic("sensors"),
      [&](const SensorSample&, const SampleInfo&) { ++plain_samples; });
  auto sim = SecureSim(*dir_);
  // The control: the monitor's certificate reads the sim's sensors.
  auto monitor = Participant("monitor", "monitor-certificate");
  Subscriber<SensorSample> control(
      *monitor, core_topic("sensors"),
      [&](const SensorSample&, const SampleInfo&) { ++control_samples; });
  ASSERT_TRUE(wait_until([&] { return control_samples.load() >= 100; }, 180s)) << sim->describe();
  // One more second of samples for the participant without a certificate.
  EXPECT_FALSE(wait_until([&] { return plain_samples.load() > 0; }, 1s));
  EXPECT_EQ(plain_samples.load(), 0u);
  EXPECT_EQ(plain_sensors.reader().matched_writers(), 0u);
  // Discovery reports a participant's own endpoints too: its sensors reader
  // is all it knows.
  const auto known = plain->discovered_endpoints();
  ASSERT_EQ(known.size(), 1u) << known.size() << " endpoints, e.g. " << known[0].topic << " of "
                              << known[0].participant_name;
  EXPECT_EQ(known[0].topic, "sensors");
  EXPECT_FALSE(known[0].is_writer);
  // The certified one discovered the sim's sensor writer.
  bool sim_writer = false;
  for (const DiscoveredEndpoint& e : monitor->discovered_endpoints()) {
    sim_writer = sim_writer || (e.topic == "sensors" && e.is_writer);
  }
  EXPECT_TRUE(sim_writer);
  sim->signal(SIGTERM);
  EXPECT_EQ(sim->wait_exit(10s).value_or(-1), 0) << sim->describe();
}

TEST_F(Security, TheMonitorsCertificateCannotPublishMotorCommands) {
  auto sim = SecureSim(*dir_);
  auto monitor = Participant("monitor", "monitor-certificate");
  try {
    Publisher<MotorCommand> motors(*monitor, core_topic("motors"));
    FAIL() << "the monitor's identity created a motors writer";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("the permissions of identity 'monitor' do not allow "
                                         "publishing it"),
              std::string::npos)
        << e.what();
  }
  // The control: a driver's certificate may, and its writer reaches the sim.
  auto controller = Participant("controller", "controller-certificate");
  Publisher<MotorCommand> motors(*controller, core_topic("motors"));
  EXPECT_TRUE(motors.writer().wait_for_readers(1, 180s)) << sim->describe();
  sim->signal(SIGTERM);
  EXPECT_EQ(sim->wait_exit(10s).value_or(-1), 0) << sim->describe();
}

TEST_F(Security, ATamperedPermissionsFileIsRefusedAtStart) {
  const std::string tampered = *dir_ + "-tampered";
  fs::remove_all(tampered);
  fs::copy(*dir_, tampered, fs::copy_options::recursive);
  const fs::path file = fs::path(tampered) / "sim" / "permissions.p7s";
  std::string text;
  {
    std::ifstream in(file);
    std::stringstream s;
    s << in.rdbuf();
    text = s.str();
  }
  // The sim grants itself the motors: one topic name changed after signing.
  const size_t at = text.find("<topic>poses</topic>");
  ASSERT_NE(at, std::string::npos) << text;
  text.replace(at, 20, "<topic>motors</topic>");
  std::ofstream(file) << text;

  auto sim = SecureSim(tampered);
  const auto code = sim->wait_exit(120s);
  EXPECT_EQ(code.value_or(-1), 2) << sim->describe();
  const std::string err = sim->stderr_text();
  EXPECT_NE(err.find(file.string()), std::string::npos) << err;
  EXPECT_NE(err.find("does not verify against the CA"), std::string::npos) << err;

  // The launcher checks every process's files before anything exists.
  const std::string runs = tampered + "-runs";
  Process run(
      binary("direx"),
      {"run", "--runs-dir", runs, "--quiet", "--set", "domain_id=" + std::to_string(Domain()),
       "--set", "security.enabled=true", "--set", "security.dir=" + tampered, "--duration", "1"});
  EXPECT_EQ(run.wait_exit(180s).value_or(-1), 2) << run.describe();
  EXPECT_NE(run.stderr_text().find("does not verify against the CA"), std::string::npos)
      << run.stderr_text();
  EXPECT_FALSE(fs::exists(runs)) << "a run folder was made";
  fs::remove_all(tampered);
}

TEST_F(Security, ASecuredRunRunsToTheEnd) {
  const std::string runs = *dir_ + "-runs";
  Process run(binary("direx"),
              {"run", DIREX_SOURCE_DIR "/deploy/experiments/sphere_homeokinesis.pbtxt",
               "--runs-dir", runs, "--quiet", "--set", "domain_id=" + std::to_string(Domain()),
               "--set", "security.enabled=true", "--set", "security.dir=" + *dir_, "--set",
               "log_level=warn", "--duration", "2"});
  ASSERT_EQ(run.wait_exit(300s).value_or(-1), 0) << run.describe();
  const std::string run_dir = run.stdout_text().substr(0, run.stdout_text().find('\n'));
  std::ifstream in(run_dir + "/summary.json");
  ASSERT_TRUE(in) << run_dir << "\n" << run.describe();
  const nlohmann::json topics = nlohmann::json::parse(in).at("topics");
  // Lock-step, 2 s at 10 ms: every step's sample and its command, encrypted
  // end to end, recorded.
  EXPECT_EQ(topics.at("sensors").at("count"), 200);
  EXPECT_EQ(topics.at("motors").at("count"), 200);
  EXPECT_EQ(topics.at("sensors").at("dropped"), 0);
  fs::remove_all(runs);
}

TEST_F(Security, AReplayPublishesOnlyInReplayPartitions) {
  const std::string replay_partition = "replay-" + Partition();
  // The grant itself: Fast DDS refuses the replay identity a writer in the run's
  // partition, and grants one in a replay partition.
  {
    auto live = Participant("replay", "replay-in-live", Partition());
    EXPECT_THROW(Publisher<MotorCommand>(*live, core_topic("motors")), std::runtime_error);
    auto replay = Participant("replay", "replay-in-replay", replay_partition);
    EXPECT_NO_THROW(Publisher<MotorCommand>(*replay, core_topic("motors")));
  }
  // A recording to replay: a plain 1-s run on a domain of its own.
  const std::string runs = *dir_ + "-replay-runs";
  Process run(binary("direx"),
              {"run", DIREX_SOURCE_DIR "/deploy/experiments/sphere_homeokinesis.pbtxt",
               "--runs-dir", runs, "--quiet", "--set", "domain_id=" + std::to_string(Domain()),
               "--set", "log_level=warn", "--duration", "1"});
  ASSERT_EQ(run.wait_exit(300s).value_or(-1), 0) << run.describe();
  const std::string recording =
      run.stdout_text().substr(0, run.stdout_text().find('\n')) + "/recording.mcap";
  ASSERT_TRUE(fs::exists(recording)) << run.describe();
  auto replay_args = [&](const std::string& partition) {
    return std::vector<std::string>{"replay",
                                    recording,
                                    "--fast",
                                    "--topics",
                                    "sensors",
                                    "--wait-readers",
                                    "1",
                                    "--reader-timeout",
                                    "180",
                                    "--domain",
                                    std::to_string(Domain()),
                                    "--log-level",
                                    "warn",
                                    "--set",
                                    "partition=" + partition,
                                    "--set",
                                    "security.enabled=true",
                                    "--set",
                                    "security.dir=" + *dir_};
  };
  // Into the run's partition: refused before it starts, naming the fix.
  Process refused(binary("direx-monitor"), replay_args(Partition()));
  EXPECT_EQ(refused.wait_exit(60s).value_or(-1), 2) << refused.describe();
  EXPECT_NE(refused.stderr_text().find("publishes only in partitions replay*"), std::string::npos)
      << refused.describe();
  // Into a replay partition: a secured reader there gets the recorded sensors.
  auto monitor = Participant("monitor", "monitor-of-replay", replay_partition);
  std::atomic<uint64_t> samples{0};
  Subscriber<SensorSample> sensors(*monitor, core_topic("sensors"),
                                   [&](const SensorSample&, const SampleInfo&) { ++samples; });
  Process replay(binary("direx-monitor"), replay_args(replay_partition));
  EXPECT_EQ(replay.wait_exit(300s).value_or(-1), 0) << replay.describe();
  EXPECT_TRUE(wait_until([&] { return samples.load() >= 100; }, 30s))
      << samples.load() << " samples\n"
      << replay.describe();
  fs::remove_all(runs);
}

// What each component declares it publishes is within its identity's grant,
// so a secured run never meets a writer its permissions refuse.
TEST_F(Security, EveryComponentsPublicationsAreWithinItsPermissions) {
  const std::vector<std::vector<std::string>> services = {
      {"direx-sim"},     {"direx-controller"},        {"direx-player"},
      {"direx-trainer"}, {"direx-monitor", "record"}, {"direx-monitor", "bridge"}};
  for (const auto& command : services) {
    std::vector<std::string> args(command.begin() + 1, command.end());
    args.push_back("--describe");
    Process describe(binary(command[0]), args);
    ASSERT_EQ(describe.wait_exit(120s).value_or(-1), 0) << describe.describe();
    const auto table = nlohmann::json::parse(describe.stdout_text());
    std::string name = command[0] + (command.size() > 1 ? " " + command[1] : "");
    const SecurityIdentity* id = find_security_identity(security_identity_for_service(name));
    ASSERT_NE(id, nullptr) << name;
    for (const auto& t : table.at("topics")) {
      if (t.at("direction") != "publish") continue;
      const std::string topic = t.at("topic");
      EXPECT_NE(std::find(id->publishes.begin(), id->publishes.end(), topic), id->publishes.end())
          << name << " publishes " << topic << ", which identity '" << id->name << "' may not";
    }
  }
}

}  // namespace
}  // namespace direx
