// The trainer component on the in-memory bus: it finds the behaviours of a paired
// stream, publishes and saves the model, gives the same bytes whatever the order the
// two streams arrive in, and counts what it cannot use.
#include "services/trainer/trainer_component.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "services/runtime/memory_bus.h"

namespace direx::trainer {
namespace {
namespace fs = std::filesystem;

constexpr uint64_t kTrainTick = 4000;

ExperimentSpec Spec(const std::string& run_dir) {
  ExperimentSpec spec;
  spec.set_seed(3);
  spec.add_robots()->set_id(0);
  spec.set_run_dir(run_dir);
  spec.mutable_trainer()->set_train_at_s(kTrainTick * 0.01);
  spec.mutable_trainer()->set_window_s(2);
  spec.mutable_trainer()->mutable_esn()->set_reservoir_size(60);
  return spec;
}

// Rolling about body x for the first half, about body y after: the orientation sensors
// turn in the plane the axis leaves free, ω is the axis.
void Stream(uint64_t t, SensorSample* s, MotorCommand* m, uint64_t episode = 1) {
  const bool a = t < kTrainTick / 2;
  const double ph = 2 * M_PI * static_cast<double>(t) / (a ? 50.0 : 120.0);
  s->Clear();
  s->set_robot_id(0);
  s->set_tick(t);
  s->set_episode(episode);
  s->set_num_motors(3);
  s->set_sim_time(0.01 * static_cast<double>(t));
  const double v[6] = {a ? 0.0 : std::sin(ph), a ? std::sin(ph) : 0.0, std::cos(ph),
                       a ? 0.4 : 0.0,          a ? 0.0 : 0.3,          0.0};
  for (double x : v) s->add_values(x);
  s->mutable_task()->mutable_velocity()->set_x(a ? 0.5 : 0.0);
  s->mutable_task()->mutable_velocity()->set_y(a ? 0.0 : 1.2);
  m->Clear();
  m->set_robot_id(0);
  m->set_tick(t);
  m->add_values(0.5 * std::sin(ph + 0.3));
  m->add_values(a ? 0.4 * v[2] : -0.3 * v[0]);
  m->add_values(a ? 0.1 : -0.2);
}

struct Harness {
  explicit Harness(const std::string& dir, const std::function<void(ExperimentSpec&)>& edit = {})
      : spec(Spec(dir)) {
    if (edit) edit(spec);
    log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
    const auto table = TrainerKind().topics(spec);
    sensors = std::make_unique<Publisher<SensorSample>>(*bus, topic_in(table, "sensors"));
    motors = std::make_unique<Publisher<MotorCommand>>(*bus, topic_in(table, "motors"));
    models = std::make_unique<Subscriber<Model>>(
        *bus, topic_in(table, "models"),
        [this](const Model& m, const SampleInfo&) { got.push_back(m); });
    metrics = std::make_unique<Subscriber<Metric>>(
        *bus, topic_in(table, "metrics"),
        [this](const Metric& m, const SampleInfo&) { metric_names.push_back(m.name()); });
    ComponentContext context{*bus, spec, {}, counters, *log};
    component = std::make_unique<TrainerComponent>(context);
  }
  // The whole stream, every sample followed by its command, and x_(train tick).
  void FeedStream() {
    SensorSample s;
    MotorCommand m;
    for (uint64_t t = 0; t <= kTrainTick; ++t) {
      Stream(t, &s, &m);
      sensors->publish(s);
      if (t < kTrainTick) motors->publish(m);
    }
  }
  ExperimentSpec spec;
  std::unique_ptr<Bus> bus = make_memory_bus();
  std::shared_ptr<spdlog::logger> log;
  direx::Counters counters;
  std::unique_ptr<Publisher<SensorSample>> sensors;
  std::unique_ptr<Publisher<MotorCommand>> motors;
  std::unique_ptr<Subscriber<Model>> models;
  std::unique_ptr<Subscriber<Metric>> metrics;
  std::vector<Model> got;
  std::vector<std::string> metric_names;
  std::unique_ptr<TrainerComponent> component;
};

fs::path TempDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("direx-trainer-test-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string ReadFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(TrainerComponent, FindsTheTwoRollsPublishesAndSavesTheModel) {
  const fs::path dir = TempDir("find");
  Harness h(dir.string());
  SensorSample s;
  MotorCommand m;
  for (uint64_t t = 0; t <= kTrainTick; ++t) {
    Stream(t, &s, &m);
    h.sensors->publish(s);
    if (t < kTrainTick) h.motors->publish(m);
    if (t < kTrainTick) {
      EXPECT_TRUE(h.got.empty()) << "trained early, at tick " << t;
    }
  }
  ASSERT_EQ(h.got.size(), 1u);
  const Model& model = h.got[0];
  EXPECT_EQ(model.version(), 1u);
  ASSERT_GE(model.primitives_size(), 2);
  // The two largest behaviours roll about x and about y.
  bool about_x = false, about_y = false;
  for (const Primitive& p : model.primitives()) {
    if (p.behaviour().at("share") < 0.2) continue;
    about_x = about_x || p.behaviour().at("axis_x") > 0.95;
    about_y = about_y || p.behaviour().at("axis_y") > 0.95;
    EXPECT_LT(p.nrmse(), 0.3);
  }
  EXPECT_TRUE(about_x && about_y);
  EXPECT_EQ(ReadFile(dir / "model_0.pb"), SerializeModel(model));
  EXPECT_EQ(ReadFile(dir / "model.pb"), SerializeModel(model));
  EXPECT_TRUE(fs::exists(dir / "trainer_0.json"));
  EXPECT_EQ(std::count(h.metric_names.begin(), h.metric_names.end(), "nrmse"),
            model.primitives_size());
  EXPECT_EQ(h.counters["paired_steps"].load(), kTrainTick);
  fs::remove_all(dir);
}

TEST(TrainerComponent, TheOrderOfTheStreamsDoesNotChangeTheModel) {
  const fs::path d1 = TempDir("order1"), d2 = TempDir("order2");
  Harness a(d1.string()), b(d2.string());
  SensorSample s;
  MotorCommand m;
  for (uint64_t t = 0; t <= kTrainTick; ++t) {
    Stream(t, &s, &m);
    a.sensors->publish(s);  // live order: the sample, then its answer
    a.motors->publish(m);
  }
  // A recording read back in another interleaving: all commands of a block first.
  for (uint64_t block = 0; block <= kTrainTick; block += 100) {
    for (uint64_t t = block; t < block + 100 && t <= kTrainTick; ++t) {
      Stream(t, &s, &m);
      b.motors->publish(m);
    }
    for (uint64_t t = block; t < block + 100 && t <= kTrainTick; ++t) {
      Stream(t, &s, &m);
      b.sensors->publish(s);
    }
  }
  ASSERT_EQ(a.got.size(), 1u);
  ASSERT_EQ(b.got.size(), 1u);
  EXPECT_EQ(SerializeModel(a.got[0]), SerializeModel(b.got[0]));
  fs::remove_all(d1);
  fs::remove_all(d2);
}

TEST(TrainerComponent, CountsWhatItCannotUseAndStillTrains) {
  const fs::path dir = TempDir("bad");
  Harness h(dir.string());
  SensorSample s;
  MotorCommand m;
  for (uint64_t t = 0; t <= kTrainTick; ++t) {
    Stream(t, &s, &m);
    if (t == 100) s.set_values(2, std::nan(""));
    h.sensors->publish(s);
    if (t < kTrainTick) h.motors->publish(m);
    if (t == 200) {
      SensorSample wrong = s;
      wrong.add_values(1.0);  // 7 sensors
      h.sensors->publish(wrong);
      SensorSample other;
      MotorCommand ignored;
      Stream(t, &other, &ignored, /*episode=*/2);
      h.sensors->publish(other);
    }
  }
  EXPECT_EQ(h.counters["nonfinite_samples"].load(), 1u);
  EXPECT_EQ(h.counters["bad_sample_size"].load(), 1u);
  EXPECT_EQ(h.counters["other_episode_samples"].load(), 1u);
  EXPECT_EQ(h.counters["paired_steps"].load(), kTrainTick - 1);
  EXPECT_EQ(h.got.size(), 1u);
  fs::remove_all(dir);
}

TEST(TrainerComponent, RefusesABadConfigByName) {
  ExperimentSpec spec = Spec("/tmp");
  spec.mutable_trainer()->set_motor_topic("sensors");
  try {
    TrainerKind().check(spec);
    FAIL() << "accepted motor_topic 'sensors'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("trainer.motor_topic"), std::string::npos);
  }
  spec = Spec("/tmp");
  spec.mutable_trainer()->set_evidence_threshold(1.5);
  EXPECT_THROW(TrainerKind().check(spec), std::invalid_argument);
  // SETTLED needs the controller's holds, longer than the settling.
  spec = Spec("/tmp");
  spec.mutable_trainer()->set_segmentation(TrainerConfig::SETTLED);
  try {
    TrainerKind().check(spec);
    FAIL() << "accepted SETTLED without controller.hold";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controller.hold"), std::string::npos);
  }
  spec.mutable_controller()->mutable_hold()->set_learn_s(5);
  spec.mutable_controller()->mutable_hold()->set_hold_s(15);
  EXPECT_NO_THROW(TrainerKind().check(spec));  // settles after the default 10 s
  spec.mutable_trainer()->set_settle_s(15);
  EXPECT_THROW(TrainerKind().check(spec), std::invalid_argument);
}

// controller.hold {learn_s 5 hold_s 15}: holds [5 s, 20 s) and [25 s, 40 s), settled after
// 2 s; the first rolls about x, the second about y, so each is one primitive.
TEST(TrainerComponent, SettledSegmentationStoresEachHeldRoll) {
  const fs::path dir = TempDir("settled");
  Harness h(dir.string(), [](ExperimentSpec& spec) {
    spec.mutable_controller()->mutable_hold()->set_learn_s(5);
    spec.mutable_controller()->mutable_hold()->set_hold_s(15);
    spec.mutable_trainer()->set_segmentation(TrainerConfig::SETTLED);
    spec.mutable_trainer()->set_settle_s(2);
  });
  TrainerKind().check(h.spec);
  h.FeedStream();
  ASSERT_EQ(h.got.size(), 1u);
  ASSERT_EQ(h.got[0].primitives_size(), 2);
  const nlohmann::json report = h.component->report(0);
  EXPECT_EQ(report["segmentation"], "settled");
  ASSERT_EQ(report["holds"].size(), 2u);
  EXPECT_DOUBLE_EQ(report["holds"][0]["begin_s"].get<double>(), 7.0);
  EXPECT_DOUBLE_EQ(report["holds"][0]["end_s"].get<double>(), 20.0);
  EXPECT_DOUBLE_EQ(report["holds"][1]["begin_s"].get<double>(), 27.0);
  EXPECT_EQ(report["holds_settled"], 2);
  // The faster roll (about y, 1.2 L/s) and the slower (about x, 0.5 L/s) have the same
  // number of steps: each primitive is one hold, and its descriptor is that hold's roll.
  const Primitive& p0 = h.got[0].primitives(0);
  const Primitive& p1 = h.got[0].primitives(1);
  EXPECT_NEAR(p0.behaviour().at("axis_x"), 1.0, 1e-9);
  EXPECT_NEAR(p0.behaviour().at("speed"), 0.5, 1e-9);
  EXPECT_NEAR(p1.behaviour().at("axis_y"), 1.0, 1e-9);
  EXPECT_NEAR(p1.behaviour().at("speed"), 1.2, 1e-9);
  EXPECT_TRUE(fs::exists(dir / "trainer_0.json"));
  fs::remove_all(dir);
}

// Holds that span the change of roll never settle: no behaviour, and the trainer says so
// with a model of no primitive (a waiting player goes on) and a report of its holds.
TEST(TrainerComponent, SettledSegmentationWithNothingSettledPublishesAnEmptyModel) {
  const fs::path dir = TempDir("unsettled");
  Harness h(dir.string(), [](ExperimentSpec& spec) {
    spec.mutable_controller()->mutable_hold()->set_learn_s(15);
    spec.mutable_controller()->mutable_hold()->set_hold_s(10);
    spec.mutable_trainer()->set_segmentation(TrainerConfig::SETTLED);
    spec.mutable_trainer()->set_settle_s(2);
  });
  h.FeedStream();
  ASSERT_EQ(h.got.size(), 1u);
  EXPECT_EQ(h.got[0].primitives_size(), 0);
  EXPECT_EQ(h.got[0].version(), 1u);
  const nlohmann::json report = h.component->report(0);
  EXPECT_EQ(report["holds_settled"], 0);
  ASSERT_EQ(report["holds"].size(), 1u);  // [17 s, 25 s): x, then y from 20 s
  EXPECT_FALSE(report["holds"][0]["settled"].get<bool>());
  EXPECT_NE(report["error"].get<std::string>().find("no behaviour"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "trainer_0.json"));
  EXPECT_FALSE(fs::exists(dir / "model.pb"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace direx::trainer
