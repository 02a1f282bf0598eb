// The player component on the in-memory bus: it relays the controller until it plays,
// plays the chosen primitive exactly as the library's player does, and a bad model or
// a bad option changes nothing but a counter.
#include "services/player/player_component.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <functional>

#include "learner/model_io.h"
#include "learner/primitives.h"
#include "services/runtime/memory_bus.h"

namespace direx::player {
namespace {

constexpr int kSensors = 4, kMotors = 2;

Eigen::VectorXd X(uint64_t t, int b) {
  const double ph = 2 * M_PI * static_cast<double>(t) / (b == 0 ? 40.0 : 90.0);
  Eigen::VectorXd x(kSensors);
  if (b == 0) {
    x << std::sin(ph), std::cos(ph), 0.1, 0.3;
  } else {
    x << 0.2, std::sin(ph), std::sin(2 * ph), -0.3;
  }
  return x;
}

Eigen::VectorXd Y(uint64_t t, int b) {
  const Eigen::VectorXd x = X(t, b);
  Eigen::VectorXd y(kMotors);
  if (b == 0) {
    y << 0.5 * x[0], -0.4 * x[1];
  } else {
    y << -0.5 * x[2], 0.6 * x[1];
  }
  return y;
}

learner::ConceptorNetwork Network(int sensors) {
  learner::EsnParams p;
  p.reservoir_size = 40;
  p.input_size = sensors + kMotors;
  p.output_size = kMotors;
  p.spectral_radius = 0.8;
  p.input_scaling = 0.5;
  p.bias_scaling = 0.2;
  p.seed = 5;
  learner::SegmenterParams s;
  s.window = 200;
  s.washout = 50;
  s.evidence_tau_steps = 20;
  learner::PrimitiveTrainer trainer(p, sensors, kMotors, s);
  for (uint64_t t = 0; t < 4000; ++t) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(sensors);
    x.head(std::min(sensors, kSensors)) = X(t, t < 2000 ? 0 : 1).head(std::min(sensors, kSensors));
    trainer.Add(x, Y(t, t < 2000 ? 0 : 1));
  }
  return trainer.Train().network;
}

Model ModelOf(const learner::ConceptorNetwork& net, uint64_t version) {
  Model m;
  learner::ToProto(net, &m);
  m.set_robot_id(0);
  m.set_version(version);
  return m;
}

struct Harness {
  explicit Harness(const std::function<void(ExperimentSpec&)>& edit = {}) {
    spec.set_seed(2);
    spec.add_robots()->set_id(0);
    spec.mutable_controller()->set_ownership_strength(10);
    spec.mutable_player()->set_relay_exploration(true);
    if (edit) edit(spec);
    log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
    const auto table = PlayerKind().topics(spec);
    sensors = std::make_unique<Publisher<SensorSample>>(*bus, topic_in(table, "sensors"));
    exploration = std::make_unique<Publisher<MotorCommand>>(*bus, topic_in(table, "exploration"));
    models = std::make_unique<Publisher<Model>>(*bus, topic_in(table, "models"));
    options = std::make_unique<Publisher<OptionChoice>>(*bus, topic_in(table, "options"));
    motors = std::make_unique<Subscriber<MotorCommand>>(
        *bus, topic_in(table, "motors"),
        [this](const MotorCommand& m, const SampleInfo&) { out.push_back(m); });
    metrics = std::make_unique<Subscriber<Metric>>(
        *bus, topic_in(table, "metrics"),
        [this](const Metric& m, const SampleInfo&) { reports.push_back(m); });
    ComponentContext context{*bus, spec, {}, counters, *log};
    component = std::make_unique<PlayerComponent>(context);
  }
  void Sense(uint64_t t, int b) {
    SensorSample s;
    s.set_robot_id(0);
    s.set_tick(t);
    s.set_episode(1);
    s.set_num_motors(kMotors);
    for (double v : X(t, b)) s.add_values(v);
    sensors->publish(s);
  }
  void Propose(uint64_t t, double value) {
    MotorCommand m;
    m.set_robot_id(0);
    m.set_tick(t);
    m.set_episode(1);
    for (int i = 0; i < kMotors; ++i) m.add_values(value);
    exploration->publish(m);
  }
  void Choose(int option, std::vector<double> weights = {}) {
    OptionChoice o;
    o.set_robot_id(0);
    o.set_option(option);
    for (double w : weights) o.add_weights(w);
    options->publish(o);
  }
  ExperimentSpec spec;
  std::unique_ptr<Bus> bus = make_memory_bus();
  std::shared_ptr<spdlog::logger> log;
  direx::Counters counters;
  std::unique_ptr<Publisher<SensorSample>> sensors;
  std::unique_ptr<Publisher<MotorCommand>> exploration;
  std::unique_ptr<Publisher<Model>> models;
  std::unique_ptr<Publisher<OptionChoice>> options;
  std::unique_ptr<Subscriber<MotorCommand>> motors;
  std::vector<MotorCommand> out;
  std::unique_ptr<Subscriber<Metric>> metrics;
  std::vector<Metric> reports;
  std::unique_ptr<PlayerComponent> component;
};

TEST(PlayerComponent, RelaysTheControllerUntilItPlaysThenPlaysLikeTheLibrary) {
  Harness h;
  const learner::ConceptorNetwork net = Network(kSensors);
  // Before a model and an option: the controller's proposal for the same tick, once.
  h.Sense(0, 0);
  EXPECT_TRUE(h.out.empty());  // waits for the proposal
  h.Propose(0, 0.25);
  ASSERT_EQ(h.out.size(), 1u);
  EXPECT_EQ(h.out[0].tick(), 0u);
  EXPECT_EQ(h.out[0].values(0), 0.25);
  h.models->publish(ModelOf(net, 1));
  h.Choose(1);
  learner::PrimitivePlayer reference(net, kSensors, kMotors);
  reference.Select(1, 0);
  Eigen::VectorXd y(kMotors);
  for (uint64_t t = 1; t < 300; ++t) {
    h.Sense(t, 1);
    reference.Step(X(t, 1), y);
    ASSERT_EQ(h.out.size(), t + 1);
    EXPECT_EQ(h.out.back().tick(), t);
    EXPECT_EQ(h.out.back().values(0), y[0]);
    EXPECT_EQ(h.out.back().values(1), y[1]);
  }
  EXPECT_EQ(h.counters["relayed_steps"].load(), 1u);
  EXPECT_EQ(h.counters["played_steps"].load(), 299u);
  // It says once what it plays and from which tick.
  ASSERT_EQ(h.reports.size(), 1u);
  EXPECT_EQ(h.reports[0].name(), "playing");
  EXPECT_EQ(h.reports[0].value(), 1.0);
  EXPECT_EQ(h.reports[0].tick(), 1u);
  EXPECT_EQ(h.reports[0].labels().at("primitive"), "1");
}

// The tour waits at its tick for the trainer's model (lock-step holds the run meanwhile);
// a model with no primitive (the trainer found no behaviour) ends that wait: the player
// relays the controller on, and no episode is reset.
TEST(PlayerComponent, AModelWithNoPrimitiveEndsTheTourBeforeItStarts) {
  auto touring = [](ExperimentSpec& spec) {
    spec.mutable_player()->set_tour(true);
    spec.mutable_trainer()->set_train_at_s(0.5);  // tick 50 at 100 Hz
  };
  for (const bool empty_model : {false, true}) {
    Harness h(touring);
    for (uint64_t t = 0; t < 200; ++t) {
      if (t == 20 && empty_model) {
        Model none;
        none.set_robot_id(0);
        none.set_version(1);
        h.models->publish(none);
      }
      h.Sense(t, 0);
      h.Propose(t, 0.1);
    }
    if (!empty_model) {
      EXPECT_EQ(h.out.size(), 50u) << "without a model the tour waits at its tick";
      continue;
    }
    ASSERT_EQ(h.out.size(), 200u);
    for (const MotorCommand& m : h.out) {
      EXPECT_FALSE(m.reset_after()) << "tick " << m.tick();
      EXPECT_EQ(m.values(0), 0.1);
    }
    EXPECT_EQ(h.counters["played_steps"].load(), 0u);
    EXPECT_EQ(h.counters["bad_models"].load(), 0u);
  }
}

TEST(PlayerComponent, ABadModelOrOptionIsCountedAndTheRobotKeepsItsBehaviour) {
  Harness h;
  const learner::ConceptorNetwork net = Network(kSensors);
  h.Sense(0, 0);
  h.Propose(0, 0.0);
  h.models->publish(ModelOf(net, 1));
  h.Choose(0);
  learner::PrimitivePlayer reference(net, kSensors, kMotors);
  reference.Select(0, 0);
  Eigen::VectorXd y(kMotors);
  for (uint64_t t = 1; t < 400; ++t) {
    if (t == 50) h.models->publish(ModelOf(Network(kSensors + 1), 2));  // wrong dimensions
    if (t == 100) h.Choose(7);                                          // no primitive 7
    if (t == 150) h.Choose(-1, {std::nan(""), 0.5});                    // NaN weights
    if (t == 200) h.Choose(-1, {0.5, 0.5, 0.0});                        // one weight too many
    h.Sense(t, 0);
    reference.Step(X(t, 0), y);
    ASSERT_EQ(h.out.size(), t + 1);
    EXPECT_EQ(h.out.back().values(0), y[0]) << "tick " << t;
  }
  EXPECT_EQ(h.counters["bad_models"].load(), 1u);
  EXPECT_EQ(h.counters["bad_options"].load(), 3u);
}

TEST(PlayerComponent, ABlendMorphsTowardsTheMixOfConceptors) {
  Harness h;
  const learner::ConceptorNetwork net = Network(kSensors);
  h.Sense(0, 0);
  h.Propose(0, 0.0);
  h.models->publish(ModelOf(net, 1));
  h.Choose(0);
  OptionChoice o;
  o.set_robot_id(0);
  o.set_option(-1);
  o.add_weights(0.5);
  o.add_weights(0.5);
  o.set_morph_time_s(1.0);
  h.options->publish(o);
  learner::PrimitivePlayer reference(net, kSensors, kMotors);
  reference.Select(0, 0);
  Eigen::VectorXd w(2), y(kMotors);
  w << 0.5, 0.5;
  reference.Blend(w, 100);
  for (uint64_t t = 1; t < 200; ++t) {
    h.Sense(t, 0);
    reference.Step(X(t, 0), y);
    EXPECT_EQ(h.out.back().values(1), y[1]) << "tick " << t;
  }
  EXPECT_EQ(h.counters["bad_options"].load(), 0u);
}

TEST(PlayerComponent, RefusesAStrengthThatCannotWin) {
  ExperimentSpec spec;
  spec.mutable_controller()->set_ownership_strength(30);
  try {
    PlayerKind().check(spec);
    FAIL() << "accepted a player weaker than the controller";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("player.ownership_strength"), std::string::npos);
  }
}

}  // namespace
}  // namespace direx::player
