// The controller component on the in-memory bus: one answer per tick, seeded
// only through derive_seed, bad samples counted, its table follows the spec;
// runtime parameters taken at the next tick or refused with the reason.
#include "services/controller/controller_component.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "services/controller/controller_config.h"
#include "services/controller/homeokinesis.h"
#include "services/controller/motor_noise.h"
#include "services/controller/sensor_noise.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/seed.h"

namespace direx::controller {
namespace {

ExperimentSpec SphereSpec(bool drive) {
  ExperimentSpec spec;
  spec.set_seed(7);
  spec.add_robots()->set_id(0);
  spec.mutable_controller()->set_drive_motors(drive);
  spec.mutable_controller()->set_ownership_strength(10);
  spec.mutable_controller()->mutable_noise()->set_strength(0.05);
  return spec;
}

SensorSample Sample(uint32_t robot, uint64_t tick, int n, double phase) {
  SensorSample s;
  s.set_robot_id(robot);
  s.set_tick(tick);
  s.set_episode(1);
  s.set_num_motors(3);
  for (int i = 0; i < n; ++i)
    s.add_values(0.3 * std::sin(0.05 * static_cast<double>(tick) + phase + i));
  return s;
}

struct Harness {
  explicit Harness(const ExperimentSpec& s) : spec(s) {
    log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
    const auto table = ControllerKind().topics(spec);
    sensors = std::make_unique<Publisher<SensorSample>>(*bus, topic_in(table, "sensors"));
    exploration = std::make_unique<Subscriber<MotorCommand>>(
        *bus, topic_in(table, "exploration"),
        [this](const MotorCommand& m, const SampleInfo&) { proposals.push_back(m); });
    states = std::make_unique<Subscriber<ControllerState>>(
        *bus, topic_in(table, "controller_state"),
        [this](const ControllerState& m, const SampleInfo&) { state_log.push_back(m); });
    replies = std::make_unique<Subscriber<ParameterReply>>(
        *bus, topic_in(table, "parameter_replies"),
        [this](const ParameterReply& m, const SampleInfo&) { reply_log.push_back(m); });
    requests = std::make_unique<Publisher<ParameterRequest>>(*bus, topic_in(table, "parameters"));
    ComponentContext context{*bus, spec, {}, counters, *log};
    component = ControllerKind().make(context);
  }
  ExperimentSpec spec;
  std::unique_ptr<Bus> bus = make_memory_bus();
  std::shared_ptr<spdlog::logger> log;
  direx::Counters counters;
  std::unique_ptr<Publisher<SensorSample>> sensors;
  std::vector<MotorCommand> proposals;
  std::unique_ptr<Subscriber<MotorCommand>> exploration;
  std::vector<ControllerState> state_log;
  std::unique_ptr<Subscriber<ControllerState>> states;
  std::vector<ParameterReply> reply_log;
  std::unique_ptr<Subscriber<ParameterReply>> replies;
  std::unique_ptr<Publisher<ParameterRequest>> requests;
  std::unique_ptr<Component> component;

  // Asks for `name` = `value` on robot 0 and returns the reply.
  ParameterReply Set(const std::string& name, double value,
                     const std::string& component_name = "controller") {
    ParameterRequest r;
    r.set_robot_id(0);
    r.set_component(component_name);
    r.set_name(name);
    r.set_value(value);
    r.set_request_id(++last_request);
    r.set_source("test");
    const std::size_t before = reply_log.size();
    requests->publish(r);
    EXPECT_EQ(reply_log.size(), before + 1) << "one reply for request " << last_request;
    return reply_log.empty() ? ParameterReply() : reply_log.back();
  }
  uint64_t last_request = 0;
};

TEST(ControllerComponentTest, TableDeclaresMotorsOnlyWhenItDrives) {
  auto has_motors = [](const ExperimentSpec& spec) {
    const auto table = ControllerKind().topics(spec);
    return std::any_of(table.begin(), table.end(),
                       [](const TopicDecl& t) { return t.spec.name == "motors" && t.publishes; });
  };
  EXPECT_TRUE(has_motors(SphereSpec(true)));
  EXPECT_FALSE(has_motors(SphereSpec(false)));
}

TEST(ControllerComponentTest, AnswersEveryTickOnceWithTheDerivedSeed) {
  Harness h(SphereSpec(false));
  constexpr int kSensors = 6;
  for (uint64_t t = 0; t < 50; ++t) h.sensors->publish(Sample(0, t, kSensors, 0.0));
  h.sensors->publish(Sample(0, 20, kSensors, 0.0));  // a late joiner's history: not stepped again
  ASSERT_EQ(h.proposals.size(), 50u);
  EXPECT_EQ(h.counters["stale_samples"].load(), 1u);
  EXPECT_EQ(h.counters["steps"].load(), 50u);

  // The same controller and noise, built by hand from derive_seed, give the same y_t.
  const ExperimentSpec spec = SphereSpec(false);
  Homeokinesis reference(ParamsFromConfig(spec.controller(), kSensors, 3, 0.01,
                                          derive_seed(spec.seed(), "controller", 0)));
  SensorNoise noise(NoiseFromConfig(spec.controller(), derive_seed(spec.seed(), "sensor_noise", 0)),
                    kSensors);
  Eigen::VectorXd x(kSensors), y = Eigen::VectorXd::Zero(3);
  for (uint64_t t = 0; t < 50; ++t) {
    const SensorSample s = Sample(0, t, kSensors, 0.0);
    for (int i = 0; i < kSensors; ++i) x[i] = s.values(i);
    noise.Apply(x);
    reference.Step(x, y);
    const MotorCommand& m = h.proposals[t];
    ASSERT_EQ(m.tick(), t);
    ASSERT_EQ(m.values_size(), 3);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(m.values(i), y[i]) << "tick " << t << " motor " << i;
  }
}

TEST(ControllerComponentTest, CountsSamplesItCannotUseAndKeepsWorking) {
  Harness h(SphereSpec(false));
  h.sensors->publish(Sample(5, 0, 6, 0.0));  // robot 5 is not in the spec
  SensorSample empty;
  empty.set_robot_id(0);
  h.sensors->publish(empty);  // no sensors, no motors
  h.sensors->publish(Sample(0, 0, 6, 0.0));
  h.sensors->publish(Sample(0, 1, 4, 0.0));  // the size changed under it
  h.sensors->publish(Sample(0, 2, 6, 0.0));
  EXPECT_EQ(h.counters["unserved_robot_samples"].load(), 1u);
  EXPECT_EQ(h.counters["bad_sample_size"].load(), 2u);
  EXPECT_EQ(h.proposals.size(), 2u);
}

// Issue 15: NaN/Inf samples with bogus ticks from a foreign writer must not
// stop the robot's own stream.
TEST(ControllerComponentTest, NonFiniteSamplesAndBogusTicksDoNotDerailTheStream) {
  Harness h(SphereSpec(false));
  for (uint64_t t = 0; t < 10; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  SensorSample poison = Sample(0, 1000000000, 6, 0.0);
  poison.set_values(2, std::numeric_limits<double>::quiet_NaN());
  SensorSample inf = Sample(0, 11, 6, 0.0);
  inf.set_values(0, std::numeric_limits<double>::infinity());
  SensorSample far = Sample(0, 1000000000, 6, 0.0);  // finite, tick far ahead
  SensorSample episode = Sample(0, 10, 6, 0.0);
  episode.set_episode(77);  // not this episode or the next
  for (int i = 0; i < 100; ++i) {
    h.sensors->publish(poison);
    h.sensors->publish(inf);
    h.sensors->publish(far);
    h.sensors->publish(episode);
  }
  for (uint64_t t = 10; t < 20; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  ASSERT_EQ(h.proposals.size(), 20u) << "every tick of the real stream answered";
  EXPECT_EQ(h.proposals.back().tick(), 19u);
  EXPECT_EQ(h.counters["dropped_nonfinite_samples"].load(), 200u);
  EXPECT_EQ(h.counters["bogus_ticks"].load(), 200u);
  EXPECT_EQ(h.counters["steps"].load(), 20u);
}

TEST(ControllerComponentTest, AStreamThatMovedForGoodIsFollowedAfterAFewTicks) {
  Harness h(SphereSpec(false));
  for (uint64_t t = 0; t < 5; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  // A sim restarted far ahead: 7 ticks in a row are held back, the 8th is followed.
  for (uint64_t t = 50000; t < 50010; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  EXPECT_EQ(h.counters["bogus_ticks"].load(), 7u);
  ASSERT_EQ(h.proposals.size(), 5u + 3u);
  EXPECT_EQ(h.proposals.back().tick(), 50009u);
}

TEST(ControllerComponentTest, NoiseAloneSendsSeededColouredNoiseOfTheSensorNoise) {
  // The "noise alone" control: the command is the motor_noise stream, not y = g(Cx + h).
  ExperimentSpec spec = SphereSpec(false);
  spec.mutable_controller()->set_motor_output(ControllerConfig::COLORED_NOISE);
  spec.mutable_controller()->mutable_noise()->set_tau(0.25);
  Harness h(spec);
  for (uint64_t t = 0; t < 200; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  ASSERT_EQ(h.proposals.size(), 200u);
  SensorNoise reference(
      NoiseFromConfig(spec.controller(), derive_seed(spec.seed(), "motor_noise", 0)), 3);
  double sum_sq = 0;
  for (uint64_t t = 0; t < 200; ++t) {
    Eigen::VectorXd y = Eigen::VectorXd::Zero(3);
    reference.Apply(y);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(h.proposals[t].values(i), y[i]) << "tick " << t;
      sum_sq += y[i] * y[i];
    }
  }
  // Not the controller's output in disguise: it would be tanh(C x) with |x| ~ 0.3.
  EXPECT_GT(sum_sq, 0.0);
  EXPECT_LT(std::sqrt(sum_sq / 600), 0.05);  // s.d. sigma / sqrt(3 (2 - tau)) = 0.022
}

TEST(ControllerComponentTest, ArNoiseSendsTheSeededMotorNoiseStream) {
  // The undirected baseline: the command is controller.motor_noise's AR process.
  ExperimentSpec spec = SphereSpec(false);
  spec.mutable_controller()->set_motor_output(ControllerConfig::AR_NOISE);
  spec.mutable_controller()->mutable_motor_noise()->add_ar(1.5);
  spec.mutable_controller()->mutable_motor_noise()->add_ar(-0.7);
  spec.mutable_controller()->mutable_motor_noise()->set_innovation_sd(0.2);
  EXPECT_NO_THROW(ControllerKind().check(spec));
  Harness h(spec);
  for (uint64_t t = 0; t < 200; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  ASSERT_EQ(h.proposals.size(), 200u);
  MotorNoise reference(
      MotorNoiseFromConfig(spec.controller(), 3, derive_seed(spec.seed(), "motor_noise", 0)), 3);
  for (uint64_t t = 0; t < 200; ++t) {
    Eigen::VectorXd y(3);
    reference.Next(y);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(h.proposals[t].values(i), y[i]) << "tick " << t;
  }
}

TEST(ControllerComponentTest, ArNoiseRefusesASampleWithAnotherMotorCountAndKeepsWorking) {
  ExperimentSpec spec = SphereSpec(false);
  spec.mutable_controller()->set_motor_output(ControllerConfig::AR_NOISE);
  spec.mutable_controller()->mutable_motor_noise()->set_innovation_sd(0.2);
  for (int i = 0; i < 3; ++i) spec.mutable_controller()->mutable_motor_noise()->add_mean(0.1);
  Harness h(spec);
  SensorSample four = Sample(0, 0, 6, 0.0);
  four.set_num_motors(4);  // `mean` has 3 values
  h.sensors->publish(four);
  EXPECT_EQ(h.counters["bad_sample_size"].load(), 1u);
  EXPECT_TRUE(h.proposals.empty());
  h.sensors->publish(Sample(0, 1, 6, 0.0));
  ASSERT_EQ(h.proposals.size(), 1u);
  EXPECT_EQ(h.proposals[0].values_size(), 3);
}

TEST(ControllerComponentTest, ArNoiseSpecErrorsNameTheField) {
  ExperimentSpec spec = SphereSpec(false);
  spec.mutable_controller()->set_motor_output(ControllerConfig::AR_NOISE);
  try {
    ControllerKind().check(spec);
    ADD_FAILURE() << "AR_NOISE without motor_noise accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("needs controller.motor_noise"), std::string::npos)
        << e.what();
  }
  spec.mutable_controller()->mutable_motor_noise()->add_ar(1.2);  // not stationary
  try {
    ControllerKind().check(spec);
    ADD_FAILURE() << "a unit-root AR accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controller.motor_noise: motor noise: 'ar'"),
              std::string::npos)
        << e.what();
  }
  spec.mutable_controller()->mutable_motor_noise()->clear_ar();
  spec.mutable_controller()->mutable_motor_noise()->add_mean(0.1);  // 1 value, 3 motors
  EXPECT_THROW(ControllerKind().check(spec), std::invalid_argument);
}

TEST(ControllerComponentTest, LearnForFreezesTheControllerAfterItsTime) {
  ExperimentSpec spec = SphereSpec(false);
  spec.mutable_controller()->set_learn_for_s(1.0);  // 100 steps at 100 Hz
  Harness frozen(spec);
  Harness learning(SphereSpec(false));
  for (uint64_t t = 0; t < 400; ++t) {
    frozen.sensors->publish(Sample(0, t, 6, 0.0));
    learning.sensors->publish(Sample(0, t, 6, 0.0));
  }
  // Identical while both learn ...
  for (uint64_t t = 0; t <= 100; ++t) {
    EXPECT_EQ(frozen.proposals[t].values(0), learning.proposals[t].values(0)) << t;
  }
  // ... and apart once learning stopped in one of them (homeokinesis_test checks that the
  // parameters then stay put).
  bool differs = false;
  for (uint64_t t = 150; t < 400; ++t) {
    differs |= frozen.proposals[t].values(0) != learning.proposals[t].values(0);
  }
  EXPECT_TRUE(differs);
}

TEST(ControllerComponentTest, DrivesMotorsWithItsOwnershipStrength) {
  Harness h(SphereSpec(true));
  std::vector<MotorCommand> motors;
  const auto table = ControllerKind().topics(h.spec);
  Subscriber<MotorCommand> sub(
      *h.bus, topic_in(table, "motors"),
      [&](const MotorCommand& m, const SampleInfo&) { motors.push_back(m); });
  // A weaker writer on the same topic is not the owner: only the controller's commands pass.
  Publisher<MotorCommand> weak(*h.bus, topic_in(table, "motors"), WriterOptions{1});
  MotorCommand other;
  other.set_source("weak");
  weak.publish(other);
  for (uint64_t t = 0; t < 5; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  ASSERT_EQ(motors.size(), 5u);
  for (const MotorCommand& m : motors) EXPECT_EQ(m.source(), "direx-controller");
}

// Issue 16: runtime parameters. The memory bus delivers synchronously, so a
// request published between two samples is answered before the next one.
TEST(ControllerComponentTest, ARuntimeParameterTakesEffectAtTheNextTick) {
  Harness h(SphereSpec(false));
  for (uint64_t t = 0; t < 30; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  ASSERT_EQ(h.state_log.size(), 30u);
  EXPECT_EQ(h.state_log.back().eps_c(), 0.1);  // the library default
  EXPECT_EQ(h.state_log.back().eps_a(), 0.1);
  EXPECT_EQ(h.state_log.back().noise_strength(), 0.05);  // the spec's

  const ParameterReply reply = h.Set("eps_c", 0.7);
  EXPECT_TRUE(reply.accepted()) << reply.message();
  EXPECT_EQ(reply.request_id(), 1u);
  EXPECT_EQ(reply.robot_id(), 0u);
  EXPECT_EQ(reply.current(), 0.7);
  EXPECT_EQ(reply.effective_tick(), 30u);
  EXPECT_EQ(reply.episode(), 1u);
  EXPECT_EQ(h.counters["parameters_set"].load(), 1u);
  EXPECT_TRUE(h.Set("eps_a", 0.2).accepted());
  EXPECT_TRUE(h.Set("noise.strength", 0.5).accepted());
  h.sensors->publish(Sample(0, 30, 6, 0.0));
  ASSERT_EQ(h.state_log.size(), 31u);
  EXPECT_EQ(h.state_log[29].eps_c(), 0.1) << "tick 29 was stepped before the request";
  const ControllerState& next = h.state_log.back();
  EXPECT_EQ(next.tick(), 30u);
  EXPECT_EQ(next.eps_c(), 0.7);
  EXPECT_EQ(next.eps_a(), 0.2);
  EXPECT_EQ(next.noise_strength(), 0.5);

  // Exactly a controller built with those values at tick 30: the change is the
  // learning rates (and noise) and nothing else.
  const ExperimentSpec spec = SphereSpec(false);
  Homeokinesis reference(
      ParamsFromConfig(spec.controller(), 6, 3, 0.01, derive_seed(spec.seed(), "controller", 0)));
  SensorNoise noise(NoiseFromConfig(spec.controller(), derive_seed(spec.seed(), "sensor_noise", 0)),
                    6);
  Eigen::VectorXd x(6), y = Eigen::VectorXd::Zero(3);
  for (uint64_t t = 0; t < 60; ++t) {
    if (t == 30) {
      reference.SetLearningRates(0.7, 0.2);
      noise.SetStrength(0.5);
    } else if (t > 30) {
      h.sensors->publish(Sample(0, t, 6, 0.0));
    }
    const SensorSample s = Sample(0, t, 6, 0.0);
    for (int i = 0; i < 6; ++i) x[i] = s.values(i);
    noise.Apply(x);
    reference.Step(x, y);
    ASSERT_EQ(h.proposals[t].values(0), y[0]) << "tick " << t;
  }
}

TEST(ControllerComponentTest, ARefusedParameterChangesNothingAndSaysWhy) {
  Harness h(SphereSpec(false));
  for (uint64_t t = 0; t < 10; ++t) h.sensors->publish(Sample(0, t, 6, 0.0));
  // The messages are the spec's range check (idl/controller_config.proto).
  const ParameterReply high = h.Set("eps_c", 7);
  EXPECT_FALSE(high.accepted());
  EXPECT_EQ(high.message(), "controller.eps_c = 7: must be in [0, 5]");
  EXPECT_EQ(high.current(), 0.1);
  const ParameterReply nan = h.Set("eps_a", std::numeric_limits<double>::quiet_NaN());
  EXPECT_FALSE(nan.accepted());
  EXPECT_EQ(nan.message(), "controller.eps_a = nan: is not a number; allowed: in [0, 5]");
  const ParameterReply noise = h.Set("noise.strength", -0.1);
  EXPECT_FALSE(noise.accepted());
  EXPECT_EQ(noise.message(), "controller.noise.strength = -0.1: must be in [0, 10]");
  EXPECT_EQ(noise.current(), 0.05);
  const ParameterReply inf = h.Set("eps_c", std::numeric_limits<double>::infinity());
  EXPECT_FALSE(inf.accepted());
  EXPECT_NE(inf.message().find("is not finite"), std::string::npos) << inf.message();
  const ParameterReply unknown = h.Set("damping", 0.001);
  EXPECT_FALSE(unknown.accepted());
  EXPECT_EQ(unknown.message(),
            "controller.damping: not a runtime parameter of the controller (eps_c, eps_a, "
            "noise.strength)");
  EXPECT_FALSE(h.Set("", 1).accepted());
  EXPECT_EQ(h.counters["parameters_refused"].load(), 6u);
  EXPECT_EQ(h.counters["parameters_set"].load(), 0u);

  // Another component's request is not the controller's to answer.
  ParameterRequest other;
  other.set_component("player");
  other.set_name("eps_c");
  other.set_value(1);
  h.requests->publish(other);
  EXPECT_EQ(h.reply_log.size(), 6u);

  h.sensors->publish(Sample(0, 10, 6, 0.0));
  EXPECT_EQ(h.state_log.back().eps_c(), 0.1);
  EXPECT_EQ(h.state_log.back().eps_a(), 0.1);
  EXPECT_EQ(h.state_log.back().noise_strength(), 0.05);
  // The stream went on as if nothing had been asked.
  Harness untouched(SphereSpec(false));
  for (uint64_t t = 0; t <= 10; ++t) untouched.sensors->publish(Sample(0, t, 6, 0.0));
  EXPECT_EQ(h.proposals.back().values(0), untouched.proposals.back().values(0));
}

TEST(ControllerComponentTest, AParameterSetBeforeTheFirstSampleBuildsTheLoopWithIt) {
  ExperimentSpec spec = SphereSpec(false);
  spec.add_robots()->set_id(1);
  Harness h(spec);
  ParameterRequest all;
  all.set_all_robots(true);
  all.set_component("controller");
  all.set_name("eps_a");
  all.set_value(0.3);
  all.set_request_id(9);
  h.requests->publish(all);
  ASSERT_EQ(h.reply_log.size(), 2u) << "one reply per robot served";
  for (const ParameterReply& r : h.reply_log) {
    EXPECT_TRUE(r.accepted()) << r.message();
    EXPECT_EQ(r.request_id(), 9u);
    EXPECT_EQ(r.effective_tick(), 0u);
    EXPECT_EQ(r.message(), "from the robot's first tick");
  }
  EXPECT_EQ(h.reply_log[0].robot_id(), 0u);
  EXPECT_EQ(h.reply_log[1].robot_id(), 1u);
  h.sensors->publish(Sample(1, 0, 6, 0.0));
  ASSERT_EQ(h.state_log.size(), 1u);
  EXPECT_EQ(h.state_log[0].eps_a(), 0.3);
  // A robot another controller serves gets no reply from this one.
  ParameterRequest foreign;
  foreign.set_robot_id(5);
  foreign.set_component("controller");
  foreign.set_name("eps_c");
  foreign.set_value(1);
  h.requests->publish(foreign);
  EXPECT_EQ(h.reply_log.size(), 2u);
}

}  // namespace
}  // namespace direx::controller
