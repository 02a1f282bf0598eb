// Echo-state network (ESN) with leaky-integrator units (Lukoševičius 2012,
// specs/conceptors.md §1).
//
// The network is split MuJoCo-style: `EsnModel` holds everything that is
// fixed after construction or training (parameters, W, W_in, b, W_out), and
// `EsnState` holds what changes per step (x, the last input, the output and
// preallocated scratch buffers). Step functions take both and never allocate.
//
//   x̃(n) = tanh(W_in u(n) + W x(n-1) + b)
//   x(n)  = (1 - a) x(n-1) + a x̃(n)
//   y(n)  = W_out f(n),  f(n) = [1; u(n); x(n)] (the 1 and u are optional)
#pragma once

#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <cstdint>
#include <string>

#include "learner/kernels.h"

namespace direx::learner {

/// How random weights are drawn: U(-s, s) or s * N(0, 1).
enum class Distribution { kUniform, kNormal };

/// The hyper-parameters of an ESN. Defaults are the thesis' final choice
/// (leak 0.8, spectral radius 0.96, N = 100, ridge 1e-4).
struct EsnParams {
  int reservoir_size = 100;
  int input_size = 1;
  int output_size = 1;
  double spectral_radius = 0.96;
  double leak_rate = 0.8;
  double input_scaling = 1.0;
  double bias_scaling = 0.0;
  /// Fraction of non-zero recurrent weights; 1 means dense.
  double density = 1.0;
  /// Ridge β on the raw X Xᵀ (not divided by the number of samples).
  double ridge = 1e-4;
  int washout = 100;
  std::uint64_t seed = 0;
  /// Readout on [1; u; x] when true, on [1; x] (or [x]) when false.
  bool readout_uses_input = false;
  /// Readout has an unregularised intercept.
  bool readout_uses_bias = true;
  Distribution reservoir_distribution = Distribution::kUniform;
  Distribution input_distribution = Distribution::kUniform;
  Distribution bias_distribution = Distribution::kUniform;
};

/// Throws std::invalid_argument naming the first bad field of `params`.
void Validate(const EsnParams& params);

using SparseMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// The fixed part of an ESN. Exactly one of `W` (dense) and `W_sparse` is
/// non-empty, as chosen by `params.density`.
///
/// The W_float, W_windowed and W_padded members are faster layouts of W or
/// W_sparse, derived by PrepareKernels (MakeReservoir and EsnFromProto call
/// it). Code that sets W or W_sparse itself should call PrepareKernels;
/// while a layout does not match its source's shape (and non-zero count),
/// steps use the next one down, and finally W or W_sparse itself.
struct EsnModel {
  EsnParams params;
  Eigen::MatrixXd W;      ///< Dense recurrent weights, N x N (or empty).
  SparseMatrix W_sparse;  ///< Sparse recurrent weights, N x N (or empty).
  /// W as floats, when all its values are floats (MakeReservoir's are) and
  /// the CPU has AVX2 + FMA: half the memory traffic, the same bits as W.
  Eigen::MatrixXf W_float;
  /// W_sparse for the AVX-512 kernel, when its values are floats and the
  /// CPU has AVX-512 (kernels.h). Its summation order differs from W_padded's.
  WindowedSparse W_windowed;
  /// W_sparse for the AVX2 kernel, when W_windowed is not used; the same bits
  /// as W_sparse's compressed-row kernel.
  PaddedSparse W_padded;
  Eigen::MatrixXd W_in;   ///< Input weights, N x K.
  Eigen::VectorXd b;      ///< Bias, N.
  Eigen::MatrixXd W_out;  ///< Readout, L x F; empty until trained.

  bool is_sparse() const { return W_sparse.nonZeros() > 0 || W.size() == 0; }
  int feature_size() const;
  bool is_trained() const { return W_out.size() > 0; }
};

/// The mutable part: state and preallocated buffers.
struct EsnState {
  Eigen::VectorXd x;        ///< Reservoir state, N.
  Eigen::VectorXd u;        ///< Last input, K.
  Eigen::VectorXd y;        ///< Last output, L.
  Eigen::VectorXd pre;      ///< Scratch: pre-activation, N.
  Eigen::VectorXd feature;  ///< Scratch: [1; u; x], F.
};

/// Builds a random reservoir from `params` (seeded by params.seed): W scaled
/// to the spectral radius, W_in and b scaled. The readout is left empty.
/// W's entries are rounded to float after scaling (a relative change of at
/// most 6e-8 per weight, and of the spectral radius), so that the kernels can
/// stream W at half the memory traffic with the same results.
EsnModel MakeReservoir(const EsnParams& params);

/// The parameters direx's entry points for users' own series start from
/// (`direx-esn esn --input`, the Python `direx.ESN`), measured on series
/// that none of them was tuned on (docs/results/learner.md, "Defaults for
/// your own series"). The EsnParams defaults stay the thesis' choice for the
/// library and its experiments; the robot trainer has its own
/// (services/trainer). The readout is on [1; x] for a predictor that will
/// run in closed loop (`closed_loop`): a readout on u would be a linear path
/// from each output to the next that no tanh bounds, and it diverged on
/// sharp waveforms; an input-to-target mapping has no such loop, and its
/// readout is on [1; u; x].
EsnParams UserEsnParams(bool closed_loop = true);

/// Scales the input weights of `model` to a series (K x T, K = input_size):
/// column k of W_in is divided by the standard deviation of row k, and the
/// bias is shifted by -W_in mean, so that W_in u + b sees the series as if
/// it were standardised (zero mean, unit variance) while the readout still
/// predicts it in its own units. The result is an ordinary model (W_in and b
/// hold the scaling), so it saves, loads and runs as any other. A constant
/// row keeps its weights. Means and deviations are plain sums in time order,
/// so the same samples give the same bits from any view of them.
void ScaleInputsToSeries(EsnModel& model, const Eigen::Ref<const Eigen::MatrixXd>& series);

/// Builds the derived, faster layouts of the model's recurrent weights
/// (W_float, W_windowed, W_padded; see EsnModel). Call after changing W or
/// W_sparse.
void PrepareKernels(EsnModel& model);

/// y = W* x with the model's recurrent weights, dense or sparse, through the
/// fastest current layout (see EsnModel). x and y must not alias. Does not
/// allocate.
void RecurrentMatVec(const EsnModel& model, const Eigen::Ref<const Eigen::VectorXd>& x,
                     Eigen::Ref<Eigen::VectorXd> y);

/// The kernel RecurrentMatVec uses for `model`: "dense-float", "dense",
/// "sparse-windowed", "sparse-padded" or "sparse-compressed".
const char* RecurrentKernel(const EsnModel& model);

/// A zero state with buffers sized for `model`.
EsnState MakeState(const EsnModel& model);

/// The spectral radius max|eig(W)| of a square matrix.
double SpectralRadius(const Eigen::MatrixXd& W);

/// Advances the reservoir one step with input u (teacher forced); does not
/// compute the output. Does not allocate.
void Step(const EsnModel& model, EsnState& state, const Eigen::Ref<const Eigen::VectorXd>& u);

/// Computes state.y = W_out f from the current state. Does not allocate.
void Readout(const EsnModel& model, EsnState& state);

/// One closed-loop step: the last output is fed back as input, then the new
/// output is read out. Requires input_size == output_size. Does not allocate.
void GenerativeStep(const EsnModel& model, EsnState& state);

/// Runs `steps` closed-loop steps from `state` and writes outputs as columns
/// of `out` (L x steps, must be preallocated). Does not allocate.
void Generate(const EsnModel& model, EsnState& state, Eigen::Ref<Eigen::MatrixXd> out);

/// Drives the reservoir with the columns of `inputs` (K x T) from `state`
/// and returns the feature vectors f(n) of every step (F x T).
Eigen::MatrixXd CollectFeatures(const EsnModel& model, EsnState& state,
                                const Eigen::Ref<const Eigen::MatrixXd>& inputs);

/// Ridge regression W_out = Y Fᵀ (F Fᵀ + β I')⁻¹ by an LDLT solve, where I'
/// leaves the intercept row (if `unregularised_first`) unpenalised. Blocks of
/// whole columns (e.g. rightCols) are read in place, without a copy.
Eigen::MatrixXd RidgeSolve(const Eigen::Ref<const Eigen::MatrixXd>& features,
                           const Eigen::Ref<const Eigen::MatrixXd>& targets, double ridge,
                           bool unregularised_first);

/// Teacher-forced training of the readout of `model` in place, on its own
/// reservoir: drives a zero state with `inputs` (K x T), discards the first
/// params.washout steps and sets W_out by ridge regression on `targets`
/// (L x T). W, W_in and b are not touched, so one reservoir (MakeReservoir)
/// can be fitted many times; each fit gives the bits Train would give from
/// the same reservoir. `final_state`, if given, receives the state after the
/// last input (ready for generation).
void FitReadout(EsnModel& model, const Eigen::Ref<const Eigen::MatrixXd>& inputs,
                const Eigen::Ref<const Eigen::MatrixXd>& targets, EsnState* final_state = nullptr);

/// FitReadout as a one-step-ahead predictor of a series (D x T), as
/// TrainPredictor.
void FitPredictor(EsnModel& model, const Eigen::Ref<const Eigen::MatrixXd>& series,
                  EsnState* final_state = nullptr);

/// Teacher-forced training: drives a zero state with `inputs` (K x T),
/// discards the first params.washout steps and fits W_out to `targets`
/// (L x T). Returns a trained copy of `untrained` (FitReadout without
/// touching the argument); `final_state`, if given, receives the
/// state after the last input (ready for generation).
EsnModel Train(const EsnModel& untrained, const Eigen::Ref<const Eigen::MatrixXd>& inputs,
               const Eigen::Ref<const Eigen::MatrixXd>& targets, EsnState* final_state = nullptr);

/// One-step-ahead predictor of a series (D x T): inputs s(0..T-2), targets
/// s(1..T-1). After it, `final_state` has consumed s(T-2) and its y
/// predicts s(T-1); call GenerativeStep with state.y = s(T-1) to continue.
EsnModel TrainPredictor(const EsnModel& untrained, const Eigen::Ref<const Eigen::MatrixXd>& series,
                        EsnState* final_state = nullptr);

/// Throws std::invalid_argument naming `name` if `m` holds NaN or Inf.
void CheckFinite(const Eigen::Ref<const Eigen::MatrixXd>& m, const std::string& name);

}  // namespace direx::learner
