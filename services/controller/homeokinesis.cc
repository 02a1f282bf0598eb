// Implementation of specs/homeokinesis.md §1.2 (Sox form), §1.3 (motor-space form) and the
// safeguards of §1.4. Written from the spec; no LpzRobots code.
#include "services/controller/homeokinesis.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace direx::controller {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

[[noreturn]] void Fail(const std::string& name, double value, const std::string& what) {
  std::ostringstream out;
  out << "homeokinesis: parameter '" << name << "' = " << value << " " << what;
  throw std::invalid_argument(out.str());
}

void CheckRange(const std::string& name, double value, double lo, double hi) {
  if (!(value >= lo && value <= hi)) {
    std::ostringstream range;
    range << "is out of range [" << lo << ", " << hi << "]";
    Fail(name, value, range.str());
  }
}

// A clip bound must be positive; +inf switches clipping off.
void CheckClip(const std::string& name, double value) {
  if (!(value > 0.0)) Fail(name, value, "must be > 0 (+inf disables clipping)");
}

template <typename Derived>
void ClipInPlace(Eigen::MatrixBase<Derived>& m, double c) {
  if (c < kInf) m = m.cwiseMax(-c).cwiseMin(c);
}

}  // namespace

const char* FormName(Form form) { return form == Form::kSox ? "sox" : "motor_space"; }

// ---------------------------------------------------------------------------------------
// Params

void Params::Validate() const {
  if (form != Form::kSox && form != Form::kMotorSpace) {
    Fail("form", static_cast<double>(form), "is not a known form");
  }
  CheckRange("num_sensors", num_sensors, 1, 1000);
  CheckRange("num_motors", num_motors, 1, 1000);
  if (warmup_steps != -1) CheckRange("warmup_steps", warmup_steps, 0, 1e9);
  if (learning_steps != -1)
    CheckRange("learning_steps", static_cast<double>(learning_steps), 0, 1e15);
  CheckRange("hold_learn_steps", static_cast<double>(hold_learn_steps), 0, 1e12);
  CheckRange("hold_steps", static_cast<double>(hold_steps), 0, 1e12);
  CheckRange("s4delay", s4delay, 1, 9);
  CheckRange("s4avg", s4avg, 1, 9);
  CheckRange("control_dt", control_dt, 1e-6, 10);
  CheckRange("running_mean_s", running_mean_s, 1e-6, 3600);
  if (running_mean_s / control_dt > 1e7) {
    Fail("running_mean_s", running_mean_s, "gives more than 1e7 steps of window");
  }
  CheckRange("pinv_lambda", pinv_lambda, 0, 1);
  CheckRange("pinv_fallback_lambda", pinv_fallback_lambda, 1e-300, 1);
  if (form == Form::kSox) {
    CheckRange("sox.eps_c", sox.eps_c, 0, 5);
    CheckRange("sox.eps_a", sox.eps_a, 0, 5);
    CheckRange("sox.sense", sox.sense, 0, 5);
    CheckRange("sox.creativity", sox.creativity, 0, 1);
    CheckRange("sox.damping", sox.damping, 0, 0.01);
    CheckRange("sox.causeaware", sox.causeaware, 0, 0.1);
    CheckRange("sox.harmony", sox.harmony, 0, 0.1);
    CheckRange("sox.factor_s", sox.factor_s, 0, 10);
    CheckRange("sox.factor_b", sox.factor_b, 0, 10);
    CheckRange("sox.factor_h", sox.factor_h, 0, 10);
    CheckRange("sox.init_feedback_strength", sox.init_feedback_strength, -5, 5);
    CheckRange("sox.c_nat", sox.c_nat, -5, 5);
    CheckClip("sox.clip_model", sox.clip_model);
    CheckClip("sox.clip_controller", sox.clip_controller);
    CheckRange("sox.vbar_rate", sox.vbar_rate, 1e-12, 1);
  } else {
    CheckRange("motor.eps_c", motor.eps_c, 0, 5);
    CheckRange("motor.eps_a", motor.eps_a, 0, 5);
    CheckRange("motor.c_init", motor.c_init, -5, 5);
    CheckRange("motor.factor_b", motor.factor_b, 0, 10);
    CheckClip("motor.squash_size", motor.squash_size);
    CheckClip("motor.clip_h", motor.clip_h);
    CheckClip("motor.clip_eta", motor.clip_eta);
    CheckClip("motor.clip_nu", motor.clip_nu);
    CheckClip("motor.clip_z", motor.clip_z);
    CheckRange("motor.r_regularisation", motor.r_regularisation, 0, 1);
    CheckRange("motor.root_e", motor.root_e, 0, 3);
    CheckRange("motor.loga_e", motor.loga_e, 0, 3);
    CheckRange("motor.noise_b", motor.noise_b, 0, 0.1);
    if (std::isnan(motor.pain_factor)) Fail("motor.pain_factor", motor.pain_factor, "is NaN");
    CheckRange("motor.pain_rate", motor.pain_rate, 1e-12, 1);
    CheckRange("motor.adapt_rate", motor.adapt_rate, 0, 0.1);
    CheckRange("motor.nom_update", motor.nom_update, 1e-12, 1);
  }
}

int Params::EffectiveWarmup() const {
  if (warmup_steps >= 0) return warmup_steps;
  return form == Form::kSox ? 10 : 50;
}

int Params::RunningMeanSteps() const {
  return std::max(1, static_cast<int>(std::lround(running_mean_s / control_dt)));
}

// ---------------------------------------------------------------------------------------
// RunningMean

RunningMean::RunningMean(int window) : buffer_(Eigen::VectorXd::Zero(std::max(1, window))) {}

void RunningMean::Add(double value) {
  const int n = static_cast<int>(buffer_.size());
  if (count_ == n) sum_ -= buffer_[next_];
  buffer_[next_] = value;
  sum_ += value;
  if (count_ < n) ++count_;
  next_ = (next_ + 1) % n;
  // Recompute once per window so that rounding errors of the running sum do not pile up.
  if (next_ == 0) sum_ = buffer_.head(count_).sum();
}

void RunningMean::Clear() {
  buffer_.setZero();
  next_ = 0;
  count_ = 0;
  sum_ = 0.0;
}

// ---------------------------------------------------------------------------------------
// PseudoInverse: (MᵀM + λI)⁻¹Mᵀ for tall M, Mᵀ(MMᵀ + λI)⁻¹ for wide M, the plain inverse
// for square M with λ = 0. Falls back to the fallback λ only if the result is not finite.

Homeokinesis::PseudoInverse::PseudoInverse(int rows, int cols)
    : gram_(std::min(rows, cols), std::min(rows, cols)),
      identity_(Eigen::MatrixXd::Identity(rows, rows)),
      lu_(std::min(rows, cols)) {}

bool Homeokinesis::PseudoInverse::Solve(const Eigen::Ref<const Eigen::MatrixXd>& M, double lambda,
                                        Eigen::MatrixXd* out) {
  if (M.rows() == M.cols() && lambda == 0.0) {
    // Solving against a stored identity avoids the temporary that lu_.inverse() allocates.
    lu_.compute(M);
    out->noalias() = lu_.solve(identity_);
  } else if (M.rows() >= M.cols()) {
    gram_.noalias() = M.transpose() * M;
    gram_.diagonal().array() += lambda;
    lu_.compute(gram_);
    out->noalias() = lu_.solve(M.transpose());
  } else {
    gram_.noalias() = M * M.transpose();
    gram_.diagonal().array() += lambda;
    lu_.compute(gram_);
    // Mᵀ G⁻¹ = (G⁻ᵀ M)ᵀ and G is symmetric.
    out->transpose().noalias() = lu_.solve(M);
  }
  return out->allFinite();
}

bool Homeokinesis::PseudoInverse::Compute(const Eigen::Ref<const Eigen::MatrixXd>& M, double lambda,
                                          double fallback_lambda, Eigen::MatrixXd* out) {
  if (Solve(M, lambda, out)) return true;
  Solve(M, std::max(lambda, fallback_lambda), out);
  return false;
}

// ---------------------------------------------------------------------------------------
// Homeokinesis

namespace {
const Params& Validated(const Params& p) {
  p.Validate();
  return p;
}
}  // namespace

Homeokinesis::Homeokinesis(const Params& params)
    : params_(Validated(params)),
      pinv_L_(params.num_sensors, params.num_sensors),
      pinv_A_(params.num_sensors, params.num_motors),
      lu_R_(params.num_motors) {
  const int n = params_.num_sensors;
  const int m = params_.num_motors;
  const int history = params_.s4delay + 3;
  state_.C.resize(m, n);
  state_.h.resize(m);
  state_.A.resize(n, m);
  state_.b.resize(n);
  state_.S.resize(n, n);
  state_.SD.resize(n, 2 * n);
  state_.vbar.resize(n);
  state_.x_history.resize(n, history);
  state_.y_history.resize(m, history);
  state_.raw_history.resize(n, params_.s4avg);
  state_.x_smooth.resize(n);
  state_.tle_mean = RunningMean(params_.RunningMeanSteps());
  state_.xi_sq_mean = RunningMean(params_.RunningMeanSteps());
  state_.rng.seed(params_.seed);

  for (Eigen::VectorXd* v : {&xi_, &v_, &chi_, &vhat_, &cv_, &input_, &anu_, &dx_, &ddx_, &db_}) {
    v->setZero(n);
  }
  for (Eigen::VectorXd* v : {&z_, &y_, &gp_, &mu_, &er_, &yhat_, &eta_, &s_, &zeta_, &nu_, &rho_,
                             &tanh_z_, &chi_m_, &dh_, &y_last_}) {
    v->setZero(m);
  }
  L_.setZero(n, n);
  Lp_.setZero(n, n);
  Ap_.setZero(m, n);
  R_.setZero(m, m);
  RRt_.setZero(m, m);
  dC_.setZero(m, n);
  dA_.setZero(n, m);
  dS_.setZero(n, n);
  dSD_.setZero(n, 2 * n);
  GC_.setZero(m, n);
  Reset();
  state_.stats.resets = 0;
}

void Homeokinesis::SetLearningRates(double eps_c, double eps_a) {
  const bool sox = params_.form == Form::kSox;
  CheckRange(sox ? "sox.eps_c" : "motor.eps_c", eps_c, 0, 5);
  CheckRange(sox ? "sox.eps_a" : "motor.eps_a", eps_a, 0, 5);
  double& c = sox ? params_.sox.eps_c : params_.motor.eps_c;
  double& a = sox ? params_.sox.eps_a : params_.motor.eps_a;
  c = eps_c;
  a = eps_a;
  state_.eps_c = eps_c;
}

double Homeokinesis::eps_a() const {
  return params_.form == Form::kSox ? params_.sox.eps_a : params_.motor.eps_a;
}

void Homeokinesis::Reset() {
  const int n = params_.num_sensors;
  const int m = params_.num_motors;
  const bool sox = params_.form == Form::kSox;
  const double c0 = sox ? params_.sox.init_feedback_strength : params_.motor.c_init;
  state_.C.setIdentity();
  state_.C *= c0;
  state_.h.setZero();
  state_.A.setIdentity();
  state_.b.setZero();
  // Sox starts S at 0.05·I (and keeps it there without the extended model); the motor-space
  // model has no S unless use_s is set, and then starts it at 0.
  state_.S.setIdentity();
  state_.S *= sox ? 0.05 : 0.0;
  state_.SD.setZero();
  state_.vbar.setZero();
  state_.eps_c = sox ? params_.sox.eps_c : params_.motor.eps_c;
  state_.x_history.setZero();
  state_.y_history.setZero();
  state_.raw_history.setZero();
  state_.x_smooth.setZero();
  state_.t = 0;
  state_.tle = std::numeric_limits<double>::quiet_NaN();
  state_.xi_sq = std::numeric_limits<double>::quiet_NaN();
  state_.tle_mean.Clear();
  state_.xi_sq_mean.Clear();
  state_.xi_sq_pain_mean = 0.0;
  y_last_.setZero(m);
  (void)n;
  ++state_.stats.resets;
}

int Homeokinesis::Column(std::int64_t step) const {
  const auto h = static_cast<std::int64_t>(state_.x_history.cols());
  return static_cast<int>(((step % h) + h) % h);
}

bool Homeokinesis::StateFinite() const {
  return state_.C.allFinite() && state_.h.allFinite() && state_.A.allFinite() &&
         state_.b.allFinite() && state_.S.allFinite() && state_.SD.allFinite() &&
         state_.vbar.allFinite() && std::isfinite(state_.eps_c);
}

void Homeokinesis::Smooth(const Eigen::Ref<const Eigen::VectorXd>& x_raw) {
  const int k = params_.s4avg;
  if (k == 1) {
    state_.x_smooth = x_raw;
  } else if (params_.form == Form::kSox) {
    // Exponential average x̄ ← x̄ + (x − x̄)/k, started at the first sample.
    if (state_.t == 0) {
      state_.x_smooth = x_raw;
    } else {
      state_.x_smooth += (x_raw - state_.x_smooth) / k;
    }
  } else {
    // k-step moving mean over the samples seen so far.
    state_.raw_history.col(static_cast<int>(state_.t % k)) = x_raw;
    const int filled = static_cast<int>(std::min<std::int64_t>(state_.t + 1, k));
    state_.x_smooth = state_.raw_history.leftCols(filled).rowwise().sum() / filled;
  }
}

StepInfo Homeokinesis::Step(const Eigen::Ref<const Eigen::VectorXd>& x,
                            Eigen::Ref<Eigen::VectorXd> y) {
  assert(x.size() == params_.num_sensors);
  assert(y.size() == params_.num_motors);
  StepInfo info;
  ++state_.stats.steps;

  // Non-finite sensors: skip, count, and reset if configured (spec DESIGN "numerical trouble").
  if (!x.allFinite()) {
    ++state_.stats.nonfinite_input;
    if (params_.reset_on_nonfinite) Reset();
    y = y_last_;
    info.skipped = true;
    return info;
  }

  Smooth(x);
  const std::int64_t t = state_.t;
  const int col = Column(t);
  state_.x_history.col(col) = state_.x_smooth;

  // Output first, with the old parameters.
  if (params_.form == Form::kSox) {
    input_ = state_.x_smooth + params_.sox.creativity * state_.vbar;
    y_last_.noalias() = state_.C * input_;
  } else {
    y_last_.noalias() = state_.C * state_.x_smooth;
  }
  y_last_ += state_.h;
  y_last_ = y_last_.array().tanh().matrix();
  y = y_last_;
  state_.y_history.col(col) = y_last_;

  // Then learn from (x_{t-d}, y_{t-d}) -> x_t.
  const int d = params_.s4delay;
  if (t >= d) {
    const int prev = Column(t - d);
    const bool apply = t >= params_.EffectiveWarmup() &&
                       (params_.learning_steps < 0 ||
                        state_.stats.steps <= static_cast<std::uint64_t>(params_.learning_steps)) &&
                       !params_.Holding(state_.stats.steps);
    if (params_.form == Form::kSox) {
      LearnSox(state_.x_history.col(prev), state_.y_history.col(prev), state_.x_smooth, apply,
               &info);
    } else {
      // Derivatives at t-d for S_D, zero while the history is too short.
      if (t >= d + 2) {
        const auto x0 = state_.x_history.col(prev);
        const auto x1 = state_.x_history.col(Column(t - d - 1));
        const auto x2 = state_.x_history.col(Column(t - d - 2));
        dx_ = x0 - x1;
        ddx_ = x0 - 2.0 * x1 + x2;
      } else {
        dx_.setZero();
        ddx_.setZero();
      }
      LearnMotorSpace(state_.x_history.col(prev), state_.y_history.col(prev), state_.x_smooth,
                      apply, &info);
    }
  }
  ++state_.t;
  return info;
}

StepInfo Homeokinesis::Learn(const Eigen::Ref<const Eigen::VectorXd>& x,
                             const Eigen::Ref<const Eigen::VectorXd>& y_ex,
                             const Eigen::Ref<const Eigen::VectorXd>& x_new, bool apply) {
  assert(x.size() == params_.num_sensors && x_new.size() == params_.num_sensors);
  assert(y_ex.size() == params_.num_motors);
  StepInfo info;
  if (params_.form == Form::kSox) {
    LearnSox(x, y_ex, x_new, apply, &info);
  } else {
    dx_.setZero();
    ddx_.setZero();
    LearnMotorSpace(x, y_ex, x_new, apply, &info);
  }
  return info;
}

// Spec §1.2 steps 1–10 and §1.6.
// Records the TLE E and |xi|^2 of this step in `info` and the state (with
// their running means). False if either is not finite: nothing is learned.
bool Homeokinesis::RecordErrors(double E, double xi_sq, StepInfo* info) {
  State& s = state_;
  info->tle = E;
  info->xi_sq = xi_sq;
  if (!std::isfinite(E) || !std::isfinite(xi_sq)) {
    ++s.stats.nonfinite_internal;
    return false;
  }
  s.tle = E;
  s.xi_sq = xi_sq;
  s.tle_mean.Add(E);
  s.xi_sq_mean.Add(xi_sq);
  return true;
}

void Homeokinesis::LearnSox(const Eigen::Ref<const Eigen::VectorXd>& x,
                            const Eigen::Ref<const Eigen::VectorXd>& y_ex,
                            const Eigen::Ref<const Eigen::VectorXd>& x_new, bool apply,
                            StepInfo* info) {
  const SoxParams& p = params_.sox;
  State& s = state_;
  const int n = params_.num_sensors;
  const int m = params_.num_motors;

  // 1. Prediction error ξ = x_new − (A y_ex + b + S x).
  xi_ = x_new - s.b;
  xi_.noalias() -= s.A * y_ex;
  xi_.noalias() -= s.S * x;
  // 2. Operating point without creativity.
  z_.noalias() = s.C * x;
  z_ += s.h;
  y_ = z_.array().tanh().matrix();
  gp_ = (1.0 - y_.array().square()).matrix();
  // 3. L = A G' C + S.
  GC_.noalias() = gp_.asDiagonal() * s.C;
  L_.noalias() = s.A * GC_;
  L_ += s.S;
  // 5. Shift v = L⁺ξ and TLE E = ‖v‖².
  if (!pinv_L_.Compute(L_, params_.pinv_lambda, params_.pinv_fallback_lambda, &Lp_)) {
    ++s.stats.pinv_fallbacks;
  }
  v_.noalias() = Lp_ * xi_;
  const double E = v_.squaredNorm();
  const double xi_sq = xi_.squaredNorm();
  if (!RecordErrors(E, xi_sq, info) || !apply) return;

  // 6. χ = (L⁺)ᵀ v, μ = G' Aᵀ χ, ε_rel = 2·sense·(μ ⊙ C v).
  chi_.noalias() = Lp_.transpose() * v_;
  mu_.noalias() = s.A.transpose() * chi_;
  mu_.array() *= gp_.array();
  er_.noalias() = s.C * v_;
  er_.array() *= 2.0 * p.sense * mu_.array();
  // 7. v̂ and the mean shift.
  vhat_ = v_ + p.harmony * x;
  s.vbar += p.vbar_rate * (v_ - s.vbar);
  // 8. Error factor.
  const double F = p.logarithmic ? 0.1 / (E + 0.001) : 1.0;

  // 9. Model: A, damping of A, S, b (in this order).
  if (p.eps_a > 0.0) {
    yhat_ = y_;
    if (p.causeaware > 0.0) {
      if (!pinv_A_.Compute(s.A, params_.pinv_lambda, params_.pinv_fallback_lambda, &Ap_)) {
        ++s.stats.pinv_fallbacks;
      }
      // η = A⁺ξ, reusing mu-sized scratch dh_.
      dh_.noalias() = Ap_ * xi_;
      yhat_ += p.causeaware * dh_;
    }
    dA_.noalias() = (p.eps_a * xi_) * yhat_.transpose();
    ClipInPlace(dA_, p.clip_model);
    s.A += dA_;
    if (p.damping > 0.0) {
      dA_ = (p.damping * (Eigen::MatrixXd::Identity(n, m) - s.A).array().cube()).matrix();
      ClipInPlace(dA_, p.clip_model);
      s.A += dA_;
    }
    if (p.use_extended_model) {
      dS_.noalias() = (p.eps_a * p.factor_s * xi_) * x.transpose();
      dS_ -= (10.0 * p.damping) * s.S;
      ClipInPlace(dS_, p.clip_model);
      s.S += dS_;
    }
    db_ = p.eps_a * p.factor_b * xi_ - p.damping * s.b;
    ClipInPlace(db_, p.clip_model);
    s.b += db_;
  }

  // 10. Controller: C (gradient step on E), damping of C, h.
  if (s.eps_c > 0.0) {
    const double rate = F * s.eps_c;
    // er ⊙ y, kept in er_.
    er_.array() *= y_.array();
    dC_.noalias() = mu_ * vhat_.transpose();
    dC_.noalias() -= er_ * x.transpose();
    dC_ *= rate;
    ClipInPlace(dC_, p.clip_controller);
    dh_ = (rate * p.factor_h) * (p.harmony * mu_ - er_);
    ClipInPlace(dh_, p.clip_controller);
    if (!dC_.allFinite() || !dh_.allFinite()) {
      ++s.stats.nonfinite_internal;
      return;
    }
    s.C += dC_;
    if (p.damping > 0.0) {
      dC_ = (p.damping * (p.c_nat * Eigen::MatrixXd::Identity(m, n) - s.C).array().cube()).matrix();
      ClipInPlace(dC_, p.clip_controller);
      s.C += dC_;
    }
    s.h += dh_;
  }
  info->learned = true;
  if (!StateFinite()) {
    ++s.stats.nonfinite_internal;
    Reset();
  }
}

// Spec §1.3, "Update as implemented in InvertMotorNStep", steps 1–11.
void Homeokinesis::LearnMotorSpace(const Eigen::Ref<const Eigen::VectorXd>& x,
                                   const Eigen::Ref<const Eigen::VectorXd>& y_ex,
                                   const Eigen::Ref<const Eigen::VectorXd>& x_new, bool apply,
                                   StepInfo* info) {
  const MotorSpaceParams& p = params_.motor;
  State& s = state_;
  const int n = params_.num_sensors;
  const int m = params_.num_motors;

  // 1. ξ = x_new − (A y + B [+ S x] [+ S_D (ẋ, ẍ)]).
  xi_ = x_new - s.b;
  xi_.noalias() -= s.A * y_ex;
  if (p.use_s) xi_.noalias() -= s.S * x;
  if (p.use_sd) {
    xi_.noalias() -= s.SD.leftCols(n) * dx_;
    xi_.noalias() -= s.SD.rightCols(n) * ddx_;
  }
  // 2. η = clip(A⁺ξ), 3. s = clip(tanh η).
  if (!pinv_A_.Compute(s.A, params_.pinv_lambda, params_.pinv_fallback_lambda, &Ap_)) {
    ++s.stats.pinv_fallbacks;
  }
  eta_.noalias() = Ap_ * xi_;
  ClipInPlace(eta_, p.clip_eta);
  s_ = eta_.array().tanh().matrix();
  ClipInPlace(s_, p.clip_nu);
  // 4. z = C x + H; 5. derivatives at Z (mean value) or z.
  z_.noalias() = s.C * x;
  z_ += s.h;
  if (p.mean_value_derivative) {
    tanh_z_ = z_;
    ClipInPlace(tanh_z_, p.clip_z);
    tanh_z_ += s_;
  } else {
    tanh_z_ = z_;
  }
  tanh_z_ = tanh_z_.array().tanh().matrix();
  gp_ = (1.0 - tanh_z_.array().square()).matrix();
  // 6. ζ = s ⊘ g', R = C A.
  zeta_ = (s_.array() / gp_.array()).matrix();
  R_.noalias() = s.C * s.A;
  // 7. χ = (R Rᵀ + λI)⁻¹ ζ, ν = clip(Rᵀ χ), E = ‖ν‖².
  RRt_.noalias() = R_ * R_.transpose();
  RRt_.diagonal().array() += p.r_regularisation + params_.pinv_lambda;
  lu_R_.compute(RRt_);
  chi_m_.noalias() = lu_R_.solve(zeta_);
  if (!chi_m_.allFinite()) {
    ++s.stats.pinv_fallbacks;
    RRt_.diagonal().array() += params_.pinv_fallback_lambda;
    lu_R_.compute(RRt_);
    chi_m_.noalias() = lu_R_.solve(zeta_);
  }
  nu_.noalias() = R_.transpose() * chi_m_;
  ClipInPlace(nu_, p.clip_nu);
  const double E = nu_.squaredNorm();
  const double xi_sq = xi_.squaredNorm();
  if (!RecordErrors(E, xi_sq, info) || !apply) return;

  // 8. ρ = 2 tanh(Z) ⊙ χ ⊙ ζ.
  rho_ = (2.0 * tanh_z_.array() * chi_m_.array() * zeta_.array()).matrix();
  // Error factors for the controller (bit 0) and the model (bit 1).
  auto factor = [&p](int bit, double e) {
    if (p.loga_e & bit) return 0.01 / (e + 1e-6);
    if (p.root_e & bit) return 0.1 / std::sqrt(e + 1e-6);
    return 1.0;
  };
  const double F = factor(1, E);
  const double F_xi = factor(2, xi_sq);

  // 9–10. ΔC = ε_C F [χ (Aν)ᵀ − ρ xᵀ], ΔH = −ε_C F ρ, clipped.
  if (s.eps_c > 0.0) {
    anu_.noalias() = s.A * nu_;
    dC_.noalias() = chi_m_ * anu_.transpose();
    dC_.noalias() -= rho_ * x.transpose();
    dC_ *= s.eps_c * F;
    ClipInPlace(dC_, p.squash_size);
    dh_ = (-s.eps_c * F) * rho_;
    ClipInPlace(dh_, p.clip_h);
    if (!dC_.allFinite() || !dh_.allFinite()) {
      ++s.stats.nonfinite_internal;
      return;
    }
    s.C += dC_;
    s.h += dh_;
    // Optional adaptation of ε_C towards a nominal relative update size.
    if (p.adapt_rate > 0.0) {
      const double c_norm = s.C.cwiseAbs().sum();
      const double ratio = c_norm > 0.0 ? dC_.cwiseAbs().sum() / c_norm : 0.0;
      s.eps_c *= ratio < p.nom_update ? 1.0 + p.adapt_rate : 1.0 - p.adapt_rate;
      s.eps_c = std::clamp(s.eps_c, 1e-6, 5.0);
    }
  }

  // 11. Model, unless "pain": ‖ξ‖² above pain_factor × its running mean.
  const bool pain =
      p.pain_factor > 0.0 && s.xi_sq_pain_mean > 0.0 && xi_sq > p.pain_factor * s.xi_sq_pain_mean;
  if (s.xi_sq_pain_mean == 0.0) {
    s.xi_sq_pain_mean = xi_sq;
  } else {
    s.xi_sq_pain_mean += p.pain_rate * (xi_sq - s.xi_sq_pain_mean);
  }
  if (pain) {
    ++s.stats.pain_skips;
  } else if (p.eps_a > 0.0) {
    const double rate = p.eps_a * F_xi;
    dA_.noalias() = (rate * xi_) * y_ex.transpose();
    ClipInPlace(dA_, p.squash_size);
    s.A += dA_;
    std::uniform_real_distribution<double> noise(-1.0, 1.0);
    for (int i = 0; i < n; ++i) {
      db_[i] = p.factor_b * rate * xi_[i] + p.noise_b * noise(s.rng);
    }
    ClipInPlace(db_, p.squash_size);
    s.b += db_;
    if (p.use_s) {
      dS_.noalias() = (rate * xi_) * x.transpose();
      ClipInPlace(dS_, p.squash_size);
      s.S += dS_;
    }
    if (p.use_sd) {
      dSD_.leftCols(n).noalias() = (rate * xi_) * dx_.transpose();
      dSD_.rightCols(n).noalias() = (rate * xi_) * ddx_.transpose();
      ClipInPlace(dSD_, p.squash_size);
      s.SD += dSD_;
    }
  }
  (void)m;
  info->learned = true;
  if (!StateFinite()) {
    ++s.stats.nonfinite_internal;
    Reset();
  }
}

}  // namespace direx::controller
