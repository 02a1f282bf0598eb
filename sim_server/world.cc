#include "sim_server/world.h"

#include <cmath>
#include <cstring>
#include <exception>
#include <stdexcept>

#include "sim_server/model.h"
#include "sim_server/random.h"

namespace direx::sim {

using SimTK::MobilizedBody;
using SimTK::State;

namespace {

std::unique_ptr<SimTK::Integrator> makeIntegrator(const SimTK::MultibodySystem& system,
                                                  const WorldParams& p) {
  const IntegratorParams& ip = p.integrator;
  std::unique_ptr<SimTK::Integrator> integ;
  switch (ip.kind) {
    case IntegratorKind::kSemiExplicitEuler:  // stepped by World itself; kept for symmetry
    case IntegratorKind::kSimbodySemiExplicitEuler:
      integ = std::make_unique<SimTK::SemiExplicitEulerIntegrator>(system, ip.fixed_step);
      break;
    case IntegratorKind::kSemiExplicitEuler2:
      integ = std::make_unique<SimTK::SemiExplicitEuler2Integrator>(system);
      break;
    case IntegratorKind::kRungeKuttaMerson:
      integ = std::make_unique<SimTK::RungeKuttaMersonIntegrator>(system);
      break;
    case IntegratorKind::kRungeKutta3:
      integ = std::make_unique<SimTK::RungeKutta3Integrator>(system);
      break;
    case IntegratorKind::kCpodes:
      integ = std::make_unique<SimTK::CPodesIntegrator>(system);
      break;
    case IntegratorKind::kVerlet:
      integ = std::make_unique<SimTK::VerletIntegrator>(system);
      break;
  }
  if (ip.kind != IntegratorKind::kSemiExplicitEuler &&
      ip.kind != IntegratorKind::kSimbodySemiExplicitEuler) {
    integ->setAccuracy(ip.accuracy);
    integ->setMaximumStepSize(p.control_dt);
  }
  // Lock-step control: never report an interpolated state (gotcha 3).
  integ->setAllowInterpolation(false);
  integ->setReturnEveryInternalStep(false);
  return integ;
}

void fnv(uint64_t& h, const void* data, std::size_t bytes) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < bytes; ++i) {
    h ^= b[i];
    h *= 1099511628211ULL;
  }
}

void fnvVector(uint64_t& h, const SimTK::Vector& v) {
  for (int i = 0; i < v.size(); ++i) {
    const double x = v[i];
    fnv(h, &x, sizeof x);
  }
}

Vec3d toVec(const SimTK::Vec3& v) { return Vec3d{v[0], v[1], v[2]}; }

}  // namespace

struct World::Impl {
  explicit Impl(const WorldParams& p)
      : model(p),
        integ(makeIntegrator(model.system, p)),
        own_stepper(p.integrator.kind == IntegratorKind::kSemiExplicitEuler) {
    s0 = model.system.getDefaultState();
    model.system.realize(s0, SimTK::Stage::Position);
    // The base is the only free body; it uses a quaternion (4 q) by default.
    quaternion_q.push_back(
        static_cast<int>(model.matter.getMobilizedBody(model.base).getFirstQIndex(s0)));
    const std::size_t nm = static_cast<std::size_t>(model.num_motors);
    const std::size_t ns = static_cast<std::size_t>(model.num_sensors);
    command.assign(nm, 0.0);
    servo_command.assign(model.servos->servos().size(), 0.0);
    clean.assign(ns, 0.0);
    noisy.assign(ns, 0.0);
    noise.assign(ns, 0.0);
    audit.actuator_work.assign(model.servos->servos().size(), 0.0);
    total_mass = model.matter.calcSystemMass(s0);
  }

  void reset(uint64_t seed) {
    if (initialized) {
      stats.integrator_steps = steps_done();
      stats.realizations = realizations_done();
    }
    initialized = true;
    State s = s0;
    model.placeStart(s, seed);
    model.system.realize(s, SimTK::Stage::Position);
    if (own_stepper) {
      state = s;
      own_steps = 0;
    } else {
      integ->initialize(s);
    }
    steps_base = own_stepper ? 0 : static_cast<uint64_t>(integ->getNumStepsTaken());
    realizations_base = own_stepper ? 0 : static_cast<uint64_t>(integ->getNumRealizations());
    steps_before = stats.integrator_steps;
    realizations_before = stats.realizations;
    tick = 0;
    diverged = false;
    reason.clear();
    std::fill(command.begin(), command.end(), 0.0);
    std::fill(noise.begin(), noise.end(), 0.0);
    noise_rng = detail::SplitMix64(detail::streamSeed(seed, 1));
    audit.setpoint_work = 0;
    audit.external_work = 0;
    observe();
  }

  uint64_t steps_done() const {
    if (own_stepper) return steps_before + own_steps;
    return steps_before + static_cast<uint64_t>(integ->getNumStepsTaken()) - steps_base;
  }
  uint64_t realizations_done() const {
    if (own_stepper) return realizations_before + own_steps;  // one per step
    return realizations_before + static_cast<uint64_t>(integ->getNumRealizations()) -
           realizations_base;
  }

  const State& current() const { return own_stepper ? state : integ->getState(); }

  // Semi-explicit Euler over one control period, without Simbody's Integrator:
  //   u+ = u + h udot(q, u),  z+ = z + h zdot(q, u),  q+ = q + h N(q) u+,
  // the free bodies' quaternions renormalised. The same method as
  // SemiExplicitEulerIntegrator, minus its per-step copies and projections
  // (its temporaries were ~55 mallocs per step; docs/benchmarks/sim.md).
  void stepFixed(double t_start, double t_next) {
    const double h = model.params.integrator.fixed_step;
    const int n = static_cast<int>(std::lround((t_next - t_start) / h));
    for (int k = 0; k < n; ++k) {
      model.system.realize(state, SimTK::Stage::Acceleration);
      udot = state.getUDot();
      zdot = state.getZDot();
      SimTK::Vector& u = state.updU();
      for (int i = 0; i < u.size(); ++i) u[i] += h * udot[i];
      model.matter.multiplyByN(state, false, u, qdot);
      SimTK::Vector& q = state.updQ();
      for (int i = 0; i < q.size(); ++i) q[i] += h * qdot[i];
      SimTK::Vector& z = state.updZ();
      for (int i = 0; i < z.size(); ++i) z[i] += h * zdot[i];
      for (int q0 : quaternion_q) {
        const double norm = std::sqrt(q[q0] * q[q0] + q[q0 + 1] * q[q0 + 1] +
                                      q[q0 + 2] * q[q0 + 2] + q[q0 + 3] * q[q0 + 3]);
        for (int j = 0; j < 4; ++j) q[q0 + j] /= norm;
      }
      state.setTime(k + 1 == n ? t_next : t_start + (k + 1) * h);
      ++own_steps;
    }
  }

  // Reads sensors and task signals of the current state; adds the coloured noise
  // (advanced one step unless `advance_noise` is false: a push re-observes the same tick).
  void observe(bool advance_noise = true) {
    const State& s = current();
    model.system.realize(s, SimTK::Stage::Velocity);
    model.sensors(s, clean);
    const double sigma = model.params.sensor_noise;
    const double tau = model.params.noise_tau;
    for (std::size_t i = 0; i < clean.size(); ++i) {
      if (sigma > 0 && advance_noise)
        noise[i] += std::sqrt(tau) * sigma * noise_rng.uniformSymmetric() - tau * noise[i];
      noisy[i] = clean[i] + noise[i];
    }
    const MobilizedBody& mb = model.matter.getMobilizedBody(model.base);
    const SimTK::Transform& X = mb.getBodyTransform(s);
    const SimTK::Mat33& R = X.R().asMat33();
    task.position = toVec(X.p());
    task.velocity = toVec(mb.getBodyOriginVelocity(s));
    task.angular_velocity = toVec(mb.getBodyAngularVelocity(s));
    task.heading = std::atan2(R(1, 0), R(0, 0));
    task.body_height = X.p()[2];
    task.up = Vec3d{R(0, 2), R(1, 2), R(2, 2)};
    measureEnergy(s);
  }

  // The energy audit of state s (realized to Velocity).
  void measureEnergy(const State& s) {
    const detail::ServoBank& bank = *model.servos;
    audit.kinetic = model.matter.calcKineticEnergy(s);
    audit.gravitational =
        total_mass * model.params.gravity * model.matter.calcSystemMassCenterLocationInGround(s)[2];
    audit.servo_elastic = bank.servoElastic(s);
    audit.elastic = model.contact->elastic(s) + bank.stopElastic(s) +
                    (model.limiter != nullptr ? model.limiter->elastic(s) : 0.0);
    audit.mechanical = audit.kinetic + audit.gravitational + audit.servo_elastic + audit.elastic;
    audit.servo_loss = bank.servoLoss(s);
    audit.passive_loss = model.contact->loss(s) + bank.stopLoss(s) +
                         (model.spin != nullptr ? model.spin->loss(s) : 0.0) +
                         (model.limiter != nullptr ? model.limiter->loss(s) : 0.0);
    audit.limiter_work = model.limiter != nullptr ? model.limiter->work(s) : 0.0;
    for (std::size_t i = 0; i < audit.actuator_work.size(); ++i)
      audit.actuator_work[i] = bank.work(s, static_cast<int>(i));
  }

  // New targets into s; their effect on the servo springs is work of the set-points.
  void applyCommands(State& s) {
    const double before = model.servos->servoElastic(s);
    model.servos->applyCommands(s, servo_command.data(), model.params.control_dt);
    audit.setpoint_work += model.servos->servoElastic(s) - before;
  }

  // Non-finite or runaway state: the episode is over.
  bool stateIsBad() {
    const State& s = current();
    const SimTK::Vector& q = s.getQ();
    const SimTK::Vector& u = s.getU();
    const SimTK::Vector& z = s.getZ();
    for (int i = 0; i < q.size(); ++i) {
      if (!std::isfinite(q[i])) {
        reason = "non-finite q";
        return true;
      }
    }
    for (int i = 0; i < z.size(); ++i) {
      if (!std::isfinite(z[i])) {
        reason = "non-finite z";
        return true;
      }
    }
    for (int i = 0; i < u.size(); ++i) {
      if (!std::isfinite(u[i]) || std::fabs(u[i]) > model.params.max_speed) {
        reason = (std::isfinite(u[i]) ? "speed above max_speed: u[" : "non-finite u[") +
                 std::to_string(i) + "] = " + std::to_string(u[i]);
        return true;
      }
    }
    return false;
  }

  bool step(const double* motors, std::size_t count) {
    ++stats.steps;
    if (diverged) {
      ++stats.steps_while_diverged;
      return false;
    }
    // Repair the command: the physics never sees a bad value.
    if (motors == nullptr || count != command.size()) {
      ++stats.bad_length;
    } else {
      for (std::size_t i = 0; i < count; ++i) {
        double m = motors[i];
        if (!std::isfinite(m)) {
          ++stats.non_finite;
          continue;  // keep the previous value
        }
        if (m > 1.0 || m < -1.0) {
          ++stats.clipped;
          m = m > 1.0 ? 1.0 : -1.0;
        }
        command[i] = m;
      }
    }
    for (std::size_t i = 0; i < command.size(); ++i)
      servo_command[static_cast<std::size_t>(model.motor_servo[i])] = command[i];

    const double dt = model.params.control_dt;
    const double t_next = static_cast<double>(tick + 1) * dt;
    try {
      if (own_stepper) {
        applyCommands(state);
        stepFixed(static_cast<double>(tick) * dt, t_next);
        if (stateIsBad()) diverged = true;
      } else {
        // Targets go into the discrete state of the advanced state (gotcha 5).
        applyCommands(integ->updAdvancedState());
        integ->reinitialize(SimTK::Stage::Dynamics, false);
        // The first stepTo after (re)initialize may return without advancing (gotcha 4).
        for (int guard = 0; integ->getTime() < t_next; ++guard) {
          if (guard > 1000000) throw std::runtime_error("integrator made no progress");
          integ->stepTo(t_next);
        }
        if (stateIsBad()) diverged = true;
      }
      // Realizing the new state can still throw (e.g. a NaN inertia from huge q).
      if (!diverged) observe();
    } catch (const std::exception& e) {
      diverged = true;
      reason = e.what();
    }
    stats.integrator_steps = steps_done();
    stats.realizations = realizations_done();
    if (diverged) {
      ++stats.divergences;
      return false;
    }
    ++tick;
    return true;
  }

  // World::push: the base body's velocity changed in place, the bodies on it carried along.
  bool push(const Vec3d& dv, const Vec3d& dw) {
    const double all[6] = {dv.x, dv.y, dv.z, dw.x, dw.y, dw.z};
    for (double c : all)
      if (!std::isfinite(c)) return false;
    if (diverged) return false;
    try {
      State& s = own_stepper ? state : integ->updAdvancedState();
      model.system.realize(s, SimTK::Stage::Velocity);
      const double before = model.matter.calcKineticEnergy(s);
      const MobilizedBody& mb = model.matter.getMobilizedBody(model.base);
      // The base's mobilizer frames are the ground and body frames (model.cc), so its
      // V_FM is the body's spatial velocity in the ground frame.
      const SimTK::SpatialVec V = mb.getMobilizerVelocity(s);
      const SimTK::Vec3 w = V[0] + SimTK::Vec3(dw.x, dw.y, dw.z);
      const SimTK::Vec3 v = V[1] + SimTK::Vec3(dv.x, dv.y, dv.z);
      mb.setUToFitAngularVelocity(s, w);
      mb.setUToFitLinearVelocity(s, v);
      if (!own_stepper) integ->reinitialize(SimTK::Stage::Velocity, false);
      if (stateIsBad()) {
        diverged = true;
        ++stats.divergences;
        return false;
      }
      model.system.realize(current(), SimTK::Stage::Velocity);
      audit.external_work += model.matter.calcKineticEnergy(current()) - before;
      observe(/*advance_noise=*/false);
    } catch (const std::exception& e) {
      diverged = true;
      reason = e.what();
      ++stats.divergences;
      return false;
    }
    return true;
  }

  detail::Model model;
  std::unique_ptr<SimTK::Integrator> integ;
  const bool own_stepper;  // fixed-step semi-explicit Euler: stepFixed()
  State s0;
  State state;  // the current state when own_stepper
  SimTK::Vector udot, zdot, qdot;
  std::vector<int> quaternion_q;  // first q of every free body's quaternion
  uint64_t own_steps = 0;
  uint64_t tick = 0;
  bool initialized = false;
  bool diverged = false;
  std::string reason;
  std::vector<double> command, servo_command, clean, noisy, noise;
  detail::SplitMix64 noise_rng{0};
  TaskSignals task;
  EnergyAudit audit;
  double total_mass = 0;
  WorldStats stats;
  uint64_t steps_base = 0, realizations_base = 0, steps_before = 0, realizations_before = 0;
};

namespace {
const WorldParams& validated(const WorldParams& p) {
  validateParams(p);
  return p;
}
}  // namespace

World::World(const WorldParams& params, uint64_t seed)
    : impl_(std::make_unique<Impl>(validated(params))) {
  impl_->reset(seed);
}
World::World(const direx::SimConfig& config, RobotKind robot, uint64_t seed)
    : World(resolveParams(config, robot), seed) {}
World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

void World::reset(uint64_t seed) { impl_->reset(seed); }
bool World::step(const double* motors, std::size_t count) { return impl_->step(motors, count); }
bool World::push(const Vec3d& dv, const Vec3d& dw) { return impl_->push(dv, dw); }
const std::vector<double>& World::sensors() const { return impl_->noisy; }
const std::vector<double>& World::cleanSensors() const { return impl_->clean; }
const TaskSignals& World::task() const { return impl_->task; }
const EnergyAudit& World::energy() const { return impl_->audit; }
int World::numServos() const { return static_cast<int>(impl_->model.servos->servos().size()); }
const std::vector<double>& World::command() const { return impl_->command; }
const std::vector<std::string>& World::bodyNames() const { return impl_->model.names; }
int World::numMotors() const { return impl_->model.num_motors; }
int World::numSensors() const { return impl_->model.num_sensors; }
uint64_t World::tick() const { return impl_->tick; }
double World::time() const {
  return static_cast<double>(impl_->tick) * impl_->model.params.control_dt;
}
bool World::diverged() const { return impl_->diverged; }
const std::string& World::divergenceReason() const { return impl_->reason; }
const WorldStats& World::stats() const { return impl_->stats; }
const WorldParams& World::params() const { return impl_->model.params; }

void World::poses(std::vector<Pose>& out) const {
  const State& s = impl_->current();
  out.resize(impl_->model.bodies.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const SimTK::Transform& X =
        impl_->model.matter.getMobilizedBody(impl_->model.bodies[i]).getBodyTransform(s);
    const SimTK::Quaternion q = X.R().convertRotationToQuaternion();
    out[i].p = toVec(X.p());
    out[i].q = Quatd{q[0], q[1], q[2], q[3]};
  }
}

void World::motorPositions(std::vector<double>& out) const {
  const State& s = impl_->current();
  out.resize(impl_->command.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = impl_->model.servos->position(s, impl_->model.motor_servo[i]);
}

void World::motorTargets(std::vector<double>& out) const {
  const SimTK::Vector& v = impl_->model.servos->slots(impl_->current());
  out.resize(impl_->command.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = v[impl_->model.motor_servo[i]];
}

uint64_t World::stateHash() const {
  const State& s = impl_->current();
  uint64_t h = 1469598103934665603ULL;
  const double t = s.getTime();
  fnv(h, &t, sizeof t);
  fnvVector(h, s.getQ());
  fnvVector(h, s.getU());
  fnvVector(h, impl_->model.servos->slots(s));
  for (double x : impl_->noisy) fnv(h, &x, sizeof x);
  return h;
}

}  // namespace direx::sim
