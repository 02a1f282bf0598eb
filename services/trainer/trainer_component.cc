#include "services/trainer/trainer_component.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>
#include <thread>

#include "learner/model_io.h"
#include "learner/primitives.h"
#include "monitor/behaviour.h"
#include "monitor/descriptors.h"
#include "services/runtime/core_topics.h"
#include "services/runtime/seed.h"
#include "services/trainer/schedule.h"

namespace direx::trainer {
namespace {

constexpr const char* kSource = "direx-trainer";

std::string MotorTopic(const ExperimentSpec& spec) {
  return spec.trainer().motor_topic().empty() ? "motors" : spec.trainer().motor_topic();
}

std::vector<TopicDecl> TopicsFor(const ExperimentSpec& spec) {
  const std::string motors = MotorTopic(spec);
  return {
      subscribes<SensorSample>("sensors", Qos::kStream, 100, "x_t of every robot"),
      subscribes<MotorCommand>(motors, core_topic(motors).qos, 100, "y_t that answered x_t",
                               /*exclusive_ownership=*/motors == "motors"),
      publishes<Model>("models", Qos::kBulk, 0, "the trained network and its primitives"),
      publishes<Metric>("metrics", Qos::kStream, 0, "nrmse per primitive, counts, agreement"),
  };
}

learner::EsnParams EsnFor(const ExperimentSpec& spec, int sensors, int motors, uint64_t seed) {
  const direx::EsnParams& c = spec.trainer().esn();
  learner::EsnParams p;
  p.reservoir_size = c.reservoir_size() > 0 ? static_cast<int>(c.reservoir_size()) : 100;
  p.spectral_radius = c.spectral_radius() > 0 ? c.spectral_radius() : 0.8;
  p.leak_rate = c.leak_rate() > 0 ? c.leak_rate() : 0.8;
  p.input_scaling = c.input_scaling() > 0 ? c.input_scaling() : 0.5;
  p.bias_scaling = c.bias_scaling() > 0 ? c.bias_scaling() : 0.2;
  p.density = c.density() > 0 ? c.density() : 1.0;
  p.input_size = sensors + motors;
  p.output_size = motors;
  p.seed = seed;
  return p;
}

learner::SegmenterParams SegmenterFor(const ExperimentSpec& spec, double control_dt) {
  const TrainerConfig& c = spec.trainer();
  learner::SegmenterParams p;
  if (c.evidence_threshold() > 0) p.evidence_threshold = c.evidence_threshold();
  p.evidence_tau_steps =
      std::max(1.0, (c.evidence_tau_s() > 0 ? c.evidence_tau_s() : 0.5) / control_dt);
  p.window = std::max(
      10, static_cast<int>(std::lround((c.window_s() > 0 ? c.window_s() : 3.0) / control_dt)));
  p.max_behaviours = c.max_primitives() > 0 ? static_cast<int>(c.max_primitives()) : 8;
  if (c.aperture() > 0) p.aperture = c.aperture();
  if (c.min_share() > 0) p.min_share = c.min_share();
  if (c.loading().ridge_out() > 0) p.ridge = c.loading().ridge_out();
  p.centre = c.evidence() == TrainerConfig::CENTRED;
  p.evidence_aperture = c.evidence_aperture();
  return p;
}

double SettleS(const ExperimentSpec& spec) {
  return spec.trainer().settle_s() > 0 ? spec.trainer().settle_s() : 10.0;
}

// The stream's stretches under a held controller (controller.hold, counted in ticks from
// the first, as services/controller/homeokinesis.h Params::Holding), up to `steps`.
std::vector<std::pair<int, int>> HoldsOf(const ExperimentSpec& spec, double control_dt, int steps) {
  const HoldSchedule& h = spec.controller().hold();
  const long learn = std::lround(h.learn_s() / control_dt);
  const long period = learn + std::lround(h.hold_s() / control_dt);
  std::vector<std::pair<int, int>> holds;
  if (period <= learn) return holds;
  for (long start = 0; start + learn < steps; start += period) {
    holds.emplace_back(static_cast<int>(start + learn),
                       static_cast<int>(std::min<long>(start + period, steps)));
  }
  return holds;
}

// Every hold of a SETTLED segmentation: what the held loop did after settling, and which
// primitive it became (trainer_<robot>.json "holds").
nlohmann::json HoldsJson(const monitor::SettledSegmentation& held, double control_dt) {
  auto describe = [](const monitor::Descriptor& d) {
    return nlohmann::json{{"speed", d.speed},
                          {"axis", {d.axis[0], d.axis[1], d.axis[2]}},
                          {"coherence", d.coherence}};
  };
  nlohmann::json holds = nlohmann::json::array();
  for (const monitor::SettledStretch& st : held.stretches) {
    holds.push_back({{"begin_s", st.begin * control_dt},
                     {"end_s", st.end * control_dt},
                     {"first_half", describe(st.first)},
                     {"second_half", describe(st.second)},
                     {"settled", st.settled},
                     {"primitive", st.label}});
  }
  return holds;
}

int CountSettled(const monitor::SettledSegmentation& held) {
  int n = 0;
  for (const monitor::SettledStretch& st : held.stretches) n += st.settled;
  return n;
}

const RobotSpec* RobotOf(const ExperimentSpec& spec, uint32_t id) {
  for (const RobotSpec& r : spec.robots()) {
    if (r.id() == id) return &r;
  }
  return nullptr;
}

double BodyLength(const ExperimentSpec& spec, uint32_t robot) {
  const RobotSpec* r = RobotOf(spec, robot);
  if (r != nullptr && r->kind() == HEXAPOD) return 1.0;  // as monitor/run_summary.cc
  return spec.sim().sphere().diameter() > 0 ? spec.sim().sphere().diameter() : 1.0;
}

}  // namespace

std::string SerializeModel(const Model& model) {
  std::string bytes;
  google::protobuf::io::StringOutputStream stream(&bytes);
  google::protobuf::io::CodedOutputStream coded(&stream);
  coded.SetSerializationDeterministic(true);
  model.SerializeToCodedStream(&coded);
  coded.Trim();
  return bytes;
}

const ComponentKind& TrainerKind() {
  static const ComponentKind kind{
      "trainer",
      "direx-trainer",
      "Conceptor trainer: cuts a robot's sensorimotor stream into behaviours by conceptor "
      "evidence and trains one reservoir that regenerates each (docs/primitives.md). Offline, on a "
      "recording: direx-trainer --from-recording RUN/recording.mcap [--out DIR].",
      TopicsFor,
      [](const ExperimentSpec& spec) {
        const double dt = ControlDtS(spec);
        learner::Validate(SegmenterFor(spec, dt));
        learner::Validate(EsnFor(spec, 1, 1, 0));
        const std::string topic = MotorTopic(spec);
        if (topic != "motors" && topic != "exploration") {
          throw std::invalid_argument("trainer.motor_topic: '" + topic +
                                      "' (allowed: motors, exploration)");
        }
        if (!std::isfinite(spec.trainer().train_at_s()) || spec.trainer().train_at_s() < 0) {
          throw std::invalid_argument("trainer.train_at_s must be finite and >= 0");
        }
        if (spec.trainer().segmentation() == TrainerConfig::SETTLED) {
          const HoldSchedule& h = spec.controller().hold();
          if (!(h.hold_s() > 0) || !(h.learn_s() > 0)) {
            throw std::invalid_argument(
                "trainer.segmentation SETTLED stores what the controller's holds settle "
                "into: set controller.hold { learn_s: > 0 hold_s: > 0 }");
          }
          if (SettleS(spec) >= h.hold_s()) {
            std::ostringstream what;
            what << "trainer.settle_s (" << SettleS(spec)
                 << " s) must be shorter than controller.hold.hold_s (" << h.hold_s() << " s)";
            throw std::invalid_argument(what.str());
          }
        }
      },
      [](ComponentContext& c) -> std::unique_ptr<Component> {
        return std::make_unique<TrainerComponent>(c);
      },
      /*drives_time=*/false};
  return kind;
}

struct TrainerComponent::RobotTrainer {
  uint32_t id = 0;
  std::unique_ptr<learner::PrimitiveTrainer> trainer;
  monitor::Trajectory traj;  // the paired stream, for descriptors
  uint64_t episode = 0;      // the first episode seen; the only one used
  uint64_t next_tick = 0;    // next tick to pair
  std::map<uint64_t, SensorSample> sensors;
  std::map<uint64_t, std::vector<double>> motors;
  Eigen::VectorXd x, y;
  bool trained = false;
  Model model;
  nlohmann::json report;
};

TrainerComponent::TrainerComponent(ComponentContext& c, std::string out_dir)
    : spec_(c.spec),
      log_(c.log),
      out_dir_(out_dir.empty() ? c.spec.run_dir() : std::move(out_dir)),
      served_(c.robots.begin(), c.robots.end()),
      paired_(c.counters["paired_steps"]),
      nonfinite_(c.counters["nonfinite_samples"]),
      other_episode_(c.counters["other_episode_samples"]),
      bad_size_(c.counters["bad_sample_size"]),
      models_(c.counters["models_published"]) {
  if (served_.empty()) {
    for (const auto& r : spec_.robots()) served_.insert(r.id());
  }
  control_dt_ = ControlDtS(spec_);
  train_tick_ = static_cast<uint64_t>(std::llround(TrainAtS(spec_) / control_dt_));
  const std::vector<TopicDecl> table = TopicsFor(spec_);
  models_pub_ = std::make_unique<Publisher<Model>>(c.bus, topic_in(table, "models"));
  metrics_ = std::make_unique<Publisher<Metric>>(c.bus, topic_in(table, "metrics"));
  motors_ = std::make_unique<Subscriber<MotorCommand>>(
      c.bus, topic_in(table, MotorTopic(spec_)),
      [this](const MotorCommand& m, const SampleInfo&) { OnMotors(m); }, &c.counters);
  sensors_ = std::make_unique<Subscriber<SensorSample>>(
      c.bus, topic_in(table, "sensors"),
      [this](const SensorSample& s, const SampleInfo&) { OnSensors(s); }, &c.counters);
  log_.info("training at {} s simulated (tick {}) on {}", TrainAtS(spec_), train_tick_,
            MotorTopic(spec_));
}

TrainerComponent::~TrainerComponent() {
  sensors_.reset();
  motors_.reset();
}

void TrainerComponent::run(const std::function<bool()>& stop) {
  while (!stop()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  Finish();
}

void TrainerComponent::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& [id, r] : robots_) {
    if (!r->trained && r->trainer && r->trainer->steps() > 0) Train(*r);
  }
}

TrainerComponent::RobotTrainer* TrainerComponent::TrainerFor(uint32_t robot, int sensors,
                                                             int motors) {
  std::unique_ptr<RobotTrainer>& slot = robots_[robot];
  if (!slot) {
    slot = std::make_unique<RobotTrainer>();
    slot->id = robot;
  }
  RobotTrainer* r = slot.get();
  if (r->trainer || sensors == 0) return r;  // built, or only a slot for early commands
  r->trainer = std::make_unique<learner::PrimitiveTrainer>(
      EsnFor(spec_, sensors, motors, derive_seed(spec_.seed(), "trainer", robot)), sensors, motors,
      SegmenterFor(spec_, control_dt_));
  r->trainer->reserve(static_cast<int>(std::min<uint64_t>(train_tick_, 1u << 22)));
  r->traj.num_sensors = sensors;
  r->traj.num_motors = motors;
  r->traj.control_dt = control_dt_;
  r->x.resize(sensors);
  r->y.resize(motors);
  // Commands that came before the first sample and cannot be this robot's.
  for (auto it = r->motors.begin(); it != r->motors.end();) {
    if (static_cast<int>(it->second.size()) != motors) {
      ++bad_size_;
      it = r->motors.erase(it);
    } else {
      ++it;
    }
  }
  return r;
}

void TrainerComponent::OnSensors(const SensorSample& s) {
  if (served_.count(s.robot_id()) == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  const int n = s.values_size(), m = static_cast<int>(s.num_motors());
  if (n == 0 || m == 0) {
    ++bad_size_;
    return;
  }
  RobotTrainer* r = TrainerFor(s.robot_id(), n, m);
  if (r->episode == 0) r->episode = s.episode();
  if (s.episode() != r->episode || r->trained) {
    ++other_episode_;
    return;
  }
  if (n != r->x.size()) {
    ++bad_size_;
    return;
  }
  if (s.tick() < r->next_tick) return;  // a repeat (late joiner's history)
  r->sensors[s.tick()] = s;
  Advance(*r);
}

void TrainerComponent::OnMotors(const MotorCommand& m) {
  if (served_.count(m.robot_id()) == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  // A command may come before the robot's first sample (a recording's interleaving).
  RobotTrainer& r = *TrainerFor(m.robot_id(), 0, 0);
  if (r.trained || m.tick() < r.next_tick) return;
  if (r.trainer && m.values_size() != r.y.size()) {
    ++bad_size_;
    return;
  }
  r.motors[m.tick()].assign(m.values().begin(), m.values().end());
  Advance(r);
}

void TrainerComponent::Advance(RobotTrainer& r) {
  while (!r.trained && r.trainer) {
    if (r.next_tick >= train_tick_) {
      // x_(train_tick) has arrived: every step before it is in.
      if (r.sensors.count(train_tick_) > 0 || r.next_tick > train_tick_) Train(r);
      return;
    }
    auto s = r.sensors.find(r.next_tick);
    auto m = r.motors.find(r.next_tick);
    if (s == r.sensors.end() || m == r.motors.end()) return;
    bool finite = true;
    for (int i = 0; i < r.x.size(); ++i) {
      r.x[i] = s->second.values(i);
      finite = finite && std::isfinite(r.x[i]);
    }
    for (int i = 0; i < r.y.size(); ++i) {
      r.y[i] = m->second[static_cast<std::size_t>(i)];
      finite = finite && std::isfinite(r.y[i]);
    }
    if (finite) {
      r.trainer->Add(r.x, r.y);
      const SensorSample& ss = s->second;
      monitor::Trajectory& t = r.traj;
      t.t.push_back(ss.sim_time());
      t.sensors.insert(t.sensors.end(), ss.values().begin(), ss.values().end());
      t.motors.insert(t.motors.end(), m->second.begin(), m->second.end());
      t.px.push_back(ss.task().position().x());
      t.py.push_back(ss.task().position().y());
      t.vx.push_back(ss.task().velocity().x());
      t.vy.push_back(ss.task().velocity().y());
      t.speed.push_back(std::hypot(ss.task().velocity().x(), ss.task().velocity().y()));
      ++paired_;
    } else {
      ++nonfinite_;
    }
    r.sensors.erase(s);
    r.motors.erase(m);
    ++r.next_tick;
  }
}

void TrainerComponent::Train(RobotTrainer& r) {
  r.trained = true;
  r.sensors.clear();
  r.motors.clear();
  const RobotSpec* spec_robot = RobotOf(spec_, r.id);
  const bool sphere = spec_robot == nullptr || spec_robot->kind() == SPHERE;
  const bool has_omega = sphere && r.traj.num_sensors >= 6;
  const double L = BodyLength(spec_, r.id);
  const TrainerConfig& config = spec_.trainer();
  const bool by_axis = config.segmentation() == TrainerConfig::AXIS_CLUSTERS;
  const bool settled = config.segmentation() == TrainerConfig::SETTLED;
  if ((by_axis || settled) && !has_omega) {
    log_.error(
        "robot {}: trainer.segmentation {} needs a sphere with angular velocity sensors; "
        "training skipped",
        r.id, TrainerConfig::Segmentation_Name(config.segmentation()));
    return;
  }
  monitor::SettledSegmentation held;
  const auto t0 = std::chrono::steady_clock::now();
  learner::TrainedPrimitives p;
  try {
    if (by_axis) {
      const learner::SegmenterParams& seg = r.trainer->params();  // the spec's, resolved
      const double angle = config.cluster_max_angle_deg() > 0 ? config.cluster_max_angle_deg() : 20;
      p = r.trainer->Train(monitor::AxisClusterLabels(
          r.traj, seg.washout, r.trainer->steps(), seg.max_behaviours, angle,
          seg.evidence_tau_steps, L, derive_seed(spec_.seed(), "trainer_axis", r.id)));
    } else if (settled) {
      const int steps = r.trainer->steps();
      held = monitor::SettledLabels(r.traj, HoldsOf(spec_, control_dt_, steps), steps,
                                    static_cast<int>(std::lround(SettleS(spec_) / control_dt_)),
                                    r.trainer->params().max_behaviours, L);
      p = r.trainer->Train(held.labels);
    } else {
      p = r.trainer->Train();
    }
  } catch (const std::exception& e) {
    log_.error("robot {}: training on {} steps failed: {}", r.id, r.trainer->steps(), e.what());
    // What was seen is still reported: with SETTLED, why no hold became a behaviour.
    nlohmann::json report = {
        {"robot", r.id},
        {"steps", r.trainer->steps()},
        {"segmentation", TrainerConfig::Segmentation_Name(config.segmentation())},
        {"error", e.what()}};
    if (settled) {
      report["holds"] = HoldsJson(held, control_dt_);
      report["holds_settled"] = CountSettled(held);
    }
    r.report = report;
    WriteFiles(r, nullptr);
    // A model with no primitive says "nothing found": a player waiting for the model
    // (lock-step, the tour) goes on instead of holding the run.
    Model none;
    none.set_robot_id(r.id);
    none.set_version(1);
    none.set_created_by(kSource);
    models_pub_->publish(none);
    ++models_;
    PublishMetric(r.id, "primitives", 0, "", static_cast<uint64_t>(r.trainer->steps()));
    return;
  }
  const double train_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int K = static_cast<int>(p.network.primitives.size());
  const int steps = static_cast<int>(p.labels.size());

  // Descriptors of each primitive over its steps.
  std::vector<monitor::Descriptor> descriptors;
  std::vector<std::vector<int>> members(static_cast<std::size_t>(K));
  for (int s = 0; s < steps; ++s) {
    const int k = p.labels[static_cast<std::size_t>(s)];
    if (k >= 0) members[static_cast<std::size_t>(k)].push_back(s);
  }
  Model& model = r.model;
  learner::ToProto(p.network, &model);
  model.set_robot_id(r.id);
  model.set_version(1);
  model.set_created_by(kSource);
  nlohmann::json report;
  report["robot"] = r.id;
  report["steps"] = steps;
  report["train_s_simulated"] = steps * control_dt_;
  report["primitives"] = nlohmann::json::array();
  for (int k = 0; k < K; ++k) {
    monitor::Descriptor d;
    if (has_omega) {
      d = monitor::DescribeSphere(r.traj, members[static_cast<std::size_t>(k)], L);
    } else {
      double sp = 0;
      for (int s : members[static_cast<std::size_t>(k)])
        sp += r.traj.speed[static_cast<std::size_t>(s)];
      d.steps = static_cast<int>(members[static_cast<std::size_t>(k)].size());
      d.speed = d.steps > 0 ? sp / d.steps / L : 0;
    }
    descriptors.push_back(d);
    Primitive* prim = model.mutable_primitives(k);
    auto& b = *prim->mutable_behaviour();
    b["speed"] = d.speed;
    b["axis_x"] = d.axis[0];
    b["axis_y"] = d.axis[1];
    b["axis_z"] = d.axis[2];
    b["coherence"] = d.coherence;
    b["motor_freq_hz"] = d.motor_freq_hz;
    b["share"] = static_cast<double>(p.steps[static_cast<std::size_t>(k)]) / std::max(1, steps);
    b["found_at_s"] = p.found_at_step[static_cast<std::size_t>(k)] * control_dt_;
    report["primitives"].push_back({{"index", k},
                                    {"steps", p.steps[static_cast<std::size_t>(k)]},
                                    {"found_at_s", b["found_at_s"]},
                                    {"share", b["share"]},
                                    {"nrmse", p.nrmse[static_cast<std::size_t>(k)]},
                                    {"speed", d.speed},
                                    {"axis", {d.axis[0], d.axis[1], d.axis[2]}},
                                    {"coherence", d.coherence},
                                    {"motor_freq_hz", d.motor_freq_hz}});
  }
  // Distinct behaviours, counted in order of share.
  std::vector<int> order(static_cast<std::size_t>(K));
  for (int k = 0; k < K; ++k) order[static_cast<std::size_t>(k)] = k;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return p.steps[static_cast<std::size_t>(a)] > p.steps[static_cast<std::size_t>(b)];
  });
  std::vector<monitor::Descriptor> by_share;
  for (int k : order) by_share.push_back(descriptors[static_cast<std::size_t>(k)]);
  const int distinct = has_omega ? monitor::CountDistinct(by_share) : K;
  report["distinct_behaviours"] = distinct;
  report["distinct_rolls"] = has_omega ? monitor::CountDistinctRolls(by_share) : K;
  // Baseline: windowed descriptors clustered (5 s windows), agreement with the
  // evidence labels (each window's majority label).
  double ari = std::nan("");
  int baseline_k = 0;
  if (has_omega) {
    const int window = std::max(2, static_cast<int>(std::lround(5.0 / control_dt_)));
    const int begin = 100;
    const monitor::Clustering cl = monitor::ClusterWindows(
        r.traj, begin, steps, window, L, 8, derive_seed(spec_.seed(), "trainer_baseline", r.id));
    baseline_k = cl.k;
    std::vector<int> majority;
    for (std::size_t w = 0; w < cl.window_labels.size(); ++w) {
      std::map<int, int> votes;
      for (int s = begin + static_cast<int>(w) * window;
           s < begin + static_cast<int>(w + 1) * window; ++s) {
        ++votes[p.labels[static_cast<std::size_t>(s)]];
      }
      int best = -1, best_n = -1;
      for (const auto& [l, n] : votes) {
        if (n > best_n) best = l, best_n = n;
      }
      majority.push_back(best);
    }
    ari = monitor::AdjustedRandIndex(majority, cl.window_labels);
    report["baseline"] = {{"method", "k-means on 5 s window descriptors, k by BIC"},
                          {"k", cl.k},
                          {"bic", cl.bic},
                          {"adjusted_rand_index", ari}};
  }
  report["segmentation"] = by_axis ? "axis_clusters" : settled ? "settled" : "evidence";
  if (settled) {
    report["holds"] = HoldsJson(held, control_dt_);
    report["holds_settled"] = CountSettled(held);
  }
  if (by_axis || settled) {
    // How the conceptor-evidence cut (which ran on the same stream) agrees with the rolls.
    report["evidence_vs_labels_adjusted_rand_index"] =
        monitor::AdjustedRandIndex(r.trainer->labels(), p.labels);
    report["evidence_behaviours"] = r.trainer->behaviours();
  }
  report["train_wall_s"] = train_s;
  r.report = report;

  models_pub_->publish(model);
  ++models_;
  auto metric = [&](const std::string& name, double value, const std::string& primitive) {
    PublishMetric(r.id, name, value, primitive, static_cast<uint64_t>(steps));
  };
  for (int k = 0; k < K; ++k)
    metric("nrmse", p.nrmse[static_cast<std::size_t>(k)], std::to_string(k));
  metric("primitives", K, "");
  metric("distinct_behaviours", distinct, "");
  if (has_omega) {
    metric("baseline_k", baseline_k, "");
    metric("agreement_ari", ari, "");
  }
  if (settled) {
    metric("holds", static_cast<double>(held.stretches.size()), "");
    metric("holds_settled", CountSettled(held), "");
    log_.info("robot {}: {} of {} holds settled into one roll", r.id, CountSettled(held),
              held.stretches.size());
  }
  log_.info("robot {}: {} primitives ({} distinct) from {} steps in {:.2f} s; nrmse {}", r.id, K,
            distinct, steps, train_s, [&] {
              std::string s;
              for (double e : p.nrmse)
                s += (s.empty() ? "" : ", ") + std::to_string(e).substr(0, 5);
              return s;
            }());
  WriteFiles(r, &model);
}

void TrainerComponent::PublishMetric(uint32_t robot, const std::string& name, double value,
                                     const std::string& primitive, uint64_t tick) {
  Metric m;
  m.set_robot_id(robot);
  m.set_name(name);
  m.set_value(value);
  m.set_tick(tick);
  m.set_source(kSource);
  if (!primitive.empty()) (*m.mutable_labels())["primitive"] = primitive;
  metrics_->publish(m);
}

void TrainerComponent::WriteFiles(const RobotTrainer& r, const Model* model) {
  if (out_dir_.empty()) return;
  try {
    if (model != nullptr) {
      const std::string bytes = SerializeModel(*model);
      for (const std::string& name :
           {std::string("model_") + std::to_string(r.id) + ".pb",
            spec_.robots_size() <= 1 ? std::string("model.pb") : std::string()}) {
        if (name.empty()) continue;
        std::ofstream out(out_dir_ + "/" + name, std::ios::binary | std::ios::trunc);
        out << bytes;
        if (!out) throw std::runtime_error("cannot write " + out_dir_ + "/" + name);
      }
    }
    std::ofstream js(out_dir_ + "/trainer_" + std::to_string(r.id) + ".json");
    js << r.report.dump(2) << "\n";
  } catch (const std::exception& e) {
    log_.error("robot {}: {}", r.id, e.what());
  }
}

bool TrainerComponent::model(uint32_t robot, Model* out) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = robots_.find(robot);
  if (it == robots_.end() || !it->second->trained || it->second->model.primitives_size() == 0) {
    return false;
  }
  *out = it->second->model;
  return true;
}

nlohmann::json TrainerComponent::report(uint32_t robot) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = robots_.find(robot);
  return it == robots_.end() ? nlohmann::json() : it->second->report;
}

}  // namespace direx::trainer
