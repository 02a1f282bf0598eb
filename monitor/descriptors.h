// Behaviour descriptors (docs/primitives.md): what a stretch of a run does, in numbers
// that two stretches can be compared by, and the windowed-descriptor clustering that
// is the baseline for the trainer's conceptor-evidence segmentation.
//
// For the sphere: the rolling axis is the mean direction of the body-frame angular
// velocity (sensors [omega_offset, omega_offset + 3) hold ω_body up to a positive
// scale), with its sense; `coherence` = |mean ω̂| (1: one axis throughout, 0: none);
// the speed is the mean planar speed in body lengths per second; the motor frequency
// is the zero-crossing rate of the mean-removed motors, averaged over motors.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "monitor/behaviour.h"

namespace direx::monitor {

struct Descriptor {
  double speed = 0;              // L/s, mean |v_xy| / L
  std::array<double, 3> axis{};  // unit mean body-frame rolling axis (0 if none)
  double coherence = 0;          // |mean of ω/|ω||, in [0, 1]
  double motor_freq_hz = 0;
  int steps = 0;
};

// The descriptor of the steps `steps` of `traj`. Throws std::invalid_argument if the
// sensors do not hold ω at omega_offset.
Descriptor DescribeSphere(const Trajectory& traj, const std::vector<int>& steps,
                          double body_length_m, int omega_offset = 3);
// Steps [begin, end) of traj.
Descriptor DescribeSphereRange(const Trajectory& traj, int begin, int end, double body_length_m,
                               int omega_offset = 3);

// Angle between two rolling axes, degrees (180 if either has none).
double AxisAngleDeg(const Descriptor& a, const Descriptor& b);
// Two behaviours are distinct when their axes are ≥ 45° apart or their speeds ≥ 2× apart.
bool Distinct(const Descriptor& a, const Descriptor& b);
// The size of a largest set of pairwise distinct descriptors, found greedily in the given
// order (callers order by share).
int CountDistinct(const std::vector<Descriptor>& ds);
// A behaviour that is one roll: its axis holds (coherence ≥ 0.8) and it moves (≥ 0.2 L/s).
// A mixture of rolls has a mean axis that no roll has, and noise has distinct mean axes
// too (docs/RESULTS.md, the noise-driven control), so only rolls are compared for
// "distinct behaviours found".
constexpr double kRollCoherence = 0.8;
constexpr double kRollSpeed = 0.2;
bool IsRoll(const Descriptor& d);
// CountDistinct over the descriptors that are rolls.
int CountDistinctRolls(const std::vector<Descriptor>& ds);
// A replay reproduces `target` when its speed is within `speed_tol` (relative) and its
// axis within `axis_tol_deg`.
bool Reproduces(const Descriptor& replay, const Descriptor& target, double speed_tol = 0.15,
                double axis_tol_deg = 20.0);

// Baseline segmentation: descriptors of consecutive windows of `window_steps`, features
// (coherence · axis, log speed), clustered by k-means (k-means++ seeded with `seed`,
// 20 restarts) for k = 1 .. max_k; k chosen by BIC of the spherical Gaussian model.
struct Clustering {
  int k = 0;
  std::vector<int> window_labels;  // per window
  std::vector<double> bic;         // per k = 1 .. max_k
};
Clustering ClusterWindows(const Trajectory& traj, int begin, int end, int window_steps,
                          double body_length_m, int max_k, std::uint64_t seed,
                          int omega_offset = 3);

// Segmentation by the rolling axis itself (the trainer's `AXIS_CLUSTERS`, a control for
// the conceptor-evidence cut: behaviours that are pure rolls by construction). The
// body-frame rolling direction ω/|ω| is smoothed (EMA over `smooth_steps`), the steps
// that roll (planar speed ≥ kRollSpeed body lengths/s) are clustered on the unit sphere
// into `k` directions (spherical k-means, k-means++ seeding with `seed`, 10 restarts),
// and a step is labelled with its direction when it lies within `max_angle_deg` of it
// (−1 otherwise, and for steps outside [begin, end)). Labels are numbered by size, largest
// first; a direction with no step within the angle gets no label.
std::vector<int> AxisClusterLabels(const Trajectory& traj, int begin, int end, int k,
                                   double max_angle_deg, double smooth_steps, double body_length_m,
                                   std::uint64_t seed, int omega_offset = 3);

// Segmentation by held loops (the trainer's `SETTLED`; docs/primitives.md, "Settled
// behaviours"). `holds` are the stream's stretches [begin, end) in which the controller
// held its parameters. Each is described after `settle_steps`: it is *settled* when both
// halves of the rest are rolls (IsRoll) and the second half reproduces the first
// (Reproduces, 15 % and 20°), so the held loop kept one roll. Settled stretches are
// grouped in time order: a stretch joins the first group whose founding stretch it
// reproduces, else it founds a new group. Groups are numbered by steps, largest first, and
// the first `max_groups` label their stretches' settled steps (−1 elsewhere).
struct SettledStretch {
  int begin = 0, end = 0;  // the described steps, after settling
  Descriptor first, second, whole;
  bool settled = false;
  int label = -1;  // the group, or −1 (not settled, or a group beyond max_groups)
};
struct SettledSegmentation {
  std::vector<int> labels;  // per step of [0, steps)
  std::vector<SettledStretch> stretches;
};
SettledSegmentation SettledLabels(const Trajectory& traj,
                                  const std::vector<std::pair<int, int>>& holds, int steps,
                                  int settle_steps, int max_groups, double body_length_m,
                                  int omega_offset = 3);

// Adjusted Rand index of two labelings of the same items (labels < 0 are left out of both).
double AdjustedRandIndex(const std::vector<int>& a, const std::vector<int>& b);

}  // namespace direx::monitor
