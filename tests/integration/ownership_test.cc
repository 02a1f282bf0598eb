// Ownership of a robot's motors across processes (issue 13): direx-sim (lock-step),
// direx-controller driving `motors` with strength 10 and direx-player with strength 20.
// Once the player plays a primitive, every step the sim applies is the player's
// (SensorSample.command_source: the writer whose command the sim applied); kill -9 of
// the player hands the robot back to the controller within the participant lease plus
// a margin, although the sim's lock-step timeout is far longer (the primitives
// experiment waits 300 s): the sim ends its wait when a writer of `motors` is lost
// (sim_server/runner.h). The model is a small random network built here
// (tests/support/player_model.h); nothing is trained.
// The domain id comes from tests/support/domain.h.
#include <gtest/gtest.h>
#include <signal.h>

#include <map>
#include <mutex>

#include "direx/idl/model.pb.h"
#include "direx/idl/options.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/topic.h"
#include "tests/support/domain.h"
#include "tests/support/player_model.h"
#include "tests/support/process.h"
#include "tests/support/wait.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using direx::testing::binary;
using direx::testing::Process;
using direx::testing::wait_until;

constexpr double kLeaseS = 1.0;
// Lease expiry is checked on Fast DDS's timer, then one round trip: 1.00-1.02 s here
// with a busy loop on one core, but 2.34 s at load 25 and 4.03 s with a busy loop and
// the chaos test beside it (2 cores). The margin covers a loaded machine and still
// tells the mechanism from its absence: without the sim's writer-lost wait the
// hand-back would take the 120 s lock-step timeout.
constexpr double kMarginS = 9.0;

struct Step {
  uint64_t tick = 0;
  std::string source;
  Clock::time_point received;
};

TEST(Ownership, PlayerWinsAndKillNineHandsTheRobotBackWithinTheLease) {
  const int domain = direx::testing::unique_domain_id();
  DdsOptions options;
  options.domain_id = static_cast<uint32_t>(domain);
  options.participant_name = "ownership-test";
  auto bus = make_dds_bus(options);
  std::mutex mutex;
  std::vector<Step> steps;  // episode 1 of robot 0, in arrival order
  int sensors_n = 0, motors_n = 0;
  Subscriber<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream),
                                   [&](const SensorSample& s, const SampleInfo&) {
                                     std::lock_guard<std::mutex> lock(mutex);
                                     sensors_n = s.values_size();
                                     motors_n = static_cast<int>(s.num_motors());
                                     steps.push_back({s.tick(), s.command_source(), Clock::now()});
                                   });
  Publisher<Model> models(*bus, topic_of<Model>("models", Qos::kBulk));
  Publisher<OptionChoice> options_pub(*bus, topic_of<OptionChoice>("options", Qos::kCommand));

  const std::vector<std::string> common = {
      "--domain",    std::to_string(domain),
      "--log-level", "warn",
      "--set",       "network.participant_lease_s=" + std::to_string(kLeaseS),
      "--set",       "time_mode=LOCK_STEP",
      "--set",       "sim.lockstep_timeout_s=120",
      "--set",       "duration_s=3600",
      "--set",       "controller.drive_motors=true",
      "--set",       "controller.ownership_strength=10",
      "--set",       "player.ownership_strength=20"};
  Process controller(binary("direx-controller"), common);
  Process player(binary("direx-player"), common);
  Process sim(binary("direx-sim"), common);

  // The index of the first step (after `from`) whose command came from `source`.
  auto first_from = [&](const std::string& source, std::size_t from) -> std::optional<std::size_t> {
    std::lock_guard<std::mutex> lock(mutex);
    for (std::size_t i = from; i < steps.size(); ++i)
      if (steps[i].source == source) return i;
    return std::nullopt;
  };
  auto count = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return steps.size();
  };

  // The controller drives while the player has nothing to play.
  ASSERT_TRUE(wait_until([&] { return first_from("direx-controller", 0).has_value(); }, 60s))
      << sim.describe() << controller.describe();
  int n = 0, m = 0;
  {
    std::lock_guard<std::mutex> lock(mutex);
    n = sensors_n;
    m = motors_n;
  }
  ASSERT_GT(n, 0);
  ASSERT_GT(m, 0);
  models.publish(direx::testing::SmallPlayerModel(0, n, m, 60, 7));

  // Play primitive 0. The option is refused until the player has installed the model
  // (it installs on its next sample), so it is sent again until the player drives.
  OptionChoice play;
  play.set_robot_id(0);
  play.set_option(0);
  std::optional<std::size_t> taken;
  const auto give_up = Clock::now() + 60s;
  while (!taken && Clock::now() < give_up) {
    options_pub.publish(play);
    wait_until([&] { return (taken = first_from("direx-player", 0)).has_value(); }, 500ms);
  }
  ASSERT_TRUE(taken) << player.describe() << sim.describe();

  // While the player plays, every step applies its command: 300 steps in a row.
  ASSERT_TRUE(wait_until([&] { return count() > *taken + 300; }, 60s)) << sim.describe();
  {
    std::lock_guard<std::mutex> lock(mutex);
    std::map<std::string, int> sources;
    for (std::size_t i = *taken; i <= *taken + 300; ++i) ++sources[steps[i].source];
    EXPECT_EQ(sources["direx-player"], 301)
        << "steps by source: controller " << sources["direx-controller"] << ", held "
        << sources[""];
  }

  // kill -9: the robot goes back to the controller within the lease plus a margin.
  const std::size_t before_kill = count();
  const auto killed = Clock::now();
  player.signal(SIGKILL);
  ASSERT_EQ(player.wait_exit(5s).value_or(-1), 128 + SIGKILL);
  std::optional<std::size_t> back;
  ASSERT_TRUE(
      wait_until([&] { return (back = first_from("direx-controller", before_kill)).has_value(); },
                 std::chrono::milliseconds(static_cast<int>((kLeaseS + 30) * 1000))))
      << "the controller never drove again; " << sim.describe();
  Step handed;
  {
    std::lock_guard<std::mutex> lock(mutex);
    handed = steps[*back];
  }
  const double handover_s = std::chrono::duration<double>(handed.received - killed).count();
  std::cout << "handed back to the controller " << handover_s << " s after kill -9 (lease "
            << kLeaseS << " s), at tick " << handed.tick << std::endl;
  EXPECT_LE(handover_s, kLeaseS + kMarginS);

  // And it keeps driving: the next 200 steps are all the controller's.
  ASSERT_TRUE(wait_until([&] { return count() > *back + 200; }, 30s)) << sim.describe();
  {
    std::lock_guard<std::mutex> lock(mutex);
    int controller_steps = 0;
    for (std::size_t i = *back; i <= *back + 200; ++i)
      controller_steps += steps[i].source == "direx-controller";
    EXPECT_EQ(controller_steps, 201);
  }
  EXPECT_TRUE(sim.running()) << sim.describe();
  sim.signal(SIGTERM);
  controller.signal(SIGTERM);
  EXPECT_EQ(sim.wait_exit(10s).value_or(-1), 0) << sim.describe();
  EXPECT_EQ(controller.wait_exit(10s).value_or(-1), 0) << controller.describe();
  direx::testing::clean_shared_memory();  // the killed participant's segment
}

}  // namespace
}  // namespace direx
