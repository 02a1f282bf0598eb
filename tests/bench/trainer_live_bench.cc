// The trainer live (issue 13: keeps up at 100 Hz with lag ≤ 1 s): direx-sim free-running
// at real time (100 Hz), direx-controller driving, direx-trainer training at
// --train-at simulated seconds, as processes over DDS with the spec of
// deploy/experiments/sphere_primitives.pbtxt. This process watches:
//   stream lag   at each of the trainer's health heartbeats (1 Hz), the ticks this
//                process has received minus the steps the trainer has paired, in
//                seconds (an upper bound: the heartbeat is a little older than the tick);
//   model lag    from the arrival of x at the training tick to the arrival of the model
//                (pairing the last steps, training, serializing, sending).
//
//   build/bench/trainer_live_bench [--train-at 600]
#include <signal.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <iostream>
#include <mutex>
#include <optional>
#include <thread>

#include "direx/idl/health.pb.h"
#include "direx/idl/model.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/topic.h"
#include "tests/support/domain.h"
#include "tests/support/process.h"

int main(int argc, char** argv) {
  using namespace direx;
  using Clock = std::chrono::steady_clock;
  CLI::App app{"the trainer live at 100 Hz: stream lag and model lag"};
  double train_at = 600;
  std::string spec_path =
      std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_primitives.pbtxt";
  app.add_option("--train-at", train_at, "simulated seconds of exploration before training");
  app.add_option("--spec", spec_path, "experiment spec");
  CLI11_PARSE(app, argc, argv);
  const double dt = 0.01;
  const uint64_t train_tick = static_cast<uint64_t>(std::llround(train_at / dt));

  const int domain = testing::unique_domain_id();
  DdsOptions options;
  options.domain_id = static_cast<uint32_t>(domain);
  options.participant_name = "trainer-live-bench";
  auto bus = make_dds_bus(options);
  std::mutex mutex;
  uint64_t newest_tick = 0;
  std::optional<Clock::time_point> train_tick_at, model_at;
  std::vector<std::pair<uint64_t, double>> lags;  // (tick, stream lag) per heartbeat
  Subscriber<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream),
                                   [&](const SensorSample& s, const SampleInfo&) {
                                     std::lock_guard<std::mutex> lock(mutex);
                                     if (s.episode() != 1) return;
                                     newest_tick = std::max(newest_tick, s.tick());
                                     if (s.tick() == train_tick && !train_tick_at)
                                       train_tick_at = Clock::now();
                                   });
  Subscriber<Health> health(
      *bus, topic_of<Health>("health", Qos::kStream), [&](const Health& h, const SampleInfo&) {
        if (h.service() != "direx-trainer") return;
        const auto it = h.counters().find("paired_steps");
        if (it == h.counters().end()) return;
        std::lock_guard<std::mutex> lock(mutex);
        if (newest_tick == 0 || newest_tick >= train_tick) return;
        // Ticks 0..newest published, `paired` of them paired.
        const int64_t behind =
            static_cast<int64_t>(newest_tick) + 1 - static_cast<int64_t>(it->second);
        lags.emplace_back(newest_tick, static_cast<double>(std::max<int64_t>(0, behind)) * dt);
      });
  Subscriber<Model> models(*bus, topic_of<Model>("models", Qos::kBulk),
                           [&](const Model&, const SampleInfo&) {
                             std::lock_guard<std::mutex> lock(mutex);
                             if (!model_at) model_at = Clock::now();
                           });
  std::vector<std::string> args = {"--spec",      spec_path, "--domain", std::to_string(domain),
                                   "--log-level", "warn"};
  for (const std::string& s :
       {std::string("time_mode=FREE_RUNNING"), std::string("sim.real_time_factor=1"),
        "trainer.train_at_s=" + std::to_string(train_at),
        "duration_s=" + std::to_string(train_at + 30)}) {
    args.push_back("--set");
    args.push_back(s);
  }
  const auto t0 = Clock::now();
  Process controller(testing::binary("direx-controller"), args);
  Process trainer(testing::binary("direx-trainer"), args);
  Process sim(testing::binary("direx-sim"), args);
  const auto deadline = t0 + std::chrono::duration<double>(train_at * 2 + 120);
  bool done = false;
  while (!done && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::lock_guard<std::mutex> lock(mutex);
    done = model_at.has_value();
  }
  sim.signal(SIGTERM);
  trainer.signal(SIGTERM);
  controller.signal(SIGTERM);
  for (Process* p : {&sim, &trainer, &controller}) p->wait_exit(std::chrono::seconds(20));
  testing::clean_shared_memory();
  std::lock_guard<std::mutex> lock(mutex);
  if (!model_at || !train_tick_at || lags.empty()) {
    std::cerr << "no model (or no training tick seen)\n" << trainer.describe() << sim.describe();
    return 1;
  }
  std::vector<double> sorted;
  std::pair<uint64_t, double> worst{0, -1};
  int over_1s = 0;
  for (const auto& [tick, lag] : lags) {
    sorted.push_back(lag);
    if (lag > worst.second) worst = {tick, lag};
    over_1s += lag > 1.0;
  }
  std::sort(sorted.begin(), sorted.end());
  const double model_lag = std::chrono::duration<double>(*model_at - *train_tick_at).count();
  std::printf(
      "train_at_s %.0f: %zu heartbeats; stream lag median %.3f s, p99 %.3f s, max %.3f s (at "
      "tick %llu), %d heartbeats over 1 s; model lag %.3f s (x at the training tick -> "
      "model)\n",
      train_at, sorted.size(), sorted[sorted.size() / 2], sorted[sorted.size() * 99 / 100],
      sorted.back(), static_cast<unsigned long long>(worst.first), over_1s, model_lag);
  return 0;
}
