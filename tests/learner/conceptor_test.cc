#include "learner/conceptor.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "learner/metrics.h"
#include "learner/signals.h"
#include "tests/learner/alloc_counter.h"

namespace direx::learner {
namespace {

constexpr double kTol = 1e-8;

template <typename F>
void ExpectThrowsNaming(F f, const std::string& name) {
  try {
    f();
    FAIL() << "no exception; expected one naming " << name;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

double MaxAbs(const Eigen::MatrixXd& a) { return a.cwiseAbs().maxCoeff(); }

void ExpectSpectrumInUnitInterval(const Eigen::MatrixXd& C) {
  const Eigen::VectorXd s = SymmetricEigenvalues(C);
  EXPECT_GE(s.minCoeff(), -1e-12);
  EXPECT_LE(s.maxCoeff(), 1.0 + 1e-12);
}

// Jaeger's demo reservoir (spec §2.10), smaller for speed.
EsnModel DemoReservoir(int n, std::uint64_t seed) {
  EsnParams p;
  p.reservoir_size = n;
  p.spectral_radius = 1.5;
  p.leak_rate = 1.0;
  p.input_scaling = 1.5;
  p.bias_scaling = 0.2;
  p.density = n <= 20 ? 1.0 : 10.0 / n;
  p.reservoir_distribution = Distribution::kUniform;
  p.input_distribution = Distribution::kNormal;
  p.bias_distribution = Distribution::kNormal;
  p.seed = seed;
  // Uniform weights U(-0.5, 0.5) before scaling: the scale drops out.
  return MakeReservoir(p);
}

// Correlation of a reservoir driven by white noise: full rank.
Eigen::MatrixXd FullRankR(int n, std::uint64_t seed) {
  const EsnModel res = DemoReservoir(n, seed);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd u(1, 600);
  for (int t = 0; t < 600; ++t) u(0, t) = g(rng);
  return Correlation(Drive(res, u, 100).X);
}

// Correlation of a reservoir driven by a period-5 pattern: rank 5.
Eigen::MatrixXd Period5R(int n, std::uint64_t seed) {
  return Correlation(Drive(DemoReservoir(n, seed), Periodic5(700, seed, false), 500).X);
}

class BooleanAlgebra : public ::testing::TestWithParam<bool> {
 protected:
  Eigen::MatrixXd R(std::uint64_t seed) const {
    return GetParam() ? Period5R(40, seed) : FullRankR(40, seed);
  }
};

TEST_P(BooleanAlgebra, ApertureAdaptationComposes) {
  const Eigen::MatrixXd r = R(1);
  for (double gamma : {0.3, 2.0, 7.0}) {
    const Eigen::MatrixXd lhs = AdaptAperture(ConceptorFromCorrelation(r, 10.0), gamma);
    EXPECT_LT(MaxAbs(lhs - ConceptorFromCorrelation(r, 10.0 * gamma)), kTol) << gamma;
    ExpectSpectrumInUnitInterval(lhs);
  }
}

TEST_P(BooleanAlgebra, AndOrOfItselfIsApertureAdaptation) {
  const Eigen::MatrixXd C = ConceptorFromCorrelation(R(2), 10.0);
  const Eigen::MatrixXd c_and_c = And(C, C);
  const Eigen::MatrixXd c_or_c = Or(C, C);
  EXPECT_LT(MaxAbs(c_and_c - AdaptAperture(C, 1.0 / std::sqrt(2.0))), kTol);
  EXPECT_LT(MaxAbs(c_or_c - AdaptAperture(C, std::sqrt(2.0))), kTol);
  ExpectSpectrumInUnitInterval(c_and_c);
  ExpectSpectrumInUnitInterval(c_or_c);
}

TEST_P(BooleanAlgebra, DeMorgan) {
  const Eigen::MatrixXd C = ConceptorFromCorrelation(R(3), 10.0);
  const Eigen::MatrixXd B = ConceptorFromCorrelation(R(4), 5.0);
  EXPECT_LT(MaxAbs(Or(C, B) - Not(And(Not(C), Not(B)))), kTol);
  EXPECT_LT(MaxAbs(And(C, B) - Not(Or(Not(C), Not(B)))), kTol);
  ExpectSpectrumInUnitInterval(And(C, B));
  ExpectSpectrumInUnitInterval(Or(C, B));
  ExpectSpectrumInUnitInterval(Not(C));
  // AND is inside both, OR contains both (Loewner order).
  EXPECT_GE(SymmetricEigenvalues(C - And(C, B)).minCoeff(), -1e-10);
  EXPECT_GE(SymmetricEigenvalues(Or(C, B) - B).minCoeff(), -1e-10);
}

TEST_P(BooleanAlgebra, OrOfOneApertureIsConceptorOfSummedCorrelations) {
  const Eigen::MatrixXd r = R(5), q = R(6);
  const Eigen::MatrixXd lhs =
      Or(ConceptorFromCorrelation(r, 10.0), ConceptorFromCorrelation(q, 10.0));
  EXPECT_LT(MaxAbs(lhs - ConceptorFromCorrelation(r + q, 10.0)), kTol);
  ExpectSpectrumInUnitInterval(lhs);
}

INSTANTIATE_TEST_SUITE_P(FullRankAndRankDeficient, BooleanAlgebra, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& param_info) {
                           return param_info.param ? std::string("RankDeficient")
                                                   : std::string("FullRank");
                         });

TEST(Conceptor, Period5CorrelationIsRankDeficient) {
  const Eigen::VectorXd s = SymmetricEigenvalues(Period5R(40, 1));
  // 5 eigenvalues carry the pattern; the rest are numerically zero.
  EXPECT_GT(s(s.size() - 5), 1e-4);
  EXPECT_LT(std::abs(s(s.size() - 6)), 1e-12);
}

TEST(Conceptor, EigenvaluesInUnitIntervalAndApertureMonotone) {
  const Eigen::MatrixXd r = FullRankR(30, 7);
  double last = 0.0;
  for (double a : {0.5, 1.0, 10.0, 100.0}) {
    const Eigen::MatrixXd C = ConceptorFromCorrelation(r, a);
    ExpectSpectrumInUnitInterval(C);
    EXPECT_GT(C.trace(), last);
    last = C.trace();
  }
}

TEST(Conceptor, NormGradientClosedFormMatchesFiniteDifference) {
  const Eigen::MatrixXd r = FullRankR(30, 8);
  const Eigen::VectorXd s = SymmetricEigenvalues(r);
  const double a = 7.0, h = 1e-5;
  const double fd = (ConceptorFromCorrelation(r, a * std::exp(h)).squaredNorm() -
                     ConceptorFromCorrelation(r, a * std::exp(-h)).squaredNorm()) /
                    (2 * h);
  EXPECT_NEAR(NormGradient(s, a), fd, 1e-5 * std::abs(fd));
}

TEST(Conceptor, AutoconceptorConvergesToTheBatchConceptor) {
  const EsnModel res = DemoReservoir(20, 5);
  const DrivenStates d = Drive(res, Sine(400, 8.8342522), 200);
  const Eigen::MatrixXd target = ConceptorFromCorrelation(Correlation(d.X), 3.0);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(20, 20);
  Eigen::VectorXd scratch(20);
  for (int pass = 0; pass < 300; ++pass)
    for (Eigen::Index t = 0; t < d.X.cols(); ++t)
      AutoconceptorUpdate(C, d.X.col(t), 0.02, 3.0, scratch);
  EXPECT_LT((C - target).norm() / target.norm(), 0.05);
}

TEST(Conceptor, BadInputNamesTheParameter) {
  const Eigen::MatrixXd r = FullRankR(10, 1);
  ExpectThrowsNaming([&] { ConceptorFromCorrelation(r, 0.0); }, "aperture");
  ExpectThrowsNaming([&] { ConceptorFromCorrelation(r, -1.0); }, "aperture");
  ExpectThrowsNaming([&] { AdaptAperture(r, 0.0); }, "gamma");
  ExpectThrowsNaming([&] { And(r, Eigen::MatrixXd::Identity(5, 5)); }, "B");
  Eigen::MatrixXd bad = r;
  bad(1, 2) = std::nan("");
  ExpectThrowsNaming([&] { ConceptorFromCorrelation(bad, 1.0); }, "R");
  const EsnModel res = DemoReservoir(10, 1);
  ExpectThrowsNaming([&] { Drive(res, Eigen::MatrixXd(1, 0), 0); }, "pattern");
  ExpectThrowsNaming([&] { Drive(res, Eigen::MatrixXd::Zero(2, 50), 0); }, "pattern");
  Eigen::MatrixXd nan_pattern = Eigen::MatrixXd::Zero(1, 50);
  nan_pattern(0, 3) = std::nan("");
  ExpectThrowsNaming([&] { Drive(res, nan_pattern, 0); }, "pattern");
  ExpectThrowsNaming([&] { LoadPatterns(res, {}, {}, {}, LoadingParams{}); }, "patterns");
  ExpectThrowsNaming([&] { LoadPatterns(res, {Sine(600, 9.0)}, {"a"}, {0.0}, LoadingParams{}); },
                     "aperture");
  ExpectThrowsNaming([&] { Morph({r, r}, {0.5, 0.6}); }, "weights");
}

// Jaeger's 4-pattern demo at N = 100, α = 10 (spec §2.10), phase aligned.
class JaegerDemo : public ::testing::Test {
 protected:
  void SetUp() override {
    reservoir_ = DemoReservoir(100, 11);
    patterns_ = {Sine(1500, 8.8342522), Sine(1500, 9.8342522), Periodic5(1500, 11, false),
                 Periodic5(1500, 11, true)};
    net_ = LoadPatterns(reservoir_, {patterns_[0], patterns_[1], patterns_[2], patterns_[3]},
                        {"sine1", "sine2", "p5", "p5noisy"}, {10, 10, 10, 10}, LoadingParams{},
                        &driven_);
  }
  double AlignedError(int j) {
    ConceptorState s = MakeConceptorState(net_);
    SelectPrimitive(net_, s, j);
    std::mt19937_64 rng(99 + static_cast<unsigned>(j));
    std::normal_distribution<double> g(0.0, 1.0);
    for (int i = 0; i < s.x.size(); ++i) s.x(i) = 0.5 * g(rng);
    Eigen::MatrixXd out(1, 200);
    Regenerate(net_, s, out);
    return PhaseAlignedNrmse(patterns_[static_cast<size_t>(j)].segment(500, 20), out.rightCols(100))
        .nrmse;
  }
  EsnModel reservoir_;
  std::vector<Eigen::RowVectorXd> patterns_;
  std::vector<DrivenStates> driven_;
  ConceptorNetwork net_;
};

TEST_F(JaegerDemo, RegeneratesAllFourPatterns) {
  for (int j = 0; j < 4; ++j) EXPECT_LT(AlignedError(j), 0.02) << "pattern " << j;
}

TEST_F(JaegerDemo, RegenerationDoesNotAllocate) {
  ConceptorState s = MakeConceptorState(net_);
  Eigen::VectorXd w = Eigen::VectorXd::Constant(4, 0.25);
  Eigen::VectorXd u = Eigen::VectorXd::Zero(1);
  Eigen::MatrixXd out(1, 50);
  const long before = g_allocations.load();
  SelectPrimitive(net_, s, 1);
  SelectBlend(net_, s, w);
  for (int i = 0; i < 10; ++i) ConceptorStep(net_, s);
  AutoconceptorStep(net_, s, 0.01, 10.0);
  ConceptorStep(net_, s, u);
  Regenerate(net_, s, out);
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST_F(JaegerDemo, MorphingPeriodIsMonotoneInTheWeight) {
  SetAperture(net_, 0, 4.0);
  SetAperture(net_, 1, 4.0);
  double last = 0.0;
  for (double mu : {0.0, 0.25, 0.5, 0.75, 1.0}) {
    ConceptorState s = MakeConceptorState(net_);
    Eigen::VectorXd w = Eigen::VectorXd::Zero(4);
    w(0) = 1.0 - mu;
    w(1) = mu;
    SelectBlend(net_, s, w);
    s.x = driven_[0].X.col(0);
    Eigen::MatrixXd out(1, 600);
    Regenerate(net_, s, out);
    const double period = MeanPeriod(out.rightCols(400));
    EXPECT_GT(period, last + 0.05) << "mu " << mu;
    last = period;
  }
}

TEST_F(JaegerDemo, ApertureSelectionByValidationBeatsFixedAperture) {
  const auto grid = ApertureGrid(1.0, 1e5, 2);
  for (int j = 0; j < 4; ++j) {
    const double fixed = ContinuationNrmse(net_, j, driven_[static_cast<size_t>(j)], 300, 100);
    SelectApertureByValidation(net_, j, driven_[static_cast<size_t>(j)], grid, 100, 3);
    const double chosen = ContinuationNrmse(net_, j, driven_[static_cast<size_t>(j)], 300, 100);
    EXPECT_LE(chosen, fixed * 1.0001) << "pattern " << j;
  }
}

TEST(ConceptorNetwork, IncrementalLoadingKeepsOldPatterns) {
  // Jaeger's memory-management set-up: washout 100, learn 100, α = 1000.
  const EsnModel res = DemoReservoir(100, 12);
  ConceptorNetwork net;
  net.reservoir = res;
  LoadingParams loading;
  loading.washout = 100;
  loading.ridge_out = 0.01;
  const std::vector<Eigen::RowVectorXd> patterns = {Sine(200, 10.0), Periodic5(200, 12, false)};
  std::vector<DrivenStates> driven(2);
  LoadIncrementally(net, patterns[0], "sine", 1000.0, loading, &driven[0]);
  const double first_alone = ContinuationNrmse(net, 0, driven[0], 10, 80);
  const double quota_one = Quota(net);
  LoadIncrementally(net, patterns[1], "p5", 1000.0, loading, &driven[1]);
  const double first_after = ContinuationNrmse(net, 0, driven[0], 10, 80);
  const double second = ContinuationNrmse(net, 1, driven[1], 10, 80);
  EXPECT_LT(first_alone, 0.01);
  EXPECT_LT(first_after, 0.05);
  EXPECT_LT(second, 0.05);
  // A sine occupies about 10 dimensions, a period-5 pattern 5 more.
  EXPECT_NEAR(quota_one, 0.10, 0.03);
  EXPECT_NEAR(Quota(net), 0.15, 0.04);
  // Loading the same pattern again changes nothing: its space is used.
  const Eigen::MatrixXd D = net.D;
  LoadIncrementally(net, patterns[0], "sine again", 1000.0, loading);
  EXPECT_LT((net.D - D).cwiseAbs().maxCoeff(), 1e-3 * D.cwiseAbs().maxCoeff());
  EXPECT_THROW(LoadIncrementally(net, patterns[0], "x", 0.0, loading), std::invalid_argument);
}

// Jaeger's memory-management reservoir (§3.11): N = 100, bias 0.25.
EsnModel MemoryReservoir(std::uint64_t seed) {
  EsnModel res = DemoReservoir(100, seed);
  res.b *= 0.25 / 0.2;
  return res;
}

LoadingParams MemoryLoading() {
  LoadingParams loading;
  loading.washout = 100;
  loading.ridge_out = 0.01;
  return loading;
}

// A periodic pattern with the given values scaled to [-0.9, 0.9], as Jaeger does.
Eigen::RowVectorXd ScaledPeriodic(std::vector<double> v, int length) {
  const double lo = *std::min_element(v.begin(), v.end());
  const double hi = *std::max_element(v.begin(), v.end());
  Eigen::RowVectorXd out(length);
  for (int t = 0; t < length; ++t)
    out(t) = 1.8 * (v[static_cast<size_t>(t) % v.size()] - lo) / (hi - lo) - 0.9;
  return out;
}

// The first five distinct patterns of Jaeger's memory-management demo.
std::vector<Eigen::RowVectorXd> MemoryPatterns() {
  return {Sine(200, 10.0), Sine(200, 15.0),
          ScaledPeriodic({-0.4564, 0.6712, -2.3953, -2.1594}, 200),
          ScaledPeriodic({0.5329, 0.9621, 0.1845, 0.5099, 0.3438, 0.7697}, 200),
          ScaledPeriodic({0.8029, 0.4246, 0.2041, 0.0671, 0.1986, 0.2724, 0.5988}, 200)};
}

// As the CLI: 200 steps from the last driven state, a 20-sample template
// aligned against the last 100 outputs.
double Recall(const ConceptorNetwork& net, int j, const DrivenStates& d,
              const Eigen::RowVectorXd& pattern, int washout = 100) {
  ConceptorState s = MakeConceptorState(net);
  SelectPrimitive(net, s, j);
  s.x = d.X.col(d.X.cols() - 1);
  Eigen::MatrixXd out(1, 200);
  Regenerate(net, s, out);
  if (!out.allFinite()) return std::numeric_limits<double>::infinity();
  return PhaseAlignedNrmse(pattern.segment(washout, 20), out.rightCols(100)).nrmse;
}

// Orthonormal eigenvectors of A with eigenvalue >= 0.5: the used directions.
Eigen::MatrixXd UsedDirections(const Eigen::MatrixXd& A) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(A);
  std::vector<Eigen::Index> used;
  for (Eigen::Index i = 0; i < A.rows(); ++i)
    if (e.eigenvalues()(i) >= 0.5) used.push_back(i);
  Eigen::MatrixXd U(A.rows(), static_cast<Eigen::Index>(used.size()));
  for (size_t k = 0; k < used.size(); ++k)
    U.col(static_cast<Eigen::Index>(k)) = e.eigenvectors().col(used[k]);
  return U;
}

TEST(ConceptorNetwork, FreeSpaceIsAProjectorOntoUnusedDirections) {
  ConceptorNetwork net;
  net.reservoir = MemoryReservoir(3);
  const auto patterns = MemoryPatterns();
  for (int j = 0; j < 2; ++j)
    LoadIncrementally(net, patterns[static_cast<size_t>(j)], "p", 1000.0, MemoryLoading());
  const Eigen::MatrixXd A = UsedSpace(net);
  const Eigen::MatrixXd F = FreeSpace(net, 0.5);
  const Eigen::MatrixXd U = UsedDirections(A);
  // A sine of period 10 and one of period 15 use 10 + 15 directions.
  EXPECT_EQ(U.cols(), 25);
  EXPECT_LT(MaxAbs(F * F - F), 1e-10);
  EXPECT_LT(MaxAbs(F * U), 1e-10);
  EXPECT_NEAR(F.trace(), 100.0 - 25.0, 1e-9);
  // Jaeger's NOT A is not a projector: some eigenvalues lie inside (0, 1).
  const Eigen::MatrixXd notA = FreeSpace(net, 0.0);
  EXPECT_LT(MaxAbs(notA - (Eigen::MatrixXd::Identity(100, 100) - A)), 1e-12);
  EXPECT_GT(MaxAbs(notA * notA - notA), 1e-6);
  ExpectThrowsNaming([&] { FreeSpace(net, 1.5); }, "free_space_threshold");
  LoadingParams bad = MemoryLoading();
  bad.free_space_threshold = 2.0;
  ExpectThrowsNaming([&] { LoadIncrementally(net, patterns[2], "x", 1000.0, bad); },
                     "free_space_threshold");
}

TEST(ConceptorNetwork, IncrementalUpdateLeavesUsedDirectionsAlone) {
  // With the projector, ΔD and ΔW_out vanish on the used directions; with
  // Jaeger's F = I − A they do not (the leak that broke old patterns).
  for (const double threshold : {0.5, 0.0}) {
    ConceptorNetwork net;
    net.reservoir = MemoryReservoir(4);
    LoadingParams loading = MemoryLoading();
    loading.free_space_threshold = threshold;
    const auto patterns = MemoryPatterns();
    for (int j = 0; j < 4; ++j)
      LoadIncrementally(net, patterns[static_cast<size_t>(j)], "p", 1000.0, loading);
    const Eigen::MatrixXd U = UsedDirections(UsedSpace(net));
    const Eigen::MatrixXd D = net.D, W_out = net.W_out;
    LoadIncrementally(net, patterns[4], "per7", 1000.0, loading);
    const Eigen::MatrixXd dD = net.D - D, dW = net.W_out - W_out;
    const double leak_D = MaxAbs(dD * U) / MaxAbs(dD);
    const double leak_W = MaxAbs(dW * U) / MaxAbs(dW);
    if (threshold > 0) {
      EXPECT_LT(leak_D, 1e-9);
      EXPECT_LT(leak_W, 1e-9);
    } else {
      EXPECT_GT(leak_D, 1e-6);
    }
  }
}

TEST(ConceptorNetwork, EarlyPatternsStillRegenerateAfterLaterLoads) {
  // Jaeger's first five patterns, then the first three again (which must
  // not change D or the quota), over two seeds. (With seed 1 this reservoir's
  // response to per7 is not yet periodic after the washout: quota 0.50.)
  for (const std::uint64_t seed : {2u, 3u}) {
    ConceptorNetwork net;
    net.reservoir = MemoryReservoir(seed);
    const auto patterns = MemoryPatterns();
    std::vector<DrivenStates> driven(patterns.size());
    std::vector<double> alone;
    for (size_t j = 0; j < patterns.size(); ++j) {
      LoadIncrementally(net, patterns[j], "p", 1000.0, MemoryLoading(), &driven[j]);
      alone.push_back(Recall(net, static_cast<int>(j), driven[j], patterns[j]));
    }
    const double quota = Quota(net);
    const Eigen::MatrixXd D = net.D;
    for (size_t j = 0; j < 3; ++j)
      LoadIncrementally(net, patterns[j], "again", 1000.0, MemoryLoading());
    EXPECT_LT(MaxAbs(net.D - D), 1e-3 * MaxAbs(D)) << "seed " << seed;
    EXPECT_NEAR(Quota(net), quota, 1e-3) << "seed " << seed;
    // sine10 10, sine15 15, then periods 4 + 6 + 7 directions.
    EXPECT_NEAR(quota, 0.42, 0.01) << "seed " << seed;
    for (size_t j = 0; j < patterns.size(); ++j) {
      const double after = Recall(net, static_cast<int>(j), driven[j], patterns[j]);
      EXPECT_LT(alone[j], 0.02) << "seed " << seed << " pattern " << j;
      EXPECT_LT(after, 0.02) << "seed " << seed << " pattern " << j;
    }
  }
}

// Jaeger's 16-pattern sequence (patterns 6-8 repeat 1-3), `length` steps each.
std::vector<Eigen::RowVectorXd> MemorySequence(int length) {
  const std::vector<Eigen::RowVectorXd> d = {
      Sine(length, 10.0),
      Sine(length, 15.0),
      ScaledPeriodic({-0.4564, 0.6712, -2.3953, -2.1594}, length),
      ScaledPeriodic({0.5329, 0.9621, 0.1845, 0.5099, 0.3438, 0.7697}, length),
      ScaledPeriodic({0.8029, 0.4246, 0.2041, 0.0671, 0.1986, 0.2724, 0.5988}, length),
      Sine(length, 12.0),
      Sine(length, 5.0),
      Sine(length, 6.0),
      ScaledPeriodic({0.8731, 0.1282, 0.9582, 0.6832, 0.7420, 0.9829, 0.4161, 0.5316}, length),
      ScaledPeriodic({0.6792, 0.5129, 0.2991, 0.1054, 0.2849, 0.7689, 0.6408}, length),
      ScaledPeriodic({1.4101, -0.0992, -0.0902}, length),
      Sine(length, 11.0),
      ScaledPeriodic({0.9, -0.0214, 0.0380, -0.9, 0.0666}, length)};
  std::vector<Eigen::RowVectorXd> out;
  for (int i : {0, 1, 2, 3, 4, 0, 1, 2, 5, 6, 7, 8, 9, 10, 11, 12})
    out.push_back(d[static_cast<size_t>(i)]);
  return out;
}

TEST(ConceptorNetwork, SixteenPatternsNeedTheProjectorFreeSpace) {
  // All 16 of Jaeger's patterns into N = 100 (washout 500 so that every
  // pattern is entrained). With the projector free space patterns 1-15 are
  // all recalled; with Jaeger's F = I − A this reservoir loses early ones.
  for (const double threshold : {0.5, 0.0}) {
    ConceptorNetwork net;
    net.reservoir = MemoryReservoir(7);
    LoadingParams loading = MemoryLoading();
    loading.washout = 500;
    loading.free_space_threshold = threshold;
    const auto patterns = MemorySequence(600);
    std::vector<DrivenStates> driven(patterns.size());
    for (size_t j = 0; j < patterns.size(); ++j)
      LoadIncrementally(net, patterns[j], "p", 1000.0, loading, &driven[j]);
    EXPECT_NEAR(Quota(net), 0.99, 0.01);
    double worst = 0.0;
    for (size_t j = 0; j < 15; ++j)
      worst = std::max(worst, Recall(net, static_cast<int>(j), driven[j], patterns[j], 500));
    if (threshold > 0) {
      EXPECT_LT(worst, 0.06);
    } else {
      EXPECT_GT(worst, 0.2);
    }
  }
}

}  // namespace
}  // namespace direx::learner
