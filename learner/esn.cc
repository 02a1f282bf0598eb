#include "learner/esn.h"

#include <Eigen/Eigenvalues>
#include <cassert>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "learner/kernels.h"

namespace direx::learner {
namespace {

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

double Draw(std::mt19937_64& rng, Distribution d, double scale) {
  if (d == Distribution::kNormal) return scale * std::normal_distribution<double>(0.0, 1.0)(rng);
  return std::uniform_real_distribution<double>(-scale, scale)(rng);
}

}  // namespace

void CheckFinite(const Eigen::Ref<const Eigen::MatrixXd>& m, const std::string& name) {
  if (!m.allFinite()) throw std::invalid_argument(name + " contains NaN or Inf");
}

void Validate(const EsnParams& p) {
  Require(p.reservoir_size > 0, "reservoir_size must be > 0");
  Require(p.input_size >= 0, "input_size must be >= 0");
  Require(p.output_size > 0, "output_size must be > 0");
  Require(std::isfinite(p.spectral_radius) && p.spectral_radius >= 0,
          "spectral_radius must be finite and >= 0");
  Require(p.leak_rate > 0 && p.leak_rate <= 1, "leak_rate must be in (0, 1]");
  Require(std::isfinite(p.input_scaling) && p.input_scaling >= 0,
          "input_scaling must be finite and >= 0");
  Require(std::isfinite(p.bias_scaling) && p.bias_scaling >= 0,
          "bias_scaling must be finite and >= 0");
  Require(p.density > 0 && p.density <= 1, "density must be in (0, 1]");
  Require(std::isfinite(p.ridge) && p.ridge >= 0, "ridge must be finite and >= 0");
  Require(p.washout >= 0, "washout must be >= 0");
}

int EsnModel::feature_size() const {
  return (params.readout_uses_bias ? 1 : 0) + (params.readout_uses_input ? params.input_size : 0) +
         params.reservoir_size;
}

double SpectralRadius(const Eigen::MatrixXd& W) {
  if (W.size() == 0) return 0.0;
  Eigen::EigenSolver<Eigen::MatrixXd> solver(W, /*computeEigenvectors=*/false);
  return solver.eigenvalues().cwiseAbs().maxCoeff();
}

EsnModel MakeReservoir(const EsnParams& params) {
  Validate(params);
  const int n = params.reservoir_size;
  const int k = params.input_size;
  EsnModel m;
  m.params = params;
  std::mt19937_64 rng(params.seed);

  // W: dense, or sparse with each entry present with probability `density`.
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(n, n);
  const bool dense = params.density >= 1.0;
  std::uniform_real_distribution<double> coin(0.0, 1.0);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (dense || coin(rng) < params.density)
        w(i, j) = Draw(rng, params.reservoir_distribution, 1.0);
  const double radius = SpectralRadius(w);
  if (radius > 0) w *= params.spectral_radius / radius;
  w = w.cast<float>().cast<double>();  // see MakeReservoir in esn.h
  if (dense) {
    m.W = std::move(w);
  } else {
    m.W_sparse = w.sparseView();
    m.W_sparse.makeCompressed();
  }
  PrepareKernels(m);

  m.W_in.resize(n, k);
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < n; ++i)
      m.W_in(i, j) = Draw(rng, params.input_distribution, params.input_scaling);
  m.b.resize(n);
  for (int i = 0; i < n; ++i) m.b(i) = Draw(rng, params.bias_distribution, params.bias_scaling);
  return m;
}

EsnParams UserEsnParams(bool closed_loop) {
  EsnParams p;
  p.readout_uses_input = !closed_loop;
  p.leak_rate = 0.3;
  p.spectral_radius = 0.9;
  p.input_scaling = 0.2;
  p.bias_scaling = 0.2;
  p.ridge = 1e-5;
  return p;
}

void ScaleInputsToSeries(EsnModel& model, const Eigen::Ref<const Eigen::MatrixXd>& series) {
  Require(series.rows() == model.W_in.cols(), "series must have input_size rows");
  Require(series.cols() >= 2, "series must have at least 2 samples to scale the inputs to");
  CheckFinite(series, "series");
  const Eigen::Index t_len = series.cols();
  for (Eigen::Index k = 0; k < series.rows(); ++k) {
    double sum = 0;
    for (Eigen::Index t = 0; t < t_len; ++t) sum += series(k, t);
    const double mean = sum / static_cast<double>(t_len);
    double squares = 0;
    for (Eigen::Index t = 0; t < t_len; ++t)
      squares += (series(k, t) - mean) * (series(k, t) - mean);
    const double sd = std::sqrt(squares / static_cast<double>(t_len));
    if (sd > 0) model.W_in.col(k) /= sd;
    model.b -= model.W_in.col(k) * mean;
  }
}

void PrepareKernels(EsnModel& model) {
  const bool float_dense =
      HasAvx2Fma() && model.W.size() > 0 && IsFloatExact(model.W.data(), model.W.size());
  model.W_float = float_dense ? Eigen::MatrixXf(model.W.cast<float>()) : Eigen::MatrixXf();
  const bool sparse = model.W_sparse.nonZeros() > 0;
  model.W_windowed = sparse && HasAvx512() ? WindowSparse(model.W_sparse) : WindowedSparse{};
  model.W_padded = sparse && !Matches(model.W_windowed, model.W_sparse) ? PadSparse(model.W_sparse)
                                                                        : PaddedSparse{};
}

namespace {

enum class Kernel { kDenseFloat, kDense, kSparseWindowed, kSparsePadded, kSparseCompressed };

Kernel ChooseKernel(const EsnModel& model) {
  if (!model.is_sparse())
    return model.W_float.rows() == model.W.rows() && model.W_float.cols() == model.W.cols()
               ? Kernel::kDenseFloat
               : Kernel::kDense;
  if (Matches(model.W_windowed, model.W_sparse)) return Kernel::kSparseWindowed;
  if (Matches(model.W_padded, model.W_sparse)) return Kernel::kSparsePadded;
  return Kernel::kSparseCompressed;
}

}  // namespace

const char* RecurrentKernel(const EsnModel& model) {
  switch (ChooseKernel(model)) {
    case Kernel::kDenseFloat:
      return "dense-float";
    case Kernel::kDense:
      return "dense";
    case Kernel::kSparseWindowed:
      return "sparse-windowed";
    case Kernel::kSparsePadded:
      return "sparse-padded";
    case Kernel::kSparseCompressed:
      break;
  }
  return "sparse-compressed";
}

void RecurrentMatVec(const EsnModel& model, const Eigen::Ref<const Eigen::VectorXd>& x,
                     Eigen::Ref<Eigen::VectorXd> y) {
  switch (ChooseKernel(model)) {
    case Kernel::kDenseFloat:
      DenseMatVec(model.W_float, x, y);
      return;
    case Kernel::kDense:
      DenseMatVec(model.W, x, y);
      return;
    case Kernel::kSparseWindowed:
      SparseMatVec(model.W_windowed, x.data(), y.data());
      return;
    case Kernel::kSparsePadded:
      SparseMatVec(model.W_padded, x.data(), y.data());
      return;
    case Kernel::kSparseCompressed:
      SparseMatVec(model.W_sparse, x, y);
      return;
  }
}

EsnState MakeState(const EsnModel& model) {
  EsnState s;
  const int n = model.params.reservoir_size;
  s.x = Eigen::VectorXd::Zero(n);
  s.u = Eigen::VectorXd::Zero(model.params.input_size);
  s.y = Eigen::VectorXd::Zero(model.params.output_size);
  s.pre = Eigen::VectorXd::Zero(n);
  s.feature = Eigen::VectorXd::Zero(model.feature_size());
  return s;
}

void Step(const EsnModel& model, EsnState& state, const Eigen::Ref<const Eigen::VectorXd>& u) {
  assert(u.size() == model.params.input_size);
  state.u = u;
  RecurrentMatVec(model, state.x, state.pre);
  const double a = model.params.leak_rate;
  if (HasAvx512()) {
    avx512::LeakyTanhUpdate(static_cast<long>(state.x.size()), static_cast<long>(state.u.size()),
                            model.W_in.data(), state.u.data(), model.b.data(), a, state.pre.data(),
                            state.x.data());
    return;
  }
  if (HasAvx2Fma()) {
    avx2::LeakyTanhUpdate(static_cast<long>(state.x.size()), static_cast<long>(state.u.size()),
                          model.W_in.data(), state.u.data(), model.b.data(), a, state.pre.data(),
                          state.x.data());
    return;
  }
  state.pre.noalias() += model.W_in * state.u;
  state.pre += model.b;
  if (a == 1.0) {
    state.x = FastTanh(state.pre.array());
  } else {
    state.x = (1.0 - a) * state.x.array() + a * FastTanh(state.pre.array());
  }
}

void Readout(const EsnModel& model, EsnState& state) {
  assert(model.is_trained());
  int at = 0;
  if (model.params.readout_uses_bias) state.feature(at++) = 1.0;
  if (model.params.readout_uses_input) {
    state.feature.segment(at, state.u.size()) = state.u;
    at += static_cast<int>(state.u.size());
  }
  state.feature.tail(state.x.size()) = state.x;
  DenseMatVec(model.W_out, state.feature, state.y);
}

void GenerativeStep(const EsnModel& model, EsnState& state) {
  assert(model.params.input_size == model.params.output_size);
  // state.u is overwritten by Step; y is a separate buffer, so no aliasing.
  Step(model, state, state.y);
  Readout(model, state);
}

void Generate(const EsnModel& model, EsnState& state, Eigen::Ref<Eigen::MatrixXd> out) {
  assert(out.rows() == model.params.output_size);
  for (Eigen::Index t = 0; t < out.cols(); ++t) {
    GenerativeStep(model, state);
    out.col(t) = state.y;
  }
}

Eigen::MatrixXd CollectFeatures(const EsnModel& model, EsnState& state,
                                const Eigen::Ref<const Eigen::MatrixXd>& inputs) {
  const int f = model.feature_size();
  const int n = model.params.reservoir_size;
  Eigen::MatrixXd features(f, inputs.cols());
  for (Eigen::Index t = 0; t < inputs.cols(); ++t) {
    Step(model, state, inputs.col(t));
    int at = 0;
    if (model.params.readout_uses_bias) features(at++, t) = 1.0;
    if (model.params.readout_uses_input) {
      features.block(at, t, inputs.rows(), 1) = inputs.col(t);
      at += static_cast<int>(inputs.rows());
    }
    features.block(at, t, n, 1) = state.x;
  }
  return features;
}

Eigen::MatrixXd RidgeSolve(const Eigen::Ref<const Eigen::MatrixXd>& features,
                           const Eigen::Ref<const Eigen::MatrixXd>& targets, double ridge,
                           bool unregularised_first) {
  Require(features.cols() == targets.cols(), "targets must have as many columns as features");
  Require(features.cols() > 0, "training data must not be empty");
  if (HasAvx2Fma()) {
    // The AVX2 solve reads plain column-major arrays.
    if (features.outerStride() != features.rows() || targets.outerStride() != targets.rows())
      return RidgeSolve(Eigen::MatrixXd(features), Eigen::MatrixXd(targets), ridge,
                        unregularised_first);
    Eigen::MatrixXd w_out(targets.rows(), features.rows());
    if (!avx2::RidgeSolve(features.data(), static_cast<long>(features.rows()),
                          static_cast<long>(features.cols()), targets.data(),
                          static_cast<long>(targets.rows()), ridge, unregularised_first,
                          w_out.data()))
      throw std::runtime_error("ridge: LDLT factorisation failed");
    return w_out;
  }
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(features.rows(), features.rows());
  gram.selfadjointView<Eigen::Lower>().rankUpdate(features);
  gram.diagonal().array() += ridge;
  if (unregularised_first) gram(0, 0) -= ridge;
  const Eigen::MatrixXd rhs = features * targets.transpose();
  Eigen::LDLT<Eigen::MatrixXd, Eigen::Lower> ldlt(gram);
  if (ldlt.info() != Eigen::Success) throw std::runtime_error("ridge: LDLT factorisation failed");
  return ldlt.solve(rhs).transpose();
}

void FitReadout(EsnModel& model, const Eigen::Ref<const Eigen::MatrixXd>& inputs,
                const Eigen::Ref<const Eigen::MatrixXd>& targets, EsnState* final_state) {
  const EsnParams& p = model.params;
  Require(inputs.rows() == p.input_size, "inputs must have input_size rows");
  Require(targets.rows() == p.output_size, "targets must have output_size rows");
  Require(inputs.cols() == targets.cols(), "inputs and targets must have the same length");
  Require(inputs.cols() > p.washout, "inputs must be longer than washout");
  CheckFinite(inputs, "inputs");
  CheckFinite(targets, "targets");
  EsnState state = MakeState(model);
  const Eigen::MatrixXd all = CollectFeatures(model, state, inputs);
  const Eigen::Index used = inputs.cols() - p.washout;
  // The old readout (if any) is replaced, never read: features do not use it.
  model.W_out =
      RidgeSolve(all.rightCols(used), targets.rightCols(used), p.ridge, p.readout_uses_bias);
  if (final_state) {
    Readout(model, state);
    *final_state = std::move(state);
  }
}

void FitPredictor(EsnModel& model, const Eigen::Ref<const Eigen::MatrixXd>& series,
                  EsnState* final_state) {
  Require(series.cols() >= 2, "series must have at least 2 samples");
  const Eigen::Index t = series.cols();
  FitReadout(model, series.leftCols(t - 1), series.rightCols(t - 1), final_state);
}

EsnModel Train(const EsnModel& untrained, const Eigen::Ref<const Eigen::MatrixXd>& inputs,
               const Eigen::Ref<const Eigen::MatrixXd>& targets, EsnState* final_state) {
  EsnModel trained = untrained;
  FitReadout(trained, inputs, targets, final_state);
  return trained;
}

EsnModel TrainPredictor(const EsnModel& untrained, const Eigen::Ref<const Eigen::MatrixXd>& series,
                        EsnState* final_state) {
  EsnModel trained = untrained;
  FitPredictor(trained, series, final_state);
  return trained;
}

}  // namespace direx::learner
