#include "services/controller/controller_component.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>

#include "services/controller/controller_config.h"
#include "services/controller/homeokinesis.h"
#include "services/controller/sensor_noise.h"
#include "services/runtime/fleet.h"
#include "services/runtime/seed.h"
#include "services/runtime/spec_check.h"

namespace direx::controller {
namespace {

constexpr const char* kSource = "direx-controller";

TopicDecl Optional(TopicDecl d) {
  d.optional = true;
  return d;
}

std::vector<TopicDecl> TopicsFor(const ExperimentSpec& spec) {
  std::vector<TopicDecl> t = {
      subscribes<SensorSample>("sensors", Qos::kStream, 100, "x_t of every robot"),
      publishes<MotorCommand>("exploration", Qos::kStream, 100, "homeokinetic motor proposal y_t"),
      publishes<ControllerState>("controller_state", Qos::kStream, 100,
                                 "TLE, |xi|^2, running means, runtime parameters; C, A, h at a "
                                 "decimation"),
      Optional(subscribes<ParameterRequest>("parameters", Qos::kCommand, 0,
                                            "runtime parameters: eps_c, eps_a, noise.strength")),
      publishes<ParameterReply>("parameter_replies", Qos::kStream, 0,
                                "accepted or refused (why), per request and robot"),
  };
  if (spec.controller().drive_motors()) {
    t.push_back(publishes<MotorCommand>("motors", Qos::kCommand, 100,
                                        "y_t with controller.ownership_strength",
                                        /*exclusive_ownership=*/true));
  }
  return t;
}

void ToMatrix(const Eigen::MatrixXd& m, Matrix* out) {
  out->set_rows(static_cast<uint32_t>(m.rows()));
  out->set_cols(static_cast<uint32_t>(m.cols()));
  out->clear_data();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) out->add_data(m(r, c));
  }
}

// Motors of a robot whose samples do not say (older sims).
int MotorsOfKind(const ExperimentSpec& spec, uint32_t robot_id) {
  for (const auto& robot : spec.robots()) {
    if (robot.id() == robot_id) {
      if (robot.kind() == SPHERE) return 3;
      return spec.sim().hexapod().knee_motors() ? 18 : 12;
    }
  }
  return 0;
}

}  // namespace

const ComponentKind& ControllerKind() {
  static const ComponentKind kind{
      "controller",
      "direx-controller",
      "Homeokinetic controller: sensors in, motor proposals and TLE out "
      "(docs/design.md, services/controller/homeokinesis.h).",
      TopicsFor,
      [](const ExperimentSpec& spec) {
        // With the run's control step: its limits cross fields (running_mean_s /
        // control_dt, learn_for_s / control_dt).
        const double dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
        ParamsFromConfig(spec.controller(), 1, 1, dt, 0);
        NoiseFromConfig(spec.controller(), 0);
        if (spec.controller().motor_output() == ControllerConfig::AR_NOISE) {
          if (!spec.controller().has_motor_noise()) {
            throw std::invalid_argument(
                "controller.motor_output AR_NOISE needs controller.motor_noise "
                "(deploy/experiments/noise_fit.py writes one)");
          }
          for (const auto& r : spec.robots()) {
            MotorNoiseFromConfig(spec.controller(), MotorsOfKind(spec, r.id()), 0);
          }
        }
      },
      [](ComponentContext& c) -> std::unique_ptr<Component> {
        return std::make_unique<ControllerComponent>(c);
      },
      /*drives_time=*/false};
  return kind;
}

// One robot's controller and its reusable buffers and messages.
struct ControllerComponent::RobotLoop {
  std::unique_ptr<Homeokinesis> controller;
  std::unique_ptr<SensorNoise> noise;
  std::unique_ptr<SensorNoise> motor_noise;  // the noise-alone control, else null
  std::unique_ptr<MotorNoise> ar_noise;      // the undirected baseline (AR_NOISE), else null
  Eigen::VectorXd x, y;
  MotorCommand command;
  ControllerState state;
  uint64_t steps = 0;
  uint64_t episode = 0;
  int64_t last_tick = -1;
  // Samples in a row that were too far from the stream, each the tick after
  // the one before: kResyncRun of them move the stream.
  int far_run = 0;
  uint64_t far_episode = 0;
  int64_t far_tick = 0;
};

ControllerComponent::ControllerComponent(ComponentContext& c)
    : spec_(c.spec),
      log_(c.log),
      served_(c.robots.begin(), c.robots.end()),
      steps_(c.counters["steps"]),
      skipped_(c.counters["nonfinite_samples"]),
      wrong_size_(c.counters["bad_sample_size"]),
      foreign_(c.counters["unserved_robot_samples"]),
      stale_(c.counters["stale_samples"]),
      nonfinite_(c.counters["dropped_nonfinite_samples"]),
      bogus_(c.counters["bogus_ticks"]),
      parameters_set_(c.counters["parameters_set"]),
      parameters_refused_(c.counters["parameters_refused"]) {
  if (served_.empty()) {
    for (const auto& r : spec_.robots()) served_.insert(r.id());
  }
  for (uint32_t r : served_) configs_[r] = spec_.controller();
  if (spec_.sim().control_dt() > 0) control_dt_ = spec_.sim().control_dt();
  const std::vector<TopicDecl> table = TopicsFor(spec_);
  const ControllerConfig& config = spec_.controller();
  // A fleet's per-step streams go out asynchronously (services/runtime/fleet.h).
  const bool async = fleet_async(served_.size());
  exploration_ = std::make_unique<Publisher<MotorCommand>>(c.bus, topic_in(table, "exploration"),
                                                           WriterOptions{0, async});
  if (config.drive_motors()) {
    motors_ = std::make_unique<Publisher<MotorCommand>>(
        c.bus, topic_in(table, "motors"), WriterOptions{config.ownership_strength(), async});
  }
  state_ = std::make_unique<Publisher<ControllerState>>(c.bus, topic_in(table, "controller_state"),
                                                        WriterOptions{0, async});
  replies_ =
      std::make_unique<Publisher<ParameterReply>>(c.bus, topic_in(table, "parameter_replies"));
  parameters_ = std::make_unique<Subscriber<ParameterRequest>>(
      c.bus, topic_in(table, "parameters"),
      [this](const ParameterRequest& r, const SampleInfo&) { OnParameter(r); }, &c.counters);
  sensors_ = std::make_unique<Subscriber<SensorSample>>(
      c.bus, topic_in(table, "sensors"),
      [this](const SensorSample& s, const SampleInfo&) { OnSensors(s); }, &c.counters);
  std::ostringstream list;
  for (uint32_t r : served_) list << (list.tellp() > 0 ? "," : "") << r;
  log_.info("serving robots [{}]{}", list.str(),
            config.drive_motors()
                ? ", driving motors with strength " + std::to_string(config.ownership_strength())
                : ", proposing on exploration only");
}

ControllerComponent::~ControllerComponent() {
  // No callback may run into a half-destroyed component.
  sensors_.reset();
  parameters_.reset();
}

void ControllerComponent::run(const std::function<bool()>& stop) {
  // Event-driven: the work happens in OnSensors on bus threads.
  while (!stop()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

ControllerComponent::RobotLoop* ControllerComponent::LoopFor(const SensorSample& sample) {
  auto it = loops_.find(sample.robot_id());
  if (it != loops_.end()) return it->second.get();
  const int n = sample.values_size();
  const int m = sample.num_motors() > 0 ? static_cast<int>(sample.num_motors())
                                        : MotorsOfKind(spec_, sample.robot_id());
  if (n == 0 || m == 0) return nullptr;
  const ControllerConfig& config = configs_.at(sample.robot_id());
  auto loop = std::make_unique<RobotLoop>();
  loop->controller = std::make_unique<Homeokinesis>(ParamsFromConfig(
      config, n, m, control_dt_, derive_seed(spec_.seed(), "controller", sample.robot_id())));
  loop->noise = std::make_unique<SensorNoise>(
      NoiseFromConfig(config, derive_seed(spec_.seed(), "sensor_noise", sample.robot_id())), n);
  if (config.motor_output() == ControllerConfig::COLORED_NOISE) {
    loop->motor_noise = std::make_unique<SensorNoise>(
        NoiseFromConfig(config, derive_seed(spec_.seed(), "motor_noise", sample.robot_id())), m);
  } else if (config.motor_output() == ControllerConfig::AR_NOISE) {
    // The spec check validated motor_noise for the robot's kind; a sample claiming another
    // motor count (a `mean` of the wrong size) is refused like a sample of the wrong size.
    try {
      loop->ar_noise = std::make_unique<MotorNoise>(
          MotorNoiseFromConfig(config, m,
                               derive_seed(spec_.seed(), "motor_noise", sample.robot_id())),
          m);
    } catch (const std::invalid_argument& e) {
      log_.error("robot {}: {} motors: {}", sample.robot_id(), m, e.what());
      return nullptr;
    }
  }
  loop->x.resize(n);
  loop->y = Eigen::VectorXd::Zero(m);
  loop->command.set_robot_id(sample.robot_id());
  loop->command.set_source(kSource);
  loop->command.mutable_values()->Resize(m, 0.0);
  loop->state.set_robot_id(sample.robot_id());
  loop->state.set_form(FormName(loop->controller->params().form));
  log_.info("robot {}: {} sensors, {} motors, form {}", sample.robot_id(), n, m,
            loop->state.form());
  return loops_.emplace(sample.robot_id(), std::move(loop)).first->second.get();
}

void ControllerComponent::OnSensors(const SensorSample& sample) {
  if (served_.count(sample.robot_id()) == 0) {
    ++foreign_;
    return;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  RobotLoop* loop = LoopFor(sample);
  const int n = sample.values_size();
  if (loop == nullptr || n != loop->x.size()) {
    ++wrong_size_;
    return;
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(sample.values(i))) {
      ++nonfinite_;
      return;
    }
  }
  // Each tick once: a late joiner receives the sim's recent history, and a
  // repeated sample must not step the controller twice.
  const auto tick = static_cast<int64_t>(sample.tick());
  if (loop->last_tick >= 0) {
    const bool same = sample.episode() == loop->episode;
    const bool next = sample.episode() == loop->episode + 1 && tick < kMaxTickJump;
    const bool far =
        same ? (tick > loop->last_tick + kMaxTickJump || tick < loop->last_tick - kMaxTickJump)
             : !next;
    if (far) {
      const bool continues =
          loop->far_run > 0 && sample.episode() == loop->far_episode && tick == loop->far_tick + 1;
      loop->far_run = continues ? loop->far_run + 1 : 1;
      loop->far_episode = sample.episode();
      loop->far_tick = tick;
      if (loop->far_run < kResyncRun) {
        ++bogus_;
        return;
      }
      log_.warn("robot {}: the sensor stream moved to episode {} tick {}", sample.robot_id(),
                sample.episode(), tick);
    } else if (same && tick <= loop->last_tick) {
      ++stale_;
      return;
    }
  }
  loop->far_run = 0;
  loop->episode = sample.episode();
  loop->last_tick = tick;
  for (int i = 0; i < n; ++i) loop->x[i] = sample.values(i);
  loop->noise->Apply(loop->x);
  const StepInfo info = loop->controller->Step(loop->x, loop->y);
  if (loop->motor_noise) {
    loop->y.setZero();
    loop->motor_noise->Apply(loop->y);
  } else if (loop->ar_noise) {
    loop->ar_noise->Next(loop->y);
  }
  if (info.skipped) ++skipped_;
  ++steps_;
  ++loop->steps;

  loop->command.set_tick(sample.tick());
  loop->command.set_episode(sample.episode());
  for (int i = 0; i < loop->y.size(); ++i) loop->command.set_values(i, loop->y[i]);
  loop->command.set_publish_time_ns(static_cast<uint64_t>(wall_time_ns()));
  if (motors_) motors_->publish(loop->command);
  exploration_->publish(loop->command);

  const auto& st = loop->controller->state();
  ControllerState& s = loop->state;
  s.set_tick(sample.tick());
  s.set_episode(sample.episode());
  s.set_tle(info.tle);
  s.set_xi_norm2(info.xi_sq);
  s.set_tle_mean(st.tle_mean.mean());
  s.set_xi_norm2_mean(st.xi_sq_mean.mean());
  s.set_skipped_steps(st.stats.nonfinite_input);
  s.set_resets(st.stats.resets);
  s.set_eps_c(st.eps_c);
  s.set_eps_a(loop->controller->eps_a());
  s.set_noise_strength(loop->noise->params().strength);
  const uint32_t decimation = spec_.controller().matrix_decimation();
  if (decimation > 0 && loop->steps % decimation == 0) {
    ToMatrix(st.C, s.mutable_c());
    ToMatrix(st.A, s.mutable_a());
    s.clear_h();
    for (Eigen::Index i = 0; i < st.h.size(); ++i) s.add_h(st.h[i]);
  } else if (s.has_c()) {
    s.clear_c();
    s.clear_a();
    s.clear_h();
  }
  state_->publish(s);
}

// ---------------------------------------------------------------- runtime parameters

void ControllerComponent::OnParameter(const ParameterRequest& request) {
  if (request.component() != "controller") return;  // another component's
  std::vector<uint32_t> robots;
  if (request.all_robots()) {
    robots.assign(served_.begin(), served_.end());
  } else if (served_.count(request.robot_id()) > 0) {
    robots.push_back(request.robot_id());
  }
  std::lock_guard<std::mutex> lock(mutex_);
  for (uint32_t robot : robots) {
    ParameterReply reply;
    reply.set_robot_id(robot);
    reply.set_request_id(request.request_id());
    reply.set_component(request.component());
    reply.set_name(request.name());
    reply.set_value(request.value());
    reply.set_source(kSource);
    SetParameter(robot, request, reply);
    if (reply.accepted()) {
      ++parameters_set_;
      log_.info("robot {}: controller.{} = {} from tick {} of episode {} (request {} from {})",
                robot, request.name(), request.value(), reply.effective_tick(), reply.episode(),
                request.request_id(), request.source().empty() ? "?" : request.source());
    } else {
      ++parameters_refused_;
      log_.warn("robot {}: request {} from {} refused: {}", robot, request.request_id(),
                request.source().empty() ? "?" : request.source(), reply.message());
    }
    replies_->publish(reply);
  }
}

void ControllerComponent::SetParameter(uint32_t robot, const ParameterRequest& request,
                                       ParameterReply& reply) {
  ControllerConfig& config = configs_.at(robot);
  RobotLoop* loop = loops_.count(robot) ? loops_.at(robot).get() : nullptr;
  const std::string& name = request.name();
  const double value = request.value();
  // The values in force: the loop's, or what a loop built now would take.
  const Params params = ParamsFromConfig(config, 1, 1, control_dt_, 0);
  const bool sox = params.form == Form::kSox;
  double eps_c = loop  ? loop->controller->state().eps_c
                 : sox ? params.sox.eps_c
                       : params.motor.eps_c;
  double eps_a = loop ? loop->controller->eps_a() : sox ? params.sox.eps_a : params.motor.eps_a;
  double noise = loop ? loop->noise->params().strength : NoiseFromConfig(config, 0).strength;
  const bool known = std::find(std::begin(kRuntimeParameters), std::end(kRuntimeParameters),
                               name) != std::end(kRuntimeParameters);
  double* target = name == "eps_c" ? &eps_c : name == "eps_a" ? &eps_a : &noise;
  reply.set_current(known ? *target : 0.0);
  if (!known) {
    std::string names;
    for (const char* n : kRuntimeParameters) names += std::string(names.empty() ? "" : ", ") + n;
    reply.set_message("controller." + name + ": not a runtime parameter of the controller (" +
                      names + ")");
    return;
  }
  // The spec's own range check of that field of idl/controller_config.proto.
  const std::string why = check_number_field(ControllerConfig::descriptor(), name, value);
  if (!why.empty()) {
    reply.set_message("controller." + why);
    return;
  }
  *target = value;
  if (loop) {
    // The library checks its own ranges too; they are the spec's, so this
    // refuses nothing the check above let through, but a message never throws
    // into the bus thread.
    try {
      loop->controller->SetLearningRates(eps_c, eps_a);
      loop->noise->SetStrength(noise);
      if (loop->motor_noise) loop->motor_noise->SetStrength(noise);
    } catch (const std::invalid_argument& e) {
      reply.set_message("controller." + name + ": " + e.what());
      return;
    }
  }
  if (name == "eps_c") config.set_eps_c(value);
  if (name == "eps_a") config.set_eps_a(value);
  if (name == "noise.strength") config.mutable_noise()->set_strength(value);
  reply.set_accepted(true);
  reply.set_current(value);
  // The next sample it steps: the tick after the last one, or the first.
  const uint64_t tick =
      loop && loop->last_tick >= 0 ? static_cast<uint64_t>(loop->last_tick) + 1 : 0;
  reply.set_effective_tick(tick);
  reply.set_episode(loop ? loop->episode : 0);
  reply.set_message(loop && loop->last_tick >= 0
                        ? "from tick " + std::to_string(tick) + " of episode " +
                              std::to_string(loop->episode)
                        : "from the robot's first tick");
}

}  // namespace direx::controller
