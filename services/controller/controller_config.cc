#include "services/controller/controller_config.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace direx::controller {
namespace {

// Copies a proto3 optional field if it is set.
#define DIREX_COPY(msg, field, target) \
  if ((msg).has_##field()) (target) = (msg).field()

}  // namespace

Params ParamsFromConfig(const direx::ControllerConfig& c, int num_sensors, int num_motors,
                        double control_dt, std::uint64_t seed) {
  Params p;
  p.form = c.form() == direx::ControllerConfig::MOTOR_SPACE ? Form::kMotorSpace : Form::kSox;
  p.num_sensors = num_sensors;
  p.num_motors = num_motors;
  p.control_dt = control_dt;
  p.seed = seed;
  DIREX_COPY(c, running_mean_s, p.running_mean_s);
  DIREX_COPY(c, warmup_steps, p.warmup_steps);
  DIREX_COPY(c, s4delay, p.s4delay);
  DIREX_COPY(c, s4avg, p.s4avg);
  DIREX_COPY(c, reset_on_nonfinite, p.reset_on_nonfinite);
  DIREX_COPY(c, pinv_lambda, p.pinv_lambda);
  DIREX_COPY(c, pinv_fallback_lambda, p.pinv_fallback_lambda);
  if (c.has_learn_for_s()) {
    if (!(c.learn_for_s() >= 0) || !std::isfinite(c.learn_for_s())) {
      throw std::invalid_argument("controller.learn_for_s must be >= 0, got " +
                                  std::to_string(c.learn_for_s()));
    }
    p.learning_steps = std::llround(c.learn_for_s() / control_dt);
  }
  if (c.has_hold() && c.hold().hold_s() > 0) {
    p.hold_learn_steps = std::llround(c.hold().learn_s() / control_dt);
    p.hold_steps = std::llround(c.hold().hold_s() / control_dt);
  }
  if (p.form == Form::kSox) {
    DIREX_COPY(c, eps_c, p.sox.eps_c);
    DIREX_COPY(c, eps_a, p.sox.eps_a);
    DIREX_COPY(c, init_feedback_strength, p.sox.init_feedback_strength);
  } else {
    DIREX_COPY(c, eps_c, p.motor.eps_c);
    DIREX_COPY(c, eps_a, p.motor.eps_a);
    DIREX_COPY(c, init_feedback_strength, p.motor.c_init);
  }
  const direx::SoxConfig& s = c.sox();
  DIREX_COPY(s, sense, p.sox.sense);
  DIREX_COPY(s, creativity, p.sox.creativity);
  DIREX_COPY(s, damping, p.sox.damping);
  DIREX_COPY(s, harmony, p.sox.harmony);
  DIREX_COPY(s, logarithmic, p.sox.logarithmic);
  DIREX_COPY(s, use_extended_model, p.sox.use_extended_model);
  // Spec default of causeaware: 0.01 with the extended model, else 0.
  p.sox.causeaware = p.sox.use_extended_model ? 0.01 : 0.0;
  DIREX_COPY(s, causeaware, p.sox.causeaware);
  DIREX_COPY(s, factor_s, p.sox.factor_s);
  DIREX_COPY(s, factor_b, p.sox.factor_b);
  DIREX_COPY(s, factor_h, p.sox.factor_h);
  DIREX_COPY(s, c_nat, p.sox.c_nat);
  DIREX_COPY(s, clip_model, p.sox.clip_model);
  DIREX_COPY(s, clip_controller, p.sox.clip_controller);
  DIREX_COPY(s, vbar_rate, p.sox.vbar_rate);
  const direx::MotorSpaceConfig& m = c.motor();
  DIREX_COPY(m, factor_b, p.motor.factor_b);
  DIREX_COPY(m, squash_size, p.motor.squash_size);
  DIREX_COPY(m, clip_h, p.motor.clip_h);
  DIREX_COPY(m, clip_eta, p.motor.clip_eta);
  DIREX_COPY(m, clip_nu, p.motor.clip_nu);
  DIREX_COPY(m, clip_z, p.motor.clip_z);
  DIREX_COPY(m, mean_value_derivative, p.motor.mean_value_derivative);
  DIREX_COPY(m, r_regularisation, p.motor.r_regularisation);
  DIREX_COPY(m, root_e, p.motor.root_e);
  DIREX_COPY(m, loga_e, p.motor.loga_e);
  DIREX_COPY(m, noise_b, p.motor.noise_b);
  DIREX_COPY(m, pain_factor, p.motor.pain_factor);
  DIREX_COPY(m, pain_rate, p.motor.pain_rate);
  DIREX_COPY(m, adapt_rate, p.motor.adapt_rate);
  DIREX_COPY(m, nom_update, p.motor.nom_update);
  DIREX_COPY(m, use_s, p.motor.use_s);
  DIREX_COPY(m, use_sd, p.motor.use_sd);
  p.Validate();
  return p;
}

SensorNoiseParams NoiseFromConfig(const direx::ControllerConfig& c, std::uint64_t seed) {
  SensorNoiseParams n;
  switch (c.noise().kind()) {
    case direx::SensorNoiseConfig::WHITE_UNIFORM:
      n.kind = SensorNoiseParams::Kind::kWhiteUniform;
      break;
    case direx::SensorNoiseConfig::NONE:
      n.kind = SensorNoiseParams::Kind::kNone;
      break;
    default:
      n.kind = SensorNoiseParams::Kind::kColoredUniform;
  }
  DIREX_COPY(c.noise(), strength, n.strength);
  DIREX_COPY(c.noise(), tau, n.tau);
  n.seed = seed;
  n.Validate();
  return n;
}

MotorNoiseParams MotorNoiseFromConfig(const direx::ControllerConfig& c, int num_motors,
                                      std::uint64_t seed) {
  MotorNoiseParams n;
  n.ar.assign(c.motor_noise().ar().begin(), c.motor_noise().ar().end());
  n.innovation_sd = c.motor_noise().innovation_sd();
  n.mean.assign(c.motor_noise().mean().begin(), c.motor_noise().mean().end());
  n.seed = seed;
  try {
    n.Validate(num_motors);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("controller.motor_noise: ") + e.what());
  }
  return n;
}

#undef DIREX_COPY

}  // namespace direx::controller
