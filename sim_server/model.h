// Internal: the Simbody systems behind World. Includes Simbody, so only code
// compiled with -UNDEBUG (the SIMBODY flag of direx_library) may include it.
#ifndef DIREX_SIM_SERVER_MODEL_H_
#define DIREX_SIM_SERVER_MODEL_H_

#include <memory>
#include <string>
#include <vector>

#include "Simbody.h"
#include "sim_server/world.h"

#ifdef NDEBUG
#error "Debian libsimbody is built without NDEBUG: compile Simbody clients with -UNDEBUG"
#endif

namespace direx::sim::detail {

// One position servo acting on one mobility (specs/simbody.md 4.1, 4.3).
//
// Both laws have the form F = clip(a(e) - b(u), +-B(e)) with b(u) u >= 0 and a
// clip that is monotone in its argument, so F - f_s(e), f_s(e) = clip(a(e), +-B(e)),
// never has the sign of u: for a held target the servo is a spring of potential
// Phi(e) = int_0^e f_s plus a damper that only removes energy (docs/results/sim.md,
// "Servo law"). The optional PID integral (LpzRobots, ki > 0) breaks this.
struct ServoSpec {
  enum class Law { kPid, kVelocity };
  SimTK::MobilizedBodyIndex body;
  int q = 0;  // mobility of `body`; q and u coincide for Slider, Pin, Universal
  Law law = Law::kPid;
  double scale = 1;  // target = command * scale
  // PD(+I): F = clip(kp (e + I - clip(kd u, +-d_clip)), +-force_limit); I advanced per
  // tick, only if ki > 0 (opt-in, not passive).
  double kp = 0, kd = 0, d_clip = 0, ki = 0, i_clip = 0, force_limit = 0;
  // Velocity servo: F = clip(gain (speed e - u), +-((1-damp) tanh(|e|/limit) + damp) power).
  double speed = 0, gain = 0, power = 0, damp = 0, limit = 1;
  // Velocity servo: the spring is gain speed |e| below |e| = cross and the bound above
  // (set by finishServo; the two cross once since the bound is concave).
  double cross = 0;
  // End stops at [lo, hi]: linear spring-damper F = -k x - b u beyond a stop, never
  // pulling back into it. (Simbody's MobilityLinearStop damps with k x d u, whose
  // rate grows with the penetration and made light links blow up in explicit steps.)
  double lo = 0, hi = 0, stop_k = 0, stop_b = 0;
};

// Computes ServoSpec::cross of a velocity servo.
void finishServo(ServoSpec& sv);

// A servo's force `total` at error e = target - q and speed u, split for the audit
// into the spring f_s(e) and the rest (the damper; plus the integral term if ki > 0).
struct ServoForce {
  double total = 0, spring = 0, damper = 0;
};
ServoForce servoForce(const ServoSpec& sv, double e, double u, double integral);
// Phi(e) = int_0^e f_s: the energy stored in the servo spring.
double servoPotential(const ServoSpec& sv, double e);

// All servos in one force element. Targets and PID integrals live in one discrete
// state variable (gotcha 5), laid out [targets (n), integrals (n)]. The energy
// audit integrates, as continuous state z (zdot set in realizeAcceleration),
// [actuator work int f_s+f_d u dt per servo (n), servo damper loss, end-stop loss].
class ServoBank : public SimTK::Force::Custom::Implementation {
 public:
  ServoBank(const SimTK::SimbodyMatterSubsystem& matter, const SimTK::GeneralForceSubsystem& forces,
            std::vector<ServoSpec> servos);
  void calcForce(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>& particle_forces,
                 SimTK::Vector& mobility_forces) const override;
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }
  void realizeTopology(SimTK::State& s) const override;
  void realizeAcceleration(const SimTK::State& s) const override;

  // Energy audit at state s: servo springs (sum of Phi), end-stop springs, and the
  // integrals [work (n), servo loss, stop loss].
  double servoElastic(const SimTK::State& s) const;
  double stopElastic(const SimTK::State& s) const;
  double work(const SimTK::State& s, int i) const;
  double servoLoss(const SimTK::State& s) const;
  double stopLoss(const SimTK::State& s) const;

  // Writes targets = commands * scale and advances the PID integrals by dt with the
  // error at the current state (LpzRobots evaluates its PID once per tick).
  void applyCommands(SimTK::State& s, const double* commands, double dt) const;
  const SimTK::Vector& slots(const SimTK::State& s) const;
  const std::vector<ServoSpec>& servos() const { return servos_; }
  double position(const SimTK::State& s, int i) const;

 private:
  const SimTK::SimbodyMatterSubsystem& matter_;
  const SimTK::GeneralForceSubsystem& forces_;
  std::vector<ServoSpec> servos_;
  mutable SimTK::DiscreteVariableIndex slots_;
  mutable SimTK::ZIndex z_;
  mutable std::vector<double> power_;  // zdot of the last calcForce, handed to ZDot
};

// Contact of spheres fixed on bodies with the ground plane z = 0 (see ContactParams).
struct ContactPoint {
  SimTK::MobilizedBodyIndex body;
  SimTK::Vec3 station;  // sphere centre in the body frame
  double radius = 0;
  double k = 0;  // 4/3 E sqrt(radius)
  double c = 0, mu = 0, vt = 0;
  double sigma0 = 0, sigma1 = 0;  // elastic friction; sigma0 = 0 selects the vt law
};

// With sigma0 > 0, friction is a Dahl/LuGre bristle per contact: a tangential
// deflection s (two continuous state variables z, world x and y) with
//   ds/dt = v - r s,  r = min(|v| sigma0 / (mu F_n), rate_limit),
//   F_t = -(sigma0 s + sigma1 ds/dt), |F_t| <= mu F_n,
// so that a sub-Coulomb load is held at a deflection of at most mu F_n / sigma0
// instead of creeping at ~vt, and the stiffness (sigma0 over the effective mass
// at the foot) is a parameter rather than mu F_n / vt. Out of contact s relaxes.
class GroundContact : public SimTK::Force::Custom::Implementation {
 public:
  GroundContact(const SimTK::SimbodyMatterSubsystem& matter,
                const SimTK::GeneralForceSubsystem& forces, std::vector<ContactPoint> points,
                double rate_limit)
      : matter_(matter), forces_(forces), points_(std::move(points)), rate_limit_(rate_limit) {}
  void calcForce(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>& particle_forces,
                 SimTK::Vector& mobility_forces) const override;
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }
  void realizeTopology(SimTK::State& s) const override;
  void realizeAcceleration(const SimTK::State& s) const override;
  const std::vector<ContactPoint>& points() const { return points_; }
  // Energy audit: Hertz springs 2/5 k d^2.5 plus bristles sigma0 |s|^2 / 2 at state s,
  // and the dissipated energy (the last z: power lost in Hunt-Crossley damping,
  // friction and bristle damping, integrated).
  double elastic(const SimTK::State& s) const;
  double loss(const SimTK::State& s) const;
  // Number of points touching the ground in state s (realized to Position).
  int countContacts(const SimTK::State& s) const;

 private:
  const SimTK::SimbodyMatterSubsystem& matter_;
  const SimTK::GeneralForceSubsystem& forces_;
  std::vector<ContactPoint> points_;
  double rate_limit_;
  mutable SimTK::ZIndex z_;
  mutable std::vector<double> sdot_;  // bristle rates and lost power of the last calcForce
};

// Damps spin about world z beyond a dead band (a continuous form of LpzRobots'
// switch, so that error-controlled integrators see no discontinuity).
class SpinDamper : public SimTK::Force::Custom::Implementation {
 public:
  SpinDamper(const SimTK::SimbodyMatterSubsystem& matter,
             const SimTK::GeneralForceSubsystem& forces, SimTK::MobilizedBodyIndex body,
             double damping, double dead_band)
      : forces_(&forces), matter_(matter), body_(body), damping_(damping), dead_band_(dead_band) {}
  void calcForce(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>& particle_forces,
                 SimTK::Vector& mobility_forces) const override;
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }
  void realizeTopology(SimTK::State& s) const override;
  void realizeAcceleration(const SimTK::State& s) const override;
  double loss(const SimTK::State& s) const;  // energy it removed so far (one z)

 private:
  double power(const SimTK::State& s) const;
  const SimTK::GeneralForceSubsystem* forces_ = nullptr;
  const SimTK::SimbodyMatterSubsystem& matter_;
  SimTK::MobilizedBodyIndex body_;
  double damping_, dead_band_;
  mutable SimTK::ZIndex z_;
};

// LpzRobots' LimitOrientationOperator (OrientationLimitParams in world.h). Continuous
// state z: [work int tau . omega dt, damper loss].
class OrientationLimiter : public SimTK::Force::Custom::Implementation {
 public:
  OrientationLimiter(const SimTK::SimbodyMatterSubsystem& matter,
                     const SimTK::GeneralForceSubsystem& forces, SimTK::MobilizedBodyIndex body,
                     const OrientationLimitParams& params)
      : forces_(&forces), matter_(matter), body_(body), params_(params) {}
  void calcForce(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>& particle_forces,
                 SimTK::Vector& mobility_forces) const override;
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }
  void realizeTopology(SimTK::State& s) const override;
  void realizeAcceleration(const SimTK::State& s) const override;
  double elastic(const SimTK::State& s) const;  // stiffness e^2 / 2
  double work(const SimTK::State& s) const;
  double loss(const SimTK::State& s) const;

 private:
  // Torque in ground (zero inside the limit) and the spring's excess e.
  // rate = omega . axis (minus the tilt rate).
  SimTK::Vec3 torque(const SimTK::State& s, double* excess, double* rate) const;
  const SimTK::GeneralForceSubsystem* forces_ = nullptr;
  const SimTK::SimbodyMatterSubsystem& matter_;
  SimTK::MobilizedBodyIndex body_;
  OrientationLimitParams params_;
  mutable SimTK::ZIndex z_;
};

// One robot in one MultibodySystem. Not movable (Simbody subsystems hold pointers).
struct Model {
  explicit Model(const WorldParams& params);
  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;

  // Sensor vector (clean) of the state, into out (size numSensors()).
  void sensors(const SimTK::State& s, std::vector<double>& out) const;
  // Start pose for an episode: modifies q of the default state.
  void placeStart(SimTK::State& s, uint64_t seed) const;

  WorldParams params;
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter;
  SimTK::GeneralForceSubsystem forces;
  const ServoBank* servos = nullptr;              // owned by `forces`
  const GroundContact* contact = nullptr;         // owned by `forces`
  const SpinDamper* spin = nullptr;               // owned by `forces`; may be null
  const OrientationLimiter* limiter = nullptr;    // owned by `forces`; may be null
  SimTK::MobilizedBodyIndex base;                 // shell or trunk
  std::vector<SimTK::MobilizedBodyIndex> bodies;  // every non-ground body, pose order
  std::vector<std::string> names;
  int num_motors = 0;
  std::vector<int> motor_servo;  // servo index driven by motor i; other servos get 0
  int num_sensors = 0;
  double base_height = 0;  // resting height of the base origin at the start

 private:
  void buildSphere();
  void buildHexapod();
};

}  // namespace direx::sim::detail

#endif  // DIREX_SIM_SERVER_MODEL_H_
