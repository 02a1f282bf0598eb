#include "learner/conceptor.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "learner/kernels.h"
#include "learner/metrics.h"

namespace direx::learner {
namespace {

// Takes a C string so that a passing check allocates nothing (hot-path setters use it).
void Require(bool ok, const char* message) {
  if (!ok) throw std::invalid_argument(message);
}
void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

void RequireSquare(const Eigen::MatrixXd& m, const std::string& name) {
  if (!(m.rows() == m.cols() && m.rows() > 0))
    Require(false, name + " must be a non-empty square matrix");
  CheckFinite(m, name);
}

void RequireAperture(double aperture, const std::string& name) {
  if (!(std::isfinite(aperture) && aperture > 0)) Require(false, name + " must be finite and > 0");
}

// Eigen-decomposition of a symmetric matrix with eigenvalues clamped to [lo, hi].
struct Eig {
  Eigen::MatrixXd U;
  Eigen::VectorXd s;
};

Eig Decompose(const Eigen::MatrixXd& m, double lo, double hi) {
  const Eigen::MatrixXd sym = 0.5 * (m + m.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(sym);
  if (solver.info() != Eigen::Success)
    throw std::runtime_error("symmetric eigen-decomposition failed");
  return {solver.eigenvectors(), solver.eigenvalues().cwiseMax(lo).cwiseMin(hi)};
}

Eigen::MatrixXd Compose(const Eigen::MatrixXd& U, const Eigen::VectorXd& d) {
  Eigen::MatrixXd m = U * d.asDiagonal() * U.transpose();
  return 0.5 * (m + m.transpose());
}

Eigen::MatrixXd ConceptorFromEig(const Eig& r, double aperture) {
  const double inv2 = 1.0 / (aperture * aperture);
  return Compose(r.U, (r.s.array() / (r.s.array() + inv2)).matrix());
}

// Median of a small vector (copied, partially sorted).
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void RecurrentInput(const ConceptorNetwork& net, ConceptorState& state) {
  if (net.incremental()) {
    RecurrentMatVec(net.reservoir, state.x, state.pre);
    state.pre.noalias() += net.D * state.x;
  } else {
    DenseMatVec(net.W, state.x, state.pre);
  }
  state.pre += net.reservoir.b;
}

// z = (1 − a) x + a tanh(pre).
void Leak(const ConceptorNetwork& net, ConceptorState& state) {
  const double a = net.reservoir.params.leak_rate;
  if (a == 1.0) {
    state.z = FastTanh(state.pre.array());
  } else {
    state.z = (1.0 - a) * state.x.array() + a * FastTanh(state.pre.array());
  }
}

void FinishStep(const ConceptorNetwork& net, ConceptorState& state) {
  Leak(net, state);
  DenseMatVec(state.C, state.z, state.x);
  state.y.noalias() = net.W_out * state.x;
}

}  // namespace

Eigen::MatrixXd Correlation(const Eigen::MatrixXd& X) {
  Require(X.cols() > 0, "states must not be empty");
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(X.rows(), X.rows());
  R.selfadjointView<Eigen::Lower>().rankUpdate(X, 1.0 / static_cast<double>(X.cols()));
  return R.selfadjointView<Eigen::Lower>();
}

Eigen::VectorXd SymmetricEigenvalues(const Eigen::MatrixXd& m) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(0.5 * (m + m.transpose()),
                                                        Eigen::EigenvaluesOnly);
  return solver.eigenvalues();
}

Eigen::MatrixXd ConceptorFromCorrelation(const Eigen::MatrixXd& R, double aperture) {
  RequireSquare(R, "R");
  RequireAperture(aperture, "aperture");
  return ConceptorFromEig(Decompose(R, 0.0, std::numeric_limits<double>::infinity()), aperture);
}

Eigen::MatrixXd AdaptAperture(const Eigen::MatrixXd& C, double gamma) {
  RequireSquare(C, "C");
  RequireAperture(gamma, "gamma");
  const Eig e = Decompose(C, 0.0, 1.0);
  const double inv2 = 1.0 / (gamma * gamma);
  Eigen::VectorXd d(e.s.size());
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    const double c = e.s(i);
    d(i) = c / (c + inv2 * (1.0 - c));
  }
  return Compose(e.U, d);
}

Eigen::MatrixXd Not(const Eigen::MatrixXd& C) {
  RequireSquare(C, "C");
  return Eigen::MatrixXd::Identity(C.rows(), C.cols()) - C;
}

Eigen::MatrixXd And(const Eigen::MatrixXd& C, const Eigen::MatrixXd& B, double tolerance) {
  RequireSquare(C, "C");
  RequireSquare(B, "B");
  Require(C.rows() == B.rows(), "B must have the size of C");
  Require(tolerance >= 0 && tolerance < 1, "tolerance must be in [0, 1)");
  const Eigen::Index n = C.rows();
  const Eig ec = Decompose(C, 0.0, 1.0);
  const Eig eb = Decompose(B, 0.0, 1.0);
  // Range bases: eigenvectors with eigenvalue above the tolerance.
  auto range = [tolerance](const Eig& e) {
    std::vector<Eigen::Index> keep;
    for (Eigen::Index i = 0; i < e.s.size(); ++i)
      if (e.s(i) > tolerance) keep.push_back(i);
    return keep;
  };
  const auto rc = range(ec), rb = range(eb);
  if (rc.empty() || rb.empty()) return Eigen::MatrixXd::Zero(n, n);
  // Pseudo-inverses on the ranges.
  auto pinv = [n](const Eig& e, const std::vector<Eigen::Index>& keep, Eigen::MatrixXd& projector) {
    Eigen::MatrixXd Ur(n, static_cast<Eigen::Index>(keep.size()));
    Eigen::VectorXd inv(static_cast<Eigen::Index>(keep.size()));
    for (size_t j = 0; j < keep.size(); ++j) {
      Ur.col(static_cast<Eigen::Index>(j)) = e.U.col(keep[j]);
      inv(static_cast<Eigen::Index>(j)) = 1.0 / e.s(keep[j]);
    }
    projector = Ur * Ur.transpose();
    return Compose(Ur, inv);
  };
  Eigen::MatrixXd pc, pb;
  const Eigen::MatrixXd c_pinv = pinv(ec, rc, pc);
  const Eigen::MatrixXd b_pinv = pinv(eb, rb, pb);
  const Eigen::MatrixXd M_full = c_pinv + b_pinv - Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd result;
  if (static_cast<Eigen::Index>(rc.size()) == n && static_cast<Eigen::Index>(rb.size()) == n) {
    // Both full rank: the textbook form (C⁻¹ + B⁻¹ - I)⁻¹.
    result = M_full.ldlt().solve(Eigen::MatrixXd::Identity(n, n));
  } else {
    // Orthonormal basis of range(C) ∩ range(B) = null space of (I - P_C) + (I - P_B).
    const Eig k = Decompose(2.0 * Eigen::MatrixXd::Identity(n, n) - pc - pb, 0.0, 2.0);
    std::vector<Eigen::Index> shared;
    for (Eigen::Index i = 0; i < n; ++i)
      if (k.s(i) < 1e-8) shared.push_back(i);
    if (shared.empty()) return Eigen::MatrixXd::Zero(n, n);
    Eigen::MatrixXd basis(n, static_cast<Eigen::Index>(shared.size()));
    for (size_t j = 0; j < shared.size(); ++j)
      basis.col(static_cast<Eigen::Index>(j)) = k.U.col(shared[j]);
    const Eigen::MatrixXd M = basis.transpose() * M_full * basis;
    const Eigen::MatrixXd Minv = M.ldlt().solve(Eigen::MatrixXd::Identity(M.rows(), M.cols()));
    result = basis * Minv * basis.transpose();
  }
  return 0.5 * (result + result.transpose());
}

Eigen::MatrixXd Or(const Eigen::MatrixXd& C, const Eigen::MatrixXd& B, double tolerance) {
  return Not(And(Not(C), Not(B), tolerance));
}

Eigen::MatrixXd Morph(const std::vector<Eigen::MatrixXd>& conceptors,
                      const std::vector<double>& weights) {
  Require(!conceptors.empty(), "conceptors must not be empty");
  Require(weights.size() == conceptors.size(), "weights must have one entry per conceptor");
  double sum = 0.0;
  for (double w : weights) {
    Require(std::isfinite(w) && w >= 0, "weights must be finite and >= 0");
    sum += w;
  }
  Require(std::abs(sum - 1.0) < 1e-9, "weights must sum to 1");
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(conceptors[0].rows(), conceptors[0].cols());
  for (size_t i = 0; i < conceptors.size(); ++i) {
    Require(conceptors[i].rows() == m.rows() && conceptors[i].cols() == m.cols(),
            "conceptors must all have the same size");
    m += weights[i] * conceptors[i];
  }
  return m;
}

double NormGradient(const Eigen::VectorXd& s, double aperture) {
  RequireAperture(aperture, "aperture");
  const double inv2 = 1.0 / (aperture * aperture);
  double g = 0.0;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    const double si = std::max(s(i), 0.0);
    const double c = si / (si + inv2);
    g += 4.0 * c * c * (1.0 - c);
  }
  return g;
}

DrivenStates Drive(const EsnModel& reservoir, const Eigen::MatrixXd& pattern, int washout) {
  const EsnParams& p = reservoir.params;
  Require(pattern.rows() == p.input_size, "pattern must have input_size rows");
  Require(pattern.cols() > 0, "pattern must not be empty");
  Require(washout >= 0 && washout < pattern.cols(), "washout must be in [0, pattern length)");
  CheckFinite(pattern, "pattern");
  const int n = p.reservoir_size;
  const Eigen::Index len = pattern.cols() - washout;
  DrivenStates d;
  d.X.resize(n, len);
  d.X_prev.resize(n, len);
  d.Z.resize(n, len);
  d.P = pattern.rightCols(len);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n), z(n);
  const double a = p.leak_rate;
  for (Eigen::Index t = 0; t < pattern.cols(); ++t) {
    RecurrentMatVec(reservoir, x, z);
    z.noalias() += reservoir.W_in * pattern.col(t);
    if (t >= washout) {
      d.X_prev.col(t - washout) = x;
      d.Z.col(t - washout) = z;
    }
    x = (1.0 - a) * x.array() + a * FastTanh((z + reservoir.b).array());
    if (t >= washout) d.X.col(t - washout) = x;
  }
  return d;
}

ConceptorNetwork LoadPatterns(const EsnModel& reservoir,
                              const std::vector<Eigen::MatrixXd>& patterns,
                              const std::vector<std::string>& names,
                              const std::vector<double>& apertures, const LoadingParams& params,
                              std::vector<DrivenStates>* driven) {
  Require(!patterns.empty(), "patterns must not be empty");
  Require(names.size() == patterns.size(), "names must have one entry per pattern");
  Require(apertures.size() == patterns.size(), "apertures must have one entry per pattern");
  Require(params.ridge_W >= 0, "ridge_W must be >= 0");
  Require(params.ridge_out >= 0, "ridge_out must be >= 0");
  for (double a : apertures) RequireAperture(a, "aperture");
  std::vector<DrivenStates> all;
  Eigen::Index total = 0;
  for (const auto& pattern : patterns) {
    all.push_back(Drive(reservoir, pattern, params.washout));
    total += all.back().X.cols();
  }
  const int n = reservoir.params.reservoir_size;
  Eigen::MatrixXd X(n, total), X_prev(n, total), Z(n, total), P(reservoir.params.input_size, total);
  Eigen::Index at = 0;
  for (const auto& d : all) {
    X.middleCols(at, d.X.cols()) = d.X;
    X_prev.middleCols(at, d.X.cols()) = d.X_prev;
    Z.middleCols(at, d.X.cols()) = d.Z;
    P.middleCols(at, d.X.cols()) = d.P;
    at += d.X.cols();
  }
  ConceptorNetwork net;
  net.reservoir = reservoir;
  net.W = RidgeSolve(X_prev, Z, params.ridge_W, false);
  net.W_out = RidgeSolve(X, P, params.ridge_out, false);
  for (size_t j = 0; j < patterns.size(); ++j) {
    Primitive prim;
    prim.name = names[j];
    prim.aperture = apertures[j];
    prim.R = Correlation(all[j].X);
    prim.C = ConceptorFromCorrelation(prim.R, apertures[j]);
    net.primitives.push_back(std::move(prim));
  }
  if (driven) *driven = std::move(all);
  return net;
}

void LoadIncrementally(ConceptorNetwork& net, const Eigen::MatrixXd& pattern,
                       const std::string& name, double aperture, const LoadingParams& params,
                       DrivenStates* driven) {
  RequireAperture(aperture, "aperture");
  Require(net.W.size() == 0, "network was loaded in batch; incremental loading needs an empty W");
  Require(params.free_space_threshold <= 1.0, "free_space_threshold must be <= 1");
  const int n = net.reservoir.params.reservoir_size;
  const int dim = net.reservoir.params.input_size;
  if (net.D.size() == 0) net.D = Eigen::MatrixXd::Zero(n, n);
  if (net.W_out.size() == 0) net.W_out = Eigen::MatrixXd::Zero(dim, n);
  DrivenStates d = Drive(net.reservoir, pattern, params.washout);
  const double len = static_cast<double>(d.X.cols());
  // The free space: what the stored conceptors (A = OR of them) leave.
  const Eigen::MatrixXd F = FreeSpace(net, params.free_space_threshold);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  // Input simulation: D learns W_in p - D x̃ from F x̃ only.
  {
    const Eigen::MatrixXd T = net.reservoir.W_in * d.P - net.D * d.X_prev;
    const Eigen::MatrixXd S = F * d.X_prev;
    const double ridge_D = params.ridge_D > 0 ? params.ridge_D : 1.0 / (aperture * aperture);
    const Eigen::MatrixXd G = S * S.transpose() / len + ridge_D * I;
    net.D += G.ldlt().solve(S * T.transpose() / len).transpose();
  }
  // Readout: the same treatment on x(n) with targets P - W_out x.
  {
    const Eigen::MatrixXd T = d.P - net.W_out * d.X;
    const Eigen::MatrixXd S = F * d.X;
    const Eigen::MatrixXd G = S * S.transpose() / len + params.ridge_out * I;
    net.W_out += G.ldlt().solve(S * T.transpose() / len).transpose();
  }
  Primitive prim;
  prim.name = name;
  prim.aperture = aperture;
  prim.R = Correlation(d.X);
  prim.C = ConceptorFromCorrelation(prim.R, aperture);
  net.primitives.push_back(std::move(prim));
  if (driven) *driven = std::move(d);
}

Eigen::MatrixXd UsedSpace(const ConceptorNetwork& net) {
  const int n = net.size();
  if (net.primitives.empty()) return Eigen::MatrixXd::Zero(n, n);
  // One aperture and the correlations known: C(R¹) OR ... OR C(Rᵏ) =
  // C(R¹ + ... + Rᵏ) (spec §2.6), one eigen-decomposition instead of k ORs.
  const double aperture = net.primitives.front().aperture;
  bool sum_form = true;
  for (const auto& prim : net.primitives)
    sum_form = sum_form && prim.aperture == aperture && prim.R.rows() == n && prim.R.cols() == n;
  if (sum_form) {
    Eigen::MatrixXd R = Eigen::MatrixXd::Zero(n, n);
    for (const auto& prim : net.primitives) R += prim.R;
    return ConceptorFromCorrelation(R, aperture);
  }
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  for (const auto& prim : net.primitives) A = Or(A, prim.C);
  return A;
}

Eigen::MatrixXd FreeSpace(const ConceptorNetwork& net, double threshold) {
  Require(threshold <= 1.0, "free_space_threshold must be <= 1");
  const Eigen::MatrixXd A = UsedSpace(net);
  if (threshold <= 0) return Not(A);
  // Hard projector: eigen-directions of A below the threshold are free.
  const Eig a = Decompose(A, 0.0, 1.0);
  Eigen::VectorXd free(a.s.size());
  for (Eigen::Index i = 0; i < free.size(); ++i) free(i) = a.s(i) < threshold ? 1.0 : 0.0;
  return Compose(a.U, free);
}

double Quota(const ConceptorNetwork& net) { return UsedSpace(net).trace() / net.size(); }

void SetAperture(ConceptorNetwork& net, int primitive, double aperture) {
  Require(primitive >= 0 && primitive < static_cast<int>(net.primitives.size()),
          "primitive index out of range");
  RequireAperture(aperture, "aperture");
  Primitive& p = net.primitives[static_cast<size_t>(primitive)];
  p.aperture = aperture;
  p.C = ConceptorFromCorrelation(p.R, aperture);
}

ConceptorState MakeConceptorState(const ConceptorNetwork& net) {
  const int n = net.size();
  ConceptorState s;
  s.x = Eigen::VectorXd::Zero(n);
  s.z = Eigen::VectorXd::Zero(n);
  s.pre = Eigen::VectorXd::Zero(n);
  s.y = Eigen::VectorXd::Zero(net.reservoir.params.input_size);
  s.C = net.primitives.empty() ? Eigen::MatrixXd::Identity(n, n) : net.primitives[0].C;
  return s;
}

void SelectPrimitive(const ConceptorNetwork& net, ConceptorState& state, int index) {
  Require(index >= 0 && index < static_cast<int>(net.primitives.size()),
          "primitive index out of range");
  state.C = net.primitives[static_cast<size_t>(index)].C;
}

void SelectBlend(const ConceptorNetwork& net, ConceptorState& state,
                 const Eigen::VectorXd& weights) {
  Require(weights.size() == static_cast<Eigen::Index>(net.primitives.size()),
          "weights must have one entry per primitive");
  Require(weights.allFinite() && (weights.array() >= 0).all(), "weights must be finite and >= 0");
  Require(std::abs(weights.sum() - 1.0) < 1e-9, "weights must sum to 1");
  state.C.setZero();
  for (Eigen::Index i = 0; i < weights.size(); ++i)
    if (weights(i) > 0) state.C += weights(i) * net.primitives[static_cast<size_t>(i)].C;
}

void ConceptorStep(const ConceptorNetwork& net, ConceptorState& state) {
  RecurrentInput(net, state);
  FinishStep(net, state);
}

void ConceptorStep(const ConceptorNetwork& net, ConceptorState& state,
                   const Eigen::Ref<const Eigen::VectorXd>& u) {
  assert(u.size() == net.reservoir.params.input_size);
  RecurrentInput(net, state);
  state.pre.noalias() += net.reservoir.W_in * u;
  FinishStep(net, state);
}

void ConceptorStepCrossFade(const ConceptorNetwork& net, ConceptorState& state,
                            const Eigen::Ref<const Eigen::VectorXd>& u, const Eigen::MatrixXd& from,
                            const Eigen::MatrixXd& to, double lambda, Eigen::VectorXd& scratch) {
  assert(u.size() == net.reservoir.params.input_size && scratch.size() == state.x.size());
  RecurrentInput(net, state);
  state.pre.noalias() += net.reservoir.W_in * u;
  Leak(net, state);
  DenseMatVec(from, state.z, state.x);
  DenseMatVec(to, state.z, scratch);
  state.x = (1.0 - lambda) * state.x + lambda * scratch;
  state.y.noalias() = net.W_out * state.x;
}

void Regenerate(const ConceptorNetwork& net, ConceptorState& state,
                Eigen::Ref<Eigen::MatrixXd> out) {
  assert(out.rows() == net.reservoir.params.input_size);
  for (Eigen::Index t = 0; t < out.cols(); ++t) {
    ConceptorStep(net, state);
    out.col(t) = state.y;
  }
}

void AutoconceptorUpdate(Eigen::MatrixXd& C, const Eigen::Ref<const Eigen::VectorXd>& x,
                         double lambda, double aperture, Eigen::VectorXd& scratch) {
  assert(C.rows() == x.size() && C.cols() == x.size() && scratch.size() == x.size());
  // e = x - C x; C ← (1 - λ α⁻²) C + λ e xᵀ.
  scratch.noalias() = -(C * x);
  scratch += x;
  C *= 1.0 - lambda / (aperture * aperture);
  C.noalias() += lambda * scratch * x.transpose();
}

void AutoconceptorStep(const ConceptorNetwork& net, ConceptorState& state, double lambda,
                       double aperture) {
  ConceptorStep(net, state);
  AutoconceptorUpdate(state.C, state.x, lambda, aperture, state.pre);
}

std::vector<double> ApertureGrid(double min_aperture, double max_aperture, int steps_per_decade) {
  RequireAperture(min_aperture, "min_aperture");
  RequireAperture(max_aperture, "max_aperture");
  Require(max_aperture >= min_aperture, "max_aperture must be >= min_aperture");
  Require(steps_per_decade > 0, "steps_per_decade must be > 0");
  std::vector<double> grid;
  const int lo = static_cast<int>(std::ceil(std::log10(min_aperture) * steps_per_decade - 1e-9));
  const int hi = static_cast<int>(std::floor(std::log10(max_aperture) * steps_per_decade + 1e-9));
  for (int k = lo; k <= hi; ++k)
    grid.push_back(std::pow(10.0, static_cast<double>(k) / steps_per_decade));
  return grid;
}

double SelectApertureByNormGradient(const Eigen::MatrixXd& R, const std::vector<double>& grid) {
  RequireSquare(R, "R");
  Require(!grid.empty(), "grid must not be empty");
  const Eigen::VectorXd s = SymmetricEigenvalues(R);
  double best = grid[0], best_g = -1.0;
  for (double a : grid) {
    const double g = NormGradient(s, a);
    if (g > best_g) {
      best_g = g;
      best = a;
    }
  }
  return best;
}

double SelectApertureByAttenuation(const ConceptorNetwork& net, int primitive,
                                   const Eigen::VectorXd& start, const std::vector<double>& grid) {
  Require(primitive >= 0 && primitive < static_cast<int>(net.primitives.size()),
          "primitive index out of range");
  Require(start.size() == net.size(), "start must have reservoir_size entries");
  Require(!grid.empty(), "grid must not be empty");
  const Eig r = Decompose(net.primitives[static_cast<size_t>(primitive)].R, 0.0,
                          std::numeric_limits<double>::infinity());
  ConceptorState state = MakeConceptorState(net);
  double best = grid[0], best_att = std::numeric_limits<double>::infinity();
  for (double a : grid) {
    state.C = ConceptorFromEig(r, a);
    state.x = start;
    for (int t = 0; t < 100; ++t) ConceptorStep(net, state);
    double num = 0.0, den = 0.0;
    for (int t = 0; t < 200; ++t) {
      ConceptorStep(net, state);
      num += (state.z - state.x).squaredNorm();
      den += state.z.squaredNorm();
    }
    const double att = den > 0 ? num / den : std::numeric_limits<double>::infinity();
    if (att < best_att) {
      best_att = att;
      best = a;
    }
  }
  return best;
}

namespace {

double ContinuationWithC(const ConceptorNetwork& net, ConceptorState& state, const DrivenStates& d,
                         int t0, int horizon, Eigen::MatrixXd& out) {
  state.x = d.X.col(t0);
  Regenerate(net, state, out);
  const double e = Nrmse(d.P.middleCols(t0 + 1, horizon), out);
  return std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
}

}  // namespace

double ContinuationNrmse(const ConceptorNetwork& net, int primitive, const DrivenStates& d, int t0,
                         int horizon) {
  Require(primitive >= 0 && primitive < static_cast<int>(net.primitives.size()),
          "primitive index out of range");
  Require(horizon > 0 && t0 >= 0 && t0 + 1 + horizon <= d.P.cols(),
          "horizon must fit in the driven states");
  ConceptorState state = MakeConceptorState(net);
  SelectPrimitive(net, state, primitive);
  Eigen::MatrixXd out(d.P.rows(), horizon);
  return ContinuationWithC(net, state, d, t0, horizon, out);
}

double SelectApertureByValidation(ConceptorNetwork& net, int primitive, const DrivenStates& d,
                                  const std::vector<double>& grid, int horizon, int starts) {
  Require(primitive >= 0 && primitive < static_cast<int>(net.primitives.size()),
          "primitive index out of range");
  Require(!grid.empty(), "grid must not be empty");
  Require(starts > 0, "starts must be > 0");
  Require(horizon > 0 && horizon + 1 < d.P.cols(),
          "horizon must be shorter than the driven states");
  Primitive& prim = net.primitives[static_cast<size_t>(primitive)];
  const Eig r = Decompose(prim.R, 0.0, std::numeric_limits<double>::infinity());
  ConceptorState state = MakeConceptorState(net);
  Eigen::MatrixXd out(d.P.rows(), horizon);
  const Eigen::Index span = d.P.cols() - horizon - 1;
  double best = grid[0], best_score = std::numeric_limits<double>::infinity();
  std::vector<double> scores(static_cast<size_t>(starts));
  for (double a : grid) {
    state.C = ConceptorFromEig(r, a);
    for (int s = 0; s < starts; ++s) {
      const int t0 = static_cast<int>(span * (s + 1) / (starts + 1));
      scores[static_cast<size_t>(s)] = ContinuationWithC(net, state, d, t0, horizon, out);
    }
    const double score = Median(scores);
    if (score < best_score) {
      best_score = score;
      best = a;
    }
  }
  prim.aperture = best;
  prim.C = ConceptorFromEig(r, best);
  prim.nrmse = best_score;
  return best;
}

double SelectApertureByAlignedValidation(ConceptorNetwork& net, int primitive,
                                         const Eigen::RowVectorXd& templ,
                                         const std::vector<double>& grid, int steps,
                                         std::uint64_t seed) {
  Require(primitive >= 0 && primitive < static_cast<int>(net.primitives.size()),
          "primitive index out of range");
  Require(!grid.empty(), "grid must not be empty");
  Require(steps > 100 + templ.size(), "steps must exceed 100 + the template length");
  Primitive& prim = net.primitives[static_cast<size_t>(primitive)];
  const Eig r = Decompose(prim.R, 0.0, std::numeric_limits<double>::infinity());
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::VectorXd x0(net.size());
  for (Eigen::Index i = 0; i < x0.size(); ++i) x0(i) = 0.5 * g(rng);
  ConceptorState state = MakeConceptorState(net);
  Eigen::MatrixXd out(templ.rows(), steps);
  double best = grid[0], best_score = std::numeric_limits<double>::infinity();
  for (double a : grid) {
    state.C = ConceptorFromEig(r, a);
    state.x = x0;
    Regenerate(net, state, out);
    if (!out.allFinite()) continue;
    const double score = PhaseAlignedNrmse(templ, out.rightCols(100)).nrmse;
    if (score < best_score) {
      best_score = score;
      best = a;
    }
  }
  prim.aperture = best;
  prim.C = ConceptorFromEig(r, best);
  prim.nrmse = best_score;
  return best;
}

}  // namespace direx::learner
