// Homeokinetic controller library (specs/homeokinesis.md §1). No DDS in here.
//
// Two forms share one interface, `Homeokinesis`:
//  * Form::kSox        — sensor-space homeokinesis as in LpzRobots' `Sox` (spec §1.2, §1.6).
//                        Model x_t ≈ A y_{t-1} + S x_{t-1} + b, shift v = L⁺ξ, TLE E = ‖v‖².
//  * Form::kMotorSpace — the motor-space form of the thesis (`InvertMotorNStep`, spec §1.3).
//                        Model x_t ≈ A y_{t-1} + B [+ S x_{t-1}] [+ S_D (ẋ, ẍ)],
//                        η = A⁺ξ, ν ≈ J⁻¹η, TLE E = ‖ν‖².
//
// MuJoCo style: `Params` is immutable after construction; everything that changes lives in
// `State`, which can be read, copied (checkpoint) and written back. `Step` never allocates
// on the heap once the controller is constructed.
//
// Timing follows LpzRobots (spec §1.1): a call first outputs y_t = g(C x_t + h) with the old
// parameters, then learns from the transition (x_{t-d}, y_{t-d}) -> x_t. The TLE and ‖ξ‖² are
// computed on every call once d earlier steps exist; parameters change only after warm-up.
#ifndef DIREX_SERVICES_CONTROLLER_HOMEOKINESIS_H_
#define DIREX_SERVICES_CONTROLLER_HOMEOKINESIS_H_

#include <Eigen/Dense>
#include <cstdint>
#include <limits>
#include <random>
#include <string>

namespace direx::controller {

enum class Form { kSox, kMotorSpace };

// Returns "sox" or "motor_space".
const char* FormName(Form form);

// Parameters of the sensor-space form (spec §1.2). Ranges are checked by Params::Validate().
struct SoxParams {
  // Controller learning rate per control step. Range [0, 5].
  double eps_c = 0.1;
  // Model learning rate per control step. Range [0, 5].
  double eps_a = 0.1;
  // Weight of the de-saturation (g'-derivative) term; 1 gives the exact gradient. Range [0, 5].
  double sense = 1.0;
  // κ: adds κ·v̄ to the controller input (pushes along recent surprise). Range [0, 1].
  double creativity = 0.0;
  // δ: cubic pull of A→I and C→c_nat·I, decay of S (×10) and b. Range [0, 0.01].
  double damping = 1e-5;
  // λ_ca: trains A on y + λ_ca·A⁺ξ. Spec default 0.01 with the extended model. Range [0, 0.1].
  double causeaware = 0.01;
  // λ_harm: extra term μxᵀ on C and μ on h. Range [0, 0.1]; leave at 0.
  double harmony = 0.0;
  // Use F = 0.1/(E + 0.001), i.e. descend (1/10)·ln E instead of E.
  bool logarithmic = false;
  // Learn S. When false, S stays fixed at 0.05·I and still enters ξ and L (LpzRobots quirk).
  bool use_extended_model = true;
  // Learning-rate multipliers of S, b and h. Range [0, 10].
  double factor_s = 1.0;
  double factor_b = 1.0;
  double factor_h = 1.0;
  // c_0: initial C = c_0·I (`initFeedbackStrength`). Range [-5, 5].
  double init_feedback_strength = 1.0;
  // Target of the damping pull of C (C_nat = c_nat·I). Range [-5, 5].
  double c_nat = 1.2;
  // Element-wise clip of the A, S, b updates (spec §1.4: 0.1). > 0; +inf disables.
  double clip_model = 0.1;
  // Element-wise clip of the C, h updates (spec §1.4: 0.05). > 0; +inf disables.
  double clip_controller = 0.05;
  // Rate of the running mean v̄ ← v̄ + rate·(v − v̄). Range (0, 1].
  double vbar_rate = 0.1;
};

// Parameters of the motor-space form (spec §1.3). Ranges are checked by Params::Validate().
struct MotorSpaceParams {
  // Controller learning rate ε_C. Range [0, 5].
  double eps_c = 0.1;
  // Model learning rate ε_A. Range [0, 5].
  double eps_a = 0.1;
  // c_init: initial C = c_init·I. Range [-5, 5].
  double c_init = 1.0;
  // Multiplier of the bias (B) learning rate (`factorB`). Range [0, 10].
  double factor_b = 0.2;
  // Element-wise clip of the C, A, B, S, S_D updates (`squashsize`). > 0; +inf disables.
  double squash_size = 0.01;
  // Element-wise clip of the H update. > 0; +inf disables.
  double clip_h = 0.1;
  // Clip of η before tanh. > 0; +inf disables.
  double clip_eta = 0.5;
  // Clip of the shift s = tanh η and of ν. > 0; +inf disables.
  double clip_nu = 1.0;
  // Clip of z inside g' (mean-value derivative). > 0; +inf disables.
  double clip_z = 3.0;
  // Evaluate g' at Z = clip(z) + clip(s) (mean-value theorem, as InvertMotorNStep) instead
  // of at z. Turn off for the exact-gradient check.
  bool mean_value_derivative = true;
  // Regularisation of (RRᵀ + λI)⁻¹. Range [0, 1].
  double r_regularisation = 1e-3;
  // Bits of the error factor: bit 0 (value 1) scales the controller update, bit 1 (value 2)
  // the model update. root_e gives F = 0.1/sqrt(E + 1e-6); loga_e gives F = 0.01/(E + 1e-6)
  // and wins where both are set. Range [0, 3].
  int root_e = 0;
  int loga_e = 0;
  // Half-width of the uniform noise added to the B update (`noiseB`). Range [0, 0.1].
  double noise_b = 0.001;
  // Model learning is skipped while ‖ξ‖² > pain_factor × its running mean. <= 0 disables.
  double pain_factor = 5.0;
  // Rate of that running mean of ‖ξ‖². Range (0, 1].
  double pain_rate = 0.001;
  // Learning-rate adaptation: ε_C is multiplied by (1 ± adapt_rate) each step so that
  // ‖ΔC‖₁/‖C‖₁ approaches nom_update. 0 disables. Range [0, 0.1].
  double adapt_rate = 0.0;
  double nom_update = 0.005;  // range (0, 1]
  // Learn a sensor term S·x_{t-1} in the model (`useS`).
  bool use_s = false;
  // Learn a derivative term S_D·(ẋ, ẍ) in the model (`useSD`; the thesis sets it).
  bool use_sd = false;
};

// All parameters of one controller. Immutable once a Homeokinesis is built from them, but for
// the learning rates (Homeokinesis::SetLearningRates).
struct Params {
  Form form = Form::kSox;
  // n: number of sensors the controller sees. Range [1, 1000].
  int num_sensors = 0;
  // m: number of motors. Range [1, 1000].
  int num_motors = 0;
  // Calls before parameters change. -1 selects the form's default (Sox 10, motor space 50).
  int warmup_steps = -1;
  // Calls (counted since construction: a reset does not restart it) after which the
  // parameters stop changing, so the learned C, h and the model are frozen and y = g(Cx + h)
  // with them from then on (the "learned C frozen" control). -1 = learn for ever.
  std::int64_t learning_steps = -1;
  // Holds (controller.hold, docs/primitives.md "Settled behaviours"): of every period of
  // hold_learn_steps + hold_steps calls, counted from the first, the parameters change in
  // the first hold_learn_steps only. hold_steps 0 = no holds. Each range [0, 1e12].
  std::int64_t hold_learn_steps = 0;
  std::int64_t hold_steps = 0;
  // Whether the call with 1-based index `step` falls in a hold.
  bool Holding(std::uint64_t step) const {
    if (hold_steps <= 0 || step == 0) return false;
    const auto period = static_cast<std::uint64_t>(hold_learn_steps + hold_steps);
    return (step - 1) % period >= static_cast<std::uint64_t>(hold_learn_steps);
  }
  // d: assumed motor→sensor delay in control steps. Range [1, 9].
  int s4delay = 1;
  // k: sensor smoothing (Sox: exponential average with 1/k; motor space: k-step moving
  // mean, as in LpzRobots). Range [1, 9]; 1 = none.
  int s4avg = 1;
  // Control period in seconds; only converts running_mean_s to steps. Range (0, 10].
  double control_dt = 0.01;
  // Window of the running means of E and ‖ξ‖², in seconds. Range (0, 3600].
  double running_mean_s = 10.0;
  // Reset the state to its initial values when a non-finite input arrives.
  bool reset_on_nonfinite = true;
  // Always-on ridge λ of the pseudo-inverses (spec §1.4). Range [0, 1]. 0 = plain inverse
  // first, as LpzRobots.
  double pinv_lambda = 0.0;
  // λ used only when the plain (or λ) inverse is not finite. Range (0, 1].
  double pinv_fallback_lambda = 1e-8;
  // Seed of the controller's own randomness (motor-space noise_b).
  std::uint64_t seed = 0;
  SoxParams sox;
  MotorSpaceParams motor;

  // Throws std::invalid_argument whose message names the offending parameter.
  void Validate() const;
  int EffectiveWarmup() const;
  int RunningMeanSteps() const;
};

// Exact moving mean over a fixed window, preallocated.
class RunningMean {
 public:
  explicit RunningMean(int window = 1);
  void Add(double value);
  void Clear();
  double mean() const { return count_ == 0 ? 0.0 : sum_ / count_; }
  int window() const { return static_cast<int>(buffer_.size()); }

 private:
  Eigen::VectorXd buffer_;
  int next_ = 0;
  int count_ = 0;
  double sum_ = 0.0;
};

// Counts of exceptional events since construction (never reset by Reset()): plain
// counts in the state, kept without locks or allocation; the controller component
// reports them (services/runtime/counters.h holds the service's named counters).
struct HomeokinesisStats {
  std::uint64_t steps = 0;               // calls of Step
  std::uint64_t nonfinite_input = 0;     // steps skipped because x was NaN/Inf
  std::uint64_t nonfinite_internal = 0;  // learning skipped because v/ν/ΔC was not finite
  std::uint64_t resets = 0;              // state resets (configured or forced)
  std::uint64_t pinv_fallbacks = 0;      // pseudo-inverse needed the fallback λ
  std::uint64_t pain_skips = 0;          // motor-space model updates skipped ("pain")
};

// Everything that changes while the controller runs.
struct State {
  // Controller y = tanh(C x + h): C is m×n, h is m.
  Eigen::MatrixXd C;
  Eigen::VectorXd h;
  // Model: A is n×m, b is n (B in motor space), S is n×n, S_D is n×2n (motor space only).
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  Eigen::MatrixXd S;
  Eigen::MatrixXd SD;
  // Sox: running mean of the shift v (enters the controller through creativity).
  Eigen::VectorXd vbar;
  // Current learning rate of C (changes only with motor-space adapt_rate).
  double eps_c = 0.0;
  // Smoothed-sensor and motor history, column (t mod H) holds step t.
  Eigen::MatrixXd x_history;
  Eigen::MatrixXd y_history;
  // Raw-sensor history for the motor-space moving mean; exponential average for Sox.
  Eigen::MatrixXd raw_history;
  Eigen::VectorXd x_smooth;
  // Accepted steps since the last reset.
  std::int64_t t = 0;
  // Diagnostics of the latest step (NaN until the first transition was seen).
  double tle = std::numeric_limits<double>::quiet_NaN();
  double xi_sq = std::numeric_limits<double>::quiet_NaN();
  RunningMean tle_mean;
  RunningMean xi_sq_mean;
  // Motor space: running mean of ‖ξ‖² for the pain criterion.
  double xi_sq_pain_mean = 0.0;
  HomeokinesisStats stats;
  std::mt19937_64 rng;
};

// What one call of Step did.
struct StepInfo {
  bool skipped = false;  // non-finite input: nothing was learned, y was held (or zeroed)
  bool learned = false;  // parameters were updated
  double tle = std::numeric_limits<double>::quiet_NaN();
  double xi_sq = std::numeric_limits<double>::quiet_NaN();
};

class Homeokinesis {
 public:
  // Validates `params` (throws std::invalid_argument naming the parameter) and sets the
  // initial state.
  explicit Homeokinesis(const Params& params);

  // One control call: reads sensors x (size n), writes motors y (size m) in (-1, 1).
  // Non-finite x: the step is skipped and counted; the state is reset if configured
  // (then y = 0), otherwise the previous y is held.
  StepInfo Step(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y);

  // One learning step on a given transition (x, y_ex) -> x_new, with the step index and the
  // history untouched. Exposed for tests (gradient check) and offline learning. Updates
  // the diagnostics; `apply` false computes E and ξ only.
  StepInfo Learn(const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Eigen::Ref<const Eigen::VectorXd>& y_ex,
                 const Eigen::Ref<const Eigen::VectorXd>& x_new, bool apply = true);

  // Back to the initial parameters and an empty history; its stats are kept.
  void Reset();

  // Runtime parameters (idl/parameter.proto): the learning rates of the controller (ε_C)
  // and of the model (ε_A) of the configured form, from the next Step on. The only
  // parameters that change after construction; a reset keeps them. Throws
  // std::invalid_argument naming the parameter when a rate is outside [0, 5] (or NaN), and
  // then changes nothing. The current ε_C is state().eps_c (motor space may adapt it).
  void SetLearningRates(double eps_c, double eps_a);
  double eps_a() const;

  const Params& params() const { return params_; }
  const State& state() const { return state_; }
  // For checkpoints and tests. Writing matrices of other sizes is a programmer error.
  State& mutable_state() { return state_; }

 private:
  void LearnSox(const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& y_ex,
                const Eigen::Ref<const Eigen::VectorXd>& x_new, bool apply, StepInfo* info);
  void LearnMotorSpace(const Eigen::Ref<const Eigen::VectorXd>& x,
                       const Eigen::Ref<const Eigen::VectorXd>& y_ex,
                       const Eigen::Ref<const Eigen::VectorXd>& x_new, bool apply, StepInfo* info);
  bool RecordErrors(double E, double xi_sq, StepInfo* info);
  void Smooth(const Eigen::Ref<const Eigen::VectorXd>& x_raw);
  int Column(std::int64_t step) const;
  bool StateFinite() const;

  // Pseudo-inverse with preallocated storage (spec §1.4).
  class PseudoInverse {
   public:
    PseudoInverse(int rows, int cols);
    // Writes M⁺ (cols×rows). Returns false if the fallback λ had to be used.
    bool Compute(const Eigen::Ref<const Eigen::MatrixXd>& M, double lambda, double fallback_lambda,
                 Eigen::MatrixXd* out);

   private:
    bool Solve(const Eigen::Ref<const Eigen::MatrixXd>& M, double lambda, Eigen::MatrixXd* out);
    Eigen::MatrixXd gram_;
    Eigen::MatrixXd identity_;
    Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
  };

  Params params_;  // changes only in SetLearningRates
  State state_;

  // Workspace, sized once.
  Eigen::VectorXd xi_, z_, y_, gp_, v_, chi_, mu_, er_, vhat_, yhat_, eta_, cv_, input_;
  Eigen::VectorXd s_, zeta_, nu_, rho_, anu_, tanh_z_, chi_m_;
  Eigen::VectorXd dx_, ddx_;
  Eigen::MatrixXd L_, Lp_, Ap_, R_, RRt_, dC_, dA_, dS_, dSD_, GC_;
  Eigen::VectorXd dh_, db_;
  PseudoInverse pinv_L_, pinv_A_;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_R_;
  Eigen::VectorXd y_last_;
};

}  // namespace direx::controller

#endif  // DIREX_SERVICES_CONTROLLER_HOMEOKINESIS_H_
