// Behavioural primitives from a sensorimotor stream (docs/primitives.md).
//
// One reservoir is driven by u_t = [x_t; y_(t-1)] (sensors, and the motor command of
// the step before). `PrimitiveTrainer` cuts the stream into behaviours by conceptor
// evidence as it arrives: the smoothed evidence of conceptor C_k for the state x is
// e_k = xᵀ C_k x / xᵀ x (the share of the state's energy inside behaviour k's state
// ellipsoid, Jaeger 2014 §3.12), relative to the same share for the window C_k was made
// from; a step is explained when max_k e_k reaches a
// threshold, and `window` consecutive unexplained steps become a new behaviour with
// the conceptor of their states. `Train` then recomputes each behaviour's conceptor
// from all its steps and fits one readout y_t = W_out x_t over the states driven
// under each behaviour's own conceptor, so that in closed loop
//
//   x ← C_k [(1 − a) x + a tanh(W x + W_in u + b)],   y = W_out x
//
// regenerates behaviour k's motor mapping from the sensors (`PrimitivePlayer`): the
// robot and the reservoir form one loop, and the behaviour is its attractor rather
// than a replayed tape. A convex blend Σ μ_k C_k, reached by a linear cross-fade over
// a morphing time, gives the continuous action space RL uses.
//
// No DDS here: services/trainer and services/player are the components around it.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <vector>

#include "learner/conceptor.h"
#include "learner/esn.h"

namespace direx::learner {

struct SegmenterParams {
  double evidence_threshold = 0.9;  ///< explained when the smoothed max evidence ≥ this
  double evidence_tau_steps = 50;   ///< EMA time constant of the evidence, steps
  int window = 300;                 ///< unexplained steps that make a new behaviour
  int washout = 100;                ///< first steps of the stream, never labelled
  int max_behaviours = 8;
  double aperture = 10.0;
  /// Evidence on x − (running mean of all states so far) instead of x: the shared part of
  /// every state (bias, mean posture) no longer explains every window.
  bool centre = false;
  /// Aperture of the segmentation conceptors; 0 = `aperture` (stored conceptors always use it).
  double evidence_aperture = 0.0;
  /// A behaviour with fewer than this share of the stream's steps is dropped by Train.
  double min_share = 0.02;
  double ridge = 1e-4;  ///< readout ridge on X Xᵀ / L
  /// Steps at the start of each contiguous stretch of one behaviour that are driven
  /// under its conceptor but not fitted (the state settles into the behaviour).
  int segment_washout = 20;
};

/// Throws std::invalid_argument naming the first bad field.
void Validate(const SegmenterParams& params);

/// What Train returns besides the network.
struct TrainedPrimitives {
  ConceptorNetwork network;  ///< W = W*, W_out on x, one primitive per kept behaviour
  /// Per stream step: the primitive index after Train (−1: unexplained, washout or dropped).
  std::vector<int> labels;
  std::vector<double> nrmse;       ///< per primitive: teacher-forced readout NRMSE on its steps
  std::vector<int> steps;          ///< per primitive: labelled steps
  std::vector<int> found_at_step;  ///< per primitive: stream step at which it was found
};

class PrimitiveTrainer {
 public:
  /// `esn.input_size` must be sensors + motors and `esn.output_size` motors.
  PrimitiveTrainer(const EsnParams& esn, int sensors, int motors, const SegmenterParams& params);

  /// Appends one step: x_t and the command y_t that answered it. Non-finite values throw
  /// std::invalid_argument (callers count and skip them before). Does not allocate once
  /// the stream's storage has grown (reserve()).
  void Add(const Eigen::Ref<const Eigen::VectorXd>& sensors,
           const Eigen::Ref<const Eigen::VectorXd>& motors);
  void reserve(int steps);

  int steps() const { return static_cast<int>(labels_.size()); }
  const SegmenterParams& params() const { return params_; }
  int behaviours() const { return static_cast<int>(conceptors_.size()); }
  /// Online labels so far (−1 = not explained yet).
  const std::vector<int>& labels() const { return labels_; }

  /// Final conceptors, readout and per-primitive NRMSE. Deterministic in the stream.
  /// Throws std::runtime_error if no behaviour survives.
  TrainedPrimitives Train() const;
  /// The same training with labels from elsewhere (one per step, −1 = none, at most
  /// `max_behaviours` labels), e.g. a descriptor-based segmentation. Throws
  /// std::invalid_argument on a wrong size or label.
  TrainedPrimitives Train(const std::vector<int>& labels) const;

 private:
  void NewBehaviour(int last_step);
  TrainedPrimitives TrainOn(const std::vector<int>& labels, int behaviours,
                            const std::vector<int>& found_at) const;

  EsnModel reservoir_;
  int sensors_, motors_;
  SegmenterParams params_;
  Eigen::MatrixXd U_;  ///< inputs, (n + m) x capacity
  Eigen::MatrixXd Y_;  ///< motors, m x capacity
  std::vector<int> labels_;
  std::vector<int> found_at_;
  std::vector<Eigen::MatrixXd> conceptors_;  ///< segmentation conceptors (evidence only)
  std::vector<double> self_evidence_;        ///< per conceptor: tr(C R) / tr(R) of its window
  EsnState state_;
  Eigen::VectorXd evidence_, scratch_;
  Eigen::VectorXd mean_, centred_;  ///< running mean of the states after washout; x − mean
  long mean_count_ = 0;
  Eigen::MatrixXd window_states_;  ///< ring buffer of the last `window` states, N x window
  Eigen::VectorXd y_prev_, u_;
  int unexplained_ = 0;
};

/// One robot's closed-loop player of a trained network. Select/Blend start a linear
/// cross-fade from the conceptor in use to the target over `morph_steps` steps.
/// Step does not allocate.
class PrimitivePlayer {
 public:
  PrimitivePlayer(const ConceptorNetwork& network, int sensors, int motors);

  /// Throws std::invalid_argument if index is out of range.
  void Select(int index, int morph_steps);
  /// weights: one per primitive, ≥ 0, summing to 1 (within 1e-6); throws otherwise.
  void Blend(const Eigen::Ref<const Eigen::VectorXd>& weights, int morph_steps);
  /// Starts over from x = 0 and y_prev = 0, keeping the target conceptor, without fade.
  void ResetState();

  /// x_t in, y_t (clamped to [−1, 1]) out.
  void Step(const Eigen::Ref<const Eigen::VectorXd>& sensors, Eigen::Ref<Eigen::VectorXd> motors);
  /// The same step while someone else drives the robot: the reservoir follows the sensors,
  /// and `applied` (the command the robot got) is the next step's y_(t−1).
  void Follow(const Eigen::Ref<const Eigen::VectorXd>& sensors,
              const Eigen::Ref<const Eigen::VectorXd>& applied);

  int primitives() const { return static_cast<int>(network_.primitives.size()); }
  const ConceptorNetwork& network() const { return network_; }
  bool morphing() const { return morph_left_ > 0; }

 private:
  // The fade's λ for the step about to be taken (and state_.C = target_ when it ends).
  double NextFade();
  // Ends a fade where it is: state_.C becomes the conceptor of the last step.
  void SettleFade();
  void StepReservoir();

  ConceptorNetwork network_;
  ConceptorState state_;  // state_.C: the conceptor in use, except during a fade
  Eigen::MatrixXd from_, target_;
  Eigen::VectorXd u_, fade_scratch_;
  int sensors_, motors_;
  int morph_steps_ = 0, morph_left_ = 0;
};

}  // namespace direx::learner
