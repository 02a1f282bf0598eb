#include "services/controller/sensor_noise.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace direx::controller {

void SensorNoiseParams::Validate() const {
  auto fail = [](const char* name, double value, const char* range) {
    std::ostringstream out;
    out << "sensor noise: parameter '" << name << "' = " << value << " is out of range " << range;
    throw std::invalid_argument(out.str());
  };
  if (!(strength >= 0.0 && strength <= 10.0)) fail("strength", strength, "[0, 10]");
  if (!(tau > 0.0 && tau <= 1.0)) fail("tau", tau, "(0, 1]");
}

namespace {
const SensorNoiseParams& Validated(const SensorNoiseParams& p) {
  p.Validate();
  return p;
}
}  // namespace

SensorNoise::SensorNoise(const SensorNoiseParams& params, int num_sensors)
    : params_(Validated(params)), colored_(Eigen::VectorXd::Zero(num_sensors)), rng_(params.seed) {}

void SensorNoise::SetStrength(double strength) {
  SensorNoiseParams p = params_;
  p.strength = strength;
  p.Validate();
  params_.strength = strength;
}

void SensorNoise::Reset(std::uint64_t seed) {
  colored_.setZero();
  rng_.seed(seed);
}

void SensorNoise::Apply(Eigen::Ref<Eigen::VectorXd> x) {
  if (params_.kind == SensorNoiseParams::Kind::kNone || params_.strength == 0.0) return;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  const double sigma = params_.strength;
  if (params_.kind == SensorNoiseParams::Kind::kWhiteUniform) {
    for (Eigen::Index i = 0; i < x.size(); ++i) x[i] += sigma * uniform(rng_);
    return;
  }
  const double tau = params_.tau;
  const double amplitude = std::sqrt(tau) * sigma;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    colored_[i] += amplitude * uniform(rng_) - tau * colored_[i];
    x[i] += colored_[i];
  }
}

}  // namespace direx::controller
