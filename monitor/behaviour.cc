#include "monitor/behaviour.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <string>

namespace direx::monitor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double d) { return !std::isfinite(d); }), v.end());
  if (v.empty()) return kNaN;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid];
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

// Column j of a step-major buffer with `width` entries per step, steps [from, to).
std::vector<double> Channel(const std::vector<double>& data, int width, int j, std::size_t from,
                            std::size_t to) {
  std::vector<double> out;
  out.reserve(to - from);
  for (std::size_t k = from; k < to; ++k) out.push_back(data[k * width + j]);
  return out;
}

double PathLength(const Trajectory& tr) {
  double sum = 0;
  for (std::size_t k = 1; k < tr.steps(); ++k) {
    sum += std::hypot(tr.px[k] - tr.px[k - 1], tr.py[k] - tr.py[k - 1]);
  }
  return sum;
}

double NetDistance(const Trajectory& tr) {
  if (tr.steps() == 0) return 0;
  return std::hypot(tr.px.back() - tr.px.front(), tr.py.back() - tr.py.front());
}

double Mean(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  double s = 0;
  for (double d : v) s += d;
  return s / static_cast<double>(v.size());
}

}  // namespace

std::vector<double> WindowSpeed(const Trajectory& tr, double window_s) {
  const auto w = static_cast<std::size_t>(std::llround(window_s / tr.control_dt));
  std::vector<double> out(tr.steps(), kNaN);
  for (std::size_t k = w; k < tr.steps(); ++k) {
    out[k] = std::hypot(tr.px[k] - tr.px[k - w], tr.py[k] - tr.py[k - w]) / window_s;
  }
  return out;
}

double OnsetTime(const Trajectory& tr, double window_s, double threshold) {
  const std::vector<double> ws = WindowSpeed(tr, window_s);
  for (std::size_t k = 0; k < ws.size(); ++k) {
    if (std::isfinite(ws[k]) && ws[k] >= threshold) return tr.t[k];
  }
  return kNaN;
}

SphereSummary SummariseSphere(const Trajectory& tr, double window_s, double threshold) {
  SphereSummary s{};
  const std::size_t N = tr.steps();
  const std::vector<double> ws = WindowSpeed(tr, window_s);
  s.onset_s = OnsetTime(tr, window_s, threshold);
  std::size_t above = 0, windows = 0;
  for (double v : ws) {
    if (!std::isfinite(v)) continue;
    ++windows;
    if (v >= threshold) ++above;
  }
  s.rolling_fraction = windows ? static_cast<double>(above) / windows : kNaN;
  s.mean_speed = Mean(tr.speed);
  s.net_distance = NetDistance(tr);
  s.path_length = PathLength(tr);
  s.tle_median = Median(tr.tle);

  // 1-s blocks labelled by the rolling axis (the orientation sensor with the smallest RMS:
  // the rolling axis stays horizontal) or −1 when not rolling.
  const auto block = static_cast<std::size_t>(std::llround(1.0 / tr.control_dt));
  const std::size_t blocks = N / block;
  std::vector<int> label(blocks, -1);
  std::vector<double> block_tle(blocks, kNaN), block_tle_mean(blocks, kNaN);
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::size_t from = b * block, to = from + block;
    std::vector<double> tle(tr.tle.begin() + static_cast<std::ptrdiff_t>(from),
                            tr.tle.begin() + static_cast<std::ptrdiff_t>(to));
    block_tle_mean[b] = Mean(tle);
    block_tle[b] = Median(tle);
    const double speed_end = ws[to - 1];
    if (!std::isfinite(speed_end) || speed_end < threshold) continue;
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3 && i < tr.num_sensors; ++i) {
      double rms = 0;
      for (std::size_t k = from; k < to; ++k) {
        const double v = tr.clean[k * tr.num_sensors + i];
        rms += v * v;
      }
      if (rms < best) {
        best = rms;
        label[b] = i;
      }
    }
  }
  // A switch: the label changes and both sides persist ≥ 2 blocks.
  std::vector<bool> near_switch(blocks, false);
  s.axis_switches = 0;
  for (std::size_t b = 2; b + 1 < blocks; ++b) {
    if (label[b] != label[b - 1] && label[b - 1] == label[b - 2] && label[b] == label[b + 1]) {
      ++s.axis_switches;
      s.switch_times.push_back(tr.t[b * block]);
      for (std::size_t j = b - 1; j <= b + 1 && j < blocks; ++j) near_switch[j] = true;
    }
  }
  std::vector<double> rolling_tle, switch_tle, rolling_mean, switch_mean;
  for (std::size_t b = 0; b < blocks; ++b) {
    if (near_switch[b]) {
      switch_tle.push_back(block_tle[b]);
      if (std::isfinite(block_tle_mean[b])) switch_mean.push_back(block_tle_mean[b]);
    } else if (label[b] >= 0) {
      rolling_tle.push_back(block_tle[b]);
      if (std::isfinite(block_tle_mean[b])) rolling_mean.push_back(block_tle_mean[b]);
    }
  }
  s.tle_rolling_mean = Mean(rolling_mean);
  s.tle_switch_mean = Mean(switch_mean);
  s.tle_rolling_median = Median(rolling_tle);
  s.tle_switch_median = Median(switch_tle);

  s.max_motor_amplitude = 0;
  for (int j = 0; j < tr.num_motors; ++j) {
    const std::vector<double> y = Channel(tr.motors, tr.num_motors, j, N / 2, N);
    const double mean = Mean(y);
    double var = 0;
    for (double v : y) var += (v - mean) * (v - mean);
    var /= std::max<std::size_t>(1, y.size());
    s.max_motor_amplitude = std::max(s.max_motor_amplitude, std::sqrt(2 * var));
  }
  return s;
}

HexapodSummary SummariseHexapod(const Trajectory& tr) {
  HexapodSummary s{};
  const std::size_t N = tr.steps();
  const std::size_t from = N / 2;
  const int n = tr.num_sensors;
  Eigen::MatrixXd X(static_cast<Eigen::Index>(N - from), n);
  std::vector<double> amplitudes, freqs;
  for (int j = 0; j < n; ++j) {
    const std::vector<double> q = Channel(tr.clean, n, j, from, N);
    for (std::size_t k = 0; k < q.size(); ++k) X(static_cast<Eigen::Index>(k), j) = q[k];
    amplitudes.push_back((Quantile(q, 0.95) - Quantile(q, 0.05)) / 2);
    // Dominant frequency from mean crossings with a hysteresis of 0.2 s.d.
    const double mean = Mean(q);
    double var = 0;
    for (double v : q) var += (v - mean) * (v - mean);
    const double band = 0.2 * std::sqrt(var / std::max<std::size_t>(1, q.size()));
    int side = 0, crossings = 0;
    for (double v : q) {
      const int now = v > mean + band ? 1 : (v < mean - band ? -1 : 0);
      if (now != 0 && side != 0 && now != side) ++crossings;
      if (now != 0) side = now;
    }
    freqs.push_back(crossings / (2.0 * static_cast<double>(q.size()) * tr.control_dt));
  }
  s.mean_amplitude = Mean(amplitudes);
  s.min_amplitude = *std::min_element(amplitudes.begin(), amplitudes.end());
  s.max_amplitude = *std::max_element(amplitudes.begin(), amplitudes.end());
  s.dominant_freq_hz = Median(freqs);

  const Eigen::MatrixXd centered = X.rowwise() - X.colwise().mean();
  const Eigen::MatrixXd cov = centered.transpose() * centered / std::max<double>(1, X.rows());
  double sum_corr = 0;
  int pairs = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const double denom = std::sqrt(cov(i, i) * cov(j, j));
      if (denom > 1e-12) {
        sum_corr += std::abs(cov(i, j) / denom);
        ++pairs;
      }
    }
  }
  s.mean_abs_correlation = pairs ? sum_corr / pairs : kNaN;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  const Eigen::VectorXd ev = eig.eigenvalues().reverse();
  const double total = ev.sum();
  s.pc1_fraction = total > 0 ? ev[0] / total : kNaN;
  s.pc2_fraction = total > 0 && n > 1 ? (ev[0] + ev[1]) / total : kNaN;

  s.net_distance = NetDistance(tr);
  s.path_length = PathLength(tr);
  s.mean_speed = Mean(tr.speed);
  std::size_t upright = 0;
  for (double u : tr.up_z) upright += u > 0.5 ? 1 : 0;
  s.upright_fraction = N ? static_cast<double>(upright) / N : kNaN;
  return s;
}

std::vector<double> SmoothedSpeed(const Trajectory& tr, const MotionParams& mp) {
  std::vector<double> out(tr.steps(), 0.0);
  const double alpha = std::min(1.0, tr.control_dt / mp.smoothing_s);
  double sx = 0, sy = 0;
  for (std::size_t k = 1; k < tr.steps(); ++k) {
    const double vx = (tr.px[k] - tr.px[k - 1]) / tr.control_dt;
    const double vy = (tr.py[k] - tr.py[k - 1]) / tr.control_dt;
    sx += alpha * (vx - sx);
    sy += alpha * (vy - sy);
    out[k] = std::hypot(sx, sy) / mp.body_length_m;
  }
  return out;
}

double FirstPassageTime(const std::vector<double>& t, const std::vector<double>& signal,
                        double threshold) {
  for (std::size_t k = 0; k < signal.size() && k < t.size(); ++k) {
    if (std::isfinite(signal[k]) && signal[k] >= threshold) return t[k];
  }
  return kNaN;
}

MotionSummary SummariseMotion(const Trajectory& tr, const MotionParams& mp) {
  MotionSummary s{};
  const std::size_t N = tr.steps();
  const std::vector<double> speed = SmoothedSpeed(tr, mp);
  s.onset_s = FirstPassageTime(tr.t, speed, mp.onset_threshold);
  s.smoothed_speed_median = Median(speed);
  if (N < 2) {
    s.moving_fraction = s.travel_rate = s.windowed_travel_rate = s.path_rate = s.sway_rms = kNaN;
    return s;
  }
  const double L = mp.body_length_m;
  const double T = static_cast<double>(N - 1) * tr.control_dt;
  std::size_t moving = 0;
  for (double v : speed) moving += v >= mp.onset_threshold ? 1 : 0;
  s.moving_fraction = static_cast<double>(moving) / static_cast<double>(N);
  s.travel_rate = NetDistance(tr) / L / T;
  s.path_rate = PathLength(tr) / L / T;

  // Consecutive whole windows; a run shorter than one window uses the run.
  const auto w = std::max<std::size_t>(
      1, std::min<std::size_t>(
             N - 1, static_cast<std::size_t>(std::llround(mp.travel_window_s / tr.control_dt))));
  double sum = 0;
  int windows = 0;
  for (std::size_t from = 0; from + w < N; from += w, ++windows) {
    sum += std::hypot(tr.px[from + w] - tr.px[from], tr.py[from + w] - tr.py[from]) /
           (static_cast<double>(w) * tr.control_dt);
  }
  s.windowed_travel_rate = sum / windows / L;

  // Sway: the velocity about its value smoothed with the shorter sway time constant.
  const double alpha = std::min(1.0, tr.control_dt / mp.sway_smoothing_s);
  double sx = 0, sy = 0, sq = 0;
  for (std::size_t k = 1; k < N; ++k) {
    const double vx = (tr.px[k] - tr.px[k - 1]) / tr.control_dt;
    const double vy = (tr.py[k] - tr.py[k - 1]) / tr.control_dt;
    sx += alpha * (vx - sx);
    sy += alpha * (vy - sy);
    sq += (vx - sx) * (vx - sx) + (vy - sy) * (vy - sy);
  }
  s.sway_rms = std::sqrt(sq / static_cast<double>(N - 1)) / L;
  return s;
}

namespace {

// The nearest of the 26 directions with components in {−1, 0, 1}, as an index 0..25
// (base-3 digits of the components + 1, skipping the zero vector).
int DirectionIndex(double x, double y, double z) {
  int best = -1;
  double best_cos = -2;
  int index = 0;
  for (int a = -1; a <= 1; ++a) {
    for (int b = -1; b <= 1; ++b) {
      for (int c = -1; c <= 1; ++c) {
        if (a == 0 && b == 0 && c == 0) continue;
        const double cosine = (a * x + b * y + c * z) / std::sqrt(double(a * a + b * b + c * c));
        if (cosine > best_cos) {
          best_cos = cosine;
          best = index;
        }
        ++index;
      }
    }
  }
  return best;
}

}  // namespace

RollingModes SummariseRollingModes(const Trajectory& tr, const MotionParams& mp,
                                   const RollingModeParams& rp) {
  if (rp.omega_offset < 0 || rp.omega_offset + 3 > tr.num_sensors) {
    throw std::invalid_argument(
        "SummariseRollingModes: the sensors hold no body angular "
        "velocity at offset " +
        std::to_string(rp.omega_offset) + " (" + std::to_string(tr.num_sensors) + " sensors)");
  }
  RollingModes out;
  const std::vector<double> speed = SmoothedSpeed(tr, mp);
  const auto block = static_cast<std::size_t>(std::llround(1.0 / tr.control_dt));
  const std::size_t blocks = block ? tr.steps() / block : 0;
  out.labels.assign(blocks, -1);
  int labelled = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::size_t from = b * block, to = from + block;
    const double v = speed[to - 1];
    if (!(v >= mp.onset_threshold)) continue;
    double wx = 0, wy = 0, wz = 0, norm_sum = 0;
    for (std::size_t k = from; k < to; ++k) {
      const double* w = &tr.clean[k * tr.num_sensors + rp.omega_offset];
      wx += w[0];
      wy += w[1];
      wz += w[2];
      norm_sum += std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    }
    const double mean_norm = std::sqrt(wx * wx + wy * wy + wz * wz);
    if (norm_sum <= 0 || mean_norm < 0.5 * norm_sum) continue;
    const int band = std::min(3, static_cast<int>(std::floor(std::log2(v / mp.onset_threshold))));
    out.labels[b] = DirectionIndex(wx, wy, wz) * 4 + std::max(0, band);
    ++labelled;
  }
  std::map<int, int> dwell;
  for (int l : out.labels) {
    if (l >= 0) ++dwell[l];
  }
  std::set<int> directions;
  int visited_blocks = 0;
  for (const auto& [label, count] : dwell) {
    if (count < rp.min_dwell_blocks) continue;
    ++out.modes_visited;
    directions.insert(label / 4);
    visited_blocks += count;
  }
  for (const auto& [label, count] : dwell) {
    if (count < rp.min_dwell_blocks) continue;
    const double p = static_cast<double>(count) / visited_blocks;
    out.occupancy_entropy_bits -= p * std::log2(p);
  }
  out.directions_visited = static_cast<int>(directions.size());
  out.labelled_fraction = blocks ? static_cast<double>(labelled) / blocks : kNaN;
  // Changes between labelled blocks (unlabelled blocks in between are skipped).
  std::vector<int> seq;
  for (int l : out.labels) {
    if (l >= 0) seq.push_back(l);
  }
  for (std::size_t i = 2; i + 1 < seq.size(); ++i) {
    if (seq[i] != seq[i - 1] && seq[i - 1] == seq[i - 2] && seq[i] == seq[i + 1])
      ++out.mode_changes;
  }
  return out;
}

void WriteCsv(const Trajectory& tr, double window_s, const std::string& path, int decimation,
              const MotionParams* motion) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write CSV '" + path + "'");
  const std::vector<double> ws = WindowSpeed(tr, window_s);
  const std::vector<double> smoothed = motion ? SmoothedSpeed(tr, *motion) : std::vector<double>{};
  out << "t,tle,xi_sq,tle_mean,xi_sq_mean";
  for (int j = 0; j < tr.num_motors; ++j) out << ",y" << j;
  for (int i = 0; i < tr.num_sensors; ++i) out << ",x" << i;
  out << ",px,py,pz,speed,window_speed" << (motion ? ",smoothed_speed_L_per_s\n" : "\n");
  out.precision(7);
  for (std::size_t k = 0; k < tr.steps(); k += static_cast<std::size_t>(std::max(1, decimation))) {
    out << tr.t[k] << ',' << tr.tle[k] << ',' << tr.xi_sq[k] << ',' << tr.tle_mean[k] << ','
        << tr.xi_sq_mean[k];
    for (int j = 0; j < tr.num_motors; ++j) out << ',' << tr.motors[k * tr.num_motors + j];
    for (int i = 0; i < tr.num_sensors; ++i) out << ',' << tr.sensors[k * tr.num_sensors + i];
    out << ',' << tr.px[k] << ',' << tr.py[k] << ',' << tr.pz[k] << ',' << tr.speed[k] << ','
        << ws[k];
    if (motion) out << ',' << smoothed[k];
    out << '\n';
  }
  if (!out) throw std::runtime_error("error while writing CSV '" + path + "'");
}

}  // namespace direx::monitor
