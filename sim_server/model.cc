#include "sim_server/model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "sim_server/random.h"

namespace direx::sim::detail {

using SimTK::Inertia;
using SimTK::MassProperties;
using SimTK::MobilizedBody;
using SimTK::MobilizedBodyIndex;
using SimTK::Rotation;
using SimTK::State;
using SimTK::Transform;
using SimTK::UnitInertia;
using SimTK::UnitVec3;
using SimTK::Vec3;

namespace {

double clip(double v, double bound) { return std::max(-bound, std::min(bound, v)); }

ContactPoint makeContact(MobilizedBodyIndex body, const Vec3& station, double radius,
                         const ContactParams& c) {
  ContactPoint p;
  p.body = body;
  p.station = station;
  p.radius = radius;
  p.k = 4.0 / 3.0 * c.stiffness * std::sqrt(radius);
  p.c = c.dissipation;
  p.mu = c.friction;
  p.vt = c.transition_velocity;
  p.sigma0 = c.tangential_stiffness;
  p.sigma1 = c.tangential_damping;
  return p;
}

// Static Hertz penetration of a sphere carrying `weight` newtons.
double restingDepth(double weight, double radius, const ContactParams& c) {
  const double k = 4.0 / 3.0 * c.stiffness * std::sqrt(radius);
  return std::pow(weight / k, 2.0 / 3.0);
}

// Mass properties about the body origin of a uniform cylinder of length `length`
// from `start` along unit direction `axis` (both in the body frame).
MassProperties cylinder(double mass, double radius, double length, const Vec3& start,
                        const UnitVec3& axis, double armature) {
  const Vec3 com = start + 0.5 * length * axis;
  // Central inertia in a frame Z with z along the axis, re-expressed in the body frame B.
  const Rotation R_BZ(axis, SimTK::ZAxis);
  const Inertia central_Z = mass * UnitInertia::cylinderAlongZ(radius, 0.5 * length);
  const Inertia central_B = central_Z.reexpress(~R_BZ);
  Inertia about_origin = central_B.shiftFromMassCenter(com, mass);
  if (armature > 0) about_origin += Inertia(armature);
  return MassProperties(mass, com, about_origin);
}

// Bristle saturation rate bound: below 1/h the fixed-step update cannot overshoot.
double rateLimit(const WorldParams& p) {
  const bool fixed = p.integrator.kind == IntegratorKind::kSemiExplicitEuler ||
                     p.integrator.kind == IntegratorKind::kSimbodySemiExplicitEuler;
  return fixed ? 1.0 / p.integrator.fixed_step : 1e4;
}

}  // namespace

// ------------------------------------------------------------- servo law

namespace {

// Bound of a velocity servo at |e| = x: LpzRobots' body feeling.
double velocityBound(const ServoSpec& sv, double x) {
  return ((1.0 - sv.damp) * std::tanh(x / sv.limit) + sv.damp) * sv.power;
}

// log(cosh(y)) without overflow.
double logCosh(double y) {
  const double a = std::fabs(y);
  return a + std::log1p(std::exp(-2.0 * a)) - std::log(2.0);
}

// int_0^x bound(x') dx'.
double velocityBoundIntegral(const ServoSpec& sv, double x) {
  return ((1.0 - sv.damp) * sv.limit * logCosh(x / sv.limit) + sv.damp * x) * sv.power;
}

}  // namespace

void finishServo(ServoSpec& sv) {
  if (sv.law != ServoSpec::Law::kVelocity) return;
  // g(x) = k x - bound(x) is convex (the bound is concave) with g(0) = -damp power
  // <= 0, so it has one root on x > 0, or none if damp = 0 and the spring starts
  // above the bound (cross = 0: the spring is the bound everywhere).
  const double k = sv.gain * sv.speed;
  auto g = [&](double x) { return k * x - velocityBound(sv, x); };
  if (!(k > 0)) {  // no spring at all: Phi = 0 k x^2 / 2 = 0 everywhere
    sv.cross = std::numeric_limits<double>::infinity();
    return;
  }
  if (sv.damp == 0 && k >= sv.power / sv.limit) {
    sv.cross = 0;
    return;
  }
  double lo = 0, hi = sv.limit;
  while (g(hi) < 0) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-15 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (g(mid) < 0 ? lo : hi) = mid;
  }
  sv.cross = 0.5 * (lo + hi);
}

ServoForce servoForce(const ServoSpec& sv, double e, double u, double integral) {
  ServoForce f;
  if (sv.law == ServoSpec::Law::kPid) {
    // Derivative on the measurement: no kick when the target steps.
    f.spring = clip(sv.kp * e, sv.force_limit);
    f.total = clip(sv.kp * (e + integral - clip(sv.kd * u, sv.d_clip)), sv.force_limit);
  } else {
    const double bound = velocityBound(sv, std::fabs(e));
    f.spring = clip(sv.gain * sv.speed * e, bound);
    f.total = clip(sv.gain * (sv.speed * e - u), bound);
  }
  // The clip is monotone, so without the integral `damper` opposes u (or is 0).
  f.damper = f.total - f.spring;
  return f;
}

double servoPotential(const ServoSpec& sv, double e) {
  const double x = std::fabs(e);
  if (sv.law == ServoSpec::Law::kPid) {
    const double x0 = sv.force_limit / sv.kp;  // where the spring saturates
    return x <= x0 ? 0.5 * sv.kp * x * x : sv.force_limit * (x - 0.5 * x0);
  }
  const double k = sv.gain * sv.speed;
  if (x <= sv.cross) return 0.5 * k * x * x;
  return 0.5 * k * sv.cross * sv.cross + velocityBoundIntegral(sv, x) -
         velocityBoundIntegral(sv, sv.cross);
}

// ---------------------------------------------------------------- ServoBank

ServoBank::ServoBank(const SimTK::SimbodyMatterSubsystem& matter,
                     const SimTK::GeneralForceSubsystem& forces, std::vector<ServoSpec> servos)
    : matter_(matter), forces_(forces), servos_(std::move(servos)) {
  for (ServoSpec& sv : servos_) finishServo(sv);
}

void ServoBank::realizeTopology(State& s) const {
  const int n = static_cast<int>(servos_.size());
  slots_ = forces_.allocateDiscreteVariable(
      s, SimTK::Stage::Dynamics, new SimTK::Value<SimTK::Vector>(SimTK::Vector(2 * n, 0.0)));
  z_ = forces_.allocateZ(s, SimTK::Vector(n + 2, 0.0));
  power_.assign(static_cast<std::size_t>(n + 2), 0.0);
}

const SimTK::Vector& ServoBank::slots(const State& s) const {
  return SimTK::Value<SimTK::Vector>::downcast(forces_.getDiscreteVariable(s, slots_)).get();
}

double ServoBank::position(const State& s, int i) const {
  const ServoSpec& sv = servos_[static_cast<std::size_t>(i)];
  return matter_.getMobilizedBody(sv.body).getOneQ(s, sv.q);
}

void ServoBank::applyCommands(State& s, const double* commands, double dt) const {
  SimTK::Vector& v =
      SimTK::Value<SimTK::Vector>::updDowncast(forces_.updDiscreteVariable(s, slots_)).upd();
  const int n = static_cast<int>(servos_.size());
  for (int i = 0; i < n; ++i) {
    const ServoSpec& sv = servos_[static_cast<std::size_t>(i)];
    const double target = commands[i] * sv.scale;
    v[i] = target;
    if (sv.law == ServoSpec::Law::kPid && sv.ki > 0) {
      const double e = target - matter_.getMobilizedBody(sv.body).getOneQ(s, sv.q);
      v[n + i] = clip(v[n + i] + dt * e * sv.ki, sv.i_clip);
    }
  }
}

void ServoBank::calcForce(const State& s, SimTK::Vector_<SimTK::SpatialVec>&,
                          SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector& mobility_forces) const {
  const SimTK::Vector& v = slots(s);
  const std::size_t n = servos_.size();
  double servo_loss = 0, stop_loss = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const ServoSpec& sv = servos_[i];
    const int k = static_cast<int>(i);
    const MobilizedBody& mb = matter_.getMobilizedBody(sv.body);
    const double q = mb.getOneQ(s, sv.q);
    const double u = mb.getOneU(s, sv.q);
    const ServoForce f = servoForce(sv, v[k] - q, u, v[static_cast<int>(n) + k]);
    const double servo = f.total;  // not spring + damper, which rounds differently
    power_[i] = servo * u;
    servo_loss -= f.damper * u;
    // End stop: spring -stop_k x; the rest (the damper, and never pulling back
    // into the stop) dissipates.
    double stop = 0, spring = 0;
    if (q > sv.hi) {
      spring = -sv.stop_k * (q - sv.hi);
      stop = std::min(0.0, spring - sv.stop_b * u);
    } else if (q < sv.lo) {
      spring = -sv.stop_k * (q - sv.lo);
      stop = std::max(0.0, spring - sv.stop_b * u);
    }
    stop_loss -= (stop - spring) * u;
    mb.applyOneMobilityForce(s, sv.q, servo + stop, mobility_forces);
  }
  power_[n] = servo_loss;
  power_[n + 1] = stop_loss;
}

void ServoBank::realizeAcceleration(const State& s) const {
  SimTK::Vector& zdot = forces_.updZDot(s);
  for (std::size_t k = 0; k < power_.size(); ++k) zdot[z_ + static_cast<int>(k)] = power_[k];
}

double ServoBank::servoElastic(const State& s) const {
  const SimTK::Vector& v = slots(s);
  double sum = 0;
  for (std::size_t i = 0; i < servos_.size(); ++i)
    sum += servoPotential(servos_[i], v[static_cast<int>(i)] - position(s, static_cast<int>(i)));
  return sum;
}

double ServoBank::stopElastic(const State& s) const {
  double sum = 0;
  for (std::size_t i = 0; i < servos_.size(); ++i) {
    const ServoSpec& sv = servos_[i];
    const double q = position(s, static_cast<int>(i));
    const double x = q > sv.hi ? q - sv.hi : q < sv.lo ? q - sv.lo : 0.0;
    sum += 0.5 * sv.stop_k * x * x;
  }
  return sum;
}

double ServoBank::work(const State& s, int i) const { return forces_.getZ(s)[z_ + i]; }
double ServoBank::servoLoss(const State& s) const {
  return forces_.getZ(s)[z_ + static_cast<int>(servos_.size())];
}
double ServoBank::stopLoss(const State& s) const {
  return forces_.getZ(s)[z_ + static_cast<int>(servos_.size()) + 1];
}

// ------------------------------------------------------------ GroundContact

void GroundContact::realizeTopology(State& s) const {
  // [bristle deflections (2 per point), dissipated energy]
  z_ = forces_.allocateZ(s, SimTK::Vector(static_cast<int>(2 * points_.size() + 1), 0.0));
  sdot_.assign(2 * points_.size() + 1, 0.0);
}

double GroundContact::elastic(const State& s) const {
  const SimTK::Vector& z = forces_.getZ(s);
  double sum = 0;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const ContactPoint& cp = points_[i];
    const Vec3 centre = matter_.getMobilizedBody(cp.body).getBodyTransform(s) * cp.station;
    const double depth = cp.radius - centre[2];
    if (depth > 0) sum += 0.4 * cp.k * depth * depth * std::sqrt(depth);
    const int zi = z_ + static_cast<int>(2 * i);
    sum += 0.5 * cp.sigma0 * (z[zi] * z[zi] + z[zi + 1] * z[zi + 1]);
  }
  return sum;
}

double GroundContact::loss(const State& s) const {
  return forces_.getZ(s)[z_ + static_cast<int>(2 * points_.size())];
}

int GroundContact::countContacts(const State& s) const {
  int n = 0;
  for (const ContactPoint& cp : points_) {
    const Vec3 centre = matter_.getMobilizedBody(cp.body).getBodyTransform(s) * cp.station;
    if (centre[2] < cp.radius) ++n;
  }
  return n;
}

void GroundContact::calcForce(const State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                              SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const {
  const SimTK::Vector& z = forces_.getZ(s);
  const double relax = std::min(50.0, rate_limit_);
  // Lost power: -d/dt(Hertz + bristle energy) - (power of the contact force).
  double lost = 0;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const ContactPoint& cp = points_[i];
    const int zi = z_ + static_cast<int>(2 * i);
    const double sx = z[zi], sy = z[zi + 1];
    const MobilizedBody& mb = matter_.getMobilizedBody(cp.body);
    const Transform& X_GB = mb.getBodyTransform(s);
    const Vec3 centre = X_GB * cp.station;
    const double depth = cp.radius - centre[2];
    // Material velocity of the body point at the contact (on the plane).
    const Vec3 contact(centre[0], centre[1], 0.0);
    double fn = 0;
    Vec3 v(0);
    if (depth > 0) {
      v = mb.getBodyOriginVelocity(s) + mb.getBodyAngularVelocity(s) % (contact - X_GB.p());
      fn = cp.k * depth * std::sqrt(depth) * (1.0 + 1.5 * cp.c * (-v[2]));
    }
    // Hertz spring power k d^1.5 v_z released; F_n v_z received by the body.
    if (depth > 0) lost += (cp.k * depth * std::sqrt(depth) - std::max(fn, 0.0)) * v[2];
    if (fn <= 0) {  // airborne (Hunt-Crossley never pulls): the bristle relaxes
      sdot_[2 * i] = -relax * sx;
      sdot_[2 * i + 1] = -relax * sy;
      lost += cp.sigma0 * relax * (sx * sx + sy * sy);
      continue;
    }
    const double limit = cp.mu * fn;
    const double speed = std::sqrt(v[0] * v[0] + v[1] * v[1]);
    double fx = 0, fy = 0;
    if (cp.sigma0 > 0) {
      const double r = std::min(speed * cp.sigma0 / limit, rate_limit_);
      const double dsx = v[0] - r * sx, dsy = v[1] - r * sy;
      sdot_[2 * i] = dsx;
      sdot_[2 * i + 1] = dsy;
      fx = -(cp.sigma0 * sx + cp.sigma1 * dsx);
      fy = -(cp.sigma0 * sy + cp.sigma1 * dsy);
      const double f = std::sqrt(fx * fx + fy * fy);
      if (f > limit) {
        fx *= limit / f;
        fy *= limit / f;
      }
    } else {
      // Regularised Coulomb: damping mu F_n / vt below vt, |F_t| = mu F_n above.
      sdot_[2 * i] = sdot_[2 * i + 1] = 0;
      const double scale = -limit / std::max(speed, cp.vt);
      fx = scale * v[0];
      fy = scale * v[1];
    }
    lost -= cp.sigma0 * (sx * sdot_[2 * i] + sy * sdot_[2 * i + 1]) + fx * v[0] + fy * v[1];
    mb.applyForceToBodyPoint(s, ~X_GB * contact, Vec3(fx, fy, fn), body_forces);
  }
  sdot_[2 * points_.size()] = lost;
}

void GroundContact::realizeAcceleration(const State& s) const {
  SimTK::Vector& zdot = forces_.updZDot(s);
  for (std::size_t k = 0; k < sdot_.size(); ++k) zdot[z_ + static_cast<int>(k)] = sdot_[k];
}

// --------------------------------------------------------------- SpinDamper

void SpinDamper::calcForce(const State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                           SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const {
  const MobilizedBody& mb = matter_.getMobilizedBody(body_);
  const double wz = mb.getBodyAngularVelocity(s)[2];
  const double excess = wz - clip(wz, dead_band_);
  if (excess != 0) mb.applyBodyTorque(s, Vec3(0, 0, -damping_ * excess), body_forces);
}

double SpinDamper::power(const State& s) const {
  const double wz = matter_.getMobilizedBody(body_).getBodyAngularVelocity(s)[2];
  return damping_ * (wz - clip(wz, dead_band_)) * wz;  // >= 0: excess has the sign of wz
}

void SpinDamper::realizeTopology(State& s) const {
  z_ = forces_->allocateZ(s, SimTK::Vector(1, 0.0));
}

void SpinDamper::realizeAcceleration(const State& s) const { forces_->updZDot(s)[z_] = power(s); }

double SpinDamper::loss(const State& s) const { return forces_->getZ(s)[z_]; }

// ------------------------------------------------------- OrientationLimiter

Vec3 OrientationLimiter::torque(const State& s, double* excess, double* rate) const {
  const MobilizedBody& mb = matter_.getMobilizedBody(body_);
  const Vec3 up = mb.getBodyRotation(s).z().asVec3();
  const double tilt = std::acos(std::clamp(up[2], -1.0, 1.0));
  *excess = tilt - params_.max_tilt;
  *rate = 0;
  if (*excess <= 0) {
    *excess = 0;
    return Vec3(0);
  }
  // Upside down exactly, any horizontal axis will do: the body x axis.
  Vec3 axis = up % Vec3(0, 0, 1);
  const double norm = axis.norm();
  axis = norm > 1e-12 ? axis / norm : mb.getBodyRotation(s).x().asVec3();
  // omega . axis is minus the tilt rate; the damper opposes the tilt rate.
  *rate = ~mb.getBodyAngularVelocity(s) * axis;
  const double damping = params_.damping * std::min(1.0, *excess / 0.1);
  return (params_.stiffness * *excess - damping * *rate) * axis;
}

void OrientationLimiter::calcForce(const State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                                   SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const {
  double excess = 0, rate = 0;
  const Vec3 tau = torque(s, &excess, &rate);
  if (excess > 0) matter_.getMobilizedBody(body_).applyBodyTorque(s, tau, body_forces);
}

void OrientationLimiter::realizeTopology(State& s) const {
  z_ = forces_->allocateZ(s, SimTK::Vector(2, 0.0));
}

void OrientationLimiter::realizeAcceleration(const State& s) const {
  double excess = 0, rate = 0;
  const Vec3 tau = torque(s, &excess, &rate);
  const double power = ~tau * matter_.getMobilizedBody(body_).getBodyAngularVelocity(s);
  // The spring's power k e (omega . axis) is minus the rate of its potential; what the
  // torque does beyond it is the damper's loss (>= 0).
  SimTK::Vector& zdot = forces_->updZDot(s);
  zdot[z_] = power;
  zdot[z_ + 1] = params_.stiffness * excess * rate - power;
}

double OrientationLimiter::elastic(const State& s) const {
  double excess = 0, rate = 0;
  torque(s, &excess, &rate);
  return 0.5 * params_.stiffness * excess * excess;
}

double OrientationLimiter::work(const State& s) const { return forces_->getZ(s)[z_]; }

double OrientationLimiter::loss(const State& s) const { return forces_->getZ(s)[z_ + 1]; }

// -------------------------------------------------------------------- Model

Model::Model(const WorldParams& p) : params(p), system(), matter(system), forces(system) {
  SimTK::Force::UniformGravity(forces, matter, Vec3(0, 0, -params.gravity));
  if (params.robot == RobotKind::kSphere) {
    buildSphere();
  } else {
    buildHexapod();
  }
  if (params.orientation_limit.max_tilt > 0) {
    auto* limit = new OrientationLimiter(matter, forces, base, params.orientation_limit);
    SimTK::Force::Custom(forces, limit);
    limiter = limit;
  }
  system.realizeTopology();
  system.realizeModel(system.updDefaultState());
}

void Model::buildSphere() {
  const SphereParams& sp = params.sphere;
  const double R = 0.5 * sp.diameter;
  const double travel = sp.pendular_range * sp.diameter;

  MobilizedBody::Free shell(matter.Ground(), Transform(),
                            SimTK::Body::Rigid(MassProperties(
                                sp.shell_mass, Vec3(0), sp.shell_mass * UnitInertia::sphere(R))),
                            Transform());
  base = shell.getMobilizedBodyIndex();
  bodies.push_back(base);
  names.push_back("shell");

  // Sliders translate along the common x of their frames: rotate x onto body x, y, z.
  const Rotation axes[3] = {Rotation(), Rotation(SimTK::Pi / 2, SimTK::ZAxis),
                            Rotation(-SimTK::Pi / 2, SimTK::YAxis)};
  const char* mass_names[3] = {"mass_x", "mass_y", "mass_z"};
  const double kp = sp.pendular_mass * sp.motor_power_factor;
  std::vector<ServoSpec> specs;
  for (int i = 0; i < 3; ++i) {
    const double r_mass = sp.diameter / 14.0;
    MobilizedBody::Slider slider(
        shell, Transform(axes[i]),
        SimTK::Body::Rigid(MassProperties(sp.pendular_mass, Vec3(0),
                                          UnitInertia::sphere(r_mass) * sp.pendular_mass)),
        Transform(axes[i]));
    bodies.push_back(slider.getMobilizedBodyIndex());
    names.push_back(mass_names[i]);
    ServoSpec sv;
    sv.body = slider.getMobilizedBodyIndex();
    sv.law = ServoSpec::Law::kPid;
    sv.scale = travel;
    sv.kp = kp;
    sv.kd = sp.servo_damping;
    sv.d_clip = 0.9;
    sv.ki = sp.servo_integral;
    sv.i_clip = 0.5;
    sv.force_limit = kp;
    sv.lo = -1.3 * travel;
    sv.hi = 1.3 * travel;
    sv.stop_k = sp.stop_stiffness;
    sv.stop_b = 2.0 * std::sqrt(sp.stop_stiffness * sp.pendular_mass);  // critically damped
    specs.push_back(sv);
  }
  auto* bank = new ServoBank(matter, forces, std::move(specs));
  SimTK::Force::Custom(forces, bank);
  this->servos = bank;

  auto* ground = new GroundContact(matter, forces, {makeContact(base, Vec3(0), R, sp.contact)},
                                   rateLimit(params));
  SimTK::Force::Custom(forces, ground);
  contact = ground;
  if (sp.spin_damping > 0) {
    auto* spin_damper = new SpinDamper(matter, forces, base, sp.spin_damping, 0.2);
    SimTK::Force::Custom(forces, spin_damper);
    spin = spin_damper;
  }

  num_motors = 3;
  motor_servo = {0, 1, 2};
  num_sensors = 3 + (sp.motor_sensors ? 3 : 0) + (sp.angular_velocity_sensors ? 3 : 0);
  const double weight = (sp.shell_mass + 3 * sp.pendular_mass) * params.gravity;
  base_height = R - restingDepth(weight, R, sp.contact);
}

void Model::buildHexapod() {
  const HexapodParams& hp = params.hexapod;
  // LpzRobots' geometry with size 1 (specs/simbody.md 3.3).
  const double L = 1.0, W = 1.0 / 3.0, H = 1.0 / 8.0;
  const double coxa_len = 0.3, coxa_r = 0.04, tibia_len = 0.3, tibia_r = 0.0375;
  const double bend = 1.5;  // knee rest angle between coxa and tibia, rad
  const double trunk_mass = hp.mass * hp.body_mass_fraction;
  const double link_mass = hp.mass * (1.0 - hp.body_mass_fraction) / 12.0;

  MobilizedBody::Free trunk(
      matter.Ground(), Transform(),
      SimTK::Body::Rigid(MassProperties(trunk_mass, Vec3(0),
                                        trunk_mass * UnitInertia::brick(L / 2, W / 2, H / 2))),
      Transform());
  base = trunk.getMobilizedBodyIndex();
  bodies.push_back(base);
  names.push_back("trunk");

  std::vector<ContactPoint> contacts;
  for (int cx = -1; cx <= 1; cx += 2)
    for (int cy = -1; cy <= 1; cy += 2)
      for (int cz = -1; cz <= 1; cz += 2)
        contacts.push_back(
            makeContact(base, Vec3(cx * (L / 2 - 0.02), cy * (W / 2 - 0.02), cz * (H / 2 - 0.02)),
                        0.02, hp.contact));

  std::vector<ServoSpec> specs;
  auto velocity_servo = [&](MobilizedBodyIndex body, int q, double limit) {
    ServoSpec sv;
    sv.body = body;
    sv.q = q;
    sv.law = ServoSpec::Law::kVelocity;
    sv.scale = limit;
    sv.speed = hp.coxa_speed;
    sv.gain = hp.hip_gain;
    sv.power = hp.coxa_power;
    sv.damp = hp.coxa_damping;
    sv.limit = limit;
    sv.lo = -1.3 * limit;
    sv.hi = 1.3 * limit;
    sv.stop_k = hp.stop_stiffness;
    sv.stop_b = hp.stop_damping;
    return sv;
  };
  const SimTK::UnitVec3 ez(0, 0, 1);
  for (int n = 0; n < 6; ++n) {
    const double side = (n % 2 == 0) ? -1.0 : 1.0;  // even = right, y < 0
    const int pair = n / 2;                         // 0 back, 1 middle, 2 front
    const double spread = (pair == 0) ? -SimTK::Pi / 12 : (pair == 2) ? SimTK::Pi / 12 : 0.0;
    const Vec3 hip(-L / 2.2 + pair * 0.45, side * W / 2, -H / 3);
    const Vec3 d(std::sin(spread), side * std::cos(spread), 0);  // coxa direction, outward
    const Vec3 a1 = ez % d;                 // up/down axis: positive rotation lowers the foot
    const Vec3 a2 = -side * Vec3(0, 0, 1);  // front/back axis: positive swings forward
    // Reference pose: trunk at the origin, so ground and trunk frames coincide.
    const Rotation R_hip(UnitVec3(a1), SimTK::XAxis, a2, SimTK::YAxis);
    const Transform X_hip(R_hip, hip);
    const std::string leg = "leg" + std::to_string(n);

    MobilizedBody::Universal coxa(
        trunk, X_hip,
        SimTK::Body::Rigid(cylinder(link_mass, coxa_r, coxa_len, Vec3(0), UnitVec3(~R_hip * d),
                                    hp.joint_armature)),
        Transform());
    bodies.push_back(coxa.getMobilizedBodyIndex());
    names.push_back(leg + "_coxa");

    const Vec3 knee = hip + coxa_len * d;
    const Vec3 t = std::cos(bend) * d - std::sin(bend) * Vec3(0, 0, 1);  // tibia direction
    const Rotation R_knee(UnitVec3(a1), SimTK::ZAxis, d, SimTK::XAxis);
    const Transform X_knee(R_knee, knee);
    const UnitVec3 t_K(~R_knee * t);
    MobilizedBody::Pin tibia(coxa, ~X_hip * X_knee,
                             SimTK::Body::Rigid(cylinder(link_mass, tibia_r, tibia_len, Vec3(0),
                                                         t_K, hp.joint_armature)),
                             Transform());
    bodies.push_back(tibia.getMobilizedBodyIndex());
    names.push_back(leg + "_tibia");

    const double lim_v = hp.coxa_limit_v, lim_h = hp.coxa_limit_h, lim_k = hp.tebia_limit;
    specs.push_back(velocity_servo(coxa.getMobilizedBodyIndex(), 0, lim_v));
    specs.push_back(velocity_servo(coxa.getMobilizedBodyIndex(), 1, lim_h));
    ServoSpec kn;
    kn.body = tibia.getMobilizedBodyIndex();
    kn.law = ServoSpec::Law::kPid;
    kn.scale = hp.knee_motors ? lim_k : 0.0;  // passive knee: a spring to the rest bend
    kn.kp = hp.tebia_power;
    kn.kd = hp.tebia_damping;
    kn.d_clip = 0.9;
    kn.force_limit = hp.tebia_power;
    kn.lo = -1.3 * lim_k;
    kn.hi = 1.3 * lim_k;
    kn.stop_k = hp.stop_stiffness;
    kn.stop_b = hp.stop_damping;
    specs.push_back(kn);

    contacts.push_back(
        makeContact(tibia.getMobilizedBodyIndex(), tibia_len * Vec3(t_K), tibia_r, hp.contact));
    contacts.push_back(makeContact(coxa.getMobilizedBodyIndex(), coxa_len * (~R_hip * d), coxa_r,
                                   hp.contact));  // knee
  }
  auto* bank = new ServoBank(matter, forces, std::move(specs));
  SimTK::Force::Custom(forces, bank);
  this->servos = bank;
  auto* ground = new GroundContact(matter, forces, std::move(contacts), rateLimit(params));
  SimTK::Force::Custom(forces, ground);
  contact = ground;

  num_motors = hp.knee_motors ? 18 : 12;
  for (int n = 0; n < 6; ++n) {
    motor_servo.push_back(3 * n);
    motor_servo.push_back(3 * n + 1);
    if (hp.knee_motors) motor_servo.push_back(3 * n + 2);
  }
  num_sensors = num_motors;
  const double foot_drop = H / 3 + tibia_len * std::sin(bend) + tibia_r;
  base_height = foot_drop - restingDepth(hp.mass * params.gravity / 6, tibia_r, hp.contact);
}

void Model::sensors(const State& s, std::vector<double>& out) const {
  out.resize(static_cast<std::size_t>(num_sensors));
  const MobilizedBody& mb = matter.getMobilizedBody(base);
  std::size_t k = 0;
  if (params.robot == RobotKind::kSphere) {
    const SphereParams& sp = params.sphere;
    const Rotation& R = mb.getBodyRotation(s);
    for (int j = 0; j < 3; ++j) out[k++] = R[2][j];  // ZProjection: row 2 of R_GB
    if (sp.motor_sensors) {
      const double travel = sp.pendular_range * sp.diameter;
      for (int i = 0; i < 3; ++i) out[k++] = 0.5 * servos->position(s, i) / travel;
    }
    if (sp.angular_velocity_sensors) {
      const Vec3 w_B = ~R * mb.getBodyAngularVelocity(s);
      for (int j = 0; j < 3; ++j) out[k++] = w_B[j] / 5.0;
    }
    return;
  }
  const HexapodParams& hp = params.hexapod;
  for (int n = 0; n < 6; ++n) {
    out[k++] = servos->position(s, 3 * n) / hp.coxa_limit_v;
    out[k++] = servos->position(s, 3 * n + 1) / hp.coxa_limit_h;
    if (hp.knee_motors) out[k++] = servos->position(s, 3 * n + 2) / hp.tebia_limit;
  }
}

void Model::placeStart(State& s, uint64_t seed) const {
  const MobilizedBody& mb = matter.getMobilizedBody(base);
  mb.setQToFitTranslation(s, Vec3(0, 0, base_height));
  SplitMix64 rng(streamSeed(seed, 0));
  if (params.robot == RobotKind::kSphere) {
    // Uniform random rotation (Shoemake 1992); the identity for a fixed start.
    SimTK::Quaternion quat;  // [1, 0, 0, 0]
    if (!params.fixed_start) {
      const double u1 = rng.uniform01(), u2 = rng.uniform01(), u3 = rng.uniform01();
      const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
      quat = SimTK::Quaternion(a * std::sin(2 * SimTK::Pi * u2), a * std::cos(2 * SimTK::Pi * u2),
                               b * std::sin(2 * SimTK::Pi * u3), b * std::cos(2 * SimTK::Pi * u3));
    }
    mb.setQToFitRotation(s, Rotation(quat));
    return;
  }
  const double yaw = params.fixed_start ? 0.0 : SimTK::Pi * rng.uniformSymmetric();
  mb.setQToFitRotation(s, Rotation(yaw, SimTK::ZAxis));
  if (!params.fixed_start && params.start_joint_noise > 0) {
    for (std::size_t i = 0; i < servos->servos().size(); ++i) {
      const ServoSpec& sv = servos->servos()[i];
      matter.getMobilizedBody(sv.body).setOneQ(s, sv.q,
                                               params.start_joint_noise * rng.uniformSymmetric());
    }
  }
}

}  // namespace direx::sim::detail
