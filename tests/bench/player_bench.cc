// Cost of one step of the primitive player (issue 13: ≤ 20 µs at N = 200, no
// allocation), at the sphere's size with angular-velocity sensors (6 sensors, 3 motors):
//   Library/N     learner::PrimitivePlayer::Step, one primitive selected
//   Morphing/N    the same during a cross-fade (C recomputed every step)
//   Component/N   the player component on the in-memory bus: a SensorSample published,
//                 decoded, played, the MotorCommand encoded and delivered to a reader
// Each reports `allocs_per_step`, counted around the timed loop
// (tests/support/alloc_counter.h). The network is a random one of N units
// (tests/support/player_model.h): the cost depends on N, not on what was trained.
#include <benchmark/benchmark.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>

#include "learner/primitives.h"
#include "services/player/player_component.h"
#include "services/runtime/memory_bus.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/player_model.h"

namespace {

constexpr int kSensors = 6, kMotors = 3;

Eigen::VectorXd X(uint64_t t) {
  Eigen::VectorXd x(kSensors);
  for (int i = 0; i < kSensors; ++i) x[i] = 0.5 * std::sin(0.03 * static_cast<double>(t) + i);
  return x;
}

void Report(benchmark::State& bench, long allocations) {
  bench.counters["allocs_per_step"] =
      static_cast<double>(allocations) / static_cast<double>(bench.iterations());
  bench.SetItemsProcessed(bench.iterations());
}

void BM_Library(benchmark::State& bench, bool morphing) {
  const int n = static_cast<int>(bench.range(0));
  const auto net = direx::testing::SmallPlayerNetwork(kSensors, kMotors, n, 3);
  direx::learner::PrimitivePlayer player(net, kSensors, kMotors);
  player.Select(0, 0);
  if (morphing) player.Select(1, 1 << 30);
  std::vector<Eigen::VectorXd> xs;
  for (uint64_t t = 0; t < 1024; ++t) xs.push_back(X(t));
  Eigen::VectorXd y(kMotors);
  for (int t = 0; t < 100; ++t) player.Step(xs[static_cast<std::size_t>(t)], y);
  std::size_t t = 0;
  const long before = direx::test::Allocations();
  for (auto _ : bench) {
    player.Step(xs[t & 1023], y);
    benchmark::DoNotOptimize(y.data());
    ++t;
  }
  Report(bench, direx::test::Allocations() - before);
}

void BM_Component(benchmark::State& bench) {
  using namespace direx;
  const int n = static_cast<int>(bench.range(0));
  ExperimentSpec spec;
  spec.add_robots()->set_id(0);
  spec.mutable_controller()->set_ownership_strength(10);
  auto log = std::make_shared<spdlog::logger>("bench", std::make_shared<spdlog::sinks::null_sink_mt>());
  auto bus = make_memory_bus();
  Counters counters;
  const auto table = player::PlayerKind().topics(spec);
  Publisher<SensorSample> sensors(*bus, topic_in(table, "sensors"));
  Publisher<Model> models(*bus, topic_in(table, "models"));
  Publisher<OptionChoice> options(*bus, topic_in(table, "options"));
  uint64_t answered = 0;
  Subscriber<MotorCommand> motors(*bus, topic_in(table, "motors"),
                                  [&](const MotorCommand& m, const SampleInfo&) {
                                    answered = m.tick();
                                  });
  ComponentContext context{*bus, spec, {}, counters, *log};
  player::PlayerComponent component(context);
  SensorSample s;
  s.set_robot_id(0);
  s.set_episode(1);
  s.set_num_motors(kMotors);
  s.mutable_values()->Resize(kSensors, 0.0);
  s.mutable_task()->mutable_position()->set_x(0);
  auto sense = [&](uint64_t t) {
    const Eigen::VectorXd x = X(t & 1023);
    s.set_tick(t);
    for (int i = 0; i < kSensors; ++i) s.set_values(i, x[i]);
    sensors.publish(s);
  };
  sense(0);
  models.publish(testing::SmallPlayerModel(0, kSensors, kMotors, n, 3));
  OptionChoice play;
  play.set_robot_id(0);
  play.set_option(0);
  options.publish(play);
  uint64_t t = 1;
  for (; t < 200; ++t) sense(t);
  if (answered != t - 1 || counters["played_steps"].load() == 0) {
    bench.SkipWithError("the player does not play");
    return;
  }
  const long before = direx::test::Allocations();
  for (auto _ : bench) sense(t++);
  Report(bench, direx::test::Allocations() - before);
  if (answered != t - 1) bench.SkipWithError("a step went unanswered");
}

BENCHMARK_CAPTURE(BM_Library, Library, false)->Arg(100)->Arg(200)->Arg(400);
BENCHMARK_CAPTURE(BM_Library, Morphing, true)->Arg(200);
BENCHMARK(BM_Component)->Arg(200);

}  // namespace

BENCHMARK_MAIN();
