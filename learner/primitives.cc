#include "learner/primitives.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>

namespace direx::learner {
namespace {

void Require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

bool AllFinite(const Eigen::Ref<const Eigen::VectorXd>& v) { return v.allFinite(); }

}  // namespace

void Validate(const SegmenterParams& p) {
  Require(
      std::isfinite(p.evidence_threshold) && p.evidence_threshold > 0 && p.evidence_threshold < 1,
      "evidence_threshold must be in (0, 1)");
  Require(std::isfinite(p.evidence_tau_steps) && p.evidence_tau_steps >= 1,
          "evidence_tau_steps must be >= 1");
  Require(p.window >= 10, "window must be >= 10 steps");
  Require(p.washout >= 0, "washout must be >= 0");
  Require(p.max_behaviours >= 1 && p.max_behaviours <= 64, "max_behaviours must be in [1, 64]");
  Require(std::isfinite(p.aperture) && p.aperture > 0, "aperture must be > 0");
  Require(std::isfinite(p.evidence_aperture) && p.evidence_aperture >= 0,
          "evidence_aperture must be >= 0 (0: aperture)");
  Require(std::isfinite(p.min_share) && p.min_share >= 0 && p.min_share < 1,
          "min_share must be in [0, 1)");
  Require(std::isfinite(p.ridge) && p.ridge >= 0, "ridge must be >= 0");
  Require(p.segment_washout >= 0, "segment_washout must be >= 0");
}

// ---------------------------------------------------------------------------
// PrimitiveTrainer

PrimitiveTrainer::PrimitiveTrainer(const EsnParams& esn, int sensors, int motors,
                                   const SegmenterParams& params)
    : sensors_(sensors), motors_(motors), params_(params) {
  Validate(params_);
  Require(sensors > 0 && motors > 0, "sensors and motors must be > 0");
  Require(esn.input_size == sensors + motors, "esn.input_size must be sensors + motors");
  Require(esn.output_size == motors, "esn.output_size must be motors");
  reservoir_ = MakeReservoir(esn);
  const int n = esn.reservoir_size;
  state_ = MakeState(reservoir_);
  scratch_ = Eigen::VectorXd::Zero(n);
  evidence_ = Eigen::VectorXd::Zero(params_.max_behaviours);
  window_states_ = Eigen::MatrixXd::Zero(n, params_.window);
  y_prev_ = Eigen::VectorXd::Zero(motors);
  mean_ = Eigen::VectorXd::Zero(n);
  centred_ = Eigen::VectorXd::Zero(n);
  u_ = Eigen::VectorXd::Zero(sensors + motors);
}

void PrimitiveTrainer::reserve(int steps) {
  if (steps <= U_.cols()) return;
  U_.conservativeResize(sensors_ + motors_, steps);
  Y_.conservativeResize(motors_, steps);
  labels_.reserve(static_cast<std::size_t>(steps));
}

void PrimitiveTrainer::Add(const Eigen::Ref<const Eigen::VectorXd>& sensors,
                           const Eigen::Ref<const Eigen::VectorXd>& motors) {
  Require(sensors.size() == sensors_ && motors.size() == motors_,
          "sample sizes must match the trainer's sensors and motors");
  Require(AllFinite(sensors) && AllFinite(motors), "sample must be finite");
  const int t = steps();
  if (t >= U_.cols()) reserve(std::max(1024, 2 * static_cast<int>(U_.cols())));
  u_.head(sensors_) = sensors;
  u_.tail(motors_) = y_prev_;
  U_.col(t) = u_;
  Y_.col(t) = motors;
  y_prev_ = motors;

  Step(reservoir_, state_, u_);

  labels_.push_back(-1);
  if (t < params_.washout) return;
  const Eigen::VectorXd* seen = &state_.x;
  if (params_.centre) {
    ++mean_count_;
    mean_ += (state_.x - mean_) / static_cast<double>(mean_count_);
    centred_ = state_.x - mean_;
    seen = &centred_;
  }
  const Eigen::VectorXd& x = *seen;
  window_states_.col(t % params_.window) = x;
  const double energy = x.squaredNorm();
  const int k_count = behaviours();
  int best = -1;
  if (k_count > 0 && energy > 0) {
    const double rate = 1.0 / params_.evidence_tau_steps;
    for (int k = 0; k < k_count; ++k) {
      scratch_.noalias() = conceptors_[static_cast<std::size_t>(k)] * x;
      const double e = x.dot(scratch_) / energy / self_evidence_[static_cast<std::size_t>(k)];
      evidence_[k] += rate * (e - evidence_[k]);
      if (best < 0 || evidence_[k] > evidence_[best]) best = k;
    }
  }
  if (best >= 0 && evidence_[best] >= params_.evidence_threshold) {
    labels_.back() = best;
    unexplained_ = 0;
    return;
  }
  ++unexplained_;
  if (unexplained_ >= params_.window && k_count < params_.max_behaviours) NewBehaviour(t);
}

void PrimitiveTrainer::NewBehaviour(int last_step) {
  const Eigen::MatrixXd R = Correlation(window_states_);
  conceptors_.push_back(ConceptorFromCorrelation(
      R, params_.evidence_aperture > 0 ? params_.evidence_aperture : params_.aperture));
  // The evidence is relative to what the conceptor gives the states it was made from
  // (their energy-weighted mean evidence, tr(C R) / tr(R)), so that the threshold means
  // "explained as well as its own window" at any aperture.
  const double trace = R.trace();
  const double self = trace > 0 ? (conceptors_.back() * R).trace() / trace : 1.0;
  self_evidence_.push_back(self > 1e-12 ? self : 1.0);
  const int k = behaviours() - 1;
  for (int s = last_step - params_.window + 1; s <= last_step; ++s) {
    labels_[static_cast<std::size_t>(s)] = k;
  }
  found_at_.push_back(last_step);
  evidence_[k] = 1.0;
  unexplained_ = 0;
}

TrainedPrimitives PrimitiveTrainer::Train() const {
  return TrainOn(labels_, behaviours(), found_at_);
}

TrainedPrimitives PrimitiveTrainer::Train(const std::vector<int>& labels) const {
  Require(
      static_cast<int>(labels.size()) == steps(),
      "labels: " + std::to_string(labels.size()) + " for " + std::to_string(steps()) + " steps");
  int count = 0;
  for (int l : labels) {
    Require(l >= -1 && l < params_.max_behaviours,
            "label " + std::to_string(l) + " outside [-1, max_behaviours)");
    count = std::max(count, l + 1);
  }
  std::vector<int> found(static_cast<std::size_t>(count), -1);
  for (int t = 0; t < steps(); ++t) {
    const int l = labels[static_cast<std::size_t>(t)];
    if (l >= 0 && found[static_cast<std::size_t>(l)] < 0) found[static_cast<std::size_t>(l)] = t;
  }
  return TrainOn(labels, count, found);
}

TrainedPrimitives PrimitiveTrainer::TrainOn(const std::vector<int>& labels_in, int behaviour_count,
                                            const std::vector<int>& found_at) const {
  const int T = steps();
  const int n = reservoir_.params.reservoir_size;
  const int counted = std::max(1, T - params_.washout);
  // Keep the behaviours with their share of the stream, in the order found.
  std::vector<int> count(static_cast<std::size_t>(behaviour_count), 0);
  for (int l : labels_in) {
    if (l >= 0) ++count[static_cast<std::size_t>(l)];
  }
  std::vector<int> index(count.size(), -1);
  TrainedPrimitives out;
  int kept = 0;
  for (std::size_t k = 0; k < count.size(); ++k) {
    if (count[k] > 0 && static_cast<double>(count[k]) >= params_.min_share * counted) {
      index[k] = kept++;
      out.steps.push_back(count[k]);
      out.found_at_step.push_back(found_at[k]);
    }
  }
  if (kept == 0) throw std::runtime_error("no behaviour found in " + std::to_string(T) + " steps");
  out.labels.resize(labels_in.size());
  for (std::size_t s = 0; s < labels_in.size(); ++s) {
    out.labels[s] = labels_in[s] >= 0 ? index[static_cast<std::size_t>(labels_in[s])] : -1;
  }

  // Pass 1: the native reservoir over the stream; each primitive's correlation over its
  // steps, and the state at the start of each stretch of one primitive.
  std::vector<Eigen::MatrixXd> R(static_cast<std::size_t>(kept), Eigen::MatrixXd::Zero(n, n));
  struct Stretch {
    int k, begin, end;   // steps [begin, end)
    Eigen::VectorXd x0;  // native state before step `begin`
  };
  std::vector<Stretch> stretches;
  {
    EsnState state = MakeState(reservoir_);
    for (int t = 0; t < T; ++t) {
      const int k = out.labels[static_cast<std::size_t>(t)];
      if (k >= 0 && (t == 0 || out.labels[static_cast<std::size_t>(t - 1)] != k)) {
        stretches.push_back({k, t, t + 1, state.x});
      } else if (k >= 0) {
        stretches.back().end = t + 1;
      }
      Step(reservoir_, state, U_.col(t));
      if (k >= 0) {
        R[static_cast<std::size_t>(k)].selfadjointView<Eigen::Lower>().rankUpdate(state.x, 1.0);
      }
    }
  }
  ConceptorNetwork& net = out.network;
  net.reservoir = reservoir_;
  net.W = reservoir_.is_sparse() ? Eigen::MatrixXd(reservoir_.W_sparse) : reservoir_.W;
  for (int k = 0; k < kept; ++k) {
    Eigen::MatrixXd Rk = R[static_cast<std::size_t>(k)].selfadjointView<Eigen::Lower>();
    Rk /= static_cast<double>(out.steps[static_cast<std::size_t>(k)]);
    Primitive p;
    p.name = "p" + std::to_string(k);
    p.aperture = params_.aperture;
    p.C = ConceptorFromCorrelation(Rk, params_.aperture);
    p.R = std::move(Rk);
    net.primitives.push_back(std::move(p));
  }

  // Pass 2: each stretch driven under its primitive's conceptor (teacher forced);
  // readout statistics pooled, and per primitive for the NRMSE.
  const int m = motors_;
  Eigen::MatrixXd Sxx = Eigen::MatrixXd::Zero(n, n), Syx = Eigen::MatrixXd::Zero(m, n);
  std::vector<Eigen::MatrixXd> kSxx(static_cast<std::size_t>(kept), Eigen::MatrixXd::Zero(n, n));
  std::vector<Eigen::MatrixXd> kSyx(static_cast<std::size_t>(kept), Eigen::MatrixXd::Zero(m, n));
  std::vector<double> kSyy(static_cast<std::size_t>(kept), 0.0);
  std::vector<Eigen::VectorXd> kSy(static_cast<std::size_t>(kept), Eigen::VectorXd::Zero(m));
  std::vector<int> kN(static_cast<std::size_t>(kept), 0);
  net.W_out = Eigen::MatrixXd::Zero(m, n);
  ConceptorState cs = MakeConceptorState(net);
  for (const Stretch& s : stretches) {
    SelectPrimitive(net, cs, s.k);
    cs.x = s.x0;
    for (int t = s.begin; t < s.end; ++t) {
      ConceptorStep(net, cs, U_.col(t));
      if (t - s.begin < params_.segment_washout) continue;
      const auto k = static_cast<std::size_t>(s.k);
      kSxx[k].selfadjointView<Eigen::Lower>().rankUpdate(cs.x, 1.0);
      kSyx[k].noalias() += Y_.col(t) * cs.x.transpose();
      kSyy[k] += Y_.col(t).squaredNorm();
      kSy[k] += Y_.col(t);
      ++kN[k];
    }
  }
  int total = 0;
  for (int k = 0; k < kept; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    kSxx[kk] = kSxx[kk].selfadjointView<Eigen::Lower>();
    Sxx += kSxx[kk];
    Syx += kSyx[kk];
    total += kN[kk];
  }
  if (total == 0) throw std::runtime_error("no step left to fit the readout");
  const double L = static_cast<double>(total);
  Eigen::MatrixXd A = Sxx / L;
  A.diagonal().array() += params_.ridge;
  net.W_out = A.ldlt().solve((Syx / L).transpose()).transpose();
  for (int k = 0; k < kept; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    const double nk = std::max(1, kN[kk]);
    const double err = kSyy[kk] - 2.0 * (net.W_out.array() * kSyx[kk].array()).sum() +
                       (net.W_out * kSxx[kk] * net.W_out.transpose()).trace();
    const double var = kSyy[kk] - kSy[kk].squaredNorm() / nk;
    const double nrmse = var > 0 ? std::sqrt(std::max(0.0, err) / var) : 0.0;
    out.nrmse.push_back(nrmse);
    net.primitives[kk].nrmse = nrmse;
  }
  return out;
}

// ---------------------------------------------------------------------------
// PrimitivePlayer

PrimitivePlayer::PrimitivePlayer(const ConceptorNetwork& network, int sensors, int motors)
    : network_(network), sensors_(sensors), motors_(motors) {
  const int n = network_.size();
  Require(!network_.primitives.empty(), "the model has no primitives");
  Require(network_.reservoir.params.input_size == sensors + motors,
          "the model takes " + std::to_string(network_.reservoir.params.input_size) +
              " inputs, the robot has " + std::to_string(sensors) + " sensors + " +
              std::to_string(motors) + " motors");
  Require(network_.W_out.rows() == motors && network_.W_out.cols() == n,
          "the model's readout has " + std::to_string(network_.W_out.rows()) +
              " outputs, the robot " + std::to_string(motors) + " motors");
  Require(network_.W.rows() == n && network_.W.cols() == n && !network_.incremental(),
          "the model has no dense recurrent matrix W");
  for (const Primitive& p : network_.primitives) {
    Require(p.C.rows() == n && p.C.cols() == n, "primitive '" + p.name + "' is not N x N");
  }
  state_ = MakeConceptorState(network_);
  from_ = state_.C;
  target_ = state_.C;
  u_ = Eigen::VectorXd::Zero(sensors + motors);
  fade_scratch_ = Eigen::VectorXd::Zero(n);
}

void PrimitivePlayer::SettleFade() {
  if (morph_left_ == 0) return;
  // Where the fade is now: the conceptor of the last step taken.
  const double lambda = 1.0 - static_cast<double>(morph_left_) / morph_steps_;
  state_.C = from_ + lambda * (target_ - from_);
  morph_left_ = 0;
}

double PrimitivePlayer::NextFade() {
  --morph_left_;
  const double lambda = 1.0 - static_cast<double>(morph_left_) / morph_steps_;
  if (morph_left_ == 0) state_.C = target_;  // the fade is over: one copy
  return lambda;
}

void PrimitivePlayer::Select(int index, int morph_steps) {
  Require(index >= 0 && index < primitives(), "primitive " + std::to_string(index) +
                                                  " does not exist (the model has " +
                                                  std::to_string(primitives()) + ")");
  SettleFade();
  from_ = state_.C;
  target_ = network_.primitives[static_cast<std::size_t>(index)].C;
  morph_steps_ = std::max(0, morph_steps);
  morph_left_ = morph_steps_;
  if (morph_left_ == 0) state_.C = target_;
}

void PrimitivePlayer::Blend(const Eigen::Ref<const Eigen::VectorXd>& w, int morph_steps) {
  Require(w.size() == primitives(), "blend needs one weight per primitive (" +
                                        std::to_string(primitives()) + "), got " +
                                        std::to_string(w.size()));
  Require(w.allFinite() && (w.array() >= 0).all() && std::abs(w.sum() - 1.0) <= 1e-6,
          "blend weights must be finite, >= 0 and sum to 1");
  SettleFade();
  from_ = state_.C;
  target_.setZero();
  for (int k = 0; k < primitives(); ++k) {
    if (w[k] > 0) target_ += w[k] * network_.primitives[static_cast<std::size_t>(k)].C;
  }
  morph_steps_ = std::max(0, morph_steps);
  morph_left_ = morph_steps_;
  if (morph_left_ == 0) state_.C = target_;
}

void PrimitivePlayer::ResetState() {
  state_.x.setZero();
  state_.y.setZero();
  u_.setZero();
  morph_left_ = 0;
  state_.C = target_;
}

void PrimitivePlayer::Step(const Eigen::Ref<const Eigen::VectorXd>& sensors,
                           Eigen::Ref<Eigen::VectorXd> motors) {
  u_.head(sensors_) = sensors;  // u_.tail holds y_(t-1)
  StepReservoir();
  motors = state_.y.cwiseMax(-1.0).cwiseMin(1.0);
  u_.tail(motors_) = motors;
}

void PrimitivePlayer::Follow(const Eigen::Ref<const Eigen::VectorXd>& sensors,
                             const Eigen::Ref<const Eigen::VectorXd>& applied) {
  u_.head(sensors_) = sensors;
  StepReservoir();
  u_.tail(motors_) = applied;
}

void PrimitivePlayer::StepReservoir() {
  if (morph_left_ > 0) {
    const bool last = morph_left_ == 1;
    const double lambda = NextFade();
    if (!last) {
      ConceptorStepCrossFade(network_, state_, u_, from_, target_, lambda, fade_scratch_);
      return;
    }
  }
  ConceptorStep(network_, state_, u_);
}

}  // namespace direx::learner
