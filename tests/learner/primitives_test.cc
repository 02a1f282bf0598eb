#include "learner/primitives.h"

#include <gtest/gtest.h>

#include <cmath>

namespace direx::learner {
namespace {

constexpr int kSensors = 3, kMotors = 2;

// Behaviour b at step t: sensors on a cycle of its own period, motors a map of its own.
void Sample(int b, int t, Eigen::VectorXd& x, Eigen::VectorXd& y) {
  const double period = b == 0 ? 40.0 : 97.0;
  const double ph = 2 * M_PI * t / period;
  x.resize(kSensors);
  y.resize(kMotors);
  if (b == 0) {
    x << std::sin(ph), std::cos(ph), 0.1;
    y << 0.6 * std::sin(ph + 0.5), -0.4 * x[1];
  } else {
    x << 0.2, std::sin(ph), std::sin(2 * ph);
    y << -0.5 * x[2], 0.7 * std::cos(ph);
  }
}

EsnParams Esn(std::uint64_t seed) {
  EsnParams p;
  p.reservoir_size = 60;
  p.input_size = kSensors + kMotors;
  p.output_size = kMotors;
  p.spectral_radius = 0.8;
  p.leak_rate = 0.8;
  p.input_scaling = 0.5;
  p.bias_scaling = 0.2;
  p.seed = seed;
  return p;
}

SegmenterParams Seg() {
  SegmenterParams s;
  s.window = 200;
  s.washout = 50;
  s.evidence_threshold = 0.9;
  s.evidence_tau_steps = 20;
  return s;
}

// Ground truth of the stream A (0..1999), B (2000..3999), A (4000..5999).
int Truth(int t) { return t >= 2000 && t < 4000 ? 1 : 0; }

PrimitiveTrainer Stream(std::uint64_t seed) {
  PrimitiveTrainer trainer(Esn(seed), kSensors, kMotors, Seg());
  Eigen::VectorXd x, y;
  for (int t = 0; t < 6000; ++t) {
    Sample(Truth(t), t, x, y);
    trainer.Add(x, y);
  }
  return trainer;
}

TEST(PrimitiveTrainer, FindsTwoBehavioursAndRecognisesTheFirstWhenItReturns) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const PrimitiveTrainer trainer = Stream(seed);
    const TrainedPrimitives p = trainer.Train();
    ASSERT_EQ(p.network.primitives.size(), 2u) << "seed " << seed;
    // Labels agree with the truth (up to the found order) on the labelled steps,
    // including the return of A that no new window was needed for.
    int agree = 0, labelled = 0, return_labelled_a = 0;
    for (int t = 0; t < trainer.steps(); ++t) {
      const int l = p.labels[static_cast<std::size_t>(t)];
      if (l < 0) continue;
      ++labelled;
      agree += l == Truth(t);
      if (t >= 4200 && l == 0) ++return_labelled_a;
    }
    EXPECT_GT(labelled, 5000) << "seed " << seed;
    EXPECT_GT(static_cast<double>(agree) / labelled, 0.95) << "seed " << seed;
    EXPECT_GT(return_labelled_a, 1700) << "seed " << seed;
    for (double e : p.nrmse) EXPECT_LT(e, 0.2) << "seed " << seed;
  }
}

TEST(PrimitiveTrainer, IsDeterministicInTheStream) {
  const TrainedPrimitives a = Stream(7).Train(), b = Stream(7).Train();
  ASSERT_EQ(a.network.primitives.size(), b.network.primitives.size());
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_TRUE(a.network.W_out == b.network.W_out);
}

TEST(PrimitiveTrainer, RefusesBadSamplesAndParams) {
  PrimitiveTrainer trainer(Esn(1), kSensors, kMotors, Seg());
  Eigen::VectorXd x = Eigen::VectorXd::Zero(kSensors), y = Eigen::VectorXd::Zero(kMotors);
  x[1] = std::nan("");
  EXPECT_THROW(trainer.Add(x, y), std::invalid_argument);
  EXPECT_THROW(trainer.Add(Eigen::VectorXd::Zero(2), y), std::invalid_argument);
  SegmenterParams bad = Seg();
  bad.evidence_threshold = 1.5;
  EXPECT_THROW(PrimitiveTrainer(Esn(1), kSensors, kMotors, bad), std::invalid_argument);
  EXPECT_THROW(PrimitiveTrainer(Esn(1), kSensors, kMotors + 1, Seg()), std::invalid_argument);
  EXPECT_THROW(trainer.Train(), std::runtime_error);  // nothing found yet
}

// Labels from elsewhere (a descriptor-based cut) train the same way: the truth's labels give
// two primitives whose steps are the truth's, and the order of the labels is kept.
TEST(PrimitiveTrainer, TrainsOnLabelsFromElsewhere) {
  const PrimitiveTrainer trainer = Stream(3);
  std::vector<int> truth(6000);
  for (int t = 0; t < 6000; ++t) truth[static_cast<std::size_t>(t)] = t < 50 ? -1 : 1 - Truth(t);
  const TrainedPrimitives p = trainer.Train(truth);
  ASSERT_EQ(p.network.primitives.size(), 2u);
  EXPECT_EQ(p.labels, truth);
  EXPECT_EQ(p.steps[0], 2000);  // label 0 = behaviour B here
  EXPECT_EQ(p.found_at_step[0], 2000);
  EXPECT_EQ(p.found_at_step[1], 50);
  for (double e : p.nrmse) EXPECT_LT(e, 0.25);
  std::vector<int> bad = truth;
  bad[10] = Seg().max_behaviours;
  EXPECT_THROW(trainer.Train(bad), std::invalid_argument);
  EXPECT_THROW(trainer.Train(std::vector<int>(10, 0)), std::invalid_argument);
}

// The evidence is relative to the window a conceptor was made from, so a small aperture
// (a conceptor that gives its own states little energy) still recognises its behaviour.
TEST(PrimitiveTrainer, RecognisesABehaviourAtASmallEvidenceAperture) {
  SegmenterParams seg = Seg();
  seg.evidence_aperture = 0.5;
  PrimitiveTrainer trainer(Esn(5), kSensors, kMotors, seg);
  Eigen::VectorXd x, y;
  for (int t = 0; t < 6000; ++t) {
    Sample(Truth(t), t, x, y);
    trainer.Add(x, y);
  }
  EXPECT_EQ(trainer.behaviours(), 2);
  int agree = 0, labelled = 0;
  for (int t = 0; t < 6000; ++t) {
    const int l = trainer.labels()[static_cast<std::size_t>(t)];
    if (l < 0) continue;
    ++labelled;
    agree += l == Truth(t);
  }
  EXPECT_GT(labelled, 5000);
  EXPECT_GT(agree, 0.95 * labelled);
}

// Driven by a behaviour's sensors, the player under that behaviour's conceptor gives its
// motors; under the other conceptor it does clearly worse.
TEST(PrimitivePlayer, RegeneratesEachBehavioursMotorsFromItsSensors) {
  const TrainedPrimitives p = Stream(1).Train();
  ASSERT_EQ(p.network.primitives.size(), 2u);
  for (int b = 0; b < 2; ++b) {
    double err[2] = {0, 0}, var = 0;
    for (int k = 0; k < 2; ++k) {
      PrimitivePlayer player(p.network, kSensors, kMotors);
      player.Select(k, 0);
      Eigen::VectorXd x, y, out(kMotors);
      for (int t = 0; t < 1000; ++t) {
        Sample(b, t, x, y);
        player.Step(x, out);
        if (t < 200) continue;
        err[k] += (out - y).squaredNorm();
        if (k == 0) var += y.squaredNorm();
      }
    }
    // Primitive index = found order = behaviour index here (A first).
    EXPECT_LT(std::sqrt(err[b] / var), 0.25) << "behaviour " << b;
    EXPECT_GT(err[1 - b], 2.0 * err[b]) << "behaviour " << b;
  }
}

TEST(PrimitivePlayer, RefusesBadChoicesAndKeepsPlaying) {
  const TrainedPrimitives p = Stream(1).Train();
  PrimitivePlayer player(p.network, kSensors, kMotors);
  player.Select(1, 0);
  EXPECT_THROW(player.Select(2, 0), std::invalid_argument);
  EXPECT_THROW(player.Select(-1, 0), std::invalid_argument);
  Eigen::VectorXd w(2);
  w << std::nan(""), 0.5;
  EXPECT_THROW(player.Blend(w, 10), std::invalid_argument);
  w << 0.7, 0.7;
  EXPECT_THROW(player.Blend(w, 10), std::invalid_argument);
  EXPECT_THROW(player.Blend(Eigen::VectorXd::Ones(3) / 3, 10), std::invalid_argument);
  EXPECT_THROW(PrimitivePlayer(p.network, kSensors + 1, kMotors), std::invalid_argument);
  EXPECT_THROW(PrimitivePlayer(p.network, kSensors, kMotors + 1), std::invalid_argument);
  // After the refusals it still plays primitive 1 (the last good choice).
  PrimitivePlayer fresh(p.network, kSensors, kMotors);
  fresh.Select(1, 0);
  Eigen::VectorXd x, y, a(kMotors), b(kMotors);
  for (int t = 0; t < 300; ++t) {
    Sample(1, t, x, y);
    player.Step(x, a);
    fresh.Step(x, b);
  }
  EXPECT_TRUE(a == b);
}

TEST(PrimitivePlayer, MorphsLinearlyToABlend) {
  const TrainedPrimitives p = Stream(1).Train();
  PrimitivePlayer player(p.network, kSensors, kMotors);
  player.Select(0, 0);
  Eigen::VectorXd w(2);
  w << 0.5, 0.5;
  player.Blend(w, 100);
  Eigen::VectorXd x, y, out(kMotors);
  for (int t = 0; t < 99; ++t) {
    Sample(0, t, x, y);
    player.Step(x, out);
    EXPECT_TRUE(player.morphing());
  }
  Sample(0, 99, x, y);
  player.Step(x, out);
  EXPECT_FALSE(player.morphing());
}

// The player's cross-fade (two products, C never formed) steps as the conceptor
// (1 − λ) C_from + λ C_to would, and a switch in mid-fade starts from where the fade is.
TEST(PrimitivePlayer, CrossFadeStepsUnderTheLinearBlendAndASwitchStartsWhereItIs) {
  const TrainedPrimitives p = Stream(1).Train();
  ASSERT_GE(p.network.primitives.size(), 2u);
  const Eigen::MatrixXd& C0 = p.network.primitives[0].C;
  const Eigen::MatrixXd& C1 = p.network.primitives[1].C;
  PrimitivePlayer player(p.network, kSensors, kMotors);
  player.Select(0, 0);
  ConceptorState ref = MakeConceptorState(p.network);
  ref.C = C0;
  Eigen::VectorXd u = Eigen::VectorXd::Zero(kSensors + kMotors);
  Eigen::VectorXd x, y, out(kMotors);
  double max_diff = 0;
  auto step_both = [&](int t, const Eigen::MatrixXd& C) {
    Sample(0, t, x, y);
    player.Step(x, out);
    ref.C = C;
    u.head(kSensors) = x;
    ConceptorStep(p.network, ref, u);
    const Eigen::VectorXd ry = ref.y.cwiseMax(-1.0).cwiseMin(1.0);
    u.tail(kMotors) = ry;
    max_diff = std::max(max_diff, (out - ry).cwiseAbs().maxCoeff());
  };
  for (int t = 0; t < 10; ++t) step_both(t, C0);
  player.Select(1, 50);
  for (int t = 10; t < 30; ++t) step_both(t, C0 + (t - 9) / 50.0 * (C1 - C0));
  EXPECT_TRUE(player.morphing());
  // Back to 0 in mid-fade, from the blend of the last step (λ = 20/50).
  const Eigen::MatrixXd from = C0 + 20 / 50.0 * (C1 - C0);
  player.Select(0, 10);
  for (int t = 30; t < 40; ++t) step_both(t, from + (t - 29) / 10.0 * (C0 - from));
  EXPECT_FALSE(player.morphing());
  for (int t = 40; t < 60; ++t) step_both(t, C0);
  EXPECT_LT(max_diff, 1e-9);
  EXPECT_GT(out.norm(), 0);
}

}  // namespace
}  // namespace direx::learner
