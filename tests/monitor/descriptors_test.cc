// Descriptors and the axis-cluster segmentation on synthetic sphere trajectories whose
// answers are known (docs/primitives.md).
#include "monitor/descriptors.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

namespace direx::monitor {
namespace {

using V3 = std::array<double, 3>;

// Rolls about body axis `axis[i]` at `speeds[i]` m/s for `seconds[i]` each, with ω noise
// of `noise` (relative), 100 Hz, 6 sensors (ω in 3..5).
Trajectory RollsAt(const std::vector<V3>& axis, const std::vector<double>& seconds,
                   const std::vector<double>& speeds, double noise, std::uint64_t seed) {
  Trajectory tr;
  tr.control_dt = 0.01;
  tr.num_sensors = 6;
  tr.num_motors = 3;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01;
  double x = 0;
  for (std::size_t b = 0; b < axis.size(); ++b) {
    const int steps = static_cast<int>(std::lround(seconds[b] / tr.control_dt));
    const double speed = speeds[b];
    for (int k = 0; k < steps; ++k) {
      tr.t.push_back(static_cast<double>(tr.t.size()) * tr.control_dt);
      x += speed * tr.control_dt;
      tr.px.push_back(x);
      tr.py.push_back(0);
      tr.pz.push_back(0.5);
      tr.vx.push_back(speed);
      tr.vy.push_back(0);
      tr.speed.push_back(speed);
      tr.up_z.push_back(1);
      for (int i = 0; i < 3; ++i) tr.sensors.push_back(0);
      for (int i = 0; i < 3; ++i)
        tr.sensors.push_back(axis[b][static_cast<std::size_t>(i)] + noise * n01(rng));
      for (int i = 0; i < 3; ++i) tr.motors.push_back(0);
    }
  }
  return tr;
}

Trajectory Rolls(const std::vector<V3>& axis, const std::vector<double>& seconds, double speed,
                 double noise, std::uint64_t seed) {
  return RollsAt(axis, seconds, std::vector<double>(axis.size(), speed), noise, seed);
}

TEST(Descriptors, OnlyCoherentMovingBehavioursCountAsDistinctRolls) {
  Descriptor roll_x{1.0, {1, 0, 0}, 0.95, 0, 100};
  Descriptor roll_y{1.0, {0, 1, 0}, 0.95, 0, 100};
  Descriptor mixture{1.0, {0, 0, 1}, 0.3, 0, 100};    // a mean axis that no roll has
  Descriptor resting{0.05, {0, 0, -1}, 0.9, 0, 100};  // coherent, but it does not move
  EXPECT_TRUE(IsRoll(roll_x));
  EXPECT_FALSE(IsRoll(mixture));
  EXPECT_FALSE(IsRoll(resting));
  // The old count takes the mixture and the resting one as two more behaviours.
  EXPECT_EQ(CountDistinct({roll_x, roll_y, mixture, resting}), 4);
  EXPECT_EQ(CountDistinctRolls({roll_x, roll_y, mixture, resting}), 2);
}

TEST(AxisClusterLabels, SeparatesThreeRollsAndRecognisesOneWhenItReturns) {
  const V3 ax{1, 0, 0}, ay{0, 1, 0}, az{0, 0.6, 0.8};
  const Trajectory tr = Rolls({ax, ay, az, ax}, {20, 10, 5, 10}, 1.0, 0.2, 7);
  const std::vector<int> labels = AxisClusterLabels(tr, 100, 4500, 3, 20, 50, 1.0, 3);
  ASSERT_EQ(labels.size(), tr.steps());
  // Numbered by size: x (30 s) first, then y (10 s), then z (5 s).
  auto label_at = [&](double s) { return labels[static_cast<std::size_t>(s * 100)]; };
  EXPECT_EQ(label_at(10), 0);
  EXPECT_EQ(label_at(25), 1);
  EXPECT_EQ(label_at(33), 2);
  EXPECT_EQ(label_at(40), 0);    // the returning roll gets its first label again
  EXPECT_EQ(label_at(0.5), -1);  // before `begin`
  // Steps in a switch (the smoothed axis between two rolls) are left out.
  int unlabelled_after_switch = 0;
  for (int t = 2000; t < 2100; ++t)
    unlabelled_after_switch += labels[static_cast<std::size_t>(t)] < 0;
  EXPECT_GT(unlabelled_after_switch, 10);
}

TEST(AxisClusterLabels, LeavesRestingStepsOutAndRefusesBadArguments) {
  const Trajectory still = Rolls({{1, 0, 0}}, {5}, 0.05, 0.1, 1);  // 0.05 L/s: not rolling
  for (int l : AxisClusterLabels(still, 0, 500, 2, 20, 50, 1.0, 1)) EXPECT_EQ(l, -1);
  EXPECT_THROW(AxisClusterLabels(still, 0, 500, 0, 20, 50, 1.0, 1), std::invalid_argument);
  EXPECT_THROW(AxisClusterLabels(still, 0, 500, 2, std::nan(""), 50, 1.0, 1),
               std::invalid_argument);
  Trajectory no_omega = still;
  no_omega.num_sensors = 3;
  EXPECT_THROW(AxisClusterLabels(no_omega, 0, 500, 2, 20, 50, 1.0, 1), std::invalid_argument);
}

// Holds of 20 s after 10 s of learning, settled after 5 s: (1) one roll about x; (2) x, then
// y halfway; (3) x again, now at half the speed in the second half; (4) x as in (1); (5) z.
// Learning stretches roll about a drifting mixture.
TEST(SettledLabels, StoresHoldsThatKeepOneRollAndGroupsTheSameRoll) {
  const V3 x{1, 0, 0}, y{0, 1, 0}, z{0, 0, 1}, mix{0.5, 0.5, 0.7};
  const Trajectory tr = RollsAt({mix, x, mix, x, y, mix, x, x, mix, x, mix, z},
                                {10, 20, 10, 12.5, 7.5, 10, 12.5, 7.5, 10, 20, 10, 20},
                                {1, 1, 1, 1, 1, 1, 1, 0.5, 1, 1.1, 1, 0.8}, 0.2, 4);
  const std::vector<std::pair<int, int>> holds = {
      {1000, 3000}, {4000, 6000}, {7000, 9000}, {10000, 12000}, {13000, 15000}};
  const int steps = static_cast<int>(tr.steps());
  const SettledSegmentation seg = SettledLabels(tr, holds, steps, 500, 8, 1.0);
  ASSERT_EQ(seg.stretches.size(), 5u);
  EXPECT_EQ(seg.stretches[0].begin, 1500);
  EXPECT_EQ(seg.stretches[0].end, 3000);
  EXPECT_TRUE(seg.stretches[0].settled);
  EXPECT_FALSE(seg.stretches[1].settled);  // the axis turned
  EXPECT_FALSE(seg.stretches[2].settled);  // the speed halved
  EXPECT_TRUE(seg.stretches[3].settled);
  EXPECT_TRUE(seg.stretches[4].settled);
  // x twice is the larger group (0), z the other; unsettled holds and learning stay out.
  EXPECT_EQ(seg.stretches[0].label, 0);
  EXPECT_EQ(seg.stretches[3].label, 0);
  EXPECT_EQ(seg.stretches[4].label, 1);
  EXPECT_EQ(seg.stretches[1].label, -1);
  ASSERT_EQ(static_cast<int>(seg.labels.size()), steps);
  EXPECT_EQ(seg.labels[1499], -1);
  EXPECT_EQ(seg.labels[1500], 0);
  EXPECT_EQ(seg.labels[5500], -1);
  EXPECT_EQ(seg.labels[11999], 0);
  EXPECT_EQ(seg.labels[14000], 1);
  EXPECT_EQ(seg.labels[12500], -1);  // learning
  // At most one group: z is left out.
  const SettledSegmentation one = SettledLabels(tr, holds, steps, 500, 1, 1.0);
  EXPECT_EQ(one.stretches[4].label, -1);
  EXPECT_EQ(one.labels[14000], -1);
  EXPECT_EQ(one.labels[2000], 0);
}

TEST(SettledLabels, ClipsHoldsToTheStreamAndRefusesBadArguments) {
  const Trajectory tr = Rolls({{1, 0, 0}}, {30}, 1.0, 0.1, 5);
  // The second hold runs past the stream, the third starts after it.
  const SettledSegmentation seg =
      SettledLabels(tr, {{0, 1000}, {2000, 4000}, {5000, 6000}}, 3000, 200, 8, 1.0);
  ASSERT_EQ(seg.stretches.size(), 2u);
  EXPECT_EQ(seg.stretches[1].end, 3000);
  EXPECT_EQ(seg.stretches[1].label, 0);  // the same roll as the first hold
  EXPECT_THROW(SettledLabels(tr, {}, 3001, 0, 8, 1.0), std::invalid_argument);
  EXPECT_THROW(SettledLabels(tr, {}, 3000, 0, 0, 1.0), std::invalid_argument);
  Trajectory no_omega = tr;
  no_omega.num_sensors = 3;
  EXPECT_THROW(SettledLabels(no_omega, {}, 3000, 0, 8, 1.0), std::invalid_argument);
}

}  // namespace
}  // namespace direx::monitor
