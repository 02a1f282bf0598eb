// Ownership failover across processes: two controllers drive one sphere on
// `motors` (exclusive ownership) with strengths 10 and 20; the sim applies the
// stronger one's commands. kill -9 of the stronger: the weaker takes over and
// the sim keeps stepping. Measured with Fast DDS 2.9: ownership passes when the
// dead participant's lease expires (here 1 s), not at the writer's 0.5 s
// liveliness lease; docs/runtime.md.
// Domain id 49 belongs to this file.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <map>
#include <mutex>

#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/topic.h"
#include "tests/support/domain.h"
#include "tests/support/process.h"
#include "tests/support/wait.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
using direx::testing::wait_until;

TEST(Failover, WeakerControllerTakesOverWhenTheStrongerIsKilled) {
  DdsOptions options;
  options.domain_id = static_cast<uint32_t>(direx::testing::unique_domain_id());
  options.participant_name = "failover-observer";
  auto bus = make_dds_bus(options);
  std::mutex mutex;
  std::map<Guid, uint64_t> commands_by_writer;  // what an exclusive reader (like the sim's) passes
  Guid last_writer{};
  uint64_t last_tick = 0;
  Subscriber<MotorCommand> motors(*bus, topic_of<MotorCommand>("motors", Qos::kCommand, true),
                                  [&](const MotorCommand&, const SampleInfo& info) {
                                    std::lock_guard<std::mutex> lock(mutex);
                                    ++commands_by_writer[info.writer];
                                    last_writer = info.writer;
                                  });
  Subscriber<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream),
                                   [&](const SensorSample& s, const SampleInfo&) {
                                     std::lock_guard<std::mutex> lock(mutex);
                                     last_tick = s.tick();
                                   });
  auto args = [](int strength) {
    return std::vector<std::string>{
        "--domain",    std::to_string(direx::testing::unique_domain_id()),
        "--log-level", "warn",
        "--set",       "network.participant_lease_s=1",
        "--set",       "controller.drive_motors=true",
        "--set",       "controller.ownership_strength=" + std::to_string(strength)};
  };
  Process weak(binary("direx-controller"), args(10));
  Process strong(binary("direx-controller"), args(20));
  // Free-running at real time: the run lasts long enough to kill a writer in it.
  Process sim(binary("direx-sim"),
              {"--domain", std::to_string(direx::testing::unique_domain_id()), "--log-level",
               "warn", "--set", "network.participant_lease_s=1", "--set", "time_mode=FREE_RUNNING",
               "--set", "sim.real_time_factor=1", "--set", "duration_s=30"});
  auto tick = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return last_tick;
  };
  auto owner = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return std::make_pair(last_writer, commands_by_writer.size());
  };
  // Both controllers answer. Until this reader has matched both writers either
  // may own the topic (on a busy machine discovery can take seconds); from
  // then on only one writer's commands pass the exclusive reader.
  ASSERT_TRUE(wait_until([&] { return motors.reader().matched_writers() == 2; }, 30s))
      << motors.reader().matched_writers() << " writers matched; " << sim.describe();
  const uint64_t both_matched_at = tick();
  ASSERT_TRUE(
      wait_until([&] { return tick() > std::max<uint64_t>(200, both_matched_at + 50); }, 30s))
      << sim.describe();
  const uint64_t window_from = tick();
  {
    std::lock_guard<std::mutex> lock(mutex);
    commands_by_writer.clear();
  }
  ASSERT_TRUE(wait_until([&] { return tick() > window_from + 100; }, 30s)) << sim.describe();
  const auto [strong_guid, writers_seen] = owner();
  EXPECT_EQ(writers_seen, 1u) << "both writers passed an exclusive reader";
  strong.signal(SIGKILL);
  ASSERT_EQ(strong.wait_exit(5s).value_or(-1), 128 + SIGKILL);
  const uint64_t killed_at = tick();
  // The weaker writer takes over within the 1 s participant lease (plus margin).
  ASSERT_TRUE(wait_until([&] { return owner().first != strong_guid; }, 10s)) << "no failover";
  const auto failover_ticks = tick() - killed_at;
  EXPECT_LT(failover_ticks, 200u) << "failover took " << failover_ticks << " ticks at 100 Hz";
  // The sim keeps stepping under the new owner.
  const uint64_t after = tick();
  EXPECT_TRUE(wait_until([&] { return tick() > after + 100; }, 10s)) << sim.describe();
  EXPECT_TRUE(sim.running());
  std::cout << "failover after " << failover_ticks << " ticks (10 ms each)" << std::endl;
  sim.signal(SIGTERM);
  weak.signal(SIGTERM);
  EXPECT_EQ(sim.wait_exit(5s).value_or(-1), 0) << sim.describe();
  EXPECT_EQ(weak.wait_exit(5s).value_or(-1), 0) << weak.describe();
  direx::testing::clean_shared_memory();  // the killed participant's segment
}

}  // namespace
}  // namespace direx
