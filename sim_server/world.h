// The robot models of direx: LpzRobots' Sphererobot3Masses and Hexapod, simulated
// with Simbody, one robot per World, stepped one control period at a time.
//
// This header deliberately includes no Simbody header (the Debian library is built
// without NDEBUG, specs/simbody.md gotcha 1): code that uses a World may be compiled
// with or without NDEBUG. Link the target `direx_sim`.
//
// Typical closed loop (the controller side is yours):
//
//   direx::sim::World world(config, direx::sim::RobotKind::kSphere, /*seed=*/42);
//   std::vector<double> y(world.numMotors(), 0.0);
//   for (int t = 0; t < 2000; ++t) {
//     const std::vector<double>& x = world.sensors();   // x_t (noisy if sigma > 0)
//     controller.step(x, y);                            // y_t
//     world.step(y);                                     // integrates to t+1
//     if (world.diverged()) world.reset(next_seed);
//   }
//
// Tick semantics (LpzRobots with controlinterval 1): sensors() is read from the
// state at tick * control_dt; step(y) holds the targets y for exactly one control
// period and returns with the state at (tick + 1) * control_dt. Same parameters,
// seed and command sequence give bit-identical sensors on one platform.
#ifndef DIREX_SIM_SERVER_WORLD_H_
#define DIREX_SIM_SERVER_WORLD_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace direx {
class SimConfig;
}

namespace direx::sim {

enum class RobotKind { kSphere = 0, kHexapod = 1 };  // values match direx.RobotKind

// Sphere-on-plane contact of every contact point with the ground z = 0: Hertz
// normal force with Hunt-Crossley dissipation,
//   F_n = k d^1.5 (1 + 1.5 c ddot),  k = 4/3 E sqrt(r),
// and Coulomb friction |F_t| <= mu F_n, either elastic (a Dahl/LuGre bristle of
// stiffness sigma0 and damping sigma1 per contact: static loads are held, not
// crept) or, with sigma0 = 0, regularised linearly below the transition velocity,
//   F_t = -mu F_n v_t / max(|v_t|, vt).
struct ContactParams {
  double stiffness = 5e5;             // E, Pa
  double dissipation = 1.0;           // c, s/m
  double friction = 0.9;              // mu
  double transition_velocity = 0.05;  // vt, m/s (sigma0 = 0 only)
  double tangential_stiffness = 0;    // sigma0, N/m
  double tangential_damping = 0;      // sigma1, N s/m
};

enum class IntegratorKind {
  kSemiExplicitEuler,   // fixed step `fixed_step`, no error control, stepped by World
                        // itself (no allocations); the same method as the next one
  kSemiExplicitEuler2,  // error-controlled, `accuracy`
  kRungeKuttaMerson,    // error-controlled; the reference in the tests
  kRungeKutta3,
  kCpodes,  // implicit BDF
  kVerlet,
  kSimbodySemiExplicitEuler,  // Simbody's SemiExplicitEulerIntegrator at `fixed_step`
};

struct IntegratorParams {
  IntegratorKind kind = IntegratorKind::kSemiExplicitEuler;
  double accuracy = 1e-3;
  double fixed_step = 2.5e-3;  // s; must divide control_dt (hexapod default 1e-3)
};

// Sphererobot3Masses (specs/simbody.md section 3.2). Motors: 3 slider set-points in
// [-1, 1], target = m * pendular_range * diameter. Sensors, in this order:
//   [R20, R21, R22]                       world-z components of the body axes,
//   0.5 * q_i / (pendular_range * d)      if motor_sensors (3),
//   omega_body / 5                        if angular_velocity_sensors (3).
struct SphereParams {
  double diameter = 1.0;
  double shell_mass = 0.3;
  double pendular_mass = 1.0;
  double pendular_range = 0.2;
  double motor_power_factor = 100.0;  // KP = pendular_mass * factor; force bound +-KP
  double servo_damping = 0.1;         // KD
  // KI of LpzRobots' PID (0.5 there; integral advanced once per control step). Off by
  // default: with KI > 0 the servo is not passive and the resting sphere rolls away
  // (docs/results/sim.md). Without it gravity sags a slider by pendular_mass g / KP
  // (9.8 cm of the 20 cm travel for a vertical one).
  double servo_integral = 0.0;
  double spin_damping = 0.04;      // N m s about world z, dead band +-0.2 rad/s
  double stop_stiffness = 5000.0;  // stops at +-1.3 * travel
  bool motor_sensors = false;
  bool angular_velocity_sensors = false;
  ContactParams contact{5e5, 1.0, 0.9, 0.05, 5000.0, 25.0};
};

// LpzRobots' Hexapod without the tarsus (specs/simbody.md 3.3, 4.3). Legs n = 0..5,
// back to front, even n on the right (y < 0). Motors and sensors per leg n:
//   [hip up/down, hip front/back]  (+ knee if knee_motors)
// so 12 or 18 of each. Motor target = m * limit of that joint; sensor = q / limit.
// Positive up/down presses the foot down, positive front/back swings it forward.
// Hip: LpzRobots' velocity servo, tau = clip(kv (coxa_speed e - qdot), +-P) with
// P = ((1 - coxa_damping) tanh(|e| / limit) + coxa_damping) * coxa_power.
// Knee: PD spring (tebia_power, KD 0.01) to the target (0 when passive).
struct HexapodParams {
  bool knee_motors = false;
  double mass = 1.0;
  double body_mass_fraction = 0.5;
  double coxa_power = 1.5;
  double coxa_damping = 0.0;
  double coxa_speed = 15.0;
  double hip_gain = 0.5;
  double tebia_power = 0.8;
  double tebia_damping = 0.01;
  double coxa_limit_v = 0.9;
  double coxa_limit_h = 1.3;
  double tebia_limit = 1.8;
  // Rotor inertia (kg m^2) added at every hip and knee, as an isotropic inertia of
  // the outboard link about the joint. It stands in for the gearbox inertia that
  // real servos have and raises the effective mass at the feet, which is what limits
  // explicit step sizes (docs/benchmarks/sim.md).
  double joint_armature = 0.0;
  double stop_stiffness = 20.0;  // end stops at 1.3 x range, N m/rad
  double stop_damping = 0.05;    // N m s/rad (linear)
  ContactParams contact{5e5, 0.2, 0.9, 0.05, 1000.0, 2.5};
};

// LpzRobots' LimitOrientationOperator on the base body (off while max_tilt is 0). With
// tilt = angle(body z, world z), e = tilt - max_tilt > 0 and axis = (body z) x (world z)
// normalised (turning about it reduces the tilt), it applies the torque
//   tau = (stiffness e + damping min(1, e / 0.1) dtilt/dt) axis.
// The spring is conservative (potential stiffness e^2 / 2, in EnergyAudit::elastic) and the
// damper only removes energy (passive_loss): the limiter cannot feed the body.
struct OrientationLimitParams {
  double max_tilt = 0.0;    // rad; 0 = off
  double stiffness = 30.0;  // N m/rad
  double damping = 1.0;     // N m s/rad, full 0.1 rad beyond the limit (continuous force)
};

// All parameters of one World. Immutable after construction. Start from
// defaultParams(robot): the member defaults below are the sphere's, and the
// hexapod needs its own fixed step (1 ms).
struct WorldParams {
  RobotKind robot = RobotKind::kSphere;
  double control_dt = 0.01;
  double gravity = 9.81;
  IntegratorParams integrator;
  double sensor_noise = 0.0;  // sigma of LpzRobots' ColorUniformNoise
  double noise_tau = 0.05;    // m <- m + sqrt(tau) sigma U(-1,1) - tau m
  bool fixed_start = false;   // if false, reset(seed) draws a random start
  double start_joint_noise = 0.0;
  double max_speed = 1000.0;  // any |u| (rad/s or m/s) beyond this flags divergence
  SphereParams sphere;
  HexapodParams hexapod;
  OrientationLimitParams orientation_limit;
};

// Defaults for a robot (the table in docs/benchmarks/sim.md says why).
WorldParams defaultParams(RobotKind robot);

// Throws std::invalid_argument naming the field if `params` cannot be simulated.
void validateParams(const WorldParams& params);

// Defaults overridden by every field set in `config`. Throws std::invalid_argument
// naming the field for a bad value (unknown integrator, negative step, ...).
WorldParams resolveParams(const direx::SimConfig& config, RobotKind robot);

struct Vec3d {
  double x = 0, y = 0, z = 0;
};
struct Quatd {  // [w, x, y, z]
  double w = 1, x = 0, y = 0, z = 0;
};

// Task signals of the trunk (hexapod) or shell (sphere), all in world coordinates.
struct TaskSignals {
  Vec3d position;
  Vec3d velocity;
  Vec3d angular_velocity;
  double heading = 0;      // atan2 of the body x axis in the world xy plane, rad
  double body_height = 0;  // z of the body origin, m
  Vec3d up;                // body z axis
};

// Energy bookkeeping of the robot at the current tick, J (docs/results/sim.md).
// The integrals run from reset() and are integrated with the state (continuous
// state variables), so they are as accurate as the trajectory. Balances:
//   mechanical - mechanical(0) = setpoint_work - servo_loss - passive_loss,
//   sum(actuator_work) = -(change of servo_elastic) + setpoint_work - servo_loss.
// For held commands setpoint_work does not grow and both losses are >= 0 for
// passive elements, so mechanical cannot rise.
struct EnergyAudit {
  double kinetic = 0;
  double gravitational = 0;  // M g z of the centre of mass (0 at the ground plane)
  double servo_elastic = 0;  // sum of the servo spring potentials Phi_i(e_i)
  double elastic = 0;        // contact springs (Hertz, friction bristles) and end stops
  double mechanical = 0;     // kinetic + gravitational + servo_elastic + elastic
  double setpoint_work = 0;  // sum of the jumps of Phi_i when the targets change
  double servo_loss = 0;     // int -f_damper u dt over the servos
  double passive_loss = 0;   // contact damping, friction, end-stop, spin and
                             // orientation-limit damping
  // Kinetic energy added by pushes (World::push) since reset(): with pushes the balance
  // is mechanical - mechanical(0) = setpoint_work - servo_loss - passive_loss +
  // external_work. Not in the SensorSample.
  double external_work = 0;
  std::vector<double> actuator_work;  // int f_i u_i dt per servo (World::numServos())
  // int tau . omega dt of the orientation limiter (0 without one): minus the change of its
  // spring potential (in `elastic`) minus its damper loss (in `passive_loss`). Not in the
  // SensorSample (its elastic and loss parts are).
  double limiter_work = 0;
};

// Pose of one body frame in world coordinates; index-aligned with bodyNames().
struct Pose {
  Vec3d p;
  Quatd q;
};

// How often commands were repaired, and how the integration went: plain counts that
// step() keeps without locks or allocation; the sim component adds them to the
// service's named direx::Counters (services/runtime/counters.h).
struct WorldStats {
  uint64_t steps = 0;                 // step() calls
  uint64_t bad_length = 0;            // commands of the wrong length (ignored; last held)
  uint64_t non_finite = 0;            // NaN/Inf entries (replaced by the last value)
  uint64_t clipped = 0;               // entries outside [-1, 1] (clipped)
  uint64_t divergences = 0;           // episodes ended by a failed integration
  uint64_t steps_while_diverged = 0;  // step() calls ignored until reset()
  uint64_t integrator_steps = 0;      // since construction
  uint64_t realizations = 0;          // since construction
};

class World {
 public:
  // Validates `params`, builds the Simbody system (about 1 ms) and calls reset(seed).
  explicit World(const WorldParams& params, uint64_t seed = 0);
  World(const direx::SimConfig& config, RobotKind robot, uint64_t seed = 0);
  ~World();
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // Starts an episode: tick 0, servo targets and integrals 0, and a start pose drawn
  // from `seed` (sphere: uniformly random orientation; hexapod: random heading and
  // optional joint offsets) unless fixed_start. The sensor noise is reseeded from
  // `seed` too. The same seed restores the same state bit for bit.
  void reset(uint64_t seed);

  // Applies `motors` (numMotors() values in [-1, 1]) for one control period and
  // integrates to the next tick. Never throws for bad input: entries outside
  // [-1, 1] are clipped, NaN/Inf entries keep the previous value, a command of the
  // wrong length is ignored (previous targets held); each case is counted. Returns
  // false if the world is (or just became) diverged; it then stays put until reset().
  bool step(const double* motors, std::size_t count);
  bool step(const std::vector<double>& motors) { return step(motors.data(), motors.size()); }

  // A perturbation (SimControl PUSH): adds dv (m/s) and dw (rad/s), world frame, to the
  // linear and angular velocity of the base body (sphere: shell, hexapod: trunk); the
  // bodies on it keep their joint velocities, so they are carried along. The sensors and
  // task signals of the current tick are read again (the noise is not advanced), and the
  // kinetic energy it adds is in EnergyAudit::external_work. Returns false and changes
  // nothing for a non-finite component or a diverged world; a push that makes the state
  // bad diverges the world (as a step would). Bounds are the caller's (the sim runner's).
  bool push(const Vec3d& dv, const Vec3d& dw);

  // Sensor vector x_t at the current tick, with noise if sensor_noise > 0.
  const std::vector<double>& sensors() const;
  // The same without noise.
  const std::vector<double>& cleanSensors() const;
  const TaskSignals& task() const;
  // Energy audit at the current tick (updated by reset() and step()).
  const EnergyAudit& energy() const;
  // Servos, i.e. entries of EnergyAudit::actuator_work: sphere x, y, z sliders;
  // hexapod per leg [up/down, front/back, knee] (knees also when not motors).
  int numServos() const;

  // Body names (fixed) and their current poses, for viewers and logs.
  const std::vector<std::string>& bodyNames() const;
  void poses(std::vector<Pose>& out) const;

  // The command currently held (after repair), numMotors() values.
  const std::vector<double>& command() const;

  // Raw joint positions behind each motor (m for the sphere, rad for the hexapod),
  // and the targets they are driven to.
  void motorPositions(std::vector<double>& out) const;
  void motorTargets(std::vector<double>& out) const;

  int numMotors() const;
  int numSensors() const;
  uint64_t tick() const;
  double time() const;  // tick * control_dt, s
  bool diverged() const;
  const std::string& divergenceReason() const;
  const WorldStats& stats() const;
  const WorldParams& params() const;

  // FNV-1a hash over time, q, u and the discrete state: equal hashes mean equal
  // states, bit for bit.
  uint64_t stateHash() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace direx::sim

#endif  // DIREX_SIM_SERVER_WORLD_H_
