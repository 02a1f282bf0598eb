// Tests of the homeokinetic controller library (specs/homeokinesis.md §1.7).
#include "services/controller/homeokinesis.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>

namespace direx::controller {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using ::testing::HasSubstr;

constexpr double kInf = std::numeric_limits<double>::infinity();

MatrixXd RandomMatrix(int rows, int cols, double scale, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MatrixXd m(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) m(i, j) = scale * u(rng);
  return m;
}

// Sox with every clip, damping and extra term switched off: step 10 is then exactly
// −(ε_C/2)·∇E.
Params ExactSoxParams(int n, int m) {
  Params p;
  p.form = Form::kSox;
  p.num_sensors = n;
  p.num_motors = m;
  p.warmup_steps = 0;
  p.sox.eps_c = 1e-3;
  p.sox.eps_a = 0.0;
  p.sox.damping = 0.0;
  p.sox.causeaware = 0.0;
  p.sox.harmony = 0.0;
  p.sox.sense = 1.0;
  p.sox.clip_model = kInf;
  p.sox.clip_controller = kInf;
  return p;
}

Params ExactMotorParams(int n, int m) {
  Params p;
  p.form = Form::kMotorSpace;
  p.num_sensors = n;
  p.num_motors = m;
  p.warmup_steps = 0;
  p.motor.eps_c = 1e-3;
  p.motor.eps_a = 0.0;
  p.motor.squash_size = kInf;
  p.motor.clip_h = kInf;
  p.motor.clip_eta = kInf;
  p.motor.clip_nu = kInf;
  p.motor.clip_z = kInf;
  p.motor.mean_value_derivative = false;
  p.motor.r_regularisation = 0.0;
  p.motor.noise_b = 0.0;
  return p;
}

// Central finite differences of f over every entry of *M.
MatrixXd NumericGradient(MatrixXd* M, const std::function<double()>& f) {
  const double h = 1e-6;
  MatrixXd g(M->rows(), M->cols());
  for (int i = 0; i < M->rows(); ++i) {
    for (int j = 0; j < M->cols(); ++j) {
      const double keep = (*M)(i, j);
      (*M)(i, j) = keep + h;
      const double up = f();
      (*M)(i, j) = keep - h;
      const double down = f();
      (*M)(i, j) = keep;
      g(i, j) = (up - down) / (2 * h);
    }
  }
  return g;
}

struct GradientCase {
  int n;
  int m;
};

void PrintTo(const GradientCase& c, std::ostream* os) { *os << c.n << "x" << c.m; }

std::string ShapeName(const ::testing::TestParamInfo<GradientCase>& param_info) {
  return "n" + std::to_string(param_info.param.n) + "_m" + std::to_string(param_info.param.m);
}

class SoxGradient : public ::testing::TestWithParam<GradientCase> {};

// §1.7 check 1, sensor space: ΔC, Δh == −(ε_C/2) ∂E/∂(C,h) with ξ fixed,
// E = ‖L⁻¹ξ‖², L = A G'(Cx+h) C + S.
TEST_P(SoxGradient, AnalyticUpdateMatchesFiniteDifferences) {
  const auto [n, m] = GetParam();
  std::mt19937_64 rng(42 + n * 10 + m);
  Params p = ExactSoxParams(n, m);
  for (int trial = 0; trial < 5; ++trial) {
    Homeokinesis hk(p);
    State& s = hk.mutable_state();
    s.A = MatrixXd::Identity(n, m) + RandomMatrix(n, m, 0.3, rng);
    s.C = 1.2 * MatrixXd::Identity(m, n) + RandomMatrix(m, n, 0.3, rng);
    s.S = 0.05 * MatrixXd::Identity(n, n) + RandomMatrix(n, n, 0.05, rng);
    s.h = RandomMatrix(m, 1, 0.3, rng);
    s.b = RandomMatrix(n, 1, 0.1, rng);
    const VectorXd x = RandomMatrix(n, 1, 0.5, rng);
    const VectorXd y_ex = RandomMatrix(m, 1, 0.5, rng);
    const VectorXd x_new = RandomMatrix(n, 1, 0.5, rng);
    const VectorXd xi = x_new - (s.A * y_ex + s.b + s.S * x);

    MatrixXd C = s.C;
    MatrixXd h = s.h;
    const MatrixXd A = s.A, S = s.S;
    auto energy = [&]() {
      const VectorXd z = C * x + h.col(0);
      const VectorXd gp = (1.0 - z.array().tanh().square()).matrix();
      const MatrixXd L = A * gp.asDiagonal() * C + S;
      const VectorXd v = L.fullPivLu().solve(xi);
      return v.squaredNorm();
    };
    const MatrixXd grad_C = NumericGradient(&C, energy);
    const MatrixXd grad_h = NumericGradient(&h, energy);

    const MatrixXd C0 = s.C;
    const VectorXd h0 = s.h;
    const StepInfo info = hk.Learn(x, y_ex, x_new);
    ASSERT_TRUE(info.learned);
    EXPECT_NEAR(info.tle, energy(), 1e-9 * (1 + energy()));
    const MatrixXd dC = hk.state().C - C0;
    const VectorXd dh = hk.state().h - h0;
    const MatrixXd expected_dC = -0.5 * p.sox.eps_c * grad_C;
    const VectorXd expected_dh = -0.5 * p.sox.eps_c * grad_h.col(0);
    EXPECT_LT((dC - expected_dC).norm(), 1e-6 * expected_dC.norm() + 1e-12) << "analytic\n"
                                                                            << dC << "\nnumeric\n"
                                                                            << expected_dC;
    EXPECT_LT((dh - expected_dh).norm(), 1e-6 * expected_dh.norm() + 1e-12)
        << "analytic\n"
        << dh.transpose() << "\nnumeric\n"
        << expected_dh.transpose();
    EXPECT_GT(expected_dC.norm(), 1e-8);  // the check is not vacuous
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, SoxGradient,
                         ::testing::Values(GradientCase{3, 3}, GradientCase{6, 3},
                                           GradientCase{2, 4}, GradientCase{12, 12}),
                         ShapeName);

class MotorGradient : public ::testing::TestWithParam<GradientCase> {};

// §1.7 check 1, motor space: with ξ (hence the shift s = tanh(A⁺ξ)) fixed,
// E = ‖J⁻¹ s‖², J = G'(Cx+h)·C·A; ΔC, ΔH == −(ε_C/2) ∂E/∂(C,H).
TEST_P(MotorGradient, AnalyticUpdateMatchesFiniteDifferences) {
  const auto [n, m] = GetParam();
  std::mt19937_64 rng(7 + n * 10 + m);
  Params p = ExactMotorParams(n, m);
  for (int trial = 0; trial < 5; ++trial) {
    Homeokinesis hk(p);
    State& s = hk.mutable_state();
    s.A = MatrixXd::Identity(n, m) + RandomMatrix(n, m, 0.3, rng);
    s.C = MatrixXd::Identity(m, n) + RandomMatrix(m, n, 0.3, rng);
    s.h = RandomMatrix(m, 1, 0.3, rng);
    s.b = RandomMatrix(n, 1, 0.1, rng);
    const VectorXd x = RandomMatrix(n, 1, 0.5, rng);
    const VectorXd y_ex = RandomMatrix(m, 1, 0.5, rng);
    const VectorXd x_new = RandomMatrix(n, 1, 0.5, rng);
    const VectorXd xi = x_new - (s.A * y_ex + s.b);
    const MatrixXd A = s.A;
    const VectorXd shift =
        (A.transpose() * A).ldlt().solve(A.transpose() * xi).array().tanh().matrix();

    MatrixXd C = s.C;
    MatrixXd h = s.h;
    auto energy = [&]() {
      const VectorXd z = C * x + h.col(0);
      const VectorXd gp = (1.0 - z.array().tanh().square()).matrix();
      const MatrixXd J = gp.asDiagonal() * C * A;
      return J.fullPivLu().solve(shift).squaredNorm();
    };
    const MatrixXd grad_C = NumericGradient(&C, energy);
    const MatrixXd grad_h = NumericGradient(&h, energy);

    const MatrixXd C0 = s.C;
    const VectorXd h0 = s.h;
    const StepInfo info = hk.Learn(x, y_ex, x_new);
    ASSERT_TRUE(info.learned);
    EXPECT_NEAR(info.tle, energy(), 1e-9 * (1 + energy()));
    const MatrixXd dC = hk.state().C - C0;
    const VectorXd dh = hk.state().h - h0;
    const MatrixXd expected_dC = -0.5 * p.motor.eps_c * grad_C;
    const VectorXd expected_dh = -0.5 * p.motor.eps_c * grad_h.col(0);
    EXPECT_LT((dC - expected_dC).norm(), 1e-6 * expected_dC.norm() + 1e-12) << "analytic\n"
                                                                            << dC << "\nnumeric\n"
                                                                            << expected_dC;
    EXPECT_LT((dh - expected_dh).norm(), 1e-6 * expected_dh.norm() + 1e-12)
        << "analytic\n"
        << dh.transpose() << "\nnumeric\n"
        << expected_dh.transpose();
    EXPECT_GT(expected_dC.norm(), 1e-8);
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, MotorGradient,
                         ::testing::Values(GradientCase{3, 3}, GradientCase{6, 3},
                                           GradientCase{12, 12}),
                         ShapeName);

// The default (clipped) update still points downhill on E.
TEST(SoxGradient, DefaultClippedUpdateDescends) {
  std::mt19937_64 rng(3);
  Params p = ExactSoxParams(6, 3);
  p.sox = SoxParams();  // spec defaults, clipping on
  p.sox.eps_a = 0.0;
  p.sox.damping = 0.0;
  Homeokinesis hk(p);
  State& s = hk.mutable_state();
  s.C += RandomMatrix(3, 6, 0.2, rng);
  const VectorXd x = RandomMatrix(6, 1, 0.5, rng);
  const VectorXd y = RandomMatrix(3, 1, 0.5, rng);
  const VectorXd x_new = RandomMatrix(6, 1, 0.5, rng);
  const double e0 = hk.Learn(x, y, x_new).tle;
  const double e1 = hk.Learn(x, y, x_new, /*apply=*/false).tle;
  EXPECT_LT(e1, e0);
}

// ---------------------------------------------------------------------------------------
// Parameter validation: the message names the parameter.

struct BadParam {
  std::string name;
  std::function<void(Params&)> set;
};

void PrintTo(const BadParam& b, std::ostream* os) { *os << b.name; }

class Validation : public ::testing::TestWithParam<BadParam> {};

TEST_P(Validation, MessageNamesParameter) {
  Params p;
  p.num_sensors = 6;
  p.num_motors = 3;
  p.form = GetParam().name.rfind("motor.", 0) == 0 ? Form::kMotorSpace : Form::kSox;
  GetParam().set(p);
  try {
    Homeokinesis hk(p);
    FAIL() << "no exception for " << GetParam().name;
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("'" + GetParam().name + "'"));
  }
}

INSTANTIATE_TEST_SUITE_P(
    Params, Validation,
    ::testing::Values(BadParam{"num_sensors", [](Params& p) { p.num_sensors = 0; }},
                      BadParam{"num_motors", [](Params& p) { p.num_motors = -2; }},
                      BadParam{"s4delay", [](Params& p) { p.s4delay = 0; }},
                      BadParam{"s4avg", [](Params& p) { p.s4avg = 10; }},
                      BadParam{"warmup_steps", [](Params& p) { p.warmup_steps = -5; }},
                      BadParam{"running_mean_s", [](Params& p) { p.running_mean_s = 0; }},
                      BadParam{"control_dt", [](Params& p) { p.control_dt = std::nan(""); }},
                      BadParam{"pinv_lambda", [](Params& p) { p.pinv_lambda = -1; }},
                      BadParam{"sox.eps_c", [](Params& p) { p.sox.eps_c = 7; }},
                      BadParam{"sox.eps_a", [](Params& p) { p.sox.eps_a = -0.1; }},
                      BadParam{"sox.sense", [](Params& p) { p.sox.sense = 9; }},
                      BadParam{"sox.creativity", [](Params& p) { p.sox.creativity = 2; }},
                      BadParam{"sox.damping", [](Params& p) { p.sox.damping = 0.5; }},
                      BadParam{"sox.causeaware", [](Params& p) { p.sox.causeaware = 1; }},
                      BadParam{"sox.clip_controller", [](Params& p) { p.sox.clip_controller = 0; }},
                      BadParam{"motor.eps_c", [](Params& p) { p.motor.eps_c = 6; }},
                      BadParam{"motor.squash_size", [](Params& p) { p.motor.squash_size = -1; }},
                      BadParam{"motor.root_e", [](Params& p) { p.motor.root_e = 4; }},
                      BadParam{"motor.adapt_rate", [](Params& p) { p.motor.adapt_rate = 1; }},
                      BadParam{"motor.pain_rate", [](Params& p) { p.motor.pain_rate = 0; }}),
    [](const ::testing::TestParamInfo<BadParam>& param_info) {
      std::string name = param_info.param.name;
      for (char& c : name)
        if (c == '.') c = '_';
      return name;
    });

// ---------------------------------------------------------------------------------------
// Timing and warm-up (spec §1.1).

TEST(Timing, OutputUsesOldParametersAndWarmupFreezesThem) {
  for (Form form : {Form::kSox, Form::kMotorSpace}) {
    Params p;
    p.form = form;
    p.num_sensors = 3;
    p.num_motors = 3;
    p.warmup_steps = 5;
    Homeokinesis hk(p);
    const MatrixXd C0 = hk.state().C;
    VectorXd y(3);
    std::mt19937_64 rng(1);
    for (int t = 0; t < 5; ++t) {
      const VectorXd x = RandomMatrix(3, 1, 0.5, rng);
      const StepInfo info = hk.Step(x, y);
      EXPECT_FALSE(info.learned) << FormName(form) << " t=" << t;
      EXPECT_TRUE(y.isApprox((C0 * x).array().tanh().matrix())) << FormName(form);
      // TLE is computed during warm-up too, once a transition exists.
      EXPECT_EQ(std::isfinite(info.tle), t >= 1) << FormName(form) << " t=" << t;
    }
    EXPECT_EQ(hk.state().C, C0) << FormName(form);
    const MatrixXd C_before = hk.state().C;
    const VectorXd x = RandomMatrix(3, 1, 0.5, rng);
    const StepInfo info = hk.Step(x, y);
    EXPECT_TRUE(info.learned) << FormName(form);
    // y of this call was computed before the update.
    EXPECT_TRUE(y.isApprox((C_before * x).array().tanh().matrix())) << FormName(form);
    EXPECT_NE(hk.state().C, C_before) << FormName(form);
  }
}

TEST(RunningMeans, ExactWindowMean) {
  RunningMean mean(4);
  for (double v : {1.0, 2.0, 3.0}) mean.Add(v);
  EXPECT_DOUBLE_EQ(mean.mean(), 2.0);
  for (double v : {4.0, 5.0, 6.0}) mean.Add(v);
  EXPECT_DOUBLE_EQ(mean.mean(), (3.0 + 4 + 5 + 6) / 4);
}

TEST(RunningMeans, WindowFromSeconds) {
  Params p;
  p.num_sensors = 2;
  p.num_motors = 2;
  EXPECT_EQ(p.RunningMeanSteps(), 1000);  // 10 s at 100 Hz
  p.running_mean_s = 2.0;
  p.control_dt = 0.02;
  Homeokinesis hk(p);
  EXPECT_EQ(hk.state().tle_mean.window(), 100);
}

// ---------------------------------------------------------------------------------------
// Non-finite input: skipped, counted, reset if configured.

TEST(NonFinite, SkippedCountedAndResetWhenConfigured) {
  for (Form form : {Form::kSox, Form::kMotorSpace}) {
    Params p;
    p.form = form;
    p.num_sensors = 6;
    p.num_motors = 3;
    p.warmup_steps = 0;
    p.reset_on_nonfinite = true;
    Homeokinesis hk(p);
    const MatrixXd C0 = hk.state().C;
    VectorXd y(3);
    std::mt19937_64 rng(5);
    for (int t = 0; t < 20; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
    ASSERT_NE(hk.state().C, C0);
    VectorXd bad = RandomMatrix(6, 1, 0.5, rng);
    bad[2] = std::numeric_limits<double>::quiet_NaN();
    const StepInfo info = hk.Step(bad, y);
    EXPECT_TRUE(info.skipped);
    EXPECT_FALSE(info.learned);
    EXPECT_EQ(hk.state().stats.nonfinite_input, 1u);
    EXPECT_EQ(hk.state().stats.resets, 1u);
    EXPECT_EQ(hk.state().C, C0) << FormName(form);
    EXPECT_EQ(hk.state().t, 0);
    EXPECT_TRUE(y.isZero());
    // It runs normally afterwards.
    for (int t = 0; t < 5; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
    EXPECT_TRUE(y.allFinite());
    EXPECT_TRUE(std::isfinite(hk.state().tle));
  }
}

TEST(NonFinite, HeldWithoutResetWhenNotConfigured) {
  for (Form form : {Form::kSox, Form::kMotorSpace}) {
    Params p;
    p.form = form;
    p.num_sensors = 6;
    p.num_motors = 3;
    p.warmup_steps = 0;
    p.reset_on_nonfinite = false;
    Homeokinesis hk(p);
    VectorXd y(3);
    std::mt19937_64 rng(6);
    for (int t = 0; t < 20; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
    const VectorXd y_prev = y;
    const MatrixXd C = hk.state().C;
    const auto t_before = hk.state().t;
    VectorXd bad = RandomMatrix(6, 1, 0.5, rng);
    bad[0] = std::numeric_limits<double>::infinity();
    EXPECT_TRUE(hk.Step(bad, y).skipped);
    EXPECT_EQ(y, y_prev);
    EXPECT_EQ(hk.state().C, C);
    EXPECT_EQ(hk.state().t, t_before);
    EXPECT_EQ(hk.state().stats.nonfinite_input, 1u);
    EXPECT_EQ(hk.state().stats.resets, 0u);
  }
}

// A singular L (C = 0 makes L = S, and S = 0 here) must not poison the state.
TEST(NonFinite, SingularLoopUsesFallbackAndStaysFinite) {
  Params p;
  p.num_sensors = 3;
  p.num_motors = 3;
  p.warmup_steps = 0;
  p.sox.init_feedback_strength = 0.0;
  p.sox.use_extended_model = false;
  Homeokinesis hk(p);
  hk.mutable_state().S.setZero();
  VectorXd y(3);
  std::mt19937_64 rng(8);
  for (int t = 0; t < 10; ++t) hk.Step(RandomMatrix(3, 1, 0.5, rng), y);
  EXPECT_GT(hk.state().stats.pinv_fallbacks, 0u);
  EXPECT_TRUE(hk.state().C.allFinite());
  EXPECT_TRUE(y.allFinite());
}

// ---------------------------------------------------------------------------------------
// Spec details.

TEST(Sox, FixedSWithoutExtendedModel) {
  Params p;
  p.num_sensors = 3;
  p.num_motors = 3;
  p.warmup_steps = 0;
  p.sox.use_extended_model = false;
  Homeokinesis hk(p);
  VectorXd y(3);
  std::mt19937_64 rng(9);
  for (int t = 0; t < 50; ++t) hk.Step(RandomMatrix(3, 1, 0.5, rng), y);
  EXPECT_TRUE(hk.state().S.isApprox(0.05 * MatrixXd::Identity(3, 3)));
  p.sox.use_extended_model = true;
  Homeokinesis hk2(p);
  for (int t = 0; t < 50; ++t) hk2.Step(RandomMatrix(3, 1, 0.5, rng), y);
  EXPECT_FALSE(hk2.state().S.isApprox(0.05 * MatrixXd::Identity(3, 3)));
}

TEST(Sox, ZeroEpsCKeepsControllerFixed) {
  Params p;
  p.num_sensors = 6;
  p.num_motors = 3;
  p.sox.eps_c = 0.0;
  Homeokinesis hk(p);
  const MatrixXd C0 = hk.state().C;
  VectorXd y(3);
  std::mt19937_64 rng(10);
  for (int t = 0; t < 100; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
  EXPECT_EQ(hk.state().C, C0);
  EXPECT_NE(hk.state().A, MatrixXd::Identity(6, 3));  // the model still learns
}

TEST(MotorSpace, LearningStepsFreezeEveryParameterAfterThem) {
  // The "learned C frozen" control: learning for 200 calls, then C, h and the model stay
  // exactly as learned while the TLE is still computed.
  Params p;
  p.form = Form::kMotorSpace;
  p.num_sensors = 6;
  p.num_motors = 3;
  p.learning_steps = 200;
  Homeokinesis hk(p);
  VectorXd y(3);
  std::mt19937_64 rng(11);
  for (int t = 0; t < 200; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
  const State learned = hk.state();
  EXPECT_NE(learned.C, MatrixXd::Identity(3, 6));  // it did learn
  for (int t = 0; t < 300; ++t) {
    const StepInfo info = hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
    EXPECT_FALSE(info.learned);
    EXPECT_TRUE(std::isfinite(info.tle));
  }
  EXPECT_EQ(hk.state().C, learned.C);
  EXPECT_EQ(hk.state().h, learned.h);
  EXPECT_EQ(hk.state().A, learned.A);
  EXPECT_EQ(hk.state().b, learned.b);
}

TEST(MotorSpace, HoldsKeepEveryParameterAndLearningResumesAfterThem) {
  // controller.hold: of every 150 calls, learn in the first 100 and hold for 50.
  Params p;
  p.form = Form::kMotorSpace;
  p.num_sensors = 6;
  p.num_motors = 3;
  p.hold_learn_steps = 100;
  p.hold_steps = 50;
  EXPECT_FALSE(p.Holding(100));
  EXPECT_TRUE(p.Holding(101));
  EXPECT_TRUE(p.Holding(150));
  EXPECT_FALSE(p.Holding(151));
  Homeokinesis hk(p);
  VectorXd y(3);
  std::mt19937_64 rng(12);
  for (int period = 0; period < 2; ++period) {
    for (int t = 0; t < 100; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
    const State before = hk.state();
    for (int t = 0; t < 50; ++t) EXPECT_FALSE(hk.Step(RandomMatrix(6, 1, 0.5, rng), y).learned);
    EXPECT_EQ(hk.state().C, before.C);
    EXPECT_EQ(hk.state().h, before.h);
    EXPECT_EQ(hk.state().A, before.A);
    hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
    EXPECT_NE(hk.state().C, before.C);  // learning again
    for (int t = 0; t < 99; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
    for (int t = 0; t < 50; ++t) hk.Step(RandomMatrix(6, 1, 0.5, rng), y);
  }
  p.hold_steps = -1;
  EXPECT_THROW(Homeokinesis{p}, std::invalid_argument);
}

TEST(MotorSpace, UpdatesAreClippedAtSquashSize) {
  Params p;
  p.form = Form::kMotorSpace;
  p.num_sensors = 3;
  p.num_motors = 3;
  p.warmup_steps = 0;
  p.motor.eps_c = 5.0;
  Homeokinesis hk(p);
  VectorXd y(3);
  std::mt19937_64 rng(11);
  MatrixXd C_prev = hk.state().C;
  VectorXd h_prev = hk.state().h;
  for (int t = 0; t < 30; ++t) {
    hk.Step(RandomMatrix(3, 1, 0.9, rng), y);
    EXPECT_LE((hk.state().C - C_prev).cwiseAbs().maxCoeff(), 0.01 + 1e-15);
    EXPECT_LE((hk.state().h - h_prev).cwiseAbs().maxCoeff(), 0.1 + 1e-15);
    C_prev = hk.state().C;
    h_prev = hk.state().h;
  }
  // ν is clipped at ±1, so E ≤ m.
  EXPECT_LE(hk.state().tle, 3.0);
}

TEST(MotorSpace, PainSkipsModelUpdate) {
  Params p;
  p.form = Form::kMotorSpace;
  p.num_sensors = 3;
  p.num_motors = 3;
  p.warmup_steps = 0;
  Homeokinesis hk(p);
  VectorXd y(3);
  for (int t = 0; t < 100; ++t) hk.Step(VectorXd::Constant(3, 0.01 * (t % 2)), y);
  EXPECT_EQ(hk.state().stats.pain_skips, 0u);
  const MatrixXd A = hk.state().A;
  hk.Step(VectorXd::Constant(3, 0.9), y);  // a surprise far above the running mean
  EXPECT_EQ(hk.state().stats.pain_skips, 1u);
  EXPECT_EQ(hk.state().A, A);
}

TEST(Determinism, SameSeedSameTrajectory) {
  for (Form form : {Form::kSox, Form::kMotorSpace}) {
    Params p;
    p.form = form;
    p.num_sensors = 6;
    p.num_motors = 3;
    p.seed = 123;
    Homeokinesis a(p), b(p);
    VectorXd ya(3), yb(3);
    std::mt19937_64 rng(12);
    for (int t = 0; t < 200; ++t) {
      const VectorXd x = RandomMatrix(6, 1, 0.5, rng);
      a.Step(x, ya);
      b.Step(x, yb);
    }
    EXPECT_EQ(ya, yb);
    EXPECT_EQ(a.state().C, b.state().C);
  }
}

}  // namespace
}  // namespace direx::controller
