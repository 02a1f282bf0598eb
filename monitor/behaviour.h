// Behaviour of a run, from its per-step record: coherent motion (onset of
// rolling, speed, travel), TLE while rolling and around switches of the
// rolling axis, and the hexapod's joint statistics. No DDS and no physics
// here: the same analysis serves recordings (monitor/run_summary.h) and the
// in-process experiments.
#ifndef DIREX_MONITOR_BEHAVIOUR_H_
#define DIREX_MONITOR_BEHAVIOUR_H_

#include <cstdint>
#include <string>
#include <vector>

namespace direx::monitor {

// Everything recorded per control step, column-wise (index = step).
struct Trajectory {
  int num_motors = 0;
  int num_sensors = 0;
  double control_dt = 0.01;
  std::vector<double> t, tle, xi_sq, tle_mean, xi_sq_mean;
  std::vector<double> motors;   // step-major, num_motors per step
  std::vector<double> sensors;  // step-major, as the controller saw them (noisy)
  std::vector<double> clean;    // step-major, the same without our noise (for analysis)
  std::vector<double> px, py, pz, vx, vy, speed;  // shell/trunk position, velocity, |v_xy|
  std::vector<double> up_z;                       // z of the body's z axis (hexapod: > 0 upright)
  std::uint64_t divergences = 0;
  std::uint64_t nonfinite_steps = 0;  // controller steps skipped for NaN/Inf input or state
  std::size_t steps() const { return t.size(); }
};

// Net planar displacement over the trailing window, divided by the window: the speed of
// coherent motion (jitter in place averages out). NaN before a full window exists.
std::vector<double> WindowSpeed(const Trajectory& traj, double window_s);

// First time (end of the window) at which WindowSpeed ≥ threshold; NaN if never.
double OnsetTime(const Trajectory& traj, double window_s, double threshold);

struct SphereSummary {
  double onset_s;                    // OnsetTime(5 s window)
  double rolling_fraction;           // fraction of windows (after the first) above the threshold
  double mean_speed;                 // mean |v_xy| over the run
  double net_distance;               // |p_end − p_start|_xy
  double path_length;                // Σ |Δp_xy|
  double tle_median;                 // median TLE over the run
  double tle_rolling_median;         // median TLE while rolling (window speed above threshold)
  double tle_switch_median;          // median TLE within ±1 s of a change of the rolling axis
  double tle_rolling_mean;           // mean TLE while rolling, away from switches (spikes count)
  double tle_switch_mean;            // mean TLE within ±1 s of a switch
  int axis_switches;                 // changes of the dominant rolling axis lasting ≥ 2 s
  std::vector<double> switch_times;  // s, the start of the block after each switch
  double max_motor_amplitude;        // largest per-motor s.d. × √2 over the last half
};
SphereSummary SummariseSphere(const Trajectory& traj, double window_s, double threshold);

struct HexapodSummary {
  double mean_amplitude;  // mean over joints of (p95 − p5)/2 of the joint sensor, 2nd half
  double min_amplitude, max_amplitude;
  double mean_abs_correlation;  // mean |corr| over joint pairs, 2nd half
  double pc1_fraction;          // variance fraction of the first principal component
  double pc2_fraction;          // ... of the first two
  double net_distance;          // trunk |p_end − p_start|_xy
  double path_length;
  double mean_speed;
  double upright_fraction;  // fraction of steps with up_z > 0.5
  double dominant_freq_hz;  // median over joints of the dominant frequency, 2nd half
};
HexapodSummary SummariseHexapod(const Trajectory& traj);

// Planar motion of the body (shell or trunk) in its own size, for every robot kind.
// Lengths are in body lengths L (the sphere's diameter, the hexapod's trunk length), so a
// threshold means the same for a larger body. The velocity is the position difference of
// consecutive control steps; its smoothed value is a causal exponential moving average of
// the velocity vector with time constant `smoothing_s`: jitter in place averages out, and a
// start at t0 is seen at t0 + smoothing_s·ln(v / (v − threshold)), with no window length
// below which the onset cannot fall.
struct MotionParams {
  double body_length_m = 1.0;     // L
  double smoothing_s = 1.0;       // time constant of the smoothed velocity
  double onset_threshold = 0.2;   // L/s of the smoothed speed that counts as moving
  double travel_window_s = 10.0;  // window of the windowed travel rate
  // Time constant of the velocity smoother that separates sway from travel: motion above
  // about 1/(2π·0.25 s) = 0.6 Hz is sway, so a slow turn is not (the onset smoother would
  // count a turn at 0.5 rad/s as 45 % sway).
  double sway_smoothing_s = 0.25;
};

// |v̄(t)| in L/s, one entry per step (0 at step 0).
std::vector<double> SmoothedSpeed(const Trajectory& traj, const MotionParams& params);

// First t[k] with signal[k] ≥ threshold; NaN if never.
double FirstPassageTime(const std::vector<double>& t, const std::vector<double>& signal,
                        double threshold);

struct MotionSummary {
  double onset_s;               // first passage of SmoothedSpeed through onset_threshold
  double moving_fraction;       // fraction of steps with SmoothedSpeed ≥ onset_threshold
  double travel_rate;           // |p_end − p_start| / T, L/s: where the body got to
  double windowed_travel_rate;  // mean over consecutive travel windows of |Δp| / window, L/s
  double path_rate;             // Σ|Δp| / T, L/s: everything the body moved
  double sway_rms;              // RMS of |v − v̄_sway|, L/s: motion faster than sway_smoothing_s
  double smoothed_speed_median;  // median of SmoothedSpeed, L/s
};
MotionSummary SummariseMotion(const Trajectory& traj, const MotionParams& params);

// Rolling modes of the sphere: 1-s blocks in which the body moves (SmoothedSpeed at the
// block's end ≥ onset_threshold) and rotates coherently (|mean ω| ≥ half the mean |ω|) are
// labelled by the direction of the mean body-frame angular velocity ω (the rolling axis
// with its sense, rounded to the nearest of the 26 directions whose components are in
// {−1, 0, 1}) and a speed band of the block's smoothed speed (octaves from the threshold:
// [1, 2), [2, 4), [4, 8), ≥ 8 × threshold). A mode is visited when its blocks add up to at
// least `min_dwell_blocks`; the entropy is over the visited modes.
struct RollingModeParams {
  int omega_offset = 3;  // sensors [offset, offset + 3) are ω_body up to a positive scale
  int min_dwell_blocks = 3;
};
struct RollingModes {
  int modes_visited = 0;         // distinct (direction, band) labels with ≥ min_dwell_blocks
  int directions_visited = 0;    // distinct directions among them
  int mode_changes = 0;          // label changes between consecutive labelled blocks, each side
                                 // persisting ≥ 2 blocks
  double labelled_fraction = 0;  // labelled blocks / all blocks
  double occupancy_entropy_bits = 0;  // Shannon entropy of the visited modes' block shares
  std::vector<int> labels;            // per block: −1 or direction · 4 + band (direction 0..25)
};
// Throws std::invalid_argument if the sensors do not hold ω at omega_offset.
RollingModes SummariseRollingModes(const Trajectory& traj, const MotionParams& motion,
                                   const RollingModeParams& params = {});

// Writes the per-step CSV: t, tle, xi_sq, tle_mean, xi_sq_mean, y0.., x0.., px, py, pz,
// speed, window_speed [, smoothed_speed_L_per_s when `motion` is given]. Throws
// std::runtime_error naming the path on I/O failure.
void WriteCsv(const Trajectory& traj, double window_s, const std::string& path, int decimation = 1,
              const MotionParams* motion = nullptr);

}  // namespace direx::monitor

#endif  // DIREX_MONITOR_BEHAVIOUR_H_
