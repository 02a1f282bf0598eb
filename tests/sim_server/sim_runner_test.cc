// The direx-sim loop on the in-memory bus: lock-step determinism, misses,
// ownership failover, controls, free-running pacing, bad commands, divergence.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <thread>
#include <tuple>
#include <vector>

#include "direx/idl/episode.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/pose.pb.h"
#include "direx/idl/sensor.pb.h"
#include "direx/idl/sim_control.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/topic.h"
#include "sim_server/runner.h"
#include "tests/support/domain.h"
#include "tests/support/wait.h"

namespace direx::sim {
namespace {

const TopicSpec& topic(const std::string& name) {
  static const std::vector<TopicDecl> topics = simTopics();
  for (const TopicDecl& t : topics)
    if (t.spec.name == name) return t.spec;
  throw std::logic_error(name);
}

ExperimentSpec spec(std::vector<RobotKind> kinds, TimeMode mode = LOCK_STEP) {
  ExperimentSpec s;
  s.set_seed(5);
  s.set_time_mode(mode);
  uint32_t id = 1;
  for (RobotKind k : kinds) {
    RobotSpec* r = s.add_robots();
    r->set_id(id++);
    r->set_kind(k == RobotKind::kHexapod ? HEXAPOD : SPHERE);
  }
  return s;
}

RunnerOptions quick(TimeMode mode = LOCK_STEP) {
  RunnerOptions o;
  o.mode = mode;
  o.lockstep_timeout_s = 1.0;
  o.start_timeout_s = 0;
  o.pose_decimation = 4;
  return o;
}

// Answers every sensor sample with y = 0.8 sin(0.05 t + i + x_0) on `motors`.
struct FakeController {
  FakeController(Bus& bus, int32_t strength, double offset = 0)
      : motors(bus, topic("motors"), WriterOptions{strength}),
        sensors(bus, topic("sensors"), [this, offset](const SensorSample& s, const SampleInfo&) {
          MotorCommand m;
          m.set_robot_id(s.robot_id());
          m.set_tick(s.tick());
          for (uint32_t i = 0; i < s.num_motors(); ++i)
            m.add_values(offset +
                         0.8 * std::sin(0.05 * static_cast<double>(s.tick()) + i + s.values(0)));
          if (mangle) mangle(m);
          motors.publish(m);
        }) {}
  std::function<void(MotorCommand&)> mangle;
  Publisher<MotorCommand> motors;
  Subscriber<SensorSample> sensors;
};

// Everything the sim publishes, hashed without the wall-clock fields.
struct Recorder {
  explicit Recorder(Bus& bus)
      : sensors(bus, topic("sensors"),
                [this](const SensorSample& s, const SampleInfo&) {
                  SensorSample copy = s;
                  copy.clear_publish_time_ns();
                  copy.clear_achieved_rtf();
                  copy.clear_lag_s();
                  const std::string bytes = copy.SerializeAsString();
                  std::lock_guard<std::mutex> lock(mutex);
                  for (unsigned char c : bytes) hash = (hash ^ c) * 1099511628211ULL;
                  ++samples;
                  last = s;
                }),
        poses(bus, topic("poses"), [this](const PoseFrame&, const SampleInfo&) { ++frames; }),
        episodes(bus, topic("episodes"), [this](const Episode& e, const SampleInfo&) {
          std::lock_guard<std::mutex> lock(mutex);
          events.push_back(e);
        }) {}
  std::mutex mutex;
  uint64_t hash = 1469598103934665603ULL;
  uint64_t samples = 0, frames = 0;
  SensorSample last;
  std::vector<Episode> events;
  Subscriber<SensorSample> sensors;
  Subscriber<PoseFrame> poses;
  Subscriber<Episode> episodes;
};

auto never = [] { return false; };

// FakeController's answers, sent from a thread of its own `delay` after each
// sample and, of each batch of samples waiting, the last robot's first: a
// driver in another process, whose answers come late and out of robot order.
struct DelayedController {
  DelayedController(Bus& bus, std::chrono::microseconds delay)
      : motors(bus, topic("motors"), WriterOptions{1}),
        sensors(bus, topic("sensors"),
                [this](const SensorSample& s, const SampleInfo&) {
                  MotorCommand m;
                  m.set_robot_id(s.robot_id());
                  m.set_tick(s.tick());
                  for (uint32_t i = 0; i < s.num_motors(); ++i)
                    m.add_values(0.8 *
                                 std::sin(0.05 * static_cast<double>(s.tick()) + i + s.values(0)));
                  {
                    std::lock_guard<std::mutex> lock(mutex);
                    queue.push_back(m);
                  }
                  cv.notify_one();
                }),
        worker([this, delay] {
          std::unique_lock<std::mutex> lock(mutex);
          while (!done) {
            cv.wait(lock, [&] { return done || !queue.empty(); });
            if (queue.empty()) continue;
            lock.unlock();
            std::this_thread::sleep_for(delay);
            lock.lock();
            std::vector<MotorCommand> batch;
            batch.swap(queue);
            lock.unlock();
            for (auto it = batch.rbegin(); it != batch.rend(); ++it) motors.publish(*it);
            lock.lock();
          }
        }) {}
  ~DelayedController() {
    {
      std::lock_guard<std::mutex> lock(mutex);
      done = true;
    }
    cv.notify_one();
    worker.join();
  }
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<MotorCommand> queue;
  bool done = false;
  Publisher<MotorCommand> motors;
  Subscriber<SensorSample> sensors;
  std::thread worker;
};

uint64_t lockStepHash(const ExperimentSpec& s, uint64_t ticks) {
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  FakeController ctrl(*bus, 1);
  direx::Counters counters;
  RunnerOptions o = quick();
  o.max_ticks = ticks;
  SimRunner runner(*bus, s, {}, o, counters);
  runner.run(never);
  EXPECT_EQ(counters["lockstep_miss"].load(), 0u);
  return rec.hash;
}

TEST(SimRunnerTest, LockStepStreamsAreBitIdenticalAcrossRuns) {
  uint64_t hashes[2];
  for (int run = 0; run < 2; ++run) {
    auto bus = make_memory_bus();
    Recorder rec(*bus);
    FakeController ctrl(*bus, 1);
    direx::Counters counters;
    RunnerOptions o = quick();
    o.max_ticks = 150;
    SimRunner runner(*bus, spec({RobotKind::kSphere, RobotKind::kHexapod}), {}, o, counters);
    runner.run(never);
    EXPECT_EQ(counters["lockstep_miss"].load(), 0u);
    EXPECT_EQ(counters["steps"].load(), 150u);
    EXPECT_EQ(rec.samples, 300u);
    EXPECT_EQ(rec.frames, 2u * 38u);  // ticks 0, 4, ..., 148
    EXPECT_EQ(runner.world(2).tick(), 150u);
    EXPECT_EQ(rec.last.num_motors(), 12u);
    hashes[run] = rec.hash;
  }
  EXPECT_EQ(hashes[0], hashes[1]);
}

TEST(SimRunnerTest, SamplesCarryTheEnergyAudit) {
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  FakeController ctrl(*bus, 1);
  direx::Counters counters;
  RunnerOptions o = quick();
  o.max_ticks = 50;
  SimRunner runner(*bus, spec({RobotKind::kSphere}), {}, o, counters);
  runner.run(never);
  const direx::EnergyAudit& e = rec.last.energy();
  ASSERT_EQ(e.actuator_work_size(), 3);
  EXPECT_DOUBLE_EQ(e.mechanical(),
                   e.kinetic() + e.gravitational() + e.servo_elastic() + e.elastic());
  EXPECT_GT(e.gravitational(), 10.0);  // 3.3 kg at 0.5 m
  EXPECT_GT(e.setpoint_work(), 0.0);   // the fake controller moved the targets
  EXPECT_GT(e.servo_loss(), 0.0);
  EXPECT_NE(e.actuator_work(0), 0.0);
}

TEST(SimRunnerTest, MissingCommandsAreHeldAndCounted) {
  auto bus = make_memory_bus();
  direx::Counters counters;
  RunnerOptions o = quick();
  o.lockstep_timeout_s = 0.002;
  o.max_ticks = 10;
  SimRunner runner(*bus, spec({RobotKind::kSphere}), {}, o, counters);
  runner.run(never);
  EXPECT_EQ(counters["lockstep_miss"].load(), 10u);
  EXPECT_EQ(runner.world(1).tick(), 10u);  // never blocks for good
  EXPECT_EQ(runner.world(1).command(), std::vector<double>(3, 0.0));
}

TEST(SimRunnerTest, TheStrongestLiveWriterDrivesAndFailsOver) {
  auto bus = make_memory_bus();
  direx::Counters counters;
  auto weak = std::make_unique<FakeController>(*bus, 1, -5.0);    // commands clip to -1
  auto strong = std::make_unique<FakeController>(*bus, 9, +5.0);  // commands clip to +1
  SimRunner runner(*bus, spec({RobotKind::kSphere}), {}, quick(), counters);
  runner.run([&] { return runner.iterations() >= 5; });
  EXPECT_EQ(runner.world(1).command(), std::vector<double>(3, 1.0));
  strong.reset();  // the strong writer leaves: the weak one takes over
  runner.run([&] { return runner.iterations() >= 10; });
  EXPECT_EQ(runner.world(1).command(), std::vector<double>(3, -1.0));
  EXPECT_EQ(counters["lockstep_miss"].load(), 0u);
}

// A writer that answers the ticks before `stall_at` under its name, then goes quiet;
// it leaves the ticks in `skip` unanswered.
struct NamedWriter {
  NamedWriter(Bus& bus, int32_t strength, std::string name, uint64_t stall_at,
              std::set<uint64_t> skip = {})
      : motors(bus, topic("motors"), WriterOptions{strength}),
        sensors(bus, topic("sensors"),
                [this, name, stall_at, skip](const SensorSample& s, const SampleInfo&) {
                  if (s.tick() >= stall_at) {
                    stalled = true;
                    return;
                  }
                  if (skip.count(s.tick())) return;
                  MotorCommand m;
                  m.set_robot_id(s.robot_id());
                  m.set_tick(s.tick());
                  m.set_source(name);
                  for (uint32_t i = 0; i < s.num_motors(); ++i) m.add_values(0.1);
                  motors.publish(m);
                }) {}
  std::atomic<bool> stalled{false};
  Publisher<MotorCommand> motors;
  Subscriber<SensorSample> sensors;
};

// A lock-step run of `max_ticks` in which a weak writer (strength 1, leaving `weak_skips`
// unanswered) and a strong one (9) drive; the strong one goes quiet at tick 5 and, once
// the sim waits for it, is destroyed (its loss). With `restart`, a writer of strength 5
// named "restarted" matches just before the loss. The sim's timeout is 60 s: the
// hand-over must not wait for it.
struct LossRun {
  bool stalled = false;
  std::chrono::steady_clock::duration after_loss{};  // from the loss to the run's end
  uint64_t writer_lost = 0, misses = 0;
  std::vector<std::string> sources;  // per tick: the writer of the step before it
};

LossRun RunWithALoss(uint64_t max_ticks, std::set<uint64_t> weak_skips, bool restart = false) {
  auto bus = make_memory_bus();
  direx::Counters counters;
  LossRun out;
  std::mutex mutex;
  Subscriber<SensorSample> seen(*bus, topic("sensors"),
                                [&](const SensorSample& s, const SampleInfo&) {
                                  std::lock_guard<std::mutex> lock(mutex);
                                  out.sources.push_back(s.command_source());
                                });
  NamedWriter weak(*bus, 1, "weak", 1000, std::move(weak_skips));
  auto strong = std::make_unique<NamedWriter>(*bus, 9, "strong", 5);
  std::unique_ptr<NamedWriter> restarted;
  RunnerOptions o = quick();
  o.lockstep_timeout_s = 60;
  o.max_ticks = max_ticks;
  SimRunner runner(*bus, spec({RobotKind::kSphere}), {}, o, counters);
  std::thread loop([&] { runner.run(never); });
  // The strong writer dies while the sim waits for its command of tick 5.
  out.stalled =
      direx::testing::wait_until([&] { return strong->stalled.load(); }, std::chrono::seconds(30));
  if (restart) restarted = std::make_unique<NamedWriter>(*bus, 5, "restarted", 1000);
  const auto lost = std::chrono::steady_clock::now();
  strong.reset();
  loop.join();
  out.after_loss = std::chrono::steady_clock::now() - lost;
  out.writer_lost = counters["lockstep_writer_lost"].load();
  out.misses = counters["lockstep_miss"].load();
  std::lock_guard<std::mutex> lock(mutex);
  return out;
}

TEST(SimRunnerTest, AWriterLostDuringALockStepWaitHandsOverAtTheNextTick) {
  const LossRun r = RunWithALoss(10, {});
  ASSERT_TRUE(r.stalled);
  EXPECT_LT(r.after_loss, std::chrono::seconds(5));
  EXPECT_EQ(r.writer_lost, 1u);
  EXPECT_EQ(r.misses, 1u);
  // Sample t names the writer of step t - 1: tick 5 was held, tick 6 on the weak one's.
  ASSERT_EQ(r.sources.size(), 10u);
  EXPECT_EQ(r.sources[0], "");
  for (int t = 1; t <= 5; ++t) EXPECT_EQ(r.sources[t], "strong") << t;
  EXPECT_EQ(r.sources[6], "") << "step 5 holds the last command";
  for (int t = 7; t < 10; ++t) EXPECT_EQ(r.sources[t], "weak") << t;
}

// A supervised restart: the new writer matches before the dead one is noticed, so
// the count of writers never drops; the loss still ends the wait.
TEST(SimRunnerTest, AWriterLostAfterItsReplacementMatchedStillEndsTheWait) {
  const LossRun r = RunWithALoss(10, {}, /*restart=*/true);
  ASSERT_TRUE(r.stalled);
  EXPECT_LT(r.after_loss, std::chrono::seconds(5));
  EXPECT_EQ(r.writer_lost, 1u);
  EXPECT_EQ(r.misses, 1u);
  ASSERT_EQ(r.sources.size(), 10u);
  EXPECT_EQ(r.sources[6], "") << "step 5 holds the last command";
  for (int t = 7; t < 10; ++t) EXPECT_EQ(r.sources[t], "restarted") << t;
}

// Fast DDS may drop the next writer's first answers after the owner is lost (its
// ownership outlives its match by a moment). Those ticks are held after a short
// wait, not after lockstep_timeout_s, until a command is taken again.
TEST(SimRunnerTest, AnswersDroppedRightAfterALostWriterDoNotStallTheRobot) {
  const LossRun r = RunWithALoss(12, /*weak_skips=*/{6, 7});
  ASSERT_TRUE(r.stalled);
  EXPECT_LT(r.after_loss, std::chrono::seconds(5));
  EXPECT_EQ(r.writer_lost, 1u);
  EXPECT_EQ(r.misses, 3u);  // ticks 5, 6 and 7
  ASSERT_EQ(r.sources.size(), 12u);
  for (int t = 6; t <= 8; ++t) EXPECT_EQ(r.sources[t], "") << t;
  for (int t = 9; t < 12; ++t) EXPECT_EQ(r.sources[t], "weak") << t;
}

TEST(SimRunnerTest, ControlsResetPauseAndStep) {
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  FakeController ctrl(*bus, 1);
  Publisher<SimControl> control(*bus, topic("sim_control"));
  direx::Counters counters;
  SimRunner runner(*bus, spec({RobotKind::kSphere, RobotKind::kSphere}), {}, quick(), counters);
  runner.run([&] { return runner.iterations() >= 20; });
  ASSERT_EQ(runner.world(1).tick(), 20u);

  SimControl reset;
  reset.set_robot_id(1);
  reset.set_command(SimControl::RESET);
  reset.set_seed(99);
  reset.set_request_id(7);
  control.publish(reset);
  SimControl pause;
  pause.set_command(SimControl::PAUSE);
  control.publish(pause);
  SimControl step;
  step.set_command(SimControl::STEP);
  step.set_steps(3);
  control.publish(step);
  int polls = 0;
  // Stop a few polls after the budget is used up: a fourth step would show.
  runner.run([&] { return runner.iterations() >= 23 && ++polls > 5; });
  EXPECT_EQ(runner.iterations(), 23u);
  EXPECT_EQ(runner.world(1).tick(), 3u);   // reset, then 3 steps
  EXPECT_EQ(runner.world(2).tick(), 23u);  // not reset

  std::lock_guard<std::mutex> lock(rec.mutex);
  bool ended = false, started = false;
  for (const Episode& e : rec.events) {
    if (e.robot_id() != 1 || e.request_id() != 7) continue;
    if (e.event() == Episode::END && e.reason() == Episode::RESET) ended = true;
    if (e.event() == Episode::START) {
      started = true;
      EXPECT_EQ(e.seed(), 99u);
      EXPECT_EQ(e.episode(), 2u);
    }
  }
  EXPECT_TRUE(ended);
  EXPECT_TRUE(started);
}

// Velocities of robot `robot` per tick of episode `episode`, as the sim published them.
struct VelocityLog {
  explicit VelocityLog(Bus& bus)
      : sensors(bus, topic("sensors"), [this](const SensorSample& s, const SampleInfo&) {
          std::lock_guard<std::mutex> lock(mutex);
          vx[{s.robot_id(), s.episode(), s.tick()}] = s.task().velocity().x();
        }) {}
  double at(uint32_t robot, uint64_t episode, uint64_t tick) {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = vx.find({robot, episode, tick});
    return it == vx.end() ? std::nan("") : it->second;
  }
  std::mutex mutex;
  std::map<std::tuple<uint32_t, uint64_t, uint64_t>, double> vx;
  Subscriber<SensorSample> sensors;
};

SimControl push(uint32_t robot, uint64_t tick, double vx, uint64_t episode = 0) {
  SimControl c;
  c.set_command(SimControl::PUSH);
  c.set_robot_id(robot);
  c.set_tick(tick);
  c.set_episode(episode);
  c.mutable_push_velocity()->set_x(vx);
  return c;
}

// A PUSH lands at its tick of its episode, on its robot only, before that tick's sample;
// bad ones are counted and ignored, and the run goes on.
TEST(SimRunnerTest, APushLandsAtItsTickOnItsRobotAndBadOnesAreCounted) {
  auto run = [](bool pushes, direx::Counters& counters, VelocityLog*& log_out,
                std::unique_ptr<Bus>& bus_out) {
    bus_out = make_memory_bus();
    Bus& bus = *bus_out;
    log_out = new VelocityLog(bus);
    FakeController ctrl(bus, 1);
    Publisher<SimControl> control(bus, topic("sim_control"));
    RunnerOptions o = quick();
    SimRunner runner(bus, spec({RobotKind::kSphere, RobotKind::kSphere}), {}, o, counters);
    runner.run([&] { return runner.iterations() >= 5; });
    if (pushes) {
      control.publish(push(1, 20, 1.5));     // episode 1, tick 20
      control.publish(push(1, 30, 2.0, 9));  // an episode to come: never reached here
      const double nan = std::numeric_limits<double>::quiet_NaN();
      control.publish(push(1, 25, nan));   // not finite
      control.publish(push(2, 25, 11.0));  // beyond 10 m/s
      SimControl spin = push(2, 25, 0);
      spin.mutable_push_angular_velocity()->set_z(60.0);  // beyond 50 rad/s
      control.publish(spin);
      control.publish(push(7, 25, 1.0));  // no such robot
    }
    runner.run([&] { return runner.iterations() >= 40; });
    EXPECT_EQ(counters["lockstep_miss"].load(), 0u);
  };
  direx::Counters plain_counters, pushed_counters;
  VelocityLog *plain = nullptr, *pushed = nullptr;
  std::unique_ptr<Bus> plain_bus, pushed_bus;
  run(false, plain_counters, plain, plain_bus);
  run(true, pushed_counters, pushed, pushed_bus);
  std::unique_ptr<VelocityLog> own_plain(plain), own_pushed(pushed);

  EXPECT_EQ(pushed_counters["pushes"].load(), 1u);
  EXPECT_EQ(pushed_counters["bad_pushes"].load(), 4u);
  EXPECT_EQ(pushed_counters["pushes_late"].load(), 0u);
  // Identical up to tick 19; x_20 shows the push; robot 2 never changes.
  for (uint64_t t = 0; t < 20; ++t) EXPECT_EQ(pushed->at(1, 1, t), plain->at(1, 1, t)) << t;
  EXPECT_NEAR(pushed->at(1, 1, 20) - plain->at(1, 1, 20), 1.5, 1e-9);
  for (uint64_t t = 0; t < 40; ++t) EXPECT_EQ(pushed->at(2, 1, t), plain->at(2, 1, t)) << t;
}

TEST(SimRunnerTest, APushForAnEpisodeThatEndedIsDropped) {
  auto bus = make_memory_bus();
  FakeController ctrl(*bus, 1);
  Publisher<SimControl> control(*bus, topic("sim_control"));
  direx::Counters counters;
  SimRunner runner(*bus, spec({RobotKind::kSphere}), {}, quick(), counters);
  runner.run([&] { return runner.iterations() >= 5; });
  control.publish(push(1, 100, 1.0, 1));  // episode 1, tick 100: it ends before
  SimControl reset;
  reset.set_robot_id(1);
  reset.set_command(SimControl::RESET);
  control.publish(reset);
  runner.run([&] { return runner.iterations() >= 10; });
  control.publish(push(1, 3, 1.0, 1));  // episode 1 is over when it arrives
  runner.run([&] { return runner.iterations() >= 15; });
  EXPECT_EQ(counters["pushes"].load(), 0u);
  EXPECT_EQ(counters["pushes_dropped"].load(), 2u);
  // A push for a tick already passed lands at once, counted late.
  control.publish(push(1, 2, 1.0));
  runner.run([&] { return runner.iterations() >= 17; });
  EXPECT_EQ(counters["pushes"].load(), 1u);
  EXPECT_EQ(counters["pushes_late"].load(), 1u);
}

TEST(SimRunnerTest, FreeRunningPacesToTheRealTimeFactor) {
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  direx::Counters counters;
  RunnerOptions o = quick(FREE_RUNNING);
  o.real_time_factor = 5;
  o.max_ticks = 50;  // 0.5 s simulated = 0.1 s at 5x
  SimRunner runner(*bus, spec({RobotKind::kSphere}, FREE_RUNNING), {}, o, counters);
  const auto t0 = std::chrono::steady_clock::now();
  runner.run(never);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(wall, 0.49 / 5);  // never faster than the factor
  EXPECT_LT(rec.last.achieved_rtf(), 5.5);
  EXPECT_GT(rec.last.achieved_rtf(), 1.0);  // the sphere runs >100x: pacing dominates
  EXPECT_GE(rec.last.lag_s(), 0.0);
  EXPECT_EQ(counters["stale_ticks"].load(), 50u);  // no controller: the last command held
}

// real_time_factor paces lock-step too: every step still waits for its command, and
// none comes earlier than its time (a lock-step run watched live).
TEST(SimRunnerTest, LockStepPacesToTheRealTimeFactorToo) {
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  FakeController ctrl(*bus, 1);
  direx::Counters counters;
  RunnerOptions o = quick();
  o.real_time_factor = 5;
  o.max_ticks = 50;  // 0.5 s simulated = 0.1 s at 5x
  SimRunner runner(*bus, spec({RobotKind::kSphere}), {}, o, counters);
  const auto t0 = std::chrono::steady_clock::now();
  runner.run(never);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(wall, 0.49 / 5);
  EXPECT_LT(rec.last.achieved_rtf(), 5.5);
  EXPECT_EQ(runner.world(1).tick(), 50u);
  EXPECT_EQ(counters["lockstep_miss"].load(), 0u);  // every step had its command
}

// Each robot steps as soon as its command is in, in whatever order the
// commands come: the stream is the one of the in-order driver.
TEST(SimRunnerTest, LockStepOutOfOrderLateCommandsGiveTheSameStream) {
  const ExperimentSpec s =
      spec({RobotKind::kSphere, RobotKind::kSphere, RobotKind::kSphere, RobotKind::kHexapod});
  const uint64_t in_order = lockStepHash(s, 60);
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  direx::Counters counters;
  DelayedController ctrl(*bus, std::chrono::microseconds(300));
  RunnerOptions o = quick();
  o.max_ticks = 60;
  SimRunner runner(*bus, s, {}, o, counters);
  runner.run(never);
  EXPECT_EQ(counters["lockstep_miss"].load(), 0u);
  EXPECT_EQ(rec.samples, 240u);
  EXPECT_EQ(rec.hash, in_order);
  EXPECT_GT(counters["physics_us"].load(), 0u);  // the physics alone, for the fleet benchmark
}

// A fleet (services/runtime/fleet.h: 8 robots or more) steps on two threads:
// the stream is the one of one thread, with late and out-of-order commands too.
TEST(SimRunnerTest, AFleetSteppedOnTwoThreadsGivesTheOneThreadStream) {
  std::vector<RobotKind> kinds(9, RobotKind::kSphere);
  kinds[4] = RobotKind::kHexapod;
  const ExperimentSpec s = spec(kinds);
  ASSERT_EQ(setenv("DIREX_SIM_THREADS", "1", 1), 0);
  const uint64_t one = lockStepHash(s, 40);
  ASSERT_EQ(setenv("DIREX_SIM_THREADS", "2", 1), 0);
  const uint64_t two = lockStepHash(s, 40);
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  direx::Counters counters;
  DelayedController ctrl(*bus, std::chrono::microseconds(200));
  RunnerOptions o = quick();
  o.max_ticks = 40;
  {
    SimRunner runner(*bus, s, {}, o, counters);
    runner.run(never);
    EXPECT_EQ(runner.world(5).tick(), 40u);
  }
  unsetenv("DIREX_SIM_THREADS");
  EXPECT_EQ(two, one);
  EXPECT_EQ(rec.hash, one);
  EXPECT_EQ(rec.samples, 9u * 40u);
  EXPECT_EQ(counters["lockstep_miss"].load(), 0u);
}

// Paced free-running waits for the answers to x_t (here 1 ms late, from another
// thread): a driver that keeps up drives every step with its answer to the
// sample just published, so the stream is the lock-step one (the sim used to
// step on the answer to x_{t-1}).
TEST(SimRunnerTest, PacedFreeRunningStepsOnTheAnswerToTheSampleJustPublished) {
  ExperimentSpec s = spec({RobotKind::kSphere, RobotKind::kSphere}, FREE_RUNNING);
  const uint64_t lock_step = lockStepHash(s, 40);
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  direx::Counters counters;
  DelayedController ctrl(*bus, std::chrono::milliseconds(1));
  RunnerOptions o = quick(FREE_RUNNING);
  o.real_time_factor = 2;  // 5 ms a step
  o.command_grace_s = 2;   // a busy machine can keep the driver's thread from a core that long
  o.max_ticks = 40;
  SimRunner runner(*bus, s, {}, o, counters);
  runner.run(never);
  EXPECT_EQ(counters["stale_ticks"].load(), 0u);
  EXPECT_EQ(counters["lagging_commands"].load(), 0u);
  EXPECT_EQ(rec.samples, 80u);
  EXPECT_EQ(rec.hash, lock_step);
}

TEST(SimRunnerTest, BadCommandsAreCountedNotFatal) {
  auto bus = make_memory_bus();
  FakeController ctrl(*bus, 1);
  int n = 0;
  ctrl.mangle = [&](MotorCommand& m) {
    switch (n++ % 3) {
      case 0:
        m.add_values(0.1);
        break;  // wrong length
      case 1:
        m.set_values(0, std::numeric_limits<double>::quiet_NaN());
        break;
      default:
        m.set_values(1, 7.0);  // out of range
    }
  };
  direx::Counters counters;
  RunnerOptions o = quick();
  o.max_ticks = 30;
  SimRunner runner(*bus, spec({RobotKind::kHexapod}), {}, o, counters);
  runner.run(never);
  EXPECT_EQ(counters["bad_command_length"].load(), 10u);
  EXPECT_EQ(counters["bad_command_nonfinite"].load(), 10u);
  EXPECT_EQ(counters["bad_command_clipped"].load(), 10u);
  EXPECT_EQ(runner.world(1).tick(), 30u);
}

TEST(SimRunnerTest, ADivergedRobotEndsItsEpisodeAndRestarts) {
  auto bus = make_memory_bus();
  Recorder rec(*bus);
  direx::Counters counters;
  ExperimentSpec s = spec({RobotKind::kHexapod});
  s.mutable_sim()->set_fixed_step(0.01);
  s.mutable_sim()->mutable_hexapod()->mutable_contact()->set_stiffness(1e8);
  s.mutable_sim()->set_max_speed(1e300);
  RunnerOptions o = quick();
  o.lockstep_timeout_s = 0.001;
  o.max_ticks = 100;
  SimRunner runner(*bus, s, {}, o, counters);
  runner.run(never);
  EXPECT_GE(counters["divergences"].load(), 1u);
  std::lock_guard<std::mutex> lock(rec.mutex);
  bool diverged_end = false;
  for (const Episode& e : rec.events)
    if (e.event() == Episode::END && e.reason() == Episode::DIVERGED) diverged_end = true;
  EXPECT_TRUE(diverged_end);
  EXPECT_GT(rec.last.episode(), 1u);
  for (double x : rec.last.values()) EXPECT_TRUE(std::isfinite(x));
}

TEST(SimRunnerTest, UnknownRobotIdsAreRejected) {
  auto bus = make_memory_bus();
  direx::Counters counters;
  EXPECT_THROW(SimRunner(*bus, spec({RobotKind::kSphere}), {7}, quick(), counters),
               std::invalid_argument);
}

// The same loop over Fast DDS: two participants in this process (sim and
// controller), lock-step, twice. Exclusive ownership and the command QoS are the
// real ones here.
TEST(SimRunnerTest, LockStepOverFastDdsIsMissFreeAndDeterministic) {
  const auto domain = static_cast<uint32_t>(direx::testing::unique_domain_id());
  uint64_t hashes[2];
  for (int run = 0; run < 2; ++run) {
    DdsOptions sim_options, peer_options;
    sim_options.domain_id = peer_options.domain_id = domain;
    sim_options.participant_name = "sim_runner_test.sim";
    peer_options.participant_name = "sim_runner_test.peer";
    auto sim_bus = make_dds_bus(sim_options);
    auto peer_bus = make_dds_bus(peer_options);
    Recorder rec(*peer_bus);
    FakeController ctrl(*peer_bus, 3);
    direx::Counters counters;
    RunnerOptions o = quick();
    o.max_ticks = 100;
    o.lockstep_timeout_s = 2.0;
    SimRunner runner(*sim_bus, spec({RobotKind::kSphere, RobotKind::kHexapod}), {}, o, counters);
    // Both directions matched before the first sample, or it would be lost.
    ASSERT_TRUE(ctrl.motors.writer().wait_for_readers(1, std::chrono::seconds(10)));
    ASSERT_TRUE(ctrl.sensors.reader().wait_for_writers(1, std::chrono::seconds(10)));
    ASSERT_TRUE(rec.sensors.reader().wait_for_writers(1, std::chrono::seconds(10)));
    runner.run(never);
    EXPECT_EQ(counters["lockstep_miss"].load(), 0u);
    EXPECT_EQ(runner.world(1).tick(), 100u);
    // Reliable delivery: every sample reached the recorder.
    for (int i = 0; i < 200 && rec.sensors.received() < 200; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    EXPECT_EQ(rec.sensors.received(), 200u);
    hashes[run] = rec.hash;
  }
  EXPECT_EQ(hashes[0], hashes[1]);
}

}  // namespace
}  // namespace direx::sim
