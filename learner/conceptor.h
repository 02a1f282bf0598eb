// Conceptors (Jaeger 2014, arXiv 1403.3369; specs/conceptors.md §2).
//
// Two layers:
//  * free functions on conceptor matrices: C(R, α), aperture adaptation φ,
//    Boolean NOT / AND / OR, morphing;
//  * `ConceptorNetwork`, a reservoir into which patterns are loaded (batch
//    input simulation, §2.3, or incremental, §2.8) with one shared readout,
//    and `ConceptorState`, the mutable state that regenerates a primitive or
//    a convex blend of primitives step by step in closed loop (§2.4), with
//    optional sensor input. The trainer service keeps one network and one
//    state per robot.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <string>
#include <vector>

#include "learner/esn.h"

namespace direx::learner {

// ---------------------------------------------------------------------------
// Conceptor matrices.

/// Correlation R = X Xᵀ / L of the states in the columns of X (N x L).
Eigen::MatrixXd Correlation(const Eigen::MatrixXd& X);

/// C = R (R + α⁻² I)⁻¹, computed on the eigenvalues of the symmetric R.
/// Throws if aperture <= 0 or R is not square / finite.
Eigen::MatrixXd ConceptorFromCorrelation(const Eigen::MatrixXd& R, double aperture);

/// Aperture adaptation φ(C, γ) = C (C + γ⁻² (I - C))⁻¹, on eigenvalues so
/// that eigenvalues 0 and 1 stay exact. Throws if gamma <= 0.
Eigen::MatrixXd AdaptAperture(const Eigen::MatrixXd& C, double gamma);

/// NOT C = I - C.
Eigen::MatrixXd Not(const Eigen::MatrixXd& C);

/// C AND B, Jaeger's general form (§3.9): pseudo-inverses restricted to the
/// intersection of the ranges of C and B, where eigenvalues <= `tolerance`
/// count as zero. Exact for rank-deficient conceptors whose spectrum has a
/// gap at the tolerance.
Eigen::MatrixXd And(const Eigen::MatrixXd& C, const Eigen::MatrixXd& B, double tolerance = 1e-10);

/// C OR B = NOT (NOT C AND NOT B): eigenvalues within `tolerance` of 1
/// are handled by the range restriction of AND.
Eigen::MatrixXd Or(const Eigen::MatrixXd& C, const Eigen::MatrixXd& B, double tolerance = 1e-10);

/// Convex mix Σ w_i C_i. Throws unless the weights are >= 0, sum to 1
/// (within 1e-9) and match the conceptors in number and size.
Eigen::MatrixXd Morph(const std::vector<Eigen::MatrixXd>& conceptors,
                      const std::vector<double>& weights);

/// Σ 4 c_i² (1 - c_i) with c_i = s_i / (s_i + α⁻²): d‖C(α)‖²_F / d log α.
double NormGradient(const Eigen::VectorXd& correlation_eigenvalues, double aperture);

/// The symmetric eigenvalues of `m` (ascending).
Eigen::VectorXd SymmetricEigenvalues(const Eigen::MatrixXd& m);

// ---------------------------------------------------------------------------
// Loading patterns into a reservoir.

/// States of the native reservoir driven by one pattern (spec §2.1), after
/// the washout; columns are time steps n = washout .. T-1.
struct DrivenStates {
  Eigen::MatrixXd X;       ///< x(n), N x L.
  Eigen::MatrixXd X_prev;  ///< x(n-1), N x L.
  Eigen::MatrixXd Z;       ///< W* x(n-1) + W_in p(n) (pre-activation without b), N x L.
  Eigen::MatrixXd P;       ///< p(n), D x L.
};

/// Drives the native reservoir from x(0) = 0 with `pattern` (D x T),
/// D == reservoir input_size, T > washout.
DrivenStates Drive(const EsnModel& reservoir, const Eigen::MatrixXd& pattern, int washout);

/// Parameters of loading. Ridges are on the raw X Xᵀ for batch loading and
/// on X Xᵀ / L for incremental loading (as in Jaeger's code).
struct LoadingParams {
  int washout = 500;
  double ridge_W = 1e-4;    ///< ρ_W, input simulation.
  double ridge_out = 1e-2;  ///< ρ_out, readout.
  /// Incremental loading only: ridge of the D update on S Sᵀ / L; a value
  /// <= 0 means α⁻² of the pattern being loaded (Jaeger's choice).
  double ridge_D = 0.0;
  /// Incremental loading only: the free space F is the orthogonal projector
  /// onto the eigenvectors of A = OR(stored C) whose eigenvalue is below this
  /// threshold, so that the updates of D and W_out are exactly zero on the
  /// directions the stored patterns use. A value <= 0 selects Jaeger's
  /// F = NOT A = I − A instead. That F is not a projector, and a ridge
  /// regression undoes its shrinkage: a direction with eigenvalue a of A is
  /// scaled by 1 − a in S but still fitted whenever (1 − a)² times the new
  /// pattern's variance there exceeds the ridge, with a gain of about
  /// 1 / (1 − a) that then acts on the old patterns' weak components there.
  double free_space_threshold = 0.5;
};

/// One stored behavioural primitive.
struct Primitive {
  std::string name;
  double aperture = 10.0;
  Eigen::MatrixXd R;   ///< State correlation (kept so the aperture can change).
  Eigen::MatrixXd C;   ///< Conceptor C(R, aperture).
  double nrmse = 0.0;  ///< Closed-loop validation NRMSE when stored, if known.
};

/// The fixed part of a conceptor network. Batch loading sets W (the loaded
/// recurrent matrix); incremental loading keeps W* and sets D instead.
struct ConceptorNetwork {
  EsnModel reservoir;     ///< W* (dense or sparse), W_in, b, leak.
  Eigen::MatrixXd W;      ///< Loaded recurrent matrix (batch), or empty.
  Eigen::MatrixXd D;      ///< Incremental input simulation, or empty.
  Eigen::MatrixXd W_out;  ///< Readout on x, D x N, shared by all primitives.
  std::vector<Primitive> primitives;

  bool incremental() const { return D.size() > 0; }
  int size() const { return reservoir.params.reservoir_size; }
};

/// Batch loading (§2.3): W = Z X̃ᵀ (X̃ X̃ᵀ + ρ_W I)⁻¹ and W_out pooled over
/// all patterns; one primitive per pattern with conceptor C(R^j, α_j).
/// `driven`, if given, receives the driven states of each pattern.
ConceptorNetwork LoadPatterns(const EsnModel& reservoir,
                              const std::vector<Eigen::MatrixXd>& patterns,
                              const std::vector<std::string>& names,
                              const std::vector<double>& apertures, const LoadingParams& params,
                              std::vector<DrivenStates>* driven = nullptr);

/// Incremental loading (§2.8) of one more pattern into `network` (empty D
/// and W_out start a new one), without retraining the old ones: D and W_out
/// learn only in the free space F that the stored conceptors leave (see
/// FreeSpace), A = OR of the stored conceptors. Throws if the network was
/// loaded in batch.
void LoadIncrementally(ConceptorNetwork& network, const Eigen::MatrixXd& pattern,
                       const std::string& name, double aperture, const LoadingParams& params,
                       DrivenStates* driven = nullptr);

/// The used space A = OR of all stored conceptors (zero if none).
Eigen::MatrixXd UsedSpace(const ConceptorNetwork& network);

/// The free space that incremental loading learns in (see
/// LoadingParams::free_space_threshold): the projector onto the eigenvectors
/// of A with eigenvalue < threshold, or I − A if threshold <= 0. Throws if
/// threshold > 1.
Eigen::MatrixXd FreeSpace(const ConceptorNetwork& network, double threshold);

/// Fraction of the reservoir space already used: trace(OR of all C) / N.
double Quota(const ConceptorNetwork& network);

/// Replaces a primitive's aperture and recomputes its conceptor.
void SetAperture(ConceptorNetwork& network, int primitive, double aperture);

// ---------------------------------------------------------------------------
// Closed-loop regeneration.

/// Mutable regeneration state with preallocated buffers.
struct ConceptorState {
  Eigen::VectorXd x;    ///< Reservoir state, N.
  Eigen::VectorXd z;    ///< State before the conceptor, N.
  Eigen::VectorXd pre;  ///< Scratch, N.
  Eigen::VectorXd y;    ///< Output, D.
  Eigen::MatrixXd C;    ///< The active conceptor (a primitive or a blend), N x N.
};

/// A zero state whose active conceptor is primitive 0 (or I if none).
ConceptorState MakeConceptorState(const ConceptorNetwork& network);

/// Makes primitive `index` the active conceptor. Does not allocate.
void SelectPrimitive(const ConceptorNetwork& network, ConceptorState& state, int index);

/// Makes the convex blend Σ w_i C_i active; weights.size() == primitives.
/// Throws on bad weights. Does not allocate.
void SelectBlend(const ConceptorNetwork& network, ConceptorState& state,
                 const Eigen::VectorXd& weights);

/// One closed-loop step x ← C[(1-a) x + a tanh(W x + b)], y = W_out x.
/// Does not allocate.
void ConceptorStep(const ConceptorNetwork& network, ConceptorState& state);

/// Same, with sensor input u added through W_in to the pre-activation.
void ConceptorStep(const ConceptorNetwork& network, ConceptorState& state,
                   const Eigen::Ref<const Eigen::VectorXd>& u);

/// The same step under the cross-fade (1 − λ) C_from + λ C_to without forming it:
/// x ← (1 − λ) C_from z + λ C_to z (two N² products instead of three N² passes and one;
/// state.C is not used). `scratch` must have N entries. Does not allocate.
void ConceptorStepCrossFade(const ConceptorNetwork& network, ConceptorState& state,
                            const Eigen::Ref<const Eigen::VectorXd>& u, const Eigen::MatrixXd& from,
                            const Eigen::MatrixXd& to, double lambda, Eigen::VectorXd& scratch);

/// Runs out.cols() steps and stores y as columns of out (D x steps).
void Regenerate(const ConceptorNetwork& network, ConceptorState& state,
                Eigen::Ref<Eigen::MatrixXd> out);

/// Autoconceptor (§2.9): one stochastic-gradient step
/// C ← C + λ [(x − C x) xᵀ − α⁻² C] on the objective of §2.2; iterated over
/// states with correlation R it converges to R (R + α⁻² I)⁻¹. `scratch`
/// must have x.size() entries. Does not allocate.
void AutoconceptorUpdate(Eigen::MatrixXd& C, const Eigen::Ref<const Eigen::VectorXd>& x,
                         double lambda, double aperture, Eigen::VectorXd& scratch);

/// ConceptorStep followed by an autoconceptor update of the active
/// conceptor with the new state (content-addressable recall from a cue).
void AutoconceptorStep(const ConceptorNetwork& network, ConceptorState& state, double lambda,
                       double aperture);

// ---------------------------------------------------------------------------
// Aperture selection (§2.5).

/// The log grid α = 10^(k / steps_per_decade) between min and max.
std::vector<double> ApertureGrid(double min_aperture, double max_aperture,
                                 int steps_per_decade = 4);

/// Picks α maximising the norm gradient, restricted to the grid (α >= 1
/// recommended: the criterion has spurious peaks below).
double SelectApertureByNormGradient(const Eigen::MatrixXd& R, const std::vector<double>& grid);

/// Attenuation a(α) = E‖z - x‖² / E‖z‖² in closed loop (warm start from
/// `start`, 100 washout, 200 measured steps); returns the minimiser.
double SelectApertureByAttenuation(const ConceptorNetwork& network, int primitive,
                                   const Eigen::VectorXd& start, const std::vector<double>& grid);

/// Closed-loop validation on training data: from each driven state
/// driven.X.col(t0), regenerates `horizon` steps and scores standard NRMSE
/// against the pattern's own continuation driven.P(t0+1 ..). Returns the
/// aperture with the lowest median score and writes it (and its score) to
/// the primitive. This is the default criterion.
double SelectApertureByValidation(ConceptorNetwork& network, int primitive,
                                  const DrivenStates& driven, const std::vector<double>& grid,
                                  int horizon = 100, int starts = 3);

/// Closed-loop validation for periodic patterns, phase free: from x0 =
/// 0.5 N(0, 1) (seeded), regenerates `steps` steps and scores the
/// phase-aligned NRMSE of `templ` (a training excerpt, >= 2 periods) against
/// the last 100 outputs. Returns the best aperture and writes it (and its
/// score) to the primitive.
double SelectApertureByAlignedValidation(ConceptorNetwork& network, int primitive,
                                         const Eigen::RowVectorXd& templ,
                                         const std::vector<double>& grid, int steps,
                                         std::uint64_t seed);

/// Closed-loop NRMSE of primitive `primitive` continued from driven.X.col(t0)
/// for `horizon` steps against driven.P.
double ContinuationNrmse(const ConceptorNetwork& network, int primitive, const DrivenStates& driven,
                         int t0, int horizon);

}  // namespace direx::learner
