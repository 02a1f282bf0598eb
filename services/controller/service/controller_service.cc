// direx-controller: the homeokinetic controller as a DDS service.
//
// For every robot it serves, it runs one controller (services/controller/
// homeokinesis.h) on the robot's sensor samples, and answers each sample of
// tick t with a motor proposal for tick t on `exploration`, and, when it is the
// configured driver (controller.drive_motors), on `motors` with its ownership
// strength. Every step it publishes the TLE, |xi|^2 and their running means on
// `controller_state`, with the matrices C, A and h every
// controller.matrix_decimation steps. Several processes can split the robots
// between them (--robots).
#include <Eigen/Dense>

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>

#include "direx/idl/controller.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/controller/controller_config.h"
#include "services/controller/homeokinesis.h"
#include "services/controller/sensor_noise.h"
#include "services/runtime/seed.h"
#include "services/runtime/service.h"

namespace direx {
namespace {

void to_matrix(const Eigen::MatrixXd& m, Matrix* out) {
  out->set_rows(static_cast<uint32_t>(m.rows()));
  out->set_cols(static_cast<uint32_t>(m.cols()));
  out->clear_data();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) out->add_data(m(r, c));
  }
}

// Motors of a robot whose samples do not say (older sims).
int motors_of_kind(const ExperimentSpec& spec, uint32_t robot_id) {
  for (const auto& robot : spec.robots()) {
    if (robot.id() == robot_id) {
      if (robot.kind() == SPHERE) return 3;
      return spec.sim().hexapod().knee_motors() ? 18 : 12;
    }
  }
  return 0;
}

// One robot's controller and its reusable buffers and messages.
struct RobotLoop {
  std::unique_ptr<controller::Homeokinesis> controller;
  std::unique_ptr<controller::SensorNoise> noise;
  Eigen::VectorXd x, y;
  MotorCommand command;
  ControllerState state;
  uint64_t steps = 0;
  uint64_t episode = 0;
  int64_t last_tick = -1;
};

}  // namespace
}  // namespace direx

int main(int argc, char** argv) {
  using namespace direx;
  Service service("direx-controller",
                  "Homeokinetic controller: sensors in, motor proposals and TLE out "
                  "(specs/homeokinesis.md).");
  std::vector<uint32_t> robots;
  service.cli()
      .add_option("--robots", robots, "Robot ids this process serves (default: every robot of the spec)")
      ->delimiter(',');
  service.declare(subscribes<SensorSample>("sensors", Qos::kStream, 100, "x_t of every robot"));
  service.declare(publishes<MotorCommand>("exploration", Qos::kCommand, 100,
                                          "homeokinetic motor proposal y_t"));
  service.declare(publishes<MotorCommand>("motors", Qos::kCommand, 100,
                                          "y_t when this controller drives (controller.drive_motors)",
                                          /*exclusive_ownership=*/true));
  service.declare(publishes<ControllerState>("controller_state", Qos::kStream, 100,
                                             "TLE, |xi|^2, running means; C, A, h at a decimation"));
  // Configuration errors surface before anything starts, naming the field.
  service.check_spec([](const ExperimentSpec& spec) {
    controller::ParamsFromConfig(spec.controller(), 1, 1, 0.01, 0);
    controller::NoiseFromConfig(spec.controller(), 0);
  });
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    const ExperimentSpec& spec = ctx.spec();
    const ControllerConfig& config = spec.controller();
    std::set<uint32_t> served(robots.begin(), robots.end());
    if (served.empty()) {
      for (const auto& r : spec.robots()) served.insert(r.id());
    }

    const double control_dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
    auto exploration = ctx.publisher<MotorCommand>("exploration");
    std::unique_ptr<Publisher<MotorCommand>> motors;
    if (config.drive_motors()) {
      motors = ctx.publisher<MotorCommand>("motors", WriterOptions{config.ownership_strength()});
    }
    auto state_pub = ctx.publisher<ControllerState>("controller_state");
    auto& steps = ctx.counters()["steps"];
    auto& skipped = ctx.counters()["nonfinite_samples"];
    auto& wrong_size = ctx.counters()["bad_sample_size"];
    auto& foreign = ctx.counters()["unserved_robot_samples"];
    auto& stale = ctx.counters()["stale_samples"];

    std::mutex mutex;
    std::map<uint32_t, RobotLoop> loops;
    auto sensors = ctx.subscriber<SensorSample>("sensors", [&](const SensorSample& sample,
                                                                const SampleInfo&) {
      if (served.count(sample.robot_id()) == 0) {
        ++foreign;
        return;
      }
      std::lock_guard<std::mutex> lock(mutex);
      auto it = loops.find(sample.robot_id());
      const int n = sample.values_size();
      if (it == loops.end()) {
        const int m = sample.num_motors() > 0 ? static_cast<int>(sample.num_motors())
                                              : motors_of_kind(spec, sample.robot_id());
        if (n == 0 || m == 0) {
          ++wrong_size;
          return;
        }
        RobotLoop loop;
        const uint64_t seed = derive_seed(spec.seed(), "controller", sample.robot_id());
        loop.controller = std::make_unique<controller::Homeokinesis>(
            controller::ParamsFromConfig(config, n, m, control_dt, seed));
        loop.noise = std::make_unique<controller::SensorNoise>(
            controller::NoiseFromConfig(config, derive_seed(spec.seed(), "sensor_noise", sample.robot_id())), n);
        loop.x.resize(n);
        loop.y = Eigen::VectorXd::Zero(m);
        loop.command.set_robot_id(sample.robot_id());
        loop.command.set_source(ctx.name());
        loop.command.mutable_values()->Resize(m, 0.0);
        loop.state.set_robot_id(sample.robot_id());
        loop.state.set_form(controller::FormName(loop.controller->params().form));
        it = loops.emplace(sample.robot_id(), std::move(loop)).first;
        ctx.log().info("robot {}: {} sensors, {} motors, form {}", sample.robot_id(), n, m,
                       it->second.state.form());
      }
      RobotLoop& loop = it->second;
      if (n != loop.x.size()) {
        ++wrong_size;
        return;
      }
      // Each tick once: a late joiner receives the sim's recent history, and a
      // repeated sample must not step the controller twice.
      const auto tick = static_cast<int64_t>(sample.tick());
      if (sample.episode() == loop.episode && tick <= loop.last_tick) {
        ++stale;
        return;
      }
      loop.episode = sample.episode();
      loop.last_tick = tick;
      for (int i = 0; i < n; ++i) loop.x[i] = sample.values(i);
      loop.noise->Apply(loop.x);
      const controller::StepInfo info = loop.controller->Step(loop.x, loop.y);
      if (info.skipped) ++skipped;
      ++steps;
      ++loop.steps;

      loop.command.set_tick(sample.tick());
      for (int i = 0; i < loop.y.size(); ++i) loop.command.set_values(i, loop.y[i]);
      loop.command.set_publish_time_ns(static_cast<uint64_t>(wall_time_ns()));
      if (motors) motors->publish(loop.command);
      exploration->publish(loop.command);

      const auto& st = loop.controller->state();
      loop.state.set_tick(sample.tick());
      loop.state.set_tle(info.tle);
      loop.state.set_xi_norm2(info.xi_sq);
      loop.state.set_tle_mean(st.tle_mean.mean());
      loop.state.set_xi_norm2_mean(st.xi_sq_mean.mean());
      loop.state.set_skipped_steps(st.counters.nonfinite_input);
      loop.state.set_resets(st.counters.resets);
      const uint32_t decimation = config.matrix_decimation();
      if (decimation > 0 && loop.steps % decimation == 0) {
        to_matrix(st.C, loop.state.mutable_c());
        to_matrix(st.A, loop.state.mutable_a());
        loop.state.clear_h();
        for (Eigen::Index i = 0; i < st.h.size(); ++i) loop.state.add_h(st.h[i]);
      } else if (loop.state.has_c()) {
        loop.state.clear_c();
        loop.state.clear_a();
        loop.state.clear_h();
      }
      state_pub->publish(loop.state);
    });
    std::ostringstream list;
    for (uint32_t r : served) list << (list.tellp() > 0 ? "," : "") << r;
    ctx.log().info("serving robots [{}]{}", list.str(),
                   config.drive_motors() ? ", driving motors with strength " +
                                               std::to_string(config.ownership_strength())
                                         : ", proposing on exploration only");
    ctx.set_state(Health::READY);
    ctx.wait_for_stop();
    return 0;
  });
}
