// Defaults of the robot models and their resolution from a SimConfig.
#include <cmath>
#include <stdexcept>
#include <string>

#include "direx/idl/sim_config.pb.h"
#include "sim_server/world.h"

namespace direx::sim {

namespace {

// A positive field left at 0 keeps the default; a negative or non-finite one is an error.
void setPositive(double value, const char* field, double& out) {
  if (value == 0) return;
  if (!(value > 0) || !std::isfinite(value))
    throw std::invalid_argument(std::string("SimConfig.") + field + " must be positive, got " +
                                std::to_string(value));
  out = value;
}

void setNonNegative(double value, const char* field, double& out) {
  if (!(value >= 0) || !std::isfinite(value))
    throw std::invalid_argument(std::string("SimConfig.") + field + " must be >= 0, got " +
                                std::to_string(value));
  out = value;
}

void applyContact(const direx::ContactConfig& c, const char* prefix, ContactParams& out) {
  const std::string p(prefix);
  setPositive(c.stiffness(), (p + "stiffness").c_str(), out.stiffness);
  setPositive(c.dissipation(), (p + "dissipation").c_str(), out.dissipation);
  setPositive(c.friction(), (p + "friction").c_str(), out.friction);
  setPositive(c.transition_velocity(), (p + "transition_velocity").c_str(),
              out.transition_velocity);
  if (c.tangential_stiffness() < 0) {
    out.tangential_stiffness = 0;  // the vt law
  } else {
    setPositive(c.tangential_stiffness(), (p + "tangential_stiffness").c_str(),
                out.tangential_stiffness);
  }
  setPositive(c.tangential_damping(), (p + "tangential_damping").c_str(), out.tangential_damping);
}

IntegratorKind integratorFromName(const std::string& name) {
  if (name == "semi_explicit_euler") return IntegratorKind::kSemiExplicitEuler;
  if (name == "semi_explicit_euler2") return IntegratorKind::kSemiExplicitEuler2;
  if (name == "runge_kutta_merson") return IntegratorKind::kRungeKuttaMerson;
  if (name == "runge_kutta3") return IntegratorKind::kRungeKutta3;
  if (name == "cpodes") return IntegratorKind::kCpodes;
  if (name == "verlet") return IntegratorKind::kVerlet;
  if (name == "simbody_semi_explicit_euler") return IntegratorKind::kSimbodySemiExplicitEuler;
  throw std::invalid_argument("SimConfig.integrator: unknown integrator \"" + name + "\"");
}

}  // namespace

void validateParams(const WorldParams& p) {
  if (!(p.control_dt > 0)) throw std::invalid_argument("WorldParams.control_dt must be positive");
  // A fixed step must tile the control period, or the last step of every period
  // would be a sliver.
  if (p.integrator.kind == IntegratorKind::kSemiExplicitEuler ||
      p.integrator.kind == IntegratorKind::kSimbodySemiExplicitEuler) {
    if (!(p.integrator.fixed_step > 0))
      throw std::invalid_argument("SimConfig.fixed_step must be positive");
    const double ratio = p.control_dt / p.integrator.fixed_step;
    if (std::fabs(ratio - std::round(ratio)) > 1e-6 || ratio < 1 - 1e-9)
      throw std::invalid_argument("SimConfig.fixed_step must divide control_dt");
  } else if (!(p.integrator.accuracy > 0)) {
    throw std::invalid_argument("SimConfig.accuracy must be positive");
  }
  if (!(p.sensor_noise >= 0)) throw std::invalid_argument("SimConfig.sensor_noise must be >= 0");
  if (!(p.noise_tau > 0 && p.noise_tau <= 1))
    throw std::invalid_argument("SimConfig.noise_tau must be in (0, 1]");
  if (!(p.max_speed > 0)) throw std::invalid_argument("SimConfig.max_speed must be positive");
}

WorldParams defaultParams(RobotKind robot) {
  WorldParams p;
  p.robot = robot;
  // Fixed steps validated against RungeKuttaMerson in tests/sim_server and
  // docs/benchmarks/sim.md. The hexapod's is half the step at which random
  // commands first made it diverge. The sphere's is 2.5 ms since its servos are
  // passive (no integral, issue 12): at 5 ms the sine drive from the upright
  // start settles on a slow attractor the reference does not reach
  // (docs/results/sim.md); 2.5 ms agrees with RungeKuttaMerson 1e-7 to 0.3 %.
  p.integrator.kind = IntegratorKind::kSemiExplicitEuler;
  p.integrator.fixed_step = robot == RobotKind::kSphere ? 2.5e-3 : 1e-3;
  return p;
}

WorldParams resolveParams(const direx::SimConfig& c, RobotKind robot) {
  WorldParams p = defaultParams(robot);
  setPositive(c.control_dt(), "control_dt", p.control_dt);
  if (!c.integrator().empty()) p.integrator.kind = integratorFromName(c.integrator());
  setPositive(c.accuracy(), "accuracy", p.integrator.accuracy);
  setPositive(c.fixed_step(), "fixed_step", p.integrator.fixed_step);
  setNonNegative(c.sensor_noise(), "sensor_noise", p.sensor_noise);
  setPositive(c.noise_tau(), "noise_tau", p.noise_tau);
  if (p.noise_tau > 1) throw std::invalid_argument("SimConfig.noise_tau must be in (0, 1]");
  setPositive(c.gravity(), "gravity", p.gravity);
  p.fixed_start = c.fixed_start();
  setNonNegative(c.start_joint_noise(), "start_joint_noise", p.start_joint_noise);
  setPositive(c.max_speed(), "max_speed", p.max_speed);

  applyContact(c.contact(), "contact.", p.sphere.contact);
  applyContact(c.contact(), "contact.", p.hexapod.contact);

  const direx::SphereConfig& s = c.sphere();
  SphereParams& sp = p.sphere;
  setPositive(s.diameter(), "sphere.diameter", sp.diameter);
  setPositive(s.shell_mass(), "sphere.shell_mass", sp.shell_mass);
  setPositive(s.pendular_mass(), "sphere.pendular_mass", sp.pendular_mass);
  setPositive(s.pendular_range(), "sphere.pendular_range", sp.pendular_range);
  setPositive(s.motor_power_factor(), "sphere.motor_power_factor", sp.motor_power_factor);
  setPositive(s.servo_damping(), "sphere.servo_damping", sp.servo_damping);
  if (s.has_servo_integral())
    setNonNegative(s.servo_integral(), "sphere.servo_integral", sp.servo_integral);
  if (s.has_spin_damping())
    setNonNegative(s.spin_damping(), "sphere.spin_damping", sp.spin_damping);
  setPositive(s.stop_stiffness(), "sphere.stop_stiffness", sp.stop_stiffness);
  sp.motor_sensors = s.motor_sensors();
  sp.angular_velocity_sensors = s.angular_velocity_sensors();
  applyContact(s.contact(), "sphere.contact.", sp.contact);

  const direx::OrientationLimitConfig& ol = c.orientation_limit();
  setNonNegative(ol.max_tilt(), "orientation_limit.max_tilt", p.orientation_limit.max_tilt);
  if (p.orientation_limit.max_tilt >= 3.14159265358979)
    throw std::invalid_argument("SimConfig.orientation_limit.max_tilt must be below pi");
  setPositive(ol.stiffness(), "orientation_limit.stiffness", p.orientation_limit.stiffness);
  setPositive(ol.damping(), "orientation_limit.damping", p.orientation_limit.damping);

  const direx::HexapodConfig& h = c.hexapod();
  HexapodParams& hp = p.hexapod;
  hp.knee_motors = h.knee_motors();
  setPositive(h.coxa_power(), "hexapod.coxa_power", hp.coxa_power);
  setPositive(h.tebia_power(), "hexapod.tebia_power", hp.tebia_power);
  setPositive(h.coxa_limit_v(), "hexapod.coxa_limit_v", hp.coxa_limit_v);
  setPositive(h.coxa_limit_h(), "hexapod.coxa_limit_h", hp.coxa_limit_h);
  setPositive(h.tebia_limit(), "hexapod.tebia_limit", hp.tebia_limit);
  setPositive(h.mass(), "hexapod.mass", hp.mass);
  setPositive(h.body_mass_fraction(), "hexapod.body_mass_fraction", hp.body_mass_fraction);
  if (hp.body_mass_fraction >= 1)
    throw std::invalid_argument("SimConfig.hexapod.body_mass_fraction must be < 1");
  setPositive(h.coxa_speed(), "hexapod.coxa_speed", hp.coxa_speed);
  setPositive(h.hip_gain(), "hexapod.hip_gain", hp.hip_gain);
  if (h.has_joint_armature())
    setNonNegative(h.joint_armature(), "hexapod.joint_armature", hp.joint_armature);
  setPositive(h.stop_stiffness(), "hexapod.stop_stiffness", hp.stop_stiffness);
  setPositive(h.stop_damping(), "hexapod.stop_damping", hp.stop_damping);
  applyContact(h.contact(), "hexapod.contact.", hp.contact);
  if (h.has_coxa_damping())
    setNonNegative(h.coxa_damping(), "hexapod.coxa_damping", hp.coxa_damping);
  if (hp.coxa_damping > 1)
    throw std::invalid_argument("SimConfig.hexapod.coxa_damping must be in [0, 1]");
  setPositive(h.tebia_damping(), "hexapod.tebia_damping", hp.tebia_damping);

  validateParams(p);
  return p;
}

}  // namespace direx::sim
