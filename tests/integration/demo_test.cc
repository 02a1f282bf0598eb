// The runtime demo as real processes: direx-demo-ping and direx-demo-pong over
// DDS (shared memory + loopback UDP). Each test takes its domain from tests/support/domain.h.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "direx/idl/demo.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/topic.h"
#include "tests/support/domain.h"
#include "tests/support/process.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
using ::testing::HasSubstr;
using ::testing::Not;

class ShmClean : public ::testing::Environment {
 public:
  void SetUp() override { direx::testing::clean_shared_memory(); }
  void TearDown() override { direx::testing::clean_shared_memory(); }
};
[[maybe_unused]] auto* const kShmClean = ::testing::AddGlobalTestEnvironment(new ShmClean);

int D() { return direx::testing::unique_domain_id(); }

std::vector<std::string> on_domain(int domain, std::vector<std::string> args) {
  args.insert(args.begin(), {"--domain", std::to_string(domain)});
  return args;
}

// The JSON summary a demo process prints as its last stdout line.
nlohmann::json summary_of(Process& p) {
  std::string text = p.stdout_text();
  while (!text.empty() && text.back() == '\n') text.pop_back();
  const std::string last = text.substr(text.find_last_of('\n') + 1);
  try {
    return nlohmann::json::parse(last);
  } catch (const std::exception&) {
    ADD_FAILURE() << "no JSON summary: " << p.describe();
    return nlohmann::json::object();
  }
}

// The convention is a stop within 1 s; margin for a loaded CI machine, and
// more for a sanitized build (deploy/test.sh), which runs several times slower
// (the 8 MB demo stopped in 2.2 s under ASan at load 10).
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr double kStopBoundS = 4.5;
#else
constexpr double kStopBoundS = 1.5;
#endif

// SIGTERM, then a clean exit soon after.
void stop_cleanly(Process& p) {
  const auto start = std::chrono::steady_clock::now();
  p.signal(SIGTERM);
  const auto code = p.wait_exit(5s);
  ASSERT_TRUE(code.has_value()) << "did not stop: " << p.describe();
  EXPECT_EQ(*code, 0) << p.describe();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_LT(seconds, kStopBoundS) << "slow stop";
}

TEST(Demo, ThousandMessagesArriveOnceInOrderIntact) {
  Process pong(binary("direx-demo-pong"), on_domain(D(), {}));
  Process ping(binary("direx-demo-ping"),
               on_domain(D(), {"--set", "demo.messages=1000", "--linger"}));
  ASSERT_TRUE(ping.wait_for_stdout("\"sent\"", 60s)) << ping.describe();
  const auto got = summary_of(ping);
  EXPECT_EQ(got["sent"], 1000);
  EXPECT_EQ(got["received"], 1000);
  EXPECT_EQ(got["lost"], 0);
  EXPECT_EQ(got["duplicates"], 0);
  EXPECT_EQ(got["out_of_order"], 0);
  EXPECT_EQ(got["corrupt"], 0);
  stop_cleanly(ping);
  stop_cleanly(pong);
  const auto served = summary_of(pong);
  EXPECT_EQ(served["received"], 1000);
  EXPECT_EQ(served["duplicates"], 0);
  EXPECT_EQ(served["out_of_order"], 0);
  EXPECT_EQ(served["corrupt"], 0);
  EXPECT_EQ(served["bad_payloads"], 0);
}

TEST(Demo, EightMegabyteMessageRoundTripsIntact) {
  Process pong(binary("direx-demo-pong"), on_domain(D(), {}));
  Process ping(binary("direx-demo-ping"),
               on_domain(D(), {"--set", "demo.messages=3", "--set", "demo.payload_bytes=8388608"}));
  const auto code = ping.wait_exit(60s);
  ASSERT_TRUE(code.has_value()) << ping.describe();
  EXPECT_EQ(*code, 0) << ping.describe();
  const auto got = summary_of(ping);
  EXPECT_EQ(got["received"], 3);
  EXPECT_EQ(got["corrupt"], 0);
  EXPECT_EQ(got["payload_bytes"], 8388608);
  stop_cleanly(pong);
  EXPECT_EQ(summary_of(pong)["corrupt"], 0);
}

TEST(Demo, ResponderDropsAndCountsGarbageAndKeepsServing) {
  Process pong(binary("direx-demo-pong"), on_domain(D(), {}));
  DdsOptions options;
  options.domain_id = static_cast<uint32_t>(D());
  options.participant_name = "garbage-writer";
  auto bus = make_dds_bus(options);
  auto raw = bus->create_writer(topic_of<Ping>("ping", Qos::kStream));
  ASSERT_TRUE(raw->wait_for_readers(1, 10s)) << pong.describe();
  std::mt19937 rng(11);
  constexpr int kGarbage = 40;
  for (int i = 0; i < kGarbage; ++i) {
    std::string bytes(1 + rng() % 200, '\0');
    for (auto& c : bytes) c = static_cast<char>(rng());
    if (i % 2 == 0) {
      bytes[0] = '\x42';  // no direx envelope at all
      ASSERT_TRUE(raw->write_serialized(bytes, 0, /*envelope=*/false));
    } else {
      bytes.assign(bytes.size(), '\xff');  // an envelope around bytes no protobuf parses
      ASSERT_TRUE(raw->write_serialized(bytes, 0, /*envelope=*/true));
    }
  }
  ASSERT_TRUE(raw->wait_for_acknowledgments(10s));
  Process ping(binary("direx-demo-ping"), on_domain(D(), {"--set", "demo.messages=100"}));
  const auto code = ping.wait_exit(60s);
  ASSERT_TRUE(code.has_value()) << ping.describe();
  EXPECT_EQ(*code, 0) << ping.describe();
  EXPECT_EQ(summary_of(ping)["received"], 100);
  stop_cleanly(pong);
  const auto served = summary_of(pong);
  EXPECT_EQ(served["bad_payloads"], kGarbage);
  EXPECT_EQ(served["received"], 100);
}

class SpecErrors : public ::testing::TestWithParam<std::pair<std::string, std::string>> {};

TEST_P(SpecErrors, NameFileLineColumnAndFieldExitTwoAndStartNothing) {
  const auto& [text, expected] = GetParam();
  // One file per case: the cases may run at the same time.
  const std::string path = ::testing::TempDir() + "bad_spec_" +
                           std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                           std::to_string(getpid()) + ".pbtxt";
  std::ofstream(path) << text;
  DdsOptions options;
  options.domain_id = static_cast<uint32_t>(D());
  auto observer = make_dds_bus(options);
  std::atomic<int> seen{0};
  observer->on_discovery([&](const DiscoveredEndpoint& e) {
    if (e.participant_name.rfind("direx-demo-pong", 0) == 0) seen++;
  });
  Process pong(binary("direx-demo-pong"), {"--domain", std::to_string(D()), "--spec", path});
  const auto code = pong.wait_exit(10s);
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 2);
  EXPECT_THAT(pong.stderr_text(), HasSubstr(path + ":" + expected));
  EXPECT_THAT(pong.stderr_text(), Not(HasSubstr("started")));
  EXPECT_EQ(seen, 0);
}

INSTANTIATE_TEST_SUITE_P(
    Demo, SpecErrors,
    ::testing::Values(
        // A typo'd field: line 3, column 3, and the field's name.
        std::make_pair(
            std::string("name: \"x\"\ndemo {\n  mesages: 5\n}\n"),
            std::string("3:3: Message type \"direx.DemoConfig\" has no field named \"mesages\"")),
        // A syntax error: the unclosed brace is found at the end of input.
        std::make_pair(std::string("seed: 3\ndemo { messages: 5\n"), std::string("3:1:"))),
    [](const auto& param) {
      return param.index == 0 ? std::string("Typo") : std::string("Syntax");
    });

TEST(Demo, PingWithoutResponderFailsAfterItsDiscoveryDeadline) {
  Process ping(binary("direx-demo-ping"),
               on_domain(D(), {"--set", "demo.discovery_timeout_s=0.5"}));
  const auto code = ping.wait_exit(20s);
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 1);
  EXPECT_THAT(ping.stderr_text(),
              HasSubstr("no direx-demo-pong answered on domain " + std::to_string(D())));
}

}  // namespace
}  // namespace direx
