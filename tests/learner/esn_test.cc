#include "learner/esn.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

#include "learner/kernels.h"
#include "learner/metrics.h"
#include "learner/signals.h"
#include "tests/learner/alloc_counter.h"

namespace direx::learner {
namespace {

template <typename F>
void ExpectThrowsNaming(F f, const std::string& name) {
  try {
    f();
    FAIL() << "no exception; expected one naming " << name;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

EsnParams SineParams() {
  EsnParams p;
  p.reservoir_size = 100;
  p.spectral_radius = 0.9;
  p.leak_rate = 1.0;
  p.input_scaling = 0.5;
  p.bias_scaling = 0.2;
  p.ridge = 1e-8;
  p.washout = 100;
  p.seed = 3;
  return p;
}

TEST(Esn, SpectralRadiusIsScaled) {
  EsnParams p = SineParams();
  p.spectral_radius = 1.25;
  // W is rounded to float after scaling: the radius moves by ~1e-8.
  EXPECT_NEAR(SpectralRadius(MakeReservoir(p).W), 1.25, 1e-7);
  EXPECT_TRUE(IsFloatExact(MakeReservoir(p).W.data(), MakeReservoir(p).W.size()));
  p.density = 0.1;
  const EsnModel sparse = MakeReservoir(p);
  EXPECT_TRUE(sparse.is_sparse());
  EXPECT_NEAR(SpectralRadius(Eigen::MatrixXd(sparse.W_sparse)), 1.25, 1e-7);
  EXPECT_NEAR(static_cast<double>(sparse.W_sparse.nonZeros()) / (100.0 * 100.0), 0.1, 0.02);
}

TEST(Esn, SameSeedSameReservoirOtherSeedOther) {
  const EsnParams p = SineParams();
  EsnParams q = p;
  q.seed = 4;
  EXPECT_EQ(MakeReservoir(p).W, MakeReservoir(p).W);
  EXPECT_NE(MakeReservoir(p).W, MakeReservoir(q).W);
}

TEST(Esn, GeneratesASineInClosedLoop) {
  const Eigen::RowVectorXd s = Sine(1100, 20.0);
  EsnState state;
  const EsnModel m = TrainPredictor(MakeReservoir(SineParams()), s.leftCols(600), &state);
  state.y = s.col(599);
  Eigen::MatrixXd out(1, 500);
  Generate(m, state, out);
  EXPECT_LT(Nrmse(s.middleCols(600, 500), out), 1e-3);
}

// One reservoir, fitted again and again in place (the Python ESN's way):
// each fit has the bits of Train on a fresh reservoir of the same seed, and
// the reservoir itself is not touched.
TEST(Esn, FitReadoutReusesTheReservoirWithTrainsBits) {
  const Eigen::RowVectorXd a = Sine(800, 20.0), b = Sine(800, 13.1);
  EsnModel reused = MakeReservoir(SineParams());
  const Eigen::MatrixXd W = reused.W, W_in = reused.W_in;
  for (const Eigen::RowVectorXd* s : {&a, &b, &a}) {
    EsnState s_reused, s_fresh;
    FitPredictor(reused, *s, &s_reused);
    const EsnModel fresh = TrainPredictor(MakeReservoir(SineParams()), *s, &s_fresh);
    EXPECT_EQ(reused.W_out, fresh.W_out);
    EXPECT_EQ(s_reused.x, s_fresh.x);
    EXPECT_EQ(s_reused.y, s_fresh.y);
    EXPECT_EQ(reused.W, W);
    EXPECT_EQ(reused.W_in, W_in);
  }
  // The readout is replaced, so a fit on `a` after `b` forgets `b`.
  EsnModel once = MakeReservoir(SineParams());
  FitPredictor(once, a);
  EXPECT_EQ(reused.W_out, once.W_out);
  // Bad data is refused before the readout changes.
  const Eigen::MatrixXd before = reused.W_out;
  Eigen::RowVectorXd bad = a;
  bad(500) = std::nan("");
  ExpectThrowsNaming([&] { FitPredictor(reused, bad); }, "inputs");
  EXPECT_EQ(reused.W_out, before);
}

TEST(Esn, VectorInputsAndOutputs) {
  // Two sines of different periods through one network.
  Eigen::MatrixXd s(2, 900);
  s.row(0) = Sine(900, 20.0);
  s.row(1) = Sine(900, 13.0, 0.5);
  EsnParams p = SineParams();
  p.input_size = p.output_size = 2;
  p.readout_uses_input = true;
  EsnState state;
  const EsnModel m = TrainPredictor(MakeReservoir(p), s.leftCols(700), &state);
  EXPECT_EQ(m.W_out.rows(), 2);
  EXPECT_EQ(m.W_out.cols(), 1 + 2 + 100);
  state.y = s.col(699);
  Eigen::MatrixXd out(2, 200);
  Generate(m, state, out);
  EXPECT_LT(Nrmse(s.middleCols(700, 200), out), 0.05);
}

TEST(Esn, TeacherForcedPredictionOfMackeyGlass) {
  const Eigen::RowVectorXd mg = MackeyGlass(1600, 1);
  EsnParams p = SineParams();
  p.leak_rate = 0.3;
  p.spectral_radius = 1.25;
  EsnState state;
  const EsnModel m = TrainPredictor(MakeReservoir(p), mg.leftCols(1200), &state);
  // One-step prediction on unseen data.
  Eigen::MatrixXd pred(1, 399);
  for (int t = 0; t < 399; ++t) {
    Step(m, state, mg.col(1199 + t));
    Readout(m, state);
    pred(0, t) = state.y(0);
  }
  EXPECT_LT(Nrmse(mg.middleCols(1200, 399), pred), 0.02);
}

TEST(Esn, GenerativeStepDoesNotAllocate) {
  for (double density : {1.0, 0.1}) {
    EsnParams p = SineParams();
    p.density = density;
    p.readout_uses_input = true;
    const Eigen::RowVectorXd s = Sine(400, 20.0);
    EsnState state;
    const EsnModel m = TrainPredictor(MakeReservoir(p), s, &state);
    Eigen::MatrixXd out(1, 100);
    const long before = g_allocations.load();
    for (int i = 0; i < 100; ++i) GenerativeStep(m, state);
    Generate(m, state, out);
    EXPECT_EQ(g_allocations.load() - before, 0) << "density " << density;
  }
}

TEST(Esn, BadInputNamesTheParameter) {
  EsnParams p = SineParams();
  p.leak_rate = 0;
  ExpectThrowsNaming([&] { MakeReservoir(p); }, "leak_rate");
  p = SineParams();
  p.density = 1.5;
  ExpectThrowsNaming([&] { MakeReservoir(p); }, "density");
  p = SineParams();
  p.reservoir_size = 0;
  ExpectThrowsNaming([&] { MakeReservoir(p); }, "reservoir_size");
  const EsnModel m = MakeReservoir(SineParams());
  Eigen::RowVectorXd s = Sine(300, 20.0);
  s(17) = std::nan("");
  ExpectThrowsNaming([&] { TrainPredictor(m, s); }, "inputs");
  ExpectThrowsNaming(
      [&] { Train(m, Eigen::MatrixXd::Zero(2, 300), Eigen::MatrixXd::Zero(1, 300)); }, "inputs");
  ExpectThrowsNaming(
      [&] { Train(m, Eigen::MatrixXd::Zero(1, 300), Eigen::MatrixXd::Zero(1, 299)); }, "length");
  ExpectThrowsNaming([&] { TrainPredictor(m, Eigen::MatrixXd::Zero(1, 0)); }, "series");
  ExpectThrowsNaming([&] { TrainPredictor(m, Eigen::MatrixXd::Zero(1, 50)); }, "washout");
}

}  // namespace
}  // namespace direx::learner

namespace direx::learner {
namespace {

TEST(Kernels, DenseAndSparseMatVecMatchEigen) {
  for (int n : {1, 3, 7, 100, 257}) {
    EsnParams p;
    p.reservoir_size = n;
    p.seed = static_cast<std::uint64_t>(n);
    const EsnModel dense = MakeReservoir(p);
    p.density = 0.3;
    const EsnModel sparse = MakeReservoir(p);
    const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(n, -1.0, 1.0);
    Eigen::VectorXd y(n);
    DenseMatVec(dense.W, x, y);
    Eigen::VectorXd expected = dense.W * x;
    EXPECT_TRUE(y.isApprox(expected, 1e-12)) << n;
    if (sparse.is_sparse()) {
      SparseMatVec(sparse.W_sparse, x, y);
      expected = Eigen::MatrixXd(sparse.W_sparse) * x;
      EXPECT_TRUE(y.isApprox(expected, 1e-12)) << n;
    }
  }
  // The ridge solve (AVX2 path when available) matches a direct solve.
  const Eigen::MatrixXd F = Eigen::MatrixXd::Random(6, 50);
  const Eigen::MatrixXd Y = Eigen::MatrixXd::Random(2, 50);
  Eigen::MatrixXd G = F * F.transpose();
  G.diagonal().array() += 0.1;
  const Eigen::MatrixXd expected = (G.inverse() * F * Y.transpose()).transpose();
  EXPECT_LT((RidgeSolve(F, Y, 0.1, false) - expected).cwiseAbs().maxCoeff(), 1e-10);
}

}  // namespace
}  // namespace direx::learner

namespace direx::learner {
namespace {

// Rows of every length 0..40 (so every remainder mod 4 and mod 16, and
// empty rows) up to `cols`, random distinct columns and values (floats if
// `float_values`, as MakeReservoir makes them).
SparseMatrix IrregularSparse(int cols, std::uint64_t seed, bool float_values = false) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> col(0, cols - 1);
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::vector<Eigen::Triplet<double>> entries;
  const int rows = 2 * 41;
  for (int r = 0; r < rows; ++r) {
    std::vector<bool> used(static_cast<std::size_t>(cols), false);
    for (int k = 0; k < std::min(r % 41, cols);) {
      const int c = col(rng);
      if (used[static_cast<std::size_t>(c)]) continue;
      used[static_cast<std::size_t>(c)] = true;
      const double v = value(rng);
      entries.emplace_back(r, c, float_values ? static_cast<double>(static_cast<float>(v)) : v);
      ++k;
    }
  }
  SparseMatrix A(rows, cols);
  A.setFromTriplets(entries.begin(), entries.end());
  A.makeCompressed();
  return A;
}

// `n` values drawn from U(-1, 1), seeded.
Eigen::VectorXd RandomVector(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd x(n);
  for (int i = 0; i < n; ++i) x(i) = u(rng);
  return x;
}

// Runs a sparse layout's fast and portable kernels on x; checks both
// against Eigen to 1e-12 of each row's scale (a relative bound despite
// cancellation), and that empty rows give exactly 0. Returns {fast, portable}.
template <class Layout>
std::pair<Eigen::VectorXd, Eigen::VectorXd> RunBothKernels(const SparseMatrix& A, const Layout& P,
                                                           const Eigen::VectorXd& x) {
  const Eigen::VectorXd expected = A * x;
  const Eigen::VectorXd scale = A.cwiseAbs() * x.cwiseAbs();
  Eigen::VectorXd fast(A.rows()), portable(A.rows());
  SparseMatVec(P, x.data(), fast.data());
  SparseMatVecPortable(P, x.data(), portable.data());
  for (int r = 0; r < A.rows(); ++r) {
    EXPECT_LE(std::abs(fast(r) - expected(r)), 1e-12 * scale(r)) << A.cols() << " row " << r;
    EXPECT_LE(std::abs(portable(r) - expected(r)), 1e-12 * scale(r)) << A.cols() << " row " << r;
    if (A.row(r).nonZeros() == 0) {
      EXPECT_EQ(fast(r), 0.0);
      EXPECT_EQ(portable(r), 0.0);
    }
  }
  return {fast, portable};
}

TEST(Kernels, PaddedSparseMatVecMatchesEigenOnIrregularRows) {
  for (int cols : {1, 50, 1000}) {
    const SparseMatrix A = IrregularSparse(cols, static_cast<std::uint64_t>(cols));
    const PaddedSparse P = PadSparse(A);
    ASSERT_TRUE(Matches(P, A));
    for (int r = 0; r < A.rows(); ++r) EXPECT_EQ((P.row_start[r + 1] - P.row_start[r]) % 4, 0);
    RunBothKernels(A, P, RandomVector(cols, 7));
  }
}

// Models loaded without the padded layout (e.g. from a file) must replay
// the same trajectories: both layouts do the same arithmetic.
TEST(Kernels, CompressedAndPaddedSparseMatVecAreBitIdentical) {
  for (int cols : {1, 50, 1000}) {
    const SparseMatrix A = IrregularSparse(cols, static_cast<std::uint64_t>(cols) + 11);
    const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(cols, -0.9, 0.7);
    Eigen::VectorXd padded(A.rows()), compressed(A.rows());
    SparseMatVec(PadSparse(A), x.data(), padded.data());
    SparseMatVec(A, x, compressed);
    for (int r = 0; r < A.rows(); ++r) EXPECT_EQ(padded(r), compressed(r)) << cols << " row " << r;
  }
}

// The update is chosen by CPU; every choice must give the same state.
TEST(Kernels, ReservoirUpdateIsTheSameForEveryIsa) {
  if (!HasAvx2Fma()) GTEST_SKIP() << "no AVX2/FMA on this CPU";
  const long n = 37, k = 2;
  const Eigen::MatrixXd w_in = Eigen::MatrixXd::Random(n, k);
  const Eigen::VectorXd u = Eigen::VectorXd::Random(k), b = Eigen::VectorXd::Random(n);
  const Eigen::VectorXd pre = 3.0 * Eigen::VectorXd::Random(n), x = Eigen::VectorXd::Random(n);
  for (double leak : {1.0, 0.3}) {
    Eigen::VectorXd pre2 = pre, x2 = x;
    avx2::LeakyTanhUpdate(n, k, w_in.data(), u.data(), b.data(), leak, pre2.data(), x2.data());
    // The baseline-ISA formula of Step, to 1e-15.
    const Eigen::ArrayXd a = (pre + w_in * u + b).array();
    const Eigen::VectorXd expected = (1.0 - leak) * x.array() + leak * a.tanh();
    EXPECT_LT((x2 - expected).cwiseAbs().maxCoeff(), 1e-15) << leak;
    // The same bits wherever the buffers lie (here: one double further).
    Eigen::VectorXd pre_shifted(n + 1), x_shifted(n + 1);
    pre_shifted.tail(n) = pre;
    x_shifted.tail(n) = x;
    avx2::LeakyTanhUpdate(n, k, w_in.data(), u.data(), b.data(), leak, pre_shifted.data() + 1,
                          x_shifted.data() + 1);
    EXPECT_EQ(Eigen::VectorXd(x_shifted.tail(n)), x2) << leak;
    if (HasAvx512()) {
      Eigen::VectorXd pre3 = pre, x3 = x;
      avx512::LeakyTanhUpdate(n, k, w_in.data(), u.data(), b.data(), leak, pre3.data(), x3.data());
      EXPECT_EQ(x3, x2) << leak;
    }
  }
}

TEST(Kernels, PaddingDoesNotSpreadNonFiniteInputs) {
  const SparseMatrix A = IrregularSparse(50, 3);
  const PaddedSparse P = PadSparse(A);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(50, 0.5);
  x(17) = std::numeric_limits<double>::infinity();
  Eigen::VectorXd y(A.rows());
  SparseMatVec(P, x.data(), y.data());
  for (int r = 0; r < A.rows(); ++r)
    EXPECT_EQ(std::isfinite(y(r)), A.coeff(r, 17) == 0.0) << "row " << r;
}

TEST(Kernels, PaddedSparseNeedsSixteenBitColumns) {
  SparseMatrix wide(2, 70000);
  wide.insert(0, 69999) = 1.0;
  wide.makeCompressed();
  EXPECT_FALSE(Matches(PadSparse(wide), wide));
  EXPECT_TRUE(Matches(PadSparse(wide.leftCols(65536)), SparseMatrix(wide.leftCols(65536))));
}

// Every layout a model can run with gives the same trajectory (to the
// last bits: the windowed kernel sums in another order).
TEST(Esn, StepsAgreeInEveryLayout) {
  for (double density : {1.0, 0.1}) {
    EsnParams p = SineParams();
    p.density = density;
    const Eigen::RowVectorXd s = Sine(400, 20.0);
    EsnState state;
    const EsnModel fast = TrainPredictor(MakeReservoir(p), s, &state);
    std::vector<EsnModel> models{fast};
    if (density < 1.0) {
      EXPECT_STREQ(RecurrentKernel(fast), HasAvx512() ? "sparse-windowed" : "sparse-padded");
      EsnModel padded = fast;
      padded.W_windowed = WindowedSparse{};
      padded.W_padded = PadSparse(fast.W_sparse);
      EXPECT_STREQ(RecurrentKernel(padded), "sparse-padded");
      EsnModel plain = padded;
      plain.W_padded = PaddedSparse{};
      EXPECT_STREQ(RecurrentKernel(plain), "sparse-compressed");
      models.push_back(padded);
      models.push_back(plain);
    } else {
      EXPECT_STREQ(RecurrentKernel(fast), HasAvx2Fma() ? "dense-float" : "dense");
      EsnModel plain = fast;
      plain.W_float = Eigen::MatrixXf();
      EXPECT_STREQ(RecurrentKernel(plain), "dense");
      models.push_back(plain);
    }
    EsnState a = state;
    Eigen::MatrixXd out_fast(1, 200);
    Generate(models[0], a, out_fast);
    for (std::size_t i = 1; i < models.size(); ++i) {
      EsnState b = state;
      Eigen::MatrixXd out(1, 200);
      Generate(models[i], b, out);
      // The dense float kernel gives W's bits exactly.
      if (density == 1.0) {
        EXPECT_EQ(out_fast, out) << RecurrentKernel(models[i]);
      }
      EXPECT_LT((out_fast - out).cwiseAbs().maxCoeff(), 1e-10) << RecurrentKernel(models[i]);
      EXPECT_LT((a.x - b.x).cwiseAbs().maxCoeff(), 1e-10) << RecurrentKernel(models[i]);
    }
  }
}

TEST(Kernels, FloatDenseMatVecHasTheBitsOfTheDoubleOne) {
  for (int n : {1, 3, 7, 100, 257}) {
    const Eigen::MatrixXf Af = Eigen::MatrixXf::Random(n, n + 2);
    const Eigen::MatrixXd A = Af.cast<double>();
    ASSERT_TRUE(IsFloatExact(A.data(), A.size()));
    const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(n + 2, -1.0, 0.9);
    Eigen::VectorXd yf(n), yd(n);
    DenseMatVec(Af, x, yf);
    DenseMatVec(A, x, yd);
    EXPECT_TRUE(yf.isApprox(A * x, 1e-12)) << n;
    if (HasAvx2Fma()) {
      EXPECT_EQ(yf, yd) << n;
    }
  }
  const double not_float = 0.1;
  EXPECT_FALSE(IsFloatExact(&not_float, 1));
}

// The windowed layout: rows not a multiple of 8, columns not a multiple of
// 16, empty rows and rows with many entries in one window (the overflow).
TEST(Kernels, WindowedSparseMatVecMatchesEigenAndItsPortableKernel) {
  for (int cols : {1, 17, 50, 1000}) {
    const SparseMatrix A = IrregularSparse(cols, static_cast<std::uint64_t>(cols) + 5, true);
    const WindowedSparse P = WindowSparse(A);
    ASSERT_TRUE(Matches(P, A)) << cols;
    if (cols == 50) {
      EXPECT_GT(P.overflow_column.size(), 100u);
    }
    const auto [fast, portable] = RunBothKernels(A, P, RandomVector(cols, 9));
    EXPECT_EQ(fast, portable) << cols;
    SparseMatrix uncompressed = A;
    uncompressed.uncompress();
    EXPECT_EQ(WindowSparse(uncompressed).lane_value, P.lane_value) << cols;
  }
  // Values that are not floats: no windowed layout (the model uses another).
  EXPECT_FALSE(Matches(WindowSparse(IrregularSparse(50, 4)), IrregularSparse(50, 4)));
}

TEST(Kernels, WindowedSparseDoesNotSpreadNonFiniteInputs) {
  const SparseMatrix A = IrregularSparse(50, 3, true);
  const WindowedSparse P = WindowSparse(A);
  ASSERT_TRUE(Matches(P, A));
  for (double bad : {std::numeric_limits<double>::infinity(), std::nan("")}) {
    Eigen::VectorXd x = Eigen::VectorXd::Constant(50, 0.5);
    x(17) = bad;
    Eigen::VectorXd y(A.rows());
    SparseMatVec(P, x.data(), y.data());
    for (int r = 0; r < A.rows(); ++r)
      EXPECT_EQ(std::isfinite(y(r)), A.coeff(r, 17) == 0.0) << "row " << r;
  }
}

}  // namespace
}  // namespace direx::learner
