#include "monitor/descriptors.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>

namespace direx::monitor {
namespace {

void RequireOmega(const Trajectory& traj, int omega_offset) {
  if (omega_offset < 0 || traj.num_sensors < omega_offset + 3) {
    throw std::invalid_argument("descriptor: the sensors hold no body angular velocity at " +
                                std::to_string(omega_offset) + " (" +
                                std::to_string(traj.num_sensors) + " sensors)");
  }
}

double Sensor(const Trajectory& traj, int step, int i) {
  return traj.sensors[static_cast<std::size_t>(step) * traj.num_sensors + i];
}

}  // namespace

Descriptor DescribeSphere(const Trajectory& traj, const std::vector<int>& steps,
                          double body_length_m, int omega_offset) {
  RequireOmega(traj, omega_offset);
  Descriptor d;
  d.steps = static_cast<int>(steps.size());
  if (steps.empty()) return d;
  std::array<double, 3> mean_dir{};
  double speed = 0;
  for (int s : steps) {
    const double w0 = Sensor(traj, s, omega_offset), w1 = Sensor(traj, s, omega_offset + 1),
                 w2 = Sensor(traj, s, omega_offset + 2);
    const double n = std::sqrt(w0 * w0 + w1 * w1 + w2 * w2);
    if (n > 1e-9) {
      mean_dir[0] += w0 / n;
      mean_dir[1] += w1 / n;
      mean_dir[2] += w2 / n;
    }
    speed += traj.speed[static_cast<std::size_t>(s)];
  }
  const double count = static_cast<double>(steps.size());
  for (double& c : mean_dir) c /= count;
  d.coherence =
      std::sqrt(mean_dir[0] * mean_dir[0] + mean_dir[1] * mean_dir[1] + mean_dir[2] * mean_dir[2]);
  if (d.coherence > 1e-9) {
    for (int i = 0; i < 3; ++i)
      d.axis[static_cast<std::size_t>(i)] = mean_dir[static_cast<std::size_t>(i)] / d.coherence;
  }
  d.speed = speed / count / body_length_m;
  // Zero crossings of each mean-removed motor over consecutive steps of the set.
  const int m = traj.num_motors;
  double freq = 0;
  for (int j = 0; j < m; ++j) {
    double mean = 0;
    for (int s : steps) mean += traj.motors[static_cast<std::size_t>(s) * m + j];
    mean /= count;
    int crossings = 0, pairs = 0;
    for (std::size_t i = 1; i < steps.size(); ++i) {
      if (steps[i] != steps[i - 1] + 1) continue;
      ++pairs;
      const double a = traj.motors[static_cast<std::size_t>(steps[i - 1]) * m + j] - mean;
      const double b = traj.motors[static_cast<std::size_t>(steps[i]) * m + j] - mean;
      if ((a < 0) != (b < 0)) ++crossings;
    }
    if (pairs > 0) freq += crossings / (2.0 * pairs * traj.control_dt);
  }
  d.motor_freq_hz = m > 0 ? freq / m : 0;
  return d;
}

Descriptor DescribeSphereRange(const Trajectory& traj, int begin, int end, double body_length_m,
                               int omega_offset) {
  std::vector<int> steps;
  end = std::min(end, static_cast<int>(traj.steps()));
  for (int s = std::max(0, begin); s < end; ++s) steps.push_back(s);
  return DescribeSphere(traj, steps, body_length_m, omega_offset);
}

double AxisAngleDeg(const Descriptor& a, const Descriptor& b) {
  if (a.coherence <= 1e-9 || b.coherence <= 1e-9) return 180.0;
  double dot = 0;
  for (std::size_t i = 0; i < 3; ++i) dot += a.axis[i] * b.axis[i];
  return std::acos(std::clamp(dot, -1.0, 1.0)) * 180.0 / M_PI;
}

bool Distinct(const Descriptor& a, const Descriptor& b) {
  const double lo = std::min(a.speed, b.speed), hi = std::max(a.speed, b.speed);
  return AxisAngleDeg(a, b) >= 45.0 || (hi > 0 && (lo <= 0 || hi / lo >= 2.0));
}

int CountDistinct(const std::vector<Descriptor>& ds) {
  std::vector<const Descriptor*> kept;
  for (const Descriptor& d : ds) {
    bool distinct = true;
    for (const Descriptor* k : kept) distinct = distinct && Distinct(d, *k);
    if (distinct) kept.push_back(&d);
  }
  return static_cast<int>(kept.size());
}

bool IsRoll(const Descriptor& d) { return d.coherence >= kRollCoherence && d.speed >= kRollSpeed; }

int CountDistinctRolls(const std::vector<Descriptor>& ds) {
  std::vector<Descriptor> rolls;
  for (const Descriptor& d : ds) {
    if (IsRoll(d)) rolls.push_back(d);
  }
  return CountDistinct(rolls);
}

bool Reproduces(const Descriptor& replay, const Descriptor& target, double speed_tol,
                double axis_tol_deg) {
  if (!(target.speed > 0)) return false;
  return std::abs(replay.speed - target.speed) <= speed_tol * target.speed &&
         AxisAngleDeg(replay, target) <= axis_tol_deg;
}

Clustering ClusterWindows(const Trajectory& traj, int begin, int end, int window_steps,
                          double body_length_m, int max_k, std::uint64_t seed, int omega_offset) {
  RequireOmega(traj, omega_offset);
  if (window_steps < 2 || max_k < 1) throw std::invalid_argument("ClusterWindows: bad arguments");
  std::vector<std::array<double, 4>> f;
  end = std::min(end, static_cast<int>(traj.steps()));
  for (int w = std::max(0, begin); w + window_steps <= end; w += window_steps) {
    const Descriptor d =
        DescribeSphereRange(traj, w, w + window_steps, body_length_m, omega_offset);
    f.push_back({d.coherence * d.axis[0], d.coherence * d.axis[1], d.coherence * d.axis[2],
                 std::log(std::max(d.speed, 0.01))});
  }
  Clustering out;
  const int n = static_cast<int>(f.size());
  if (n == 0) return out;
  auto dist2 = [](const std::array<double, 4>& a, const std::array<double, 4>& b) {
    double s = 0;
    for (std::size_t i = 0; i < 4; ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
    return s;
  };
  std::mt19937_64 rng(seed);
  double best_bic = std::numeric_limits<double>::infinity();
  for (int k = 1; k <= std::min(max_k, n); ++k) {
    double best_sse = std::numeric_limits<double>::infinity();
    std::vector<int> best_labels;
    for (int restart = 0; restart < 20; ++restart) {
      // k-means++ seeding.
      std::vector<std::array<double, 4>> c;
      c.push_back(f[std::uniform_int_distribution<int>(0, n - 1)(rng)]);
      while (static_cast<int>(c.size()) < k) {
        std::vector<double> d2(static_cast<std::size_t>(n));
        for (int i = 0; i < n; ++i) {
          double m = std::numeric_limits<double>::infinity();
          for (const auto& cc : c) m = std::min(m, dist2(f[static_cast<std::size_t>(i)], cc));
          d2[static_cast<std::size_t>(i)] = m;
        }
        std::discrete_distribution<int> pick(d2.begin(), d2.end());
        c.push_back(f[static_cast<std::size_t>(pick(rng))]);
      }
      std::vector<int> labels(static_cast<std::size_t>(n), 0);
      for (int iter = 0; iter < 100; ++iter) {
        bool changed = false;
        for (int i = 0; i < n; ++i) {
          int arg = 0;
          for (int j = 1; j < k; ++j) {
            if (dist2(f[static_cast<std::size_t>(i)], c[static_cast<std::size_t>(j)]) <
                dist2(f[static_cast<std::size_t>(i)], c[static_cast<std::size_t>(arg)]))
              arg = j;
          }
          changed = changed || labels[static_cast<std::size_t>(i)] != arg;
          labels[static_cast<std::size_t>(i)] = arg;
        }
        std::vector<std::array<double, 4>> sum(static_cast<std::size_t>(k), {0, 0, 0, 0});
        std::vector<int> cnt(static_cast<std::size_t>(k), 0);
        for (int i = 0; i < n; ++i) {
          const auto l = static_cast<std::size_t>(labels[static_cast<std::size_t>(i)]);
          for (std::size_t q = 0; q < 4; ++q) sum[l][q] += f[static_cast<std::size_t>(i)][q];
          ++cnt[l];
        }
        for (std::size_t j = 0; j < static_cast<std::size_t>(k); ++j) {
          if (cnt[j] > 0) {
            for (std::size_t q = 0; q < 4; ++q) c[j][q] = sum[j][q] / cnt[j];
          }
        }
        if (!changed && iter > 0) break;
      }
      double sse = 0;
      for (int i = 0; i < n; ++i) {
        sse += dist2(f[static_cast<std::size_t>(i)],
                     c[static_cast<std::size_t>(labels[static_cast<std::size_t>(i)])]);
      }
      if (sse < best_sse) {
        best_sse = sse;
        best_labels = labels;
      }
    }
    // Spherical Gaussian with one shared variance: −2 log L = n d log(σ²) (+ const),
    // parameters k·d means + 1 variance + (k − 1) weights.
    const double d = 4.0;
    const double var = std::max(best_sse / (n * d), 1e-12);
    const double params = k * d + 1 + (k - 1);
    const double bic = n * d * std::log(var) + params * std::log(static_cast<double>(n));
    out.bic.push_back(bic);
    if (bic < best_bic) {
      best_bic = bic;
      out.k = k;
      out.window_labels = best_labels;
    }
  }
  return out;
}

std::vector<int> AxisClusterLabels(const Trajectory& traj, int begin, int end, int k,
                                   double max_angle_deg, double smooth_steps, double body_length_m,
                                   std::uint64_t seed, int omega_offset) {
  RequireOmega(traj, omega_offset);
  if (k < 1 || !(max_angle_deg > 0) || !(smooth_steps >= 1) || !(body_length_m > 0))
    throw std::invalid_argument("AxisClusterLabels: bad arguments");
  const int T = static_cast<int>(traj.steps());
  begin = std::max(0, begin);
  end = std::min(end, T);
  std::vector<int> labels(static_cast<std::size_t>(T), -1);
  using V3 = std::array<double, 3>;
  auto unit = [](V3 v) {
    const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (n > 1e-12) {
      for (double& c : v) c /= n;
    }
    return std::pair<V3, bool>{v, n > 1e-12};
  };
  auto dot = [](const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  // The smoothed direction of every rolling step.
  std::vector<V3> f;
  std::vector<int> at;
  V3 ema{0, 0, 0};
  const double rate = 1.0 / smooth_steps;
  const std::size_t ns = static_cast<std::size_t>(traj.num_sensors);
  for (int t = begin; t < end; ++t) {
    const double* w =
        &traj.sensors[static_cast<std::size_t>(t) * ns + static_cast<std::size_t>(omega_offset)];
    const auto [dir, ok] = unit({w[0], w[1], w[2]});
    if (!ok) continue;
    for (std::size_t i = 0; i < 3; ++i) ema[i] += rate * (dir[i] - ema[i]);
    const auto [smooth, moving] = unit(ema);
    if (!moving || traj.speed[static_cast<std::size_t>(t)] < kRollSpeed * body_length_m) continue;
    f.push_back(smooth);
    at.push_back(t);
  }
  const int n = static_cast<int>(f.size());
  if (n == 0) return labels;
  k = std::min(k, n);
  std::mt19937_64 rng(seed);
  std::vector<V3> best_c;
  double best_score = -std::numeric_limits<double>::infinity();
  std::vector<int> assign(static_cast<std::size_t>(n), 0);
  for (int restart = 0; restart < 10; ++restart) {
    std::vector<V3> c{
        f[static_cast<std::size_t>(std::uniform_int_distribution<int>(0, n - 1)(rng))]};
    while (static_cast<int>(c.size()) < k) {
      std::vector<double> d(static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) {
        double m = std::numeric_limits<double>::infinity();
        for (const V3& cc : c) m = std::min(m, 1.0 - dot(f[static_cast<std::size_t>(i)], cc));
        d[static_cast<std::size_t>(i)] = std::max(0.0, m);
      }
      std::discrete_distribution<int> pick(d.begin(), d.end());
      c.push_back(f[static_cast<std::size_t>(pick(rng))]);
    }
    double score = 0;
    for (int iter = 0; iter < 50; ++iter) {
      bool changed = false;
      score = 0;
      std::vector<V3> sum(static_cast<std::size_t>(k), V3{0, 0, 0});
      for (int i = 0; i < n; ++i) {
        int arg = 0;
        for (int j = 1; j < k; ++j) {
          if (dot(f[static_cast<std::size_t>(i)], c[static_cast<std::size_t>(j)]) >
              dot(f[static_cast<std::size_t>(i)], c[static_cast<std::size_t>(arg)]))
            arg = j;
        }
        changed = changed || assign[static_cast<std::size_t>(i)] != arg;
        assign[static_cast<std::size_t>(i)] = arg;
        score += dot(f[static_cast<std::size_t>(i)], c[static_cast<std::size_t>(arg)]);
        for (std::size_t q = 0; q < 3; ++q)
          sum[static_cast<std::size_t>(arg)][q] += f[static_cast<std::size_t>(i)][q];
      }
      for (int j = 0; j < k; ++j) {
        const auto [u, ok] = unit(sum[static_cast<std::size_t>(j)]);
        if (ok) c[static_cast<std::size_t>(j)] = u;
      }
      if (!changed && iter > 0) break;
    }
    if (score > best_score) {
      best_score = score;
      best_c = c;
    }
  }
  // Label the steps within the angle of their nearest direction; number by size.
  const double min_cos = std::cos(max_angle_deg * M_PI / 180.0);
  std::vector<int> raw(static_cast<std::size_t>(n), -1), count(static_cast<std::size_t>(k), 0);
  for (int i = 0; i < n; ++i) {
    int arg = 0;
    for (int j = 1; j < k; ++j) {
      if (dot(f[static_cast<std::size_t>(i)], best_c[static_cast<std::size_t>(j)]) >
          dot(f[static_cast<std::size_t>(i)], best_c[static_cast<std::size_t>(arg)]))
        arg = j;
    }
    if (dot(f[static_cast<std::size_t>(i)], best_c[static_cast<std::size_t>(arg)]) >= min_cos) {
      raw[static_cast<std::size_t>(i)] = arg;
      ++count[static_cast<std::size_t>(arg)];
    }
  }
  std::vector<int> order(static_cast<std::size_t>(k));
  for (int j = 0; j < k; ++j) order[static_cast<std::size_t>(j)] = j;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return count[static_cast<std::size_t>(a)] > count[static_cast<std::size_t>(b)];
  });
  std::vector<int> rank(static_cast<std::size_t>(k), -1);
  for (int r = 0; r < k; ++r) {
    if (count[static_cast<std::size_t>(order[static_cast<std::size_t>(r)])] > 0)
      rank[static_cast<std::size_t>(order[static_cast<std::size_t>(r)])] = r;
  }
  for (int i = 0; i < n; ++i) {
    if (raw[static_cast<std::size_t>(i)] >= 0)
      labels[static_cast<std::size_t>(at[static_cast<std::size_t>(i)])] =
          rank[static_cast<std::size_t>(raw[static_cast<std::size_t>(i)])];
  }
  return labels;
}

SettledSegmentation SettledLabels(const Trajectory& traj,
                                  const std::vector<std::pair<int, int>>& holds, int steps,
                                  int settle_steps, int max_groups, double body_length_m,
                                  int omega_offset) {
  RequireOmega(traj, omega_offset);
  if (steps < 0 || steps > static_cast<int>(traj.steps()) || settle_steps < 0 || max_groups < 1 ||
      !(body_length_m > 0)) {
    throw std::invalid_argument(
        "SettledLabels: steps in [0, trajectory], settle_steps >= 0, max_groups >= 1 and a "
        "positive body length");
  }
  SettledSegmentation out;
  out.labels.assign(static_cast<std::size_t>(steps), -1);
  std::vector<int> founder;  // per group: its founding stretch
  std::vector<int> group_steps;
  std::vector<int> group_of;  // per stretch
  for (const auto& [hold_begin, hold_end] : holds) {
    SettledStretch st;
    st.begin = std::max(0, hold_begin + settle_steps);
    st.end = std::min(hold_end, steps);
    if (st.end - st.begin < 4) continue;  // nothing left to describe in halves
    const int mid = st.begin + (st.end - st.begin) / 2;
    st.first = DescribeSphereRange(traj, st.begin, mid, body_length_m, omega_offset);
    st.second = DescribeSphereRange(traj, mid, st.end, body_length_m, omega_offset);
    st.whole = DescribeSphereRange(traj, st.begin, st.end, body_length_m, omega_offset);
    st.settled = IsRoll(st.first) && IsRoll(st.second) && Reproduces(st.second, st.first);
    int g = -1;
    if (st.settled) {
      for (std::size_t k = 0; k < founder.size() && g < 0; ++k) {
        if (Reproduces(st.whole, out.stretches[static_cast<std::size_t>(founder[k])].whole)) {
          g = static_cast<int>(k);
        }
      }
      if (g < 0) {
        g = static_cast<int>(founder.size());
        founder.push_back(static_cast<int>(out.stretches.size()));
        group_steps.push_back(0);
      }
      group_steps[static_cast<std::size_t>(g)] += st.end - st.begin;
    }
    group_of.push_back(g);
    out.stretches.push_back(st);
  }
  // Number the groups by steps, largest first (ties: found first).
  std::vector<int> order(founder.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return group_steps[static_cast<std::size_t>(a)] > group_steps[static_cast<std::size_t>(b)];
  });
  std::vector<int> rank(founder.size(), -1);
  for (std::size_t r = 0; r < order.size() && static_cast<int>(r) < max_groups; ++r) {
    rank[static_cast<std::size_t>(order[r])] = static_cast<int>(r);
  }
  for (std::size_t i = 0; i < out.stretches.size(); ++i) {
    SettledStretch& st = out.stretches[i];
    if (group_of[i] < 0) continue;
    st.label = rank[static_cast<std::size_t>(group_of[i])];
    if (st.label < 0) continue;
    for (int s = st.begin; s < st.end; ++s) out.labels[static_cast<std::size_t>(s)] = st.label;
  }
  return out;
}

double AdjustedRandIndex(const std::vector<int>& a, const std::vector<int>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("AdjustedRandIndex: sizes differ");
  std::map<std::pair<int, int>, double> nij;
  std::map<int, double> ai, bj;
  double n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i] < 0 || b[i] < 0) continue;
    nij[{a[i], b[i]}] += 1;
    ai[a[i]] += 1;
    bj[b[i]] += 1;
    n += 1;
  }
  auto c2 = [](double x) { return x * (x - 1) / 2; };
  double index = 0, sa = 0, sb = 0;
  for (const auto& [k, v] : nij) index += c2(v);
  for (const auto& [k, v] : ai) sa += c2(v);
  for (const auto& [k, v] : bj) sb += c2(v);
  if (n < 2) return 0;
  const double expected = sa * sb / c2(n);
  const double max = (sa + sb) / 2;
  return max - expected == 0 ? 1.0 : (index - expected) / (max - expected);
}

}  // namespace direx::monitor
