#include "services/player/player_component.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <thread>

#include "direx/idl/sim_control.pb.h"
#include "learner/model_io.h"
#include "learner/primitives.h"
#include "services/runtime/seed.h"
#include "services/trainer/schedule.h"

namespace direx::player {
namespace {

constexpr const char* kSource = "direx-player";

TopicDecl Optional(TopicDecl d) {
  d.optional = true;
  return d;
}

bool Pushes(const ExperimentSpec& spec) { return spec.player().attractor().push_at_s() > 0; }

std::vector<TopicDecl> TopicsFor(const ExperimentSpec& spec) {
  std::vector<TopicDecl> table = {
      subscribes<SensorSample>("sensors", Qos::kStream, 100, "x_t of every robot"),
      Optional(subscribes<Model>("models", Qos::kBulk, 0, "the trainer's network and primitives")),
      Optional(subscribes<OptionChoice>("options", Qos::kCommand, 0, "primitive k or a blend")),
      Optional(subscribes<MotorCommand>("exploration", Qos::kStream, 100,
                                        "the controller's proposal, relayed until playing")),
      publishes<MotorCommand>("motors", Qos::kCommand, 100, "y_t with player.ownership_strength",
                              /*exclusive_ownership=*/true),
      publishes<Metric>("metrics", Qos::kStream, 0,
                        "playing: the option chosen on `options`, from the first tick played"),
  };
  if (Pushes(spec))
    table.push_back(publishes<SimControl>("sim_control", Qos::kCommand, 0,
                                          "PUSH of the attractor test's pushed tour arms"));
  return table;
}

double Norm(const Vec3& v) { return std::sqrt(v.x() * v.x() + v.y() * v.y() + v.z() * v.z()); }

int Strength(const ExperimentSpec& spec) {
  return spec.player().ownership_strength() != 0 ? spec.player().ownership_strength() : 20;
}

}  // namespace

const ComponentKind& PlayerKind() {
  static const ComponentKind kind{
      "player",
      "direx-player",
      "Primitive player: drives the robot closed loop with the trainer's conceptor network, "
      "primitive or blend chosen on `options` (docs/primitives.md).",
      TopicsFor,
      [](const ExperimentSpec& spec) {
        const PlayerConfig& p = spec.player();
        auto finite_nonneg = [](double v, const char* name) {
          if (!std::isfinite(v) || v < 0)
            throw std::invalid_argument(std::string("player.") + name + " must be finite and >= 0");
        };
        finite_nonneg(p.tour_play_s(), "tour_play_s");
        finite_nonneg(p.morph_time_s(), "morph_time_s");
        finite_nonneg(p.tour_washout_s(), "tour_washout_s");
        const double play = p.tour_play_s() > 0 ? p.tour_play_s() : 60.0;
        if (p.tour_washout_s() >= play)
          throw std::invalid_argument("player.tour_washout_s must be below player.tour_play_s");
        if (Strength(spec) <= spec.controller().ownership_strength())
          throw std::invalid_argument("player.ownership_strength (" +
                                      std::to_string(Strength(spec)) +
                                      ") must be above controller.ownership_strength (" +
                                      std::to_string(spec.controller().ownership_strength()) + ")");
        if (p.tour() && !p.relay_exploration())
          throw std::invalid_argument(
              "player.tour needs player.relay_exploration (the tour "
              "takes over at a tick)");
        const TourPerturbation& a = p.attractor();
        if (a.push_at_s() > 0 || a.tape()) {
          if (!p.tour())
            throw std::invalid_argument(
                "player.attractor needs player.tour (its arms are tour episodes)");
          if (a.push_at_s() >= play)
            throw std::invalid_argument(
                "player.attractor.push_at_s must be below player.tour_play_s");
          if (!(Norm(a.push_velocity()) <= 10.0))
            throw std::invalid_argument(
                "player.attractor.push_velocity must be finite, |v| <= 10 m/s");
          if (!(Norm(a.push_angular_velocity()) <= 50.0))
            throw std::invalid_argument(
                "player.attractor.push_angular_velocity must be finite, |w| <= 50 rad/s");
          if (a.push_at_s() > 0 && Norm(a.push_velocity()) == 0 &&
              Norm(a.push_angular_velocity()) == 0)
            throw std::invalid_argument(
                "player.attractor.push_at_s is set but the push is zero (push_velocity, "
                "push_angular_velocity)");
        }
      },
      [](ComponentContext& c) -> std::unique_ptr<Component> {
        return std::make_unique<PlayerComponent>(c);
      },
      /*drives_time=*/false};
  return kind;
}

struct PlayerComponent::RobotPlayer {
  uint32_t id = 0;
  int n = 0, m = 0;
  bool has_pending_model = false;
  Model pending_model;
  std::unique_ptr<learner::PrimitivePlayer> player;
  uint64_t model_version = 0;
  bool playing = false;       // an option chose what to play
  std::optional<int> chosen;  // an option applied, not reported yet
  uint64_t first_episode = 0, episode = 0;
  bool waiting = false;  // the sample of `tick` not answered yet
  uint64_t tick = 0;     // of the last sample; its x_t is in `x` (copied, not the
                         // message: a copy of a SensorSample allocates its submessages)
  std::map<std::pair<uint64_t, uint64_t>, std::vector<double>> exploration;  // (episode, tick)
  std::vector<OptionChoice> queued;  // for a later tick of this episode
  int tour_k = -1;                   // primitive the tour plays (−1: not started)
  int tour_i = -1;                   // tour episode index: arm * K + tour_k
  int tour_source = 0;               // Arm::Source of this tour episode
  uint64_t tour_start_tick = 0;      // the tape's first tick
  uint64_t tour_episode = 0;         // the episode it plays in
  bool tour_done = false;
  bool nothing_to_play = false;  // the trainer's model came with no primitive
  Eigen::VectorXd x, y;
  MotorCommand command;
  // The attractor test's tapes: the motors relayed in the first episode (tick-major),
  // and each primitive's stretch of them [begin, end) in ticks.
  std::vector<double> recorded;
  uint64_t recorded_ticks = 0;
  std::vector<std::pair<uint64_t, uint64_t>> tapes;
  std::vector<double> found_at_s;  // of the installed model's primitives (−1: none)
  std::vector<std::vector<double>> replay_tapes;  // per primitive: arm 0's commands, tick-major
};

PlayerComponent::PlayerComponent(ComponentContext& c)
    : spec_(c.spec),
      log_(c.log),
      served_(c.robots.begin(), c.robots.end()),
      played_(c.counters["played_steps"]),
      relayed_(c.counters["relayed_steps"]),
      bad_models_(c.counters["bad_models"]),
      bad_options_(c.counters["bad_options"]),
      bad_samples_(c.counters["bad_sample_size"]),
      bad_tapes_(c.counters["bad_tapes"]) {
  if (served_.empty()) {
    for (const auto& r : spec_.robots()) served_.insert(r.id());
  }
  control_dt_ = trainer::ControlDtS(spec_);
  const double train_at = trainer::TrainAtS(spec_);
  tour_tick_ = static_cast<uint64_t>(std::llround(train_at / control_dt_));
  const double play = spec_.player().tour_play_s() > 0 ? spec_.player().tour_play_s() : 60.0;
  play_ticks_ = static_cast<uint64_t>(std::llround(play / control_dt_));
  washout_ticks_ =
      static_cast<uint64_t>(std::llround(spec_.player().tour_washout_s() / control_dt_));
  morph_default_ = static_cast<int>(std::lround(spec_.player().morph_time_s() / control_dt_));
  const TourPerturbation& att = spec_.player().attractor();
  const bool pushes = att.push_at_s() > 0;
  arms_.push_back({Source::kClosedLoop, false});
  if (pushes) arms_.push_back({Source::kClosedLoop, true});
  if (att.tape()) {
    arms_.push_back({Source::kHoldTape, false});
    if (pushes) arms_.push_back({Source::kHoldTape, true});
    arms_.push_back({Source::kReplayTape, false});
    if (pushes) arms_.push_back({Source::kReplayTape, true});
  }
  push_tick_ = static_cast<uint64_t>(std::llround(att.push_at_s() / control_dt_));
  tapes_ = att.tape();
  if (spec_.controller().hold().hold_s() > 0) {
    const double settle = spec_.trainer().settle_s() > 0 ? spec_.trainer().settle_s() : 10.0;
    tape_ticks_ = static_cast<uint64_t>(
        std::llround(std::max(0.0, spec_.controller().hold().hold_s() - settle) / control_dt_));
  }
  const std::vector<TopicDecl> table = TopicsFor(spec_);
  motors_ = std::make_unique<Publisher<MotorCommand>>(c.bus, topic_in(table, "motors"),
                                                      WriterOptions{Strength(spec_)});
  metrics_ = std::make_unique<Publisher<Metric>>(c.bus, topic_in(table, "metrics"));
  if (Pushes(spec_))
    sim_control_ = std::make_unique<Publisher<SimControl>>(c.bus, topic_in(table, "sim_control"));
  models_ = std::make_unique<Subscriber<Model>>(
      c.bus, topic_in(table, "models"), [this](const Model& m, const SampleInfo&) { OnModel(m); },
      &c.counters);
  options_ = std::make_unique<Subscriber<OptionChoice>>(
      c.bus, topic_in(table, "options"),
      [this](const OptionChoice& o, const SampleInfo&) { OnOption(o); }, &c.counters);
  exploration_ = std::make_unique<Subscriber<MotorCommand>>(
      c.bus, topic_in(table, "exploration"),
      [this](const MotorCommand& m, const SampleInfo&) { OnExploration(m); }, &c.counters);
  sensors_ = std::make_unique<Subscriber<SensorSample>>(
      c.bus, topic_in(table, "sensors"),
      [this](const SensorSample& s, const SampleInfo&) { OnSensors(s); }, &c.counters);
  log_.info("driving motors with strength {}{}", Strength(spec_),
            spec_.player().tour()
                ? ", touring the primitives from " + std::to_string(train_at) + " s"
                : "");
}

PlayerComponent::~PlayerComponent() {
  sensors_.reset();
  exploration_.reset();
  options_.reset();
  models_.reset();
}

void PlayerComponent::run(const std::function<bool()>& stop) {
  while (!stop()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

PlayerComponent::RobotPlayer& PlayerComponent::PlayerFor(uint32_t robot) {
  auto it = robots_.find(robot);
  if (it != robots_.end()) return *it->second;
  auto r = std::make_unique<RobotPlayer>();
  r->id = robot;
  r->command.set_robot_id(robot);
  r->command.set_source(kSource);
  return *robots_.emplace(robot, std::move(r)).first->second;
}

bool PlayerComponent::Install(RobotPlayer& r) {
  r.has_pending_model = false;
  if (r.pending_model.primitives_size() == 0 && !r.player) {
    // The trainer's word that it found nothing (services/trainer/trainer_component.h):
    // there is nothing to wait for, so the tour ends before it starts and the controller
    // keeps the robot.
    r.nothing_to_play = true;
    log_.warn(
        "robot {}: model version {} has no primitive (the trainer found no behaviour); "
        "nothing to play, relaying",
        r.id, r.pending_model.version());
    return false;
  }
  try {
    auto player = std::make_unique<learner::PrimitivePlayer>(
        learner::NetworkFromProto(r.pending_model), r.n, r.m);
    r.player = std::move(player);
    r.model_version = r.pending_model.version();
    r.player->Select(0, 0);
    r.found_at_s.clear();
    for (const Primitive& p : r.pending_model.primitives()) {
      auto found = p.behaviour().find("found_at_s");
      r.found_at_s.push_back(found != p.behaviour().end() ? found->second : -1.0);
    }
    log_.info("robot {}: model version {} with {} primitives", r.id, r.model_version,
              r.player->primitives());
    return true;
  } catch (const std::exception& e) {
    ++bad_models_;
    log_.error("robot {}: model version {} refused: {}", r.id, r.pending_model.version(), e.what());
    return false;
  }
}

void PlayerComponent::OnModel(const Model& model) {
  if (served_.count(model.robot_id()) == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  RobotPlayer& r = PlayerFor(model.robot_id());
  r.pending_model = model;
  r.has_pending_model = true;
  if (r.n > 0) {
    Install(r);
    TryAnswer(r);
  }
}

void PlayerComponent::OnOption(const OptionChoice& o) {
  if (served_.count(o.robot_id()) == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  RobotPlayer& r = PlayerFor(o.robot_id());
  // The next tick to answer: r.tick while its sample waits, else the one after it.
  // An option for a later tick waits for it (before, one that came between two
  // samples was applied at once).
  const uint64_t next = r.waiting ? r.tick : r.tick + 1;
  if (o.tick() > 0 && o.tick() > next) {
    r.queued.push_back(o);
    return;
  }
  Apply(r, o);
}

void PlayerComponent::Apply(RobotPlayer& r, const OptionChoice& o) {
  if (!r.player) {
    ++bad_options_;
    log_.warn("robot {}: option {} before any model: ignored", r.id, o.option());
    return;
  }
  if (o.model_version() != 0 && o.model_version() != r.model_version) {
    ++bad_options_;
    log_.warn("robot {}: option for model version {}, playing version {}: ignored", r.id,
              o.model_version(), r.model_version);
    return;
  }
  if (!std::isfinite(o.morph_time_s()) || o.morph_time_s() < 0) {
    ++bad_options_;
    log_.warn("robot {}: morph_time_s {} is not finite and >= 0: ignored", r.id, o.morph_time_s());
    return;
  }
  const int morph = o.morph_time_s() > 0
                        ? static_cast<int>(std::lround(o.morph_time_s() / control_dt_))
                        : morph_default_;
  try {
    if (o.option() >= 0) {
      r.player->Select(o.option(), morph);
    } else {
      const Eigen::VectorXd w =
          Eigen::Map<const Eigen::VectorXd>(o.weights().data(), o.weights_size());
      r.player->Blend(w, morph);
    }
    r.playing = true;
    r.chosen = o.option();
  } catch (const std::exception& e) {
    ++bad_options_;
    log_.warn("robot {}: option refused, behaviour unchanged: {}", r.id, e.what());
  }
}

void PlayerComponent::OnExploration(const MotorCommand& m) {
  if (served_.count(m.robot_id()) == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  RobotPlayer& r = PlayerFor(m.robot_id());
  if (r.m > 0 && m.values_size() != r.m) {
    ++bad_samples_;
    return;
  }
  r.exploration[{m.episode(), m.tick()}].assign(m.values().begin(), m.values().end());
  TryAnswer(r);
}

void PlayerComponent::OnSensors(const SensorSample& s) {
  if (served_.count(s.robot_id()) == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  RobotPlayer& r = PlayerFor(s.robot_id());
  if (r.n == 0) {
    if (s.values_size() == 0 || s.num_motors() == 0) {
      ++bad_samples_;
      return;
    }
    r.n = s.values_size();
    r.m = static_cast<int>(s.num_motors());
    r.x.resize(r.n);
    r.y = Eigen::VectorXd::Zero(r.m);
    r.command.mutable_values()->Resize(r.m, 0.0);
    if (r.has_pending_model) Install(r);
  }
  if (s.values_size() != r.n) {
    ++bad_samples_;
    return;
  }
  if (s.episode() != r.episode) {
    if (r.first_episode == 0) r.first_episode = s.episode();
    // Commands of episodes before this one will never be used.
    r.exploration.erase(r.exploration.begin(), r.exploration.lower_bound({s.episode(), 0}));
    r.episode = s.episode();
    r.queued.clear();
    if (r.tour_k >= 0 && !r.tour_done && r.tour_episode == 0 && r.player) {
      const std::size_t a = static_cast<std::size_t>(r.tour_i / r.player->primitives());
      if (a >= arms_.size() || r.tour_k >= r.player->primitives()) {
        // A model with fewer primitives came in mid-tour: the tour cannot go on.
        ++bad_models_;
        r.tour_done = true;
        log_.error(
            "robot {}: the model changed in mid-tour (primitive {} of {}); tour ended, relaying",
            r.id, r.tour_k, r.player->primitives());
      }
    }
    if (r.tour_k >= 0 && !r.tour_done && r.tour_episode == 0 && r.player) {
      const std::size_t a = static_cast<std::size_t>(r.tour_i / r.player->primitives());
      r.tour_episode = s.episode();
      r.player->ResetState();
      r.player->Select(r.tour_k, 0);
      const Arm& arm = arms_[a];
      r.tour_source = static_cast<int>(arm.source);
      r.tour_start_tick = washout_ticks_;
      if (arm.pushed) {
        const TourPerturbation& att = spec_.player().attractor();
        SimControl push;
        push.set_robot_id(r.id);
        push.set_command(SimControl::PUSH);
        push.set_episode(s.episode());
        push.set_tick(push_tick_);
        *push.mutable_push_velocity() = att.push_velocity();
        *push.mutable_push_angular_velocity() = att.push_angular_velocity();
        sim_control_->publish(push);
      }
      log_.info("robot {}: tour plays primitive {} in episode {}{}", r.id, r.tour_k, s.episode(),
                arms_.size() > 1 ? std::string(" (arm ") + arm.name() + ")" : std::string());
    }
  }
  r.tick = s.tick();
  for (int i = 0; i < r.n; ++i) r.x[i] = s.values(i);
  if (!r.x.allFinite()) r.x = r.x.unaryExpr([](double v) { return std::isfinite(v) ? v : 0.0; });
  r.waiting = true;
  TryAnswer(r);
}

void PlayerComponent::Publish(RobotPlayer& r, uint64_t tick, bool reset, uint64_t reset_seed) {
  MotorCommand& c = r.command;
  for (int i = 0; i < r.m; ++i) c.set_values(i, r.y[i]);
  c.set_tick(tick);
  c.set_episode(r.episode);
  c.set_reset_after(reset);
  c.set_reset_seed(reset ? reset_seed : 0);
  c.set_publish_time_ns(static_cast<uint64_t>(wall_time_ns()));
  motors_->publish(c);
  r.waiting = false;
}

void PlayerComponent::TryAnswer(RobotPlayer& r) {
  if (!r.waiting) return;
  const uint64_t tick = r.tick;
  for (auto it = r.queued.begin(); it != r.queued.end();) {
    if (it->tick() <= tick) {
      Apply(r, *it);
      it = r.queued.erase(it);
    } else {
      ++it;
    }
  }
  const PlayerConfig& config = spec_.player();
  auto tour_seed = [&](int k) {
    return derive_seed(spec_.seed(), "player_tour", static_cast<uint64_t>(r.id) * 1000 + k);
  };
  // The tour starts: reset the robot for primitive 0.
  if (config.tour() && r.tour_k < 0 && r.episode == r.first_episode && tick >= tour_tick_ &&
      !r.nothing_to_play) {
    if (!r.player) return;  // the trainer's model is on its way; lock-step waits for us
    r.tour_k = 0;
    r.tour_i = 0;
    r.tour_episode = 0;
    CutTapes(r);  // the exploration is over: every tape is recorded
    r.y.setZero();
    Publish(r, tick, true, tour_seed(0));
    return;
  }
  const bool touring = r.tour_k >= 0 && !r.tour_done && r.episode == r.tour_episode;
  const bool washout = touring && tick < washout_ticks_;
  if (touring && !washout) {
    if (r.tour_source == static_cast<int>(Source::kHoldTape)) {
      PlayTape(r, tick);
    } else if (r.tour_source == static_cast<int>(Source::kReplayTape)) {
      PlayReplayTape(r, tick);
    } else {
      r.player->Step(r.x, r.y);
      if (tapes_ && r.tour_i < r.player->primitives()) RecordReplay(r, tick);  // arm 0
    }
    ++played_;
    if (tick + 1 >= play_ticks_) {
      const int K = r.player->primitives();
      const int next = r.tour_i + 1;
      if (next < K * static_cast<int>(arms_.size())) {
        r.tour_i = next;
        r.tour_k = next % K;
        r.tour_episode = 0;
        Publish(r, tick, true, tour_seed(r.tour_k));
      } else {
        r.tour_done = true;
        log_.info("robot {}: tour done, relaying", r.id);
        Publish(r, tick, true, tour_seed(K));
      }
      return;
    }
    Publish(r, tick, false, 0);
    return;
  }
  if (r.playing && r.player && !washout) {
    r.player->Step(r.x, r.y);
    ++played_;
    Publish(r, tick, false, 0);
    if (r.chosen) {
      // The tick from which the choice plays (the live view shows it).
      Metric m;
      m.set_robot_id(r.id);
      m.set_name("playing");
      m.set_value(*r.chosen);
      m.set_tick(tick);
      m.set_source(kSource);
      (*m.mutable_labels())["primitive"] = std::to_string(*r.chosen);
      (*m.mutable_labels())["episode"] = std::to_string(r.episode);
      metrics_->publish(m);
      r.chosen.reset();
    }
    return;
  }
  if (!config.relay_exploration()) {
    r.waiting = false;  // nothing to say: the controller drives
    return;
  }
  auto e = r.exploration.find({r.episode, tick});
  if (e == r.exploration.end()) return;  // the controller's answer is on its way
  for (int i = 0; i < r.m; ++i) r.y[i] = e->second[static_cast<std::size_t>(i)];
  if (washout) r.player->Follow(r.x, r.y);
  if (tapes_ && r.episode == r.first_episode && r.tour_k < 0) Record(r, tick);
  r.exploration.erase(r.exploration.begin(), std::next(e));
  ++relayed_;
  Publish(r, tick, false, 0);
}

void PlayerComponent::Record(RobotPlayer& r, uint64_t tick) {
  const std::size_t m = static_cast<std::size_t>(r.m);
  if (tick >= r.recorded_ticks) {
    r.recorded.resize((tick + 1) * m, 0.0);
    r.recorded_ticks = tick + 1;
  }
  for (std::size_t i = 0; i < m; ++i) r.recorded[tick * m + i] = r.y[static_cast<Eigen::Index>(i)];
}

void PlayerComponent::CutTapes(RobotPlayer& r) {
  if (!tapes_) return;
  r.tapes.clear();
  r.replay_tapes.assign(r.found_at_s.size(), {});
  for (std::size_t k = 0; k < r.found_at_s.size(); ++k) {
    const double at = r.found_at_s[k];
    uint64_t begin = 0, end = 0;
    if (std::isfinite(at) && at >= 0) {
      begin = std::min(r.recorded_ticks, static_cast<uint64_t>(std::llround(at / control_dt_)));
      end = tape_ticks_ > 0 ? std::min(r.recorded_ticks, begin + tape_ticks_) : r.recorded_ticks;
    }
    if (end <= begin) {
      ++bad_tapes_;
      log_.error("robot {}: primitive {} has no tape (found_at_s {}, {} ticks recorded)", r.id, k,
                 at, r.recorded_ticks);
    } else {
      log_.info("robot {}: primitive {} tape: ticks [{}, {}) of the exploration", r.id, k, begin,
                end);
    }
    r.tapes.emplace_back(begin, end);
  }
}

void PlayerComponent::PlayTape(RobotPlayer& r, uint64_t tick) {
  const std::size_t k = static_cast<std::size_t>(r.tour_k);
  if (k >= r.tapes.size() || r.tapes[k].second <= r.tapes[k].first) {
    r.y.setZero();  // no tape (counted in bad_tapes when cut): the robot rests
    return;
  }
  const auto [begin, end] = r.tapes[k];
  const uint64_t at = begin + (tick - r.tour_start_tick) % (end - begin);
  const std::size_t m = static_cast<std::size_t>(r.m);
  for (std::size_t i = 0; i < m; ++i) r.y[static_cast<Eigen::Index>(i)] = r.recorded[at * m + i];
}

void PlayerComponent::RecordReplay(RobotPlayer& r, uint64_t tick) {
  const std::size_t k = static_cast<std::size_t>(r.tour_k);
  if (k >= r.replay_tapes.size()) return;
  const std::size_t m = static_cast<std::size_t>(r.m);
  const std::size_t at = static_cast<std::size_t>(tick - r.tour_start_tick);
  std::vector<double>& tape = r.replay_tapes[k];
  if (tape.size() < (at + 1) * m) tape.resize((at + 1) * m, 0.0);
  for (std::size_t i = 0; i < m; ++i) tape[at * m + i] = r.y[static_cast<Eigen::Index>(i)];
}

void PlayerComponent::PlayReplayTape(RobotPlayer& r, uint64_t tick) {
  const std::size_t k = static_cast<std::size_t>(r.tour_k);
  const std::size_t m = static_cast<std::size_t>(r.m);
  const std::size_t at = static_cast<std::size_t>(tick - r.tour_start_tick);
  if (k >= r.replay_tapes.size() || (at + 1) * m > r.replay_tapes[k].size()) {
    r.y.setZero();  // arm 0 did not play this tick (cannot happen in a tour)
    return;
  }
  for (std::size_t i = 0; i < m; ++i)
    r.y[static_cast<Eigen::Index>(i)] = r.replay_tapes[k][at * m + i];
}

}  // namespace direx::player
