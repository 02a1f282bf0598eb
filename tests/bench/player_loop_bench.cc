// Lock-step sim + player (issue 13: ≥ 2,000 steps/s over DDS), in two placements,
// interleaved round by round so that the machine's load hits them alike:
//   in-process  the sim and player components on one in-memory bus in this process
//               (every message serialized as over DDS)
//   dds         direx-sim and direx-player as processes over Fast DDS
// The sphere of deploy/experiments/sphere_primitives.pbtxt (6 sensors, 3 motors), the
// player playing primitive 0 of a random network of N units
// (tests/support/player_model.h). The rate is timed over `--steps` consecutive steps
// whose commands the sim took from the player (SensorSample.command_source), after
// the player has taken over, so start-up is not in it.
//
//   build/bench/player_loop_bench [--steps 20000] [--rounds 3] [--reservoir 200]
#include <signal.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <iostream>
#include <mutex>
#include <optional>
#include <thread>

#include "direx/idl/model.pb.h"
#include "direx/idl/options.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/player/player_component.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/spec.h"
#include "services/runtime/topic.h"
#include "sim_server/runner.h"
#include "tests/support/domain.h"
#include "tests/support/player_model.h"
#include "tests/support/process.h"

namespace {

using namespace direx;
using Clock = std::chrono::steady_clock;

struct Result {
  double steps_per_s = 0;
  uint64_t held = 0;        // steps in the timed stretch without the player's command
  uint64_t controller = 0;  // steps by anyone else
};

std::vector<std::string> Sets(int steps) {
  return {"time_mode=LOCK_STEP",
          "sim.lockstep_timeout_s=0.05",
          "duration_s=" + std::to_string(steps / 100 + 600),
          "player.ownership_strength=20",
          "controller.ownership_strength=10",
          "player.tour=false",
          "player.relay_exploration=false"};
}

// Drives the loop on `bus` (where the sim and the player already are): the model, the
// option until the player drives, then times `steps` steps.
std::optional<Result> Measure(Bus& bus, int steps, int reservoir) {
  std::mutex mutex;
  std::vector<std::pair<std::string, Clock::time_point>> seen;
  seen.reserve(static_cast<std::size_t>(steps) + 200000);
  int n = 0, m = 0;
  Subscriber<SensorSample> sensors(bus, topic_of<SensorSample>("sensors", Qos::kStream),
                                   [&](const SensorSample& s, const SampleInfo&) {
                                     std::lock_guard<std::mutex> lock(mutex);
                                     n = s.values_size();
                                     m = static_cast<int>(s.num_motors());
                                     seen.emplace_back(s.command_source(), Clock::now());
                                   });
  Publisher<Model> models(bus, topic_of<Model>("models", Qos::kBulk));
  Publisher<OptionChoice> options(bus, topic_of<OptionChoice>("options", Qos::kCommand));
  auto wait_for = [&](auto condition, std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (condition()) return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  };
  if (!wait_for([&] { return n > 0; }, std::chrono::seconds(30))) return std::nullopt;
  models.publish(testing::SmallPlayerModel(0, n, m, reservoir, 7));
  OptionChoice play;
  play.set_robot_id(0);
  play.set_option(0);
  std::size_t first = 0;
  auto player_drives = [&] {
    for (std::size_t i = 0; i < seen.size(); ++i)
      if (seen[i].first == "direx-player") return first = i, true;
    return false;
  };
  bool drives = false;
  for (int attempt = 0; attempt < 60 && !drives; ++attempt) {
    options.publish(play);
    drives = wait_for(player_drives, std::chrono::milliseconds(500));
  }
  if (!drives) return std::nullopt;
  const std::size_t last = first + static_cast<std::size_t>(steps);
  if (!wait_for([&] { return seen.size() > last; }, std::chrono::seconds(600))) return std::nullopt;
  std::lock_guard<std::mutex> lock(mutex);
  Result r;
  r.steps_per_s =
      steps / std::chrono::duration<double>(seen[last].second - seen[first].second).count();
  for (std::size_t i = first; i <= last; ++i) {
    if (seen[i].first.empty())
      ++r.held;
    else if (seen[i].first != "direx-player")
      ++r.controller;
  }
  return r;
}

std::optional<Result> InProcess(const ExperimentSpec& spec, int steps, int reservoir) {
  auto log =
      std::make_shared<spdlog::logger>("bench", std::make_shared<spdlog::sinks::null_sink_mt>());
  auto bus = make_memory_bus();
  Counters sim_counters, player_counters;
  ComponentContext player_context{*bus, spec, {}, player_counters, *log};
  ComponentContext sim_context{*bus, spec, {}, sim_counters, *log};
  auto player = player::PlayerKind().make(player_context);
  auto sim = sim::SimKind().make(sim_context);
  std::atomic<bool> stop{false};
  std::thread loop([&] { sim->run([&] { return stop.load(); }); });
  auto result = Measure(*bus, steps, reservoir);
  stop = true;
  loop.join();
  return result;
}

std::optional<Result> OverDds(const std::string& spec_path, int steps, int reservoir) {
  const int domain = testing::unique_domain_id();
  std::vector<std::string> args = {"--spec",      spec_path, "--domain", std::to_string(domain),
                                   "--log-level", "warn"};
  for (const std::string& s : Sets(steps)) {
    args.push_back("--set");
    args.push_back(s);
  }
  DdsOptions options;
  options.domain_id = static_cast<uint32_t>(domain);
  options.participant_name = "player-loop-bench";
  auto bus = make_dds_bus(options);
  std::optional<Result> result;
  {
    Process player(testing::binary("direx-player"), args);
    Process sim(testing::binary("direx-sim"), args);
    result = Measure(*bus, steps, reservoir);
    if (!result) std::cerr << sim.describe() << player.describe();
    sim.signal(SIGTERM);
    player.signal(SIGTERM);
    sim.wait_exit(std::chrono::seconds(10));
    player.wait_exit(std::chrono::seconds(10));
  }
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lock-step sim + player: in-process vs over DDS, interleaved"};
  int steps = 20000, rounds = 3, reservoir = 200;
  std::string spec_path =
      std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_primitives.pbtxt";
  app.add_option("--steps", steps, "timed steps per run");
  app.add_option("--rounds", rounds, "rounds (each: in-process, then over DDS)");
  app.add_option("--reservoir", reservoir, "reservoir size N");
  app.add_option("--spec", spec_path, "experiment spec (its robots and sim)");
  CLI11_PARSE(app, argc, argv);
  ExperimentSpec spec;
  try {
    spec = load_spec(spec_path, Sets(steps));
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 2;
  }
  std::cout << "| round | in-process steps/s | dds steps/s | in-process / dds | held (in, dds) |\n"
            << "|---:|---:|---:|---:|---|\n";
  int failed = 0;
  for (int r = 1; r <= rounds; ++r) {
    const auto in = InProcess(spec, steps, reservoir);
    const auto dds = OverDds(spec_path, steps, reservoir);
    if (!in || !dds) {
      std::cerr << "round " << r << ": the player did not take over ("
                << (in ? "dds" : "in-process") << ")\n";
      ++failed;
      continue;
    }
    std::printf("| %d | %.0f | %.0f | %.2f | %llu, %llu |\n", r, in->steps_per_s, dds->steps_per_s,
                in->steps_per_s / dds->steps_per_s,
                static_cast<unsigned long long>(in->held + in->controller),
                static_cast<unsigned long long>(dds->held + dds->controller));
    std::fflush(stdout);
  }
  testing::clean_shared_memory();
  return failed == 0 ? 0 : 1;
}
