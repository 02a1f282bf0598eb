// The closed loop as separate processes: direx-sim and direx-controller over
// DDS in lock-step. The same seed twice gives a bit-identical TLE trace.
// Its domain comes from tests/support/domain.h.
#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <cstring>
#include <map>
#include <mutex>

#include "direx/idl/controller.pb.h"
#include "direx/idl/health.pb.h"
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

constexpr int kTicks = 300;  // 3 s simulated at 100 Hz

struct Trace {
  std::map<uint64_t, std::pair<double, double>> tle_xi;  // tick -> (TLE, |xi|^2)
  uint64_t lockstep_misses = 0;
  double steps_per_second = 0;
};

Trace run_once(int domain, uint64_t seed) {
  Trace trace;
  DdsOptions options;
  options.domain_id = static_cast<uint32_t>(domain);
  options.participant_name = "lockstep-observer";
  auto bus = make_dds_bus(options);
  std::mutex mutex;
  Subscriber<ControllerState> states(*bus,
                                     topic_of<ControllerState>("controller_state", Qos::kStream),
                                     [&](const ControllerState& s, const SampleInfo&) {
                                       std::lock_guard<std::mutex> lock(mutex);
                                       trace.tle_xi[s.tick()] = {s.tle(), s.xi_norm2()};
                                     });
  Subscriber<Health> health(*bus, topic_of<Health>("health", Qos::kStream),
                            [&](const Health& h, const SampleInfo&) {
                              if (h.service() != "direx-sim") return;
                              std::lock_guard<std::mutex> lock(mutex);
                              auto it = h.counters().find("lockstep_miss");
                              if (it != h.counters().end()) trace.lockstep_misses = it->second;
                            });
  const std::vector<std::string> common = {
      "--domain",    std::to_string(domain),
      "--set",       "seed=" + std::to_string(seed),
      "--set",       "duration_s=" + std::to_string(kTicks / 100.0),
      "--set",       "controller.drive_motors=true",
      "--set",       "controller.ownership_strength=10",
      "--log-level", "warn"};
  Process controller(binary("direx-controller"), common);
  // Our reader must know the controller's writer before the first step.
  EXPECT_TRUE(states.reader().wait_for_writers(1, 20s)) << controller.describe();
  const auto start = std::chrono::steady_clock::now();
  Process sim(binary("direx-sim"), common);
  const auto code = sim.wait_exit(120s);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(code.value_or(-1), 0) << sim.describe();
  EXPECT_TRUE(wait_until(
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        return trace.tle_xi.size() >= static_cast<size_t>(kTicks);
      },
      20s))
      << trace.tle_xi.size() << " states\n"
      << controller.describe();
  controller.signal(SIGTERM);
  EXPECT_EQ(controller.wait_exit(5s).value_or(-1), 0) << controller.describe();
  trace.steps_per_second = kTicks / wall;
  std::lock_guard<std::mutex> lock(mutex);
  return trace;
}

bool bit_identical(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

TEST(LockStep, SameSeedTwiceGivesBitIdenticalTleTrace) {
  const Trace first = run_once(direx::testing::unique_domain_id(), 7);
  const Trace second = run_once(direx::testing::unique_domain_id(), 7);
  ASSERT_GE(first.tle_xi.size(), static_cast<size_t>(kTicks));
  ASSERT_EQ(first.tle_xi.size(), second.tle_xi.size());
  EXPECT_EQ(first.lockstep_misses, 0u);
  EXPECT_EQ(second.lockstep_misses, 0u);
  size_t finite = 0;
  for (const auto& [tick, values] : first.tle_xi) {
    const auto other = second.tle_xi.find(tick);
    ASSERT_NE(other, second.tle_xi.end()) << "tick " << tick;
    ASSERT_TRUE(bit_identical(values.first, other->second.first))
        << "TLE differs at tick " << tick << ": " << values.first << " vs " << other->second.first;
    ASSERT_TRUE(bit_identical(values.second, other->second.second))
        << "xi differs at tick " << tick;
    if (std::isfinite(values.first)) ++finite;
  }
  // The trace is not trivially equal: the controller learned and the TLE moved.
  EXPECT_GT(finite, static_cast<size_t>(kTicks) / 2);
  std::cout << "closed loop over DDS in lock-step: " << first.steps_per_second << " and "
            << second.steps_per_second << " steps/s (including start-up)" << std::endl;
}

}  // namespace
}  // namespace direx
