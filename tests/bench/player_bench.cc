// Cost of one step of the primitive player (issue 13: ≤ 20 µs at N = 200, no
// allocation), at the sphere's size with angular-velocity sensors (6 sensors, 3 motors):
//   Library/N     learner::PrimitivePlayer::Step, one primitive selected
//   Morphing/N    the same during a cross-fade (two conceptor products, C not formed)
//   Component/N   the player component on the in-memory bus: a SensorSample (with the
//                 task signals and energy audit the sim sends) published, decoded,
//                 played, the MotorCommand encoded and delivered to a reader
//   Relay         the same messages through a subscriber that answers at once (no
//                 player): what the bus and the messages cost; Component − Relay is the
//                 player's part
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

// X(0..1023), made before any timed loop.
const std::vector<Eigen::VectorXd>& Xs() {
  static const std::vector<Eigen::VectorXd> xs = [] {
    std::vector<Eigen::VectorXd> v;
    for (uint64_t t = 0; t < 1024; ++t) v.push_back(X(t));
    return v;
  }();
  return xs;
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
  const std::vector<Eigen::VectorXd>& xs = Xs();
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

// A SensorSample as the sim fills it (sim_server/runner.cc).
direx::SensorSample Sample() {
  direx::SensorSample s;
  s.set_robot_id(0);
  s.set_episode(1);
  s.set_num_motors(kMotors);
  s.set_sim_time(1.0);
  s.mutable_values()->Resize(kSensors, 0.0);
  auto vec = [](direx::Vec3* v) { v->set_x(0.1), v->set_y(0.2), v->set_z(0.3); };
  direx::TaskSignals* t = s.mutable_task();
  vec(t->mutable_position());
  vec(t->mutable_velocity());
  vec(t->mutable_angular_velocity());
  vec(t->mutable_up());
  t->set_heading(0.5);
  t->set_body_height(0.25);
  s.mutable_energy()->set_mechanical(1.0);
  s.mutable_energy()->set_kinetic(0.5);
  s.mutable_energy()->mutable_actuator_work()->Resize(kMotors, 0.1);
  s.set_publish_time_ns(1);
  return s;
}

void BM_Relay(benchmark::State& bench) {
  using namespace direx;
  ExperimentSpec spec;
  spec.add_robots()->set_id(0);
  auto bus = make_memory_bus();
  const auto table = player::PlayerKind().topics(spec);
  Publisher<SensorSample> sensors(*bus, topic_in(table, "sensors"));
  Publisher<MotorCommand> answer(*bus, topic_in(table, "motors"), WriterOptions{20});
  MotorCommand command;
  command.set_robot_id(0);
  command.set_source("direx-player");
  command.mutable_values()->Resize(kMotors, 0.0);
  Subscriber<SensorSample> relay(*bus, topic_in(table, "sensors"),
                                 [&](const SensorSample& s, const SampleInfo&) {
                                   for (int i = 0; i < kMotors; ++i)
                                     command.set_values(i, 0.5 * s.values(i));
                                   command.set_tick(s.tick());
                                   answer.publish(command);
                                 });
  uint64_t answered = 0;
  Subscriber<MotorCommand> motors(
      *bus, topic_in(table, "motors"),
      [&](const MotorCommand& m, const SampleInfo&) { answered = m.tick(); });
  SensorSample s = Sample();
  uint64_t t = 0;
  auto sense = [&] {
    const Eigen::VectorXd& x = Xs()[t & 1023];
    s.set_tick(t++);
    for (int i = 0; i < kSensors; ++i) s.set_values(i, x[i]);
    sensors.publish(s);
  };
  for (int i = 0; i < 200; ++i) sense();
  const long before = direx::test::Allocations();
  for (auto _ : bench) sense();
  Report(bench, direx::test::Allocations() - before);
  if (answered != t - 1) bench.SkipWithError("a step went unanswered");
}

void BM_Component(benchmark::State& bench) {
  using namespace direx;
  const int n = static_cast<int>(bench.range(0));
  ExperimentSpec spec;
  spec.add_robots()->set_id(0);
  spec.mutable_controller()->set_ownership_strength(10);
  auto log =
      std::make_shared<spdlog::logger>("bench", std::make_shared<spdlog::sinks::null_sink_mt>());
  auto bus = make_memory_bus();
  Counters counters;
  const auto table = player::PlayerKind().topics(spec);
  Publisher<SensorSample> sensors(*bus, topic_in(table, "sensors"));
  Publisher<Model> models(*bus, topic_in(table, "models"));
  Publisher<OptionChoice> options(*bus, topic_in(table, "options"));
  uint64_t answered = 0;
  Subscriber<MotorCommand> motors(
      *bus, topic_in(table, "motors"),
      [&](const MotorCommand& m, const SampleInfo&) { answered = m.tick(); });
  ComponentContext context{*bus, spec, {}, counters, *log};
  player::PlayerComponent component(context);
  SensorSample s = Sample();
  auto sense = [&](uint64_t t) {
    const Eigen::VectorXd& x = Xs()[t & 1023];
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
BENCHMARK(BM_Relay);

}  // namespace

BENCHMARK_MAIN();
