#include "sim_server/runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>
#include <map>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include "direx/idl/episode.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/pose.pb.h"
#include "direx/idl/sensor.pb.h"
#include "direx/idl/sim_control.pb.h"
#include "services/runtime/fleet.h"
#include "services/runtime/seed.h"
#include "services/runtime/topic.h"

namespace direx::sim {

using Clock = std::chrono::steady_clock;

std::vector<TopicDecl> simTopics() {
  return {
      publishes<SensorSample>("sensors", Qos::kStream, 100,
                              "x_t and task signals of every robot, every step"),
      publishes<PoseFrame>("poses", Qos::kStream, 25,
                           "body poses for viewers, every sim.pose_decimation steps"),
      publishes<Episode>("episodes", Qos::kLatched, 0,
                         "episode START/END (reset, divergence, stop)"),
      subscribes<MotorCommand>("motors", Qos::kCommand, 100, "y_t of the strongest live writer",
                               /*exclusive_ownership=*/true),
      subscribes<SimControl>("sim_control", Qos::kCommand, 0,
                             "reset, pause, resume, step, real-time factor, push"),
  };
}

RunnerOptions optionsFromSpec(const ExperimentSpec& spec) {
  RunnerOptions o;
  o.mode = spec.time_mode();
  if (spec.sim().lockstep_timeout_s() > 0) o.lockstep_timeout_s = spec.sim().lockstep_timeout_s();
  o.real_time_factor = std::max(0.0, spec.sim().real_time_factor());
  if (spec.sim().pose_decimation() > 0) o.pose_decimation = spec.sim().pose_decimation();
  const double dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
  if (spec.duration_s() > 0)
    o.max_ticks = static_cast<uint64_t>(std::llround(spec.duration_s() / dt));
  return o;
}

namespace {

const TopicSpec& topicNamed(const std::vector<TopicDecl>& topics, const std::string& name) {
  for (const TopicDecl& t : topics)
    if (t.spec.name == name) return t.spec;
  throw std::logic_error("sim topic " + name + " not declared");
}

void setVec(Vec3* out, const Vec3d& v) {
  out->set_x(v.x);
  out->set_y(v.y);
  out->set_z(v.z);
}

// Sized on the first sample, so later ones do not allocate.
void setEnergy(direx::EnergyAudit* out, const EnergyAudit& a) {
  out->set_mechanical(a.mechanical);
  out->set_kinetic(a.kinetic);
  out->set_gravitational(a.gravitational);
  out->set_servo_elastic(a.servo_elastic);
  out->set_elastic(a.elastic);
  out->set_setpoint_work(a.setpoint_work);
  out->set_servo_loss(a.servo_loss);
  out->set_passive_loss(a.passive_loss);
  const int n = static_cast<int>(a.actuator_work.size());
  if (out->actuator_work_size() != n) out->mutable_actuator_work()->Resize(n, 0.0);
  for (int i = 0; i < n; ++i)
    out->set_actuator_work(i, a.actuator_work[static_cast<std::size_t>(i)]);
}

}  // namespace

struct SimRunner::Impl {
  struct Robot {
    uint32_t id = 0;
    uint64_t seed = 0;     // the robot's seed; episode seeds derive from it
    uint64_t episode = 0;  // 1 for the first
    uint64_t episode_seed = 0;
    std::unique_ptr<World> world;
    direx::sim::WorldStats seen;
    // Incoming command (guarded by Impl::mutex).
    bool fresh = false;
    uint64_t command_tick = 0;
    std::vector<double> incoming;
    bool incoming_reset = false;  // MotorCommand.reset_after
    uint64_t incoming_reset_seed = 0;
    std::string incoming_source;  // MotorCommand.source
    // Command applied this iteration, and whether a new episode follows it.
    std::vector<double> command;
    bool reset_after = false;
    uint64_t reset_seed = 0;
    std::string source;  // of the command applied; empty when the last was held
    SensorSample sample;
    PoseFrame frame;
    // SimControl PUSH waiting for its tick (run thread only).
    struct Push {
      uint64_t episode = 0, tick = 0;
      Vec3d dv, dw;
    };
    std::vector<Push> pushes;
  };

  // The bounds of a SimControl PUSH (idl/sim_control.proto).
  static constexpr double kMaxPushVelocity = 10.0;         // m/s
  static constexpr double kMaxPushAngularVelocity = 50.0;  // rad/s

  Impl(Bus& b, const ExperimentSpec& s, const std::vector<uint32_t>& ids, const RunnerOptions& o,
       direx::Counters& c)
      : bus(b), spec(s), options(o), counters(c), topics(simTopics()) {
    for (const RobotSpec& r : spec.robots()) {
      if (!ids.empty() && std::find(ids.begin(), ids.end(), r.id()) == ids.end()) continue;
      auto robot = std::make_unique<Robot>();
      robot->id = r.id();
      robot->seed = r.seed() != 0 ? r.seed() : derive_seed(spec.seed(), "sim", r.id());
      const RobotKind kind = r.kind() == HEXAPOD ? RobotKind::kHexapod : RobotKind::kSphere;
      robot->world = std::make_unique<World>(spec.sim(), kind, robot->seed);
      robot->incoming.reserve(64);
      robot->incoming_source.reserve(64);
      robot->source.reserve(64);
      robot->command.assign(static_cast<std::size_t>(robot->world->numMotors()), 0.0);
      robot->sample.set_robot_id(r.id());
      robot->sample.set_num_motors(static_cast<uint32_t>(robot->world->numMotors()));
      robot->sample.mutable_values()->Resize(robot->world->numSensors(), 0.0);
      robot->frame.set_robot_id(r.id());
      for (const std::string& name : robot->world->bodyNames())
        robot->frame.add_bodies()->set_name(name);
      index[r.id()] = robots.size();
      robots.push_back(std::move(robot));
    }
    for (uint32_t id : ids)
      if (index.count(id) == 0)
        throw std::invalid_argument("--robots: robot " + std::to_string(id) +
                                    " is not in the spec");
    if (robots.empty()) throw std::invalid_argument("robots: direx-sim has no robot to serve");
    dt = robots.front()->world->params().control_dt;
    rtf = options.real_time_factor;

    // A fleet's per-step streams go out asynchronously (services/runtime/fleet.h).
    const bool async = fleet_async(robots.size());
    sensors = std::make_unique<Publisher<SensorSample>>(bus, topicNamed(topics, "sensors"),
                                                        WriterOptions{0, async});
    poses = std::make_unique<Publisher<PoseFrame>>(bus, topicNamed(topics, "poses"),
                                                   WriterOptions{0, async});
    episodes = std::make_unique<Publisher<Episode>>(bus, topicNamed(topics, "episodes"));
    motors = std::make_unique<Subscriber<MotorCommand>>(
        bus, topicNamed(topics, "motors"),
        [this](const MotorCommand& m, const SampleInfo&) { onMotors(m); }, &counters);
    control = std::make_unique<Subscriber<SimControl>>(
        bus, topicNamed(topics, "sim_control"),
        [this](const SimControl& msg, const SampleInfo&) { onControl(msg); }, &counters);
    for (auto& r : robots) startEpisode(*r, r->seed, 0);
    if (sim_physics_threads(robots.size()) > 1) helper = std::thread([this] { helpStep(); });
  }

  ~Impl() {
    if (!helper.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(mutex);
      quit = true;
    }
    cv.notify_all();
    helper.join();
  }

  // ---- bus callbacks (bus threads)

  void onMotors(const MotorCommand& m) {
    auto it = index.find(m.robot_id());
    if (it == index.end()) {
      ++counters["commands_unknown_robot"];
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex);
      Robot& r = *robots[it->second];
      r.incoming.assign(m.values().begin(), m.values().end());
      r.incoming_reset = m.reset_after();
      r.incoming_reset_seed = m.reset_seed();
      r.incoming_source.assign(m.source());
      r.command_tick = m.tick();
      r.fresh = true;
    }
    cv.notify_all();
  }

  void onControl(const SimControl& c) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      controls.push_back(c);
    }
    cv.notify_all();
  }

  // ---- episodes

  void publishEpisode(const Robot& r, Episode::Event event, Episode::EndReason reason,
                      uint64_t request_id) {
    Episode e;
    e.set_robot_id(r.id);
    e.set_episode(r.episode);
    e.set_event(event);
    e.set_reason(reason);
    e.set_tick(r.world->tick());
    e.set_sim_time(r.world->time());
    e.set_seed(r.episode_seed);
    e.set_request_id(request_id);
    episodes->publish(e);
  }

  void startEpisode(Robot& r, uint64_t seed, uint64_t request_id) {
    if (r.episode > 0) r.world->reset(seed);  // the first episode was reset by the constructor
    ++r.episode;
    r.episode_seed = seed;
    r.seen = r.world->stats();
    publishEpisode(r, Episode::START, Episode::NONE, request_id);
  }

  void endAndRestart(Robot& r, Episode::EndReason reason, uint64_t seed, uint64_t request_id) {
    publishEpisode(r, Episode::END, reason, request_id);
    ++counters["resets"];
    startEpisode(r, seed, request_id);
  }

  uint64_t nextSeed(const Robot& r) const { return derive_seed(r.seed, "episode", r.episode + 1); }

  // ---- controls (run thread)

  void processControls() {
    std::deque<SimControl> todo;
    {
      std::lock_guard<std::mutex> lock(mutex);
      todo.swap(controls);
    }
    for (const SimControl& c : todo) {
      ++counters["controls"];
      switch (c.command()) {
        case SimControl::RESET: {
          auto it = index.find(c.robot_id());
          if (it == index.end()) {
            ++counters["controls_unknown_robot"];
            break;
          }
          Robot& r = *robots[it->second];
          endAndRestart(r, Episode::RESET, c.seed() != 0 ? c.seed() : nextSeed(r), c.request_id());
          break;
        }
        case SimControl::PAUSE:
          paused = true;
          budget = 0;
          break;
        case SimControl::RESUME:
          paused = false;
          restartPacing();
          break;
        case SimControl::STEP:
          if (paused) budget += c.steps();
          break;
        case SimControl::SET_RTF:
          rtf = std::max(0.0, c.rtf());
          restartPacing();
          break;
        case SimControl::PUSH:
          queuePush(c);
          break;
        default:
          ++counters["controls_unknown"];
      }
    }
  }

  // A PUSH, validated (bad_pushes: an unknown robot, a non-finite component, beyond the
  // bounds) and queued for its tick; one for an episode that is over is dropped
  // (pushes_dropped).
  void queuePush(const SimControl& c) {
    auto it = index.find(c.robot_id());
    if (it == index.end()) {
      ++counters["bad_pushes"];
      ++counters["controls_unknown_robot"];
      return;
    }
    Robot& r = *robots[it->second];
    const Vec3d dv{c.push_velocity().x(), c.push_velocity().y(), c.push_velocity().z()};
    const Vec3d dw{c.push_angular_velocity().x(), c.push_angular_velocity().y(),
                   c.push_angular_velocity().z()};
    auto norm = [](const Vec3d& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); };
    const double nv = norm(dv), nw = norm(dw);
    if (!std::isfinite(nv) || !std::isfinite(nw) || nv > kMaxPushVelocity ||
        nw > kMaxPushAngularVelocity) {
      ++counters["bad_pushes"];
      return;
    }
    const uint64_t episode = c.episode() != 0 ? c.episode() : r.episode;
    if (episode < r.episode) {
      ++counters["pushes_dropped"];
      return;
    }
    r.pushes.push_back({episode, c.tick(), dv, dw});
  }

  // Before x_tick is published: the pushes due at this tick of this episode.
  void applyPushes() {
    for (auto& rp : robots) {
      Robot& r = *rp;
      if (r.pushes.empty()) continue;
      for (auto p = r.pushes.begin(); p != r.pushes.end();) {
        if (p->episode < r.episode) {
          ++counters["pushes_dropped"];
          p = r.pushes.erase(p);
        } else if (p->episode == r.episode && p->tick <= r.world->tick()) {
          if (p->tick < r.world->tick()) ++counters["pushes_late"];
          ++counters[r.world->push(p->dv, p->dw) ? "pushes" : "pushes_failed"];
          p = r.pushes.erase(p);
        } else {
          ++p;
        }
      }
      if (r.world->diverged()) {
        ++counters["divergences"];
        endAndRestart(r, Episode::DIVERGED, nextSeed(r), 0);
      }
    }
  }

  void restartPacing() {
    pace_origin = Clock::now();
    pace_ticks = 0;
  }

  // ---- one iteration

  void publishObservations(double achieved, double lag) {
    const bool pose_tick = options.pose_decimation > 0 && iterations % options.pose_decimation == 0;
    for (auto& rp : robots) {
      Robot& r = *rp;
      const World& w = *r.world;
      SensorSample& s = r.sample;
      s.set_tick(w.tick());
      s.set_sim_time(w.time());
      s.set_episode(r.episode);
      s.set_diverged(w.diverged());
      const std::vector<double>& x = w.sensors();
      for (int i = 0; i < s.values_size(); ++i) s.set_values(i, x[static_cast<std::size_t>(i)]);
      const TaskSignals& t = w.task();
      direx::TaskSignals* ts = s.mutable_task();
      setVec(ts->mutable_position(), t.position);
      setVec(ts->mutable_velocity(), t.velocity);
      setVec(ts->mutable_angular_velocity(), t.angular_velocity);
      ts->set_heading(t.heading);
      ts->set_body_height(t.body_height);
      setVec(ts->mutable_up(), t.up);
      setEnergy(s.mutable_energy(), w.energy());
      s.set_command_source(r.source);
      s.set_step(iterations);
      s.set_achieved_rtf(achieved);
      s.set_lag_s(lag);
      s.set_publish_time_ns(static_cast<uint64_t>(wall_time_ns()));
      sensors->publish(s);
      if (pose_tick) {
        w.poses(pose_buffer);
        r.frame.set_tick(w.tick());
        r.frame.set_step(iterations);
        r.frame.set_sim_time(w.time());
        for (int i = 0; i < r.frame.bodies_size(); ++i) {
          const Pose& p = pose_buffer[static_cast<std::size_t>(i)];
          BodyPose* b = r.frame.mutable_bodies(i);
          setVec(b->mutable_p(), p.p);
          b->mutable_q()->set_w(p.q.w);
          b->mutable_q()->set_x(p.q.x);
          b->mutable_q()->set_y(p.q.y);
          b->mutable_q()->set_z(p.q.z);
        }
        poses->publish(r.frame);
      }
    }
  }

  // Lock-step: every robot's command for its current tick, or the held one.
  // Each robot is stepped as soon as its command is in (stepRobot), outside
  // the lock, so that its physics overlaps the driver's work on the robots
  // after it (the sim and the controller on both cores). Robots are
  // independent worlds: the order they step in changes nothing in any robot's
  // timeline.
  //
  // A writer of `motors` that is lost while the sim waits (its participant's lease
  // expired: kill -9 of the player) ends the wait at once: the commands the next
  // strongest writer sent for this tick were dropped by exclusive ownership while the
  // lost one owned the topic, and it answers only the next tick. So the robot is handed
  // back within the lease, not after sim.lockstep_timeout_s (300 s in the primitives
  // experiment). "Lost" counts unmatched writers (Reader::lost_writers), so a loss
  // shows even when a restarted writer matched first (a supervised restart); the
  // wait polls it every kWriterPoll only when slow.
  // Until a command is taken again, while a writer is left, each wait lasts at most
  // kRecoveryWait: the lost owner's ownership may outlive its match by a moment
  // and drop the next writer's first answers too, which would otherwise stall the
  // robot for the whole lockstep_timeout_s.
  void lockStepIteration(const std::function<bool()>& stop) {
    constexpr auto kWriterPoll = std::chrono::milliseconds(20);
    constexpr auto kRecoveryWait = std::chrono::milliseconds(200);
    const Clock::time_point now = Clock::now();
    const Clock::time_point deadline =
        recovering && motors->reader().matched_writers() > 0
            ? now + kRecoveryWait
            : now + std::chrono::duration_cast<Clock::duration>(
                        std::chrono::duration<double>(options.lockstep_timeout_s));
    bool writer_lost = false;
    std::unique_lock<std::mutex> lock(mutex);
    pending.clear();
    for (auto& rp : robots) pending.push_back(rp.get());
    // With a helper thread each side takes one robot at a time, so that both step.
    const std::size_t batch = helper.joinable() ? 1 : robots.size();
    active = true;
    cv.notify_all();
    while (!pending.empty()) {
      // Take every pending robot whose command for its tick is in.
      auto take = [&] {
        takeReady(ready, batch);
        return !ready.empty() || pending.empty() || stop();
      };
      bool got = take();
      while (!got && !writer_lost && Clock::now() < deadline) {
        got = cv.wait_until(lock, std::min(deadline, Clock::now() + kWriterPoll), take);
        if (!got && motors->reader().lost_writers() > motor_writers_lost) {
          motor_writers_lost = motors->reader().lost_writers();
          writer_lost = true;
          recovering = true;
          ++counters["lockstep_writer_lost"];
        }
      }
      if (ready.empty()) {
        // Timed out, stopped or a writer lost: hold the last command of the rest.
        for (Robot* r : pending) {
          ++counters["lockstep_miss"];
          r->command = r->world->command();
          r->source.clear();
          ready.push_back(r);
        }
        pending.clear();
      }
      lock.unlock();
      for (Robot* r : ready) stepRobot(*r);
      lock.lock();
    }
    active = false;
    cv.wait(lock, [&] { return in_flight == 0; });  // the helper's last step
    lock.unlock();
    finishIteration();
  }

  // Moves up to `max` pending robots whose command for their tick is in to
  // `out`, with that command (mutex held).
  void takeReady(std::vector<Robot*>& out, std::size_t max) {
    out.clear();
    for (std::size_t i = 0; i < pending.size() && out.size() < max;) {
      Robot& r = *pending[i];
      if (r.fresh && r.command_tick == r.world->tick()) {
        r.command.assign(r.incoming.begin(), r.incoming.end());
        r.reset_after = r.incoming_reset;
        r.reset_seed = r.incoming_reset_seed;
        r.source.assign(r.incoming_source);
        r.fresh = false;
        recovering = false;
        out.push_back(&r);
        pending[i] = pending.back();
        pending.pop_back();
      } else {
        ++i;
      }
    }
  }

  // The helper thread (sim_physics_threads): during a lock-step iteration it
  // steps robots whose command is in, beside the run thread.
  void helpStep() {
    std::vector<Robot*> mine;
    std::unique_lock<std::mutex> lock(mutex);
    while (true) {
      cv.wait(lock, [&] {
        if (quit) return true;
        if (!active) return false;
        takeReady(mine, 1);
        return !mine.empty();
      });
      if (quit) return;
      ++in_flight;
      lock.unlock();
      for (Robot* r : mine) stepRobot(*r);
      lock.lock();
      --in_flight;
      cv.notify_all();
    }
  }

  // Free-running, paced: give the driver until this step is due (less the
  // time the last step took), and, when a writer of `motors` is matched, at
  // least one control period or command_grace_s of wall time, to answer x_t. A driver that keeps up
  // drives every step with its answer to the sample just published; one that was late (a busy
  // machine) still does, and the sim catches up on the schedule, which is absolute, over the next
  // steps (`lag_s` in the samples). An answer later than that drives the next
  // step instead (`lagging_commands`); no answer at all holds the last command
  // (`stale_ticks`).
  void awaitCommands(const std::function<bool()>& stop) {
    const Clock::duration period =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt / rtf));
    const Clock::time_point due =
        pace_origin + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                          static_cast<double>(pace_ticks + 1) * dt / rtf));
    Clock::time_point deadline = due - last_step;
    const bool driven = motors->reader().matched_writers() > 0;
    if (driven) {
      const Clock::duration grace = std::chrono::duration_cast<Clock::duration>(
          std::chrono::duration<double>(options.command_grace_s));
      deadline = std::max(deadline, Clock::now() + std::max(period, grace));
    }
    // The first sample of a run: the driver builds its loops on it; start the
    // schedule once it answered (as lock-step waits for its peers), up to
    // start_timeout_s.
    const bool first = iterations == 0 && driven;
    if (first)
      deadline = std::max(
          deadline, Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(options.start_timeout_s)));
    std::unique_lock<std::mutex> lock(mutex);
    cv.wait_until(lock, deadline, [&] {
      if (stop() || !controls.empty()) return true;
      for (const auto& r : robots)
        if (!r->fresh || r->command_tick != r->world->tick()) return false;
      return true;
    });
    if (first) restartPacing();
  }

  // Free-running: the latest command of each robot.
  void collectLatest() {
    std::lock_guard<std::mutex> lock(mutex);
    for (auto& rp : robots) {
      Robot& r = *rp;
      if (r.fresh) {
        if (r.command_tick != r.world->tick()) ++counters_lagging;
        r.command.assign(r.incoming.begin(), r.incoming.end());
        r.reset_after = r.incoming_reset;
        r.reset_seed = r.incoming_reset_seed;
        r.source.assign(r.incoming_source);
        r.fresh = false;
      } else {
        ++counters["stale_ticks"];
        r.command = r.world->command();
        r.source.clear();
      }
    }
  }

  // One robot one control period (run thread).
  void stepRobot(Robot& r) {
    const Clock::time_point t0 = Clock::now();
    r.world->step(r.command.data(), r.command.size());
    physics_ns += static_cast<uint64_t>(
        std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count());
    const direx::sim::WorldStats& c = r.world->stats();
    bad_length += c.bad_length - r.seen.bad_length;
    non_finite += c.non_finite - r.seen.non_finite;
    clipped += c.clipped - r.seen.clipped;
    r.seen = c;
    if (r.world->diverged()) {
      ++counters["divergences"];
      endAndRestart(r, Episode::DIVERGED, nextSeed(r), 0);
    } else if (r.reset_after) {
      ++counters["command_resets"];
      endAndRestart(r, Episode::RESET, r.reset_seed != 0 ? r.reset_seed : nextSeed(r), 0);
    }
    r.reset_after = false;
  }

  void stepAll() {
    for (auto& rp : robots) stepRobot(*rp);
    finishIteration();
  }

  void finishIteration() {
    counters_bad_length += bad_length.exchange(0);
    counters_non_finite += non_finite.exchange(0);
    counters_clipped += clipped.exchange(0);
    counters_physics_us = physics_ns.load() / 1000;
    ++counters_steps;
    ++iterations;
    ++pace_ticks;
  }

  void run(const std::function<bool()>& stop) {
    paused = options.start_paused;
    if (options.mode == LOCK_STEP && options.start_timeout_s > 0 && !options.start_paused) {
      // Samples written before a reader matched are lost: start when both sides are there.
      const auto timeout =
          std::chrono::milliseconds(static_cast<int64_t>(options.start_timeout_s * 1000));
      if (!sensors->writer().wait_for_readers(1, timeout) ||
          !motors->reader().wait_for_writers(1, timeout))
        ++counters["start_without_peers"];
    }
    motor_writers_lost = motors->reader().lost_writers();
    restartPacing();
    const Clock::time_point t0 = Clock::now();
    uint64_t ticks0 = 0;
    while (!stop() && (options.max_ticks == 0 || iterations < options.max_ticks)) {
      processControls();
      if (paused && budget == 0) {
        std::unique_lock<std::mutex> lock(mutex);
        cv.wait_for(lock, std::chrono::milliseconds(50),
                    [&] { return !controls.empty() || stop(); });
        continue;
      }
      if (paused) --budget;
      // Achieved factor since the last pacing change; lag behind the schedule.
      const Clock::time_point now = Clock::now();
      const double wall = std::chrono::duration<double>(now - t0).count();
      const double achieved = wall > 0 ? static_cast<double>(iterations - ticks0) * dt / wall : 0.0;
      double lag = 0;
      if (rtf > 0) {  // lock-step too: a step needs its answers and its time
        const double scheduled = static_cast<double>(pace_ticks) * dt / rtf;
        lag = std::max(0.0, std::chrono::duration<double>(now - pace_origin).count() - scheduled);
      }
      applyPushes();
      publishObservations(achieved, lag);
      if (options.mode == LOCK_STEP) {
        lockStepIteration(stop);
      } else {
        if (rtf > 0) awaitCommands(stop);
        collectLatest();
        const Clock::time_point step0 = Clock::now();
        stepAll();
        last_step = Clock::now() - step0;
      }
      if (rtf > 0) {  // lock-step too: a step needs its answers and its time
        const Clock::time_point due =
            pace_origin + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                              static_cast<double>(pace_ticks) * dt / rtf));
        std::unique_lock<std::mutex> lock(mutex);
        // Woken early by controls (SET_RTF, PAUSE) and by a stop.
        cv.wait_until(lock, due, [&] { return !controls.empty() || stop(); });
      }
    }
    for (auto& r : robots) publishEpisode(*r, Episode::END, Episode::STOPPED, 0);
    // Let reliable readers have the last samples before the process goes.
    sensors->writer().wait_for_acknowledgments(std::chrono::seconds(1));
    episodes->writer().wait_for_acknowledgments(std::chrono::seconds(1));
  }

  Bus& bus;
  ExperimentSpec spec;
  RunnerOptions options;
  direx::Counters& counters;
  std::vector<TopicDecl> topics;
  std::vector<std::unique_ptr<Robot>> robots;
  std::map<uint32_t, std::size_t> index;  // fixed after construction
  double dt = 0.01;
  double rtf = 0;
  bool paused = false;
  uint64_t budget = 0;  // STEP while paused
  uint64_t iterations = 0;
  uint64_t pace_ticks = 0;
  // Lock-step after a lost writer: wait at most kRecoveryWait until a command
  // is taken again (the next writer's first answer may still be dropped by the
  // lost owner's ownership).
  bool recovering = false;
  uint64_t motor_writers_lost = 0;  // lost writers of `motors` the lock-step wait has seen
  Clock::time_point pace_origin;
  std::vector<Pose> pose_buffer;
  std::vector<Robot*> pending, ready;  // lock-step: robots without / with their command
  // Wall time in World::step, summed over robots (counter physics_us): the
  // physics alone, on one thread, the limit of the loop (docs/BENCHMARKS.md
  // "Fleet speed").
  std::atomic<uint64_t> physics_ns{0};
  // Since the last iteration (the run thread and the helper add to them).
  std::atomic<uint64_t> bad_length{0}, non_finite{0}, clipped{0};
  // The helper thread that steps robots beside the run thread (lock-step), and
  // its state (guarded by `mutex`).
  std::thread helper;
  bool active = false;  // a lock-step iteration is taking commands
  bool quit = false;
  int in_flight = 0;             // robots the helper is stepping
  Clock::duration last_step{0};  // free-running: wall time of the last stepAll
  std::atomic<uint64_t>& counters_steps = counters["steps"];
  std::atomic<uint64_t>& counters_lagging = counters["lagging_commands"];
  std::atomic<uint64_t>& counters_physics_us = counters["physics_us"];
  std::atomic<uint64_t>& counters_bad_length = counters["bad_command_length"];
  std::atomic<uint64_t>& counters_non_finite = counters["bad_command_nonfinite"];
  std::atomic<uint64_t>& counters_clipped = counters["bad_command_clipped"];

  std::mutex mutex;  // incoming commands and controls
  std::condition_variable cv;
  std::deque<SimControl> controls;

  std::unique_ptr<Publisher<SensorSample>> sensors;
  std::unique_ptr<Publisher<PoseFrame>> poses;
  std::unique_ptr<Publisher<Episode>> episodes;
  std::unique_ptr<Subscriber<MotorCommand>> motors;
  std::unique_ptr<Subscriber<SimControl>> control;
};

namespace {

class SimComponent final : public Component {
 public:
  explicit SimComponent(ComponentContext& c)
      : runner_(c.bus, c.spec, c.robots, optionsOf(c), c.counters) {
    c.log.info("serving {} robot(s), {} mode{}",
               c.robots.empty() ? c.spec.robots_size() : static_cast<int>(c.robots.size()),
               c.spec.time_mode() == LOCK_STEP ? "lock-step" : "free-running",
               c.wait_for_start ? ", waiting for the start signal" : "");
  }
  void run(const std::function<bool()>& stop) override { runner_.run(stop); }

 private:
  static RunnerOptions optionsOf(const ComponentContext& c) {
    RunnerOptions o = optionsFromSpec(c.spec);
    o.start_paused = c.wait_for_start;
    return o;
  }
  SimRunner runner_;
};

}  // namespace

const ComponentKind& SimKind() {
  static const ComponentKind kind{
      "sim",
      "direx-sim",
      "Simbody robots (sphere with three masses, hexapod): sensors out, motors in, "
      "lock-step or free-running (sim_server/runner.h).",
      [](const ExperimentSpec&) { return simTopics(); },
      [](const ExperimentSpec& spec) {
        for (const RobotSpec& r : spec.robots())
          resolveParams(spec.sim(), r.kind() == HEXAPOD ? RobotKind::kHexapod : RobotKind::kSphere);
      },
      [](ComponentContext& c) -> std::unique_ptr<Component> {
        return std::make_unique<SimComponent>(c);
      },
      /*drives_time=*/true};
  return kind;
}

SimRunner::SimRunner(Bus& bus, const ExperimentSpec& spec, const std::vector<uint32_t>& robots,
                     const RunnerOptions& options, direx::Counters& counters)
    : impl_(std::make_unique<Impl>(bus, spec, robots, options, counters)) {}

SimRunner::~SimRunner() {
  // Subscribers first: no callback may run into a half-destroyed Impl.
  impl_->motors.reset();
  impl_->control.reset();
}

void SimRunner::run(const std::function<bool()>& stop) { impl_->run(stop); }

const World& SimRunner::world(uint32_t robot_id) const {
  return *impl_->robots.at(impl_->index.at(robot_id))->world;
}

uint64_t SimRunner::iterations() const { return impl_->iterations; }

}  // namespace direx::sim
