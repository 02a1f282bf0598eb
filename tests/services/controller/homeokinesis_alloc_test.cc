// Counts heap allocations inside the control step: there must be none (DESIGN "Performance").
// This binary replaces malloc and operator new (tests/support/alloc_counter.h), so it
// holds only this test.
#include <gtest/gtest.h>

#include <random>

#include "services/controller/homeokinesis.h"
#include "services/controller/sensor_noise.h"
#include "tests/support/alloc_counter.h"

namespace direx::controller {
namespace {

struct Case {
  const char* name;
  Params params;
};

std::vector<Case> Cases() {
  std::vector<Case> cases;
  Params sphere;
  sphere.num_sensors = 6;
  sphere.num_motors = 3;
  cases.push_back({"sox_sphere", sphere});
  Params sox_all = sphere;
  sox_all.sox.creativity = 0.1;
  sox_all.sox.harmony = 0.01;
  sox_all.sox.logarithmic = true;
  sox_all.s4avg = 3;
  sox_all.s4delay = 2;
  cases.push_back({"sox_all_options", sox_all});
  Params hexapod;
  hexapod.num_sensors = 12;
  hexapod.num_motors = 12;
  hexapod.sox.use_extended_model = false;
  hexapod.sox.logarithmic = true;
  cases.push_back({"sox_hexapod", hexapod});
  Params wide = sphere;
  wide.num_sensors = 2;
  wide.num_motors = 4;
  cases.push_back({"sox_wide", wide});
  Params motor = sphere;
  motor.form = Form::kMotorSpace;
  motor.motor.use_s = true;
  motor.motor.use_sd = true;
  motor.motor.root_e = 3;
  motor.motor.adapt_rate = 0.001;
  motor.s4avg = 2;
  cases.push_back({"motor_sphere_all_options", motor});
  Params motor_hex = hexapod;
  motor_hex.form = Form::kMotorSpace;
  cases.push_back({"motor_hexapod", motor_hex});
  return cases;
}

TEST(Allocation, NoHeapAllocationPerStep) {
  if (!test::kCountsAllocations) GTEST_SKIP() << test::kNoCounter;
  for (const Case& c : Cases()) {
    Homeokinesis hk(c.params);
    const int n = c.params.num_sensors;
    const int m = c.params.num_motors;
    SensorNoiseParams noise_params;
    noise_params.tau = 0.25;
    SensorNoise noise(noise_params, n);
    Eigen::VectorXd x(n), y(m);
    Eigen::VectorXd bad = Eigen::VectorXd::Constant(n, std::nan(""));
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> u(-0.5, 0.5);
    // Warm up past the warm-up phase first (not counted: nothing should allocate anyway).
    const long before = test::Allocations();
    for (int t = 0; t < 2000; ++t) {
      for (int i = 0; i < n; ++i) x[i] = u(rng);
      noise.Apply(x);
      hk.Step(x, y);
      if (t == 1000) hk.Step(bad, y);  // non-finite path with reset
    }
    const long after = test::Allocations();
    EXPECT_EQ(after - before, 0) << c.name;
    EXPECT_GT(hk.state().stats.steps, 2000u) << c.name;
    EXPECT_EQ(hk.state().stats.nonfinite_input, 1u) << c.name;
  }
}

// The counter itself works (otherwise the test above could not fail).
TEST(Allocation, CounterSeesAllocations) {
  if (!test::kCountsAllocations) GTEST_SKIP() << test::kNoCounter;
  const long before = test::Allocations();
  Eigen::VectorXd v(1000);
  v.setZero();
  auto* boxed = new std::vector<int>(10);
  delete boxed;
  EXPECT_GT(test::Allocations() - before, 0);
}

}  // namespace
}  // namespace direx::controller
