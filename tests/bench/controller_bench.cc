// Cost of one homeokinetic control step (output + learning), both forms, sphere and hexapod
// sizes. Inputs are a pre-generated sensor stream, so the RNG is not timed.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "services/controller/homeokinesis.h"
#include "services/controller/sensor_noise.h"

namespace {

using direx::controller::Form;
using direx::controller::Homeokinesis;
using direx::controller::Params;

// A smooth, noisy sensor stream of 4096 steps.
std::vector<Eigen::VectorXd> Stream(int n) {
  std::vector<Eigen::VectorXd> stream;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  for (int t = 0; t < 4096; ++t) {
    Eigen::VectorXd x(n);
    for (int i = 0; i < n; ++i) x[i] = 0.5 * std::sin(0.03 * t + i) + u(rng);
    stream.push_back(x);
  }
  return stream;
}

void BM_Step(benchmark::State& bench, Form form, int n, int m, bool extended) {
  Params p;
  p.form = form;
  p.num_sensors = n;
  p.num_motors = m;
  p.sox.use_extended_model = extended;
  p.motor.use_sd = extended;
  Homeokinesis hk(p);
  const auto stream = Stream(n);
  Eigen::VectorXd y(m);
  // Past warm-up, so every timed step learns.
  for (int t = 0; t < 100; ++t) hk.Step(stream[t], y);
  std::size_t t = 100;
  for (auto _ : bench) {
    hk.Step(stream[t & 4095], y);
    benchmark::DoNotOptimize(y.data());
    ++t;
  }
  bench.SetItemsProcessed(bench.iterations());
}

void BM_Noise(benchmark::State& bench, int n) {
  direx::controller::SensorNoiseParams p;
  direx::controller::SensorNoise noise(p, n);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  for (auto _ : bench) {
    noise.Apply(x);
    benchmark::DoNotOptimize(x.data());
  }
}

BENCHMARK_CAPTURE(BM_Step, sox_sphere_6x3, Form::kSox, 6, 3, true);
BENCHMARK_CAPTURE(BM_Step, sox_hexapod_12x12, Form::kSox, 12, 12, false);
BENCHMARK_CAPTURE(BM_Step, sox_hexapod_12x12_extended, Form::kSox, 12, 12, true);
BENCHMARK_CAPTURE(BM_Step, motor_sphere_6x3, Form::kMotorSpace, 6, 3, true);
BENCHMARK_CAPTURE(BM_Step, motor_hexapod_12x12, Form::kMotorSpace, 12, 12, false);
BENCHMARK_CAPTURE(BM_Step, sox_hexapod_18x18, Form::kSox, 18, 18, false);
BENCHMARK_CAPTURE(BM_Noise, noise_6, 6);
BENCHMARK_CAPTURE(BM_Noise, noise_12, 12);

}  // namespace

BENCHMARK_MAIN();
