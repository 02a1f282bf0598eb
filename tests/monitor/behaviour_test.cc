// Behaviour metrics on synthetic trajectories whose answers are known. Each test
// names the wrong definition it rules out.
#include "monitor/behaviour.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>

namespace direx::monitor {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Point {
  double x, y;
};

// A trajectory of `seconds` at 100 Hz whose planar position is `path(t)`; 6 sensors, the
// last three hold ω_body / 5 from `omega(t)` (zero by default).
Trajectory Make(double seconds, const std::function<Point(double)>& path,
                const std::function<std::array<double, 3>(double)>& omega = nullptr) {
  Trajectory tr;
  tr.control_dt = 0.01;
  tr.num_sensors = 6;
  tr.num_motors = 3;
  const auto n = static_cast<std::size_t>(std::llround(seconds / tr.control_dt));
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * tr.control_dt;
    const Point p = path(t);
    const Point q = path(t + 1e-6);
    tr.t.push_back(t);
    tr.px.push_back(p.x);
    tr.py.push_back(p.y);
    tr.pz.push_back(0.5);
    tr.vx.push_back((q.x - p.x) / 1e-6);
    tr.vy.push_back((q.y - p.y) / 1e-6);
    tr.speed.push_back(std::hypot(tr.vx.back(), tr.vy.back()));
    tr.up_z.push_back(1);
    const std::array<double, 3> w = omega ? omega(t) : std::array<double, 3>{0, 0, 0};
    for (double v : {0.0, 0.0, 1.0, w[0] / 5, w[1] / 5, w[2] / 5}) {
      tr.sensors.push_back(v);
      tr.clean.push_back(v);
    }
    for (int j = 0; j < 3; ++j) tr.motors.push_back(0);
    for (auto* v : {&tr.tle, &tr.xi_sq, &tr.tle_mean, &tr.xi_sq_mean}) v->push_back(0);
  }
  return tr;
}

// At rest until t0, then straight along x at v.
std::function<Point(double)> StartAt(double t0, double v) {
  return [=](double t) { return Point{t < t0 ? 0.0 : v * (t - t0), 0.0}; };
}

TEST(Onset, IsTheStartOfMotionNotTheEndOfAWindow) {
  // The old definition (end of the first 5 s window above threshold) cannot be below 5 s.
  const Trajectory tr = Make(20, StartAt(1.0, 1.0));
  const MotionSummary m = SummariseMotion(tr, MotionParams{});
  // Exponential smoothing, tau 1 s: crossing at t0 + ln(1 / 0.8) = 1.22 s.
  EXPECT_NEAR(m.onset_s, 1.0 + std::log(1.0 / 0.8), 0.02);
  EXPECT_GE(OnsetTime(tr, 5.0, 0.2), 5.0);  // the superseded metric, for contrast
}

TEST(Onset, ScalesWithTheBodyAndIgnoresSlowCreep) {
  // A body 2 m across moving at 0.3 m/s moves 0.15 L/s: below 0.2 L/s, no onset (an
  // absolute 0.2 m/s threshold would call it rolling).
  MotionParams big;
  big.body_length_m = 2.0;
  EXPECT_TRUE(std::isnan(SummariseMotion(Make(20, StartAt(1.0, 0.3)), big).onset_s));
  // The same motion in body lengths gives the same numbers for any size.
  const MotionSummary small = SummariseMotion(Make(20, StartAt(2.0, 0.7)), MotionParams{});
  const MotionSummary large = SummariseMotion(Make(20, StartAt(2.0, 1.4)), big);
  EXPECT_NEAR(small.onset_s, large.onset_s, 1e-9);
  EXPECT_NEAR(small.travel_rate, large.travel_rate, 1e-9);
  EXPECT_NEAR(small.travel_rate, 0.7 * 18 / 19.99, 1e-3);
}

TEST(Onset, NeverForJitterInPlace) {
  // 5 mm at 3 Hz: an instantaneous speed of up to 0.09 m/s, no coherent motion. A
  // threshold on the unsmoothed speed with a lower threshold would fire; here nothing may.
  const Trajectory tr = Make(30, [](double t) {
    return Point{0.005 * std::sin(2 * kPi * 3 * t), 0.0};
  });
  MotionParams p;
  p.onset_threshold = 0.05;
  EXPECT_TRUE(std::isnan(SummariseMotion(tr, p).onset_s));
}

TEST(TravelAndSway, OscillationInPlaceIsSwayNotTravel) {
  // 5 cm at 2 Hz in place: RMS speed 2π·2·0.05/√2 = 0.44 L/s, travel 0. The old
  // hexapod mean_speed (mean |v|) reported 0.4 here, as if it travelled.
  const double a = 0.05, f = 2.0;
  // The sway smoother passes the share ωτ/√(1 + ω²τ²) of a sinusoid.
  const double wt = 2 * kPi * f * MotionParams{}.sway_smoothing_s;
  const Trajectory tr = Make(60, [=](double t) {
    return Point{a * std::sin(2 * kPi * f * t), 0.0};
  });
  const MotionSummary m = SummariseMotion(tr, MotionParams{});
  EXPECT_LT(m.travel_rate, 0.002);
  EXPECT_LT(m.windowed_travel_rate, 0.02);
  EXPECT_NEAR(m.sway_rms, 2 * kPi * f * a / std::sqrt(2.0) * wt / std::sqrt(1 + wt * wt), 0.01);
  EXPECT_NEAR(m.path_rate, 4 * a * f, 0.01);  // 4 amplitudes per period
  EXPECT_TRUE(std::isnan(m.onset_s));
  EXPECT_EQ(m.moving_fraction, 0.0);
}

TEST(TravelAndSway, StraightRollIsTravelWithoutSway) {
  const MotionSummary m = SummariseMotion(Make(60, StartAt(0.0, 0.5)), MotionParams{});
  EXPECT_NEAR(m.travel_rate, 0.5, 1e-3);
  EXPECT_NEAR(m.windowed_travel_rate, 0.5, 1e-3);
  EXPECT_NEAR(m.path_rate, 0.5, 1e-3);
  // Only the start transient (0.5 L/s decaying with tau 0.25 s) is off the smoothed velocity.
  EXPECT_LT(m.sway_rms, 0.03);
  EXPECT_GT(m.moving_fraction, 0.95);
}

TEST(TravelAndSway, CirclesTravelPerWindowButNotOverTheRun) {
  // Radius 2 L at 1 L/s: one turn in 4π s ≈ 12.57 s; 5 turns end where they started.
  const double r = 2.0, period = 2 * kPi * r;
  const Trajectory tr = Make(5 * period + 0.005, [=](double t) {
    return Point{r * std::cos(2 * kPi * t / period), r * std::sin(2 * kPi * t / period)};
  });
  const MotionSummary m = SummariseMotion(tr, MotionParams{});
  EXPECT_LT(m.travel_rate, 0.01);
  // A 10 s chord of the circle: 2r sin(10 / (2r)) / 10 = 0.239 L/s.
  EXPECT_NEAR(m.windowed_travel_rate, 2 * r * std::sin(10.0 / (2 * r)) / 10, 0.01);
  EXPECT_NEAR(m.path_rate, 1.0, 0.01);
  // Turning at 0.5 rad/s is mostly not sway: ωτ/√(1 + ω²τ²) = 0.124 of the speed.
  EXPECT_NEAR(m.sway_rms, 0.124, 0.01);
}

TEST(RollingModes, CountsAxesWithTheirSenseAndSpeedBands) {
  // 20 s about +x, 20 s about -y, 20 s about +x again, at 1 L/s (band [0.8, 1.6)).
  auto omega = [](double t) -> std::array<double, 3> {
    if (t < 20) return {2, 0, 0};
    if (t < 40) return {0, -2, 0};
    return {2, 0, 0};
  };
  const RollingModes r = SummariseRollingModes(Make(60, StartAt(0.0, 1.0), omega), MotionParams{});
  EXPECT_EQ(r.modes_visited, 2);
  EXPECT_EQ(r.directions_visited, 2);
  EXPECT_EQ(r.mode_changes, 2);
  EXPECT_NEAR(r.occupancy_entropy_bits,
              -(2.0 / 3) * std::log2(2.0 / 3) - (1.0 / 3) * std::log2(1.0 / 3), 0.05);
  // The sense matters: rolling about -x is another mode than about +x.
  auto reversed = [](double t) -> std::array<double, 3> {
    return t < 30 ? std::array<double, 3>{2, 0, 0} : std::array<double, 3>{-2, 0, 0};
  };
  EXPECT_EQ(
      SummariseRollingModes(Make(60, StartAt(0.0, 1.0), reversed), MotionParams{}).modes_visited,
      2);
}

TEST(RollingModes, NoneWithoutCoherentRotationOrMotion) {
  // Spinning back and forth every 0.1 s: no coherent axis within a block.
  auto flicker = [](double t) -> std::array<double, 3> {
    return {std::fmod(t, 0.2) < 0.1 ? 2.0 : -2.0, 0, 0};
  };
  EXPECT_EQ(
      SummariseRollingModes(Make(30, StartAt(0.0, 1.0), flicker), MotionParams{}).modes_visited, 0);
  // Rotating but not moving (spinning in place): not a rolling mode.
  auto spin = [](double) -> std::array<double, 3> { return {0, 0, 3}; };
  const RollingModes still =
      SummariseRollingModes(Make(30, StartAt(100.0, 1.0), spin), MotionParams{});
  EXPECT_EQ(still.modes_visited, 0);
  EXPECT_EQ(still.labelled_fraction, 0.0);
}

TEST(RollingModes, RefusesSensorsWithoutAngularVelocity) {
  Trajectory tr = Make(5, StartAt(0.0, 1.0));
  RollingModeParams p;
  p.omega_offset = 4;  // 4 + 3 > 6 sensors
  EXPECT_THROW(SummariseRollingModes(tr, MotionParams{}, p), std::invalid_argument);
}

}  // namespace
}  // namespace direx::monitor
