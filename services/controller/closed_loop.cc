#include "services/controller/closed_loop.h"

#include <cmath>

#include <Eigen/Dense>

namespace direx::controller {

Trajectory RunClosedLoop(const LoopConfig& config, const ProgressFn& progress,
                         std::size_t progress_every) {
  sim::World world(config.world, config.seed);
  const int n = world.numSensors();
  const int m = world.numMotors();
  Params cp = config.controller;
  cp.num_sensors = n;
  cp.num_motors = m;
  cp.control_dt = config.world.control_dt;
  cp.seed = config.seed + 1;
  Homeokinesis hk(cp);
  SensorNoiseParams np = config.noise;
  np.seed = config.seed ^ 0x9e3779b97f4a7c15ULL;
  SensorNoise noise(np, n);

  Trajectory tr;
  tr.num_motors = m;
  tr.num_sensors = n;
  tr.control_dt = config.world.control_dt;
  const auto steps = static_cast<std::size_t>(std::llround(config.seconds / tr.control_dt));
  for (auto* v : {&tr.t, &tr.tle, &tr.xi_sq, &tr.tle_mean, &tr.xi_sq_mean, &tr.px, &tr.py,
                  &tr.pz, &tr.vx, &tr.vy, &tr.speed, &tr.up_z}) {
    v->reserve(steps);
  }
  tr.motors.reserve(steps * m);
  tr.sensors.reserve(steps * n);
  tr.clean.reserve(steps * n);

  Eigen::VectorXd x(n), y(m);
  std::uint64_t reset_seed = config.seed;
  for (std::size_t k = 0; k < steps; ++k) {
    const std::vector<double>& raw = world.sensors();
    for (int i = 0; i < n; ++i) x[i] = raw[i];
    const std::vector<double>& clean = world.cleanSensors();
    tr.clean.insert(tr.clean.end(), clean.begin(), clean.end());
    noise.Apply(x);
    const StepInfo info = hk.Step(x, y);
    const sim::TaskSignals& task = world.task();
    tr.t.push_back(world.time());
    tr.tle.push_back(info.tle);
    tr.xi_sq.push_back(info.xi_sq);
    tr.tle_mean.push_back(hk.state().tle_mean.mean());
    tr.xi_sq_mean.push_back(hk.state().xi_sq_mean.mean());
    tr.motors.insert(tr.motors.end(), y.data(), y.data() + m);
    tr.sensors.insert(tr.sensors.end(), x.data(), x.data() + n);
    tr.px.push_back(task.position.x);
    tr.py.push_back(task.position.y);
    tr.pz.push_back(task.position.z);
    tr.vx.push_back(task.velocity.x);
    tr.vy.push_back(task.velocity.y);
    tr.speed.push_back(std::hypot(task.velocity.x, task.velocity.y));
    tr.up_z.push_back(task.up.z);
    if (!world.step(y.data(), static_cast<std::size_t>(m))) {
      // Keep the run going from a fresh start; the controller keeps what it learned.
      ++tr.divergences;
      world.reset(++reset_seed + 1000003ULL);
    }
    if (progress && (k + 1) % progress_every == 0) progress(k + 1, steps, tr);
  }
  tr.nonfinite_steps = hk.state().counters.nonfinite_input + hk.state().counters.nonfinite_internal;
  return tr;
}

}  // namespace direx::controller
