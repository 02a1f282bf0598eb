// The player component on the in-memory bus: it relays the controller until it plays,
// plays the chosen primitive exactly as the library's player does, and a bad model or
// a bad option changes nothing but a counter.
#include "services/player/player_component.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <functional>
#include <map>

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
  void Sense(uint64_t t, int b, uint64_t episode = 1) {
    SensorSample s;
    s.set_robot_id(0);
    s.set_tick(t);
    s.set_episode(episode);
    s.set_num_motors(kMotors);
    for (double v : X(t, b)) s.add_values(v);
    sensors->publish(s);
  }
  void Propose(uint64_t t, double value, uint64_t episode = 1) {
    MotorCommand m;
    m.set_robot_id(0);
    m.set_tick(t);
    m.set_episode(episode);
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

// An option for a later tick is applied at that tick, also when it arrives between
// two samples (after the player answered one, before the next came).
TEST(PlayerComponent, AnOptionForALaterTickWaitsForThatTick) {
  Harness h;
  const learner::ConceptorNetwork net = Network(kSensors);
  h.Sense(0, 0);
  h.Propose(0, 0.25);
  ASSERT_EQ(h.out.size(), 1u);
  h.models->publish(ModelOf(net, 1));
  h.Choose(0);
  learner::PrimitivePlayer reference(net, kSensors, kMotors);
  reference.Select(0, 0);
  Eigen::VectorXd y(kMotors);
  for (uint64_t t = 1; t < 200; ++t) {
    if (t == 50) {  // tick 49 is answered, 50 not sensed yet
      OptionChoice later;
      later.set_robot_id(0);
      later.set_option(1);
      later.set_tick(120);
      h.options->publish(later);
    }
    if (t == 120) reference.Select(1, 0);
    h.Sense(t, 1);
    reference.Step(X(t, 1), y);
    ASSERT_EQ(h.out.size(), t + 1);
    ASSERT_EQ(h.out.back().values(0), y[0]) << "tick " << t;
    ASSERT_EQ(h.out.back().values(1), y[1]) << "tick " << t;
  }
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

// The attractor test's tour: every primitive in six arms on the same start (closed loop,
// closed loop pushed, tape, tape pushed, replay tape, replay tape pushed; episode
// 2 + arm K + k). Pushed arms ask the sim for a PUSH at their tick; the closed-loop arms
// play the primitive from a reset state; a tape arm plays, open loop and looped, the
// motors relayed in the exploration from the primitive's found_at_s for hold_s -
// settle_s (a primitive without found_at_s has no tape: counted, the robot rests); a
// replay-tape arm plays arm 0's commands again, whatever the sensors say.
TEST(PlayerComponent, TheAttractorTourPlaysPushedAndTapeArmsOnTheSameStart) {
  auto touring = [](ExperimentSpec& spec) {
    spec.mutable_player()->set_tour(true);
    spec.mutable_player()->set_tour_play_s(0.5);  // 50 ticks per episode
    spec.mutable_trainer()->set_train_at_s(1.0);  // the tour from tick 100
    spec.mutable_trainer()->set_settle_s(0.2);
    spec.mutable_controller()->mutable_hold()->set_learn_s(0.3);
    spec.mutable_controller()->mutable_hold()->set_hold_s(0.5);  // tapes of 30 ticks
    TourPerturbation* a = spec.mutable_player()->mutable_attractor();
    a->set_push_at_s(0.2);  // tick 20
    a->mutable_push_velocity()->set_x(0.7);
    a->mutable_push_angular_velocity()->set_z(-2.0);
    a->set_tape(true);
  };
  Harness h(touring);
  const auto table = PlayerKind().topics(h.spec);
  std::vector<SimControl> pushes;
  Subscriber<SimControl> control(
      *h.bus, topic_in(table, "sim_control"),
      [&](const SimControl& c, const SampleInfo&) { pushes.push_back(c); });
  const learner::ConceptorNetwork net = Network(kSensors);
  Model model = ModelOf(net, 1);
  const int K = model.primitives_size();
  ASSERT_GE(K, 2);
  (*model.mutable_primitives(0)->mutable_behaviour())["found_at_s"] = 0.4;  // ticks [40, 70)
  h.models->publish(model);
  for (uint64_t t = 0; t < 100; ++t) {  // exploration: relayed and recorded
    h.Sense(t, 0);
    h.Propose(t, 0.01 * static_cast<double>(t));
  }
  h.Sense(100, 0);  // the tour's tick: answered with a reset
  ASSERT_EQ(h.out.size(), 101u);
  EXPECT_TRUE(h.out.back().reset_after());
  EXPECT_EQ(h.counters["bad_tapes"].load(), static_cast<uint64_t>(K - 1));

  std::map<uint64_t, std::vector<double>> first_motor;  // episode -> values(0) per tick
  for (uint64_t e = 2; e < 2 + 6 * static_cast<uint64_t>(K); ++e) {
    for (uint64_t t = 0; t < 50; ++t) {
      h.Sense(t, e >= 2 + 4 * static_cast<uint64_t>(K) ? 1 : 0, e);  // replay tapes: other x
      ASSERT_EQ(h.out.back().tick(), t);
      ASSERT_EQ(h.out.back().episode(), e);
      first_motor[e].push_back(h.out.back().values(0));
      EXPECT_EQ(h.out.back().reset_after(), t == 49) << "episode " << e << " tick " << t;
    }
  }
  // Pushes: one per pushed episode (arms 1, 3 and 5), for tick 20, as configured.
  ASSERT_EQ(pushes.size(), 3u * static_cast<std::size_t>(K));
  for (int k = 0; k < K; ++k) {
    for (int arm : {1, 3, 5}) {
      const uint64_t e = 2 + static_cast<uint64_t>(arm * K + k);
      int found = 0;
      for (const SimControl& c : pushes) {
        if (c.episode() != e) continue;
        ++found;
        EXPECT_EQ(c.command(), SimControl::PUSH);
        EXPECT_EQ(c.tick(), 20u);
        EXPECT_EQ(c.robot_id(), 0u);
        EXPECT_EQ(c.push_velocity().x(), 0.7);
        EXPECT_EQ(c.push_angular_velocity().z(), -2.0);
      }
      EXPECT_EQ(found, 1) << "episode " << e;
    }
  }
  for (int k = 0; k < K; ++k) {
    const uint64_t closed = 2 + k, closed_pushed = 2 + K + k, tape = 2 + 2 * K + k,
                   tape_pushed = 2 + 3 * K + k;
    // Closed loop from a reset reservoir: the library's player, and the same in both arms
    // (the same sensors here; on the robot the push is the only difference).
    learner::PrimitivePlayer reference(net, kSensors, kMotors);
    reference.Select(k, 0);
    Eigen::VectorXd y(kMotors);
    for (uint64_t t = 0; t < 50; ++t) {
      reference.Step(X(t, 0), y);
      EXPECT_EQ(first_motor[closed][t], y[0]) << "primitive " << k << " tick " << t;
    }
    EXPECT_EQ(first_motor[closed], first_motor[closed_pushed]);
    // The tape: 0.01 * (40 + t mod 30) for primitive 0; no tape: rest.
    for (uint64_t t = 0; t < 50; ++t) {
      const double want = k == 0 ? 0.01 * static_cast<double>(40 + t % 30) : 0.0;
      EXPECT_DOUBLE_EQ(first_motor[tape][t], want) << "primitive " << k << " tick " << t;
    }
    EXPECT_EQ(first_motor[tape], first_motor[tape_pushed]);
    // The replay tapes: arm 0's commands, although the sensors are others now.
    EXPECT_EQ(first_motor[2 + 4 * K + k], first_motor[closed]);
    EXPECT_EQ(first_motor[2 + 5 * K + k], first_motor[closed]);
  }
  // Then the tour is done and the controller's proposals are relayed again.
  const uint64_t after = 2 + 6 * static_cast<uint64_t>(K);
  h.Sense(0, 0, after);
  h.Propose(0, 0.33, after);
  EXPECT_EQ(h.out.back().episode(), after);
  EXPECT_EQ(h.out.back().values(0), 0.33);
  EXPECT_FALSE(h.out.back().reset_after());
}

// A model with fewer primitives in mid-tour cannot be toured on: the tour ends (counted
// in bad_models), the player relays the controller, and nothing crashes.
TEST(PlayerComponent, AModelWithFewerPrimitivesInMidTourEndsTheTour) {
  Harness h([](ExperimentSpec& spec) {
    spec.mutable_player()->set_tour(true);
    spec.mutable_player()->set_tour_play_s(0.5);
    spec.mutable_trainer()->set_train_at_s(1.0);
    TourPerturbation* a = spec.mutable_player()->mutable_attractor();
    a->set_push_at_s(0.2);
    a->mutable_push_velocity()->set_x(0.7);
    a->set_tape(true);
  });
  const learner::ConceptorNetwork net = Network(kSensors);
  Model model = ModelOf(net, 1);
  ASSERT_GE(model.primitives_size(), 2);
  h.models->publish(model);
  for (uint64_t t = 0; t <= 100; ++t) {
    h.Sense(t, 0);
    if (t < 100) h.Propose(t, 0.1);
  }
  for (uint64_t t = 0; t < 50; ++t) h.Sense(t, 0, 2);  // primitive 0, closed loop
  ASSERT_TRUE(h.out.back().reset_after());
  Model fewer = ModelOf(net, 2);
  fewer.mutable_primitives()->DeleteSubrange(1, fewer.primitives_size() - 1);
  h.models->publish(fewer);
  h.Sense(0, 0, 3);  // would be primitive 1: there is none now
  h.Propose(0, 0.42, 3);
  EXPECT_EQ(h.out.back().episode(), 3u);
  EXPECT_EQ(h.out.back().values(0), 0.42);
  EXPECT_EQ(h.counters["bad_models"].load(), 1u);
}

TEST(PlayerComponent, RefusesABadAttractorTest) {
  auto message = [](const std::function<void(ExperimentSpec&)>& edit) -> std::string {
    ExperimentSpec spec;
    spec.mutable_player()->set_tour(true);
    spec.mutable_player()->set_relay_exploration(true);
    spec.mutable_player()->set_tour_play_s(40);
    edit(spec);
    try {
      PlayerKind().check(spec);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  auto pushed = [](ExperimentSpec& s) {
    s.mutable_player()->mutable_attractor()->set_push_at_s(20);
    s.mutable_player()->mutable_attractor()->mutable_push_velocity()->set_x(1);
  };
  EXPECT_EQ(message(pushed), "");
  EXPECT_NE(message([&](ExperimentSpec& s) {
              pushed(s);
              s.mutable_player()->set_tour(false);
            }).find("player.tour"),
            std::string::npos);
  EXPECT_NE(message([&](ExperimentSpec& s) {
              pushed(s);
              s.mutable_player()->mutable_attractor()->set_push_at_s(40);
            }).find("push_at_s"),
            std::string::npos);
  EXPECT_NE(message([&](ExperimentSpec& s) {
              pushed(s);
              s.mutable_player()->mutable_attractor()->mutable_push_velocity()->set_y(std::nan(""));
            }).find("push_velocity"),
            std::string::npos);
  EXPECT_NE(message([&](ExperimentSpec& s) {
              pushed(s);
              s.mutable_player()->mutable_attractor()->mutable_push_velocity()->set_y(11);
            }).find("push_velocity"),
            std::string::npos);
  EXPECT_NE(message([&](ExperimentSpec& s) {
              pushed(s);
              s.mutable_player()->mutable_attractor()->mutable_push_angular_velocity()->set_z(51);
            }).find("push_angular_velocity"),
            std::string::npos);
  EXPECT_NE(message([&](ExperimentSpec& s) {
              s.mutable_player()->mutable_attractor()->set_push_at_s(20);
            }).find("the push is zero"),
            std::string::npos);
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
