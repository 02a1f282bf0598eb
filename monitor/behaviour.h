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
  std::vector<double> up_z;     // z of the body's z axis (hexapod: > 0 upright)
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
  double onset_s;            // OnsetTime(5 s window)
  double rolling_fraction;   // fraction of windows (after the first) above the threshold
  double mean_speed;         // mean |v_xy| over the run
  double net_distance;       // |p_end − p_start|_xy
  double path_length;        // Σ |Δp_xy|
  double tle_median;         // median TLE over the run
  double tle_rolling_median; // median TLE while rolling (window speed above threshold)
  double tle_switch_median;  // median TLE within ±1 s of a change of the rolling axis
  double tle_rolling_mean;   // mean TLE while rolling, away from switches (spikes count)
  double tle_switch_mean;    // mean TLE within ±1 s of a switch
  int axis_switches;         // changes of the dominant rolling axis lasting ≥ 2 s
  std::vector<double> switch_times;  // s, the start of the block after each switch
  double max_motor_amplitude;  // largest per-motor s.d. × √2 over the last half
};
SphereSummary SummariseSphere(const Trajectory& traj, double window_s, double threshold);

struct HexapodSummary {
  double mean_amplitude;      // mean over joints of (p95 − p5)/2 of the joint sensor, 2nd half
  double min_amplitude, max_amplitude;
  double mean_abs_correlation;  // mean |corr| over joint pairs, 2nd half
  double pc1_fraction;        // variance fraction of the first principal component
  double pc2_fraction;        // ... of the first two
  double net_distance;        // trunk |p_end − p_start|_xy
  double path_length;
  double mean_speed;
  double upright_fraction;    // fraction of steps with up_z > 0.5
  double dominant_freq_hz;    // median over joints of the dominant frequency, 2nd half
};
HexapodSummary SummariseHexapod(const Trajectory& traj);

// Writes the per-step CSV: t, tle, xi_sq, tle_mean, xi_sq_mean, y0.., x0.., px, py, pz,
// speed, window_speed. Throws std::runtime_error naming the path on I/O failure.
void WriteCsv(const Trajectory& traj, double window_s, const std::string& path,
              int decimation = 1);

}  // namespace direx::monitor

#endif  // DIREX_MONITOR_BEHAVIOUR_H_
