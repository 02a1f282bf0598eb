// Hot-path dense kernels. Built without special compiler flags: the AVX2/FMA
// path is selected at run time (the rest of direx keeps the baseline ISA, so
// Eigen's ABI is the same in every translation unit).
#pragma once

#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <cstdint>
#include <vector>

namespace direx::learner {

/// tanh as 1 - 2 / (exp(2a) + 1): Eigen vectorises exp but not tanh for
/// doubles, and this form is ~3x faster with an absolute error <= 4e-16.
/// Returns an expression (no allocation); use it within one statement.
template <typename Derived>
auto FastTanh(const Eigen::ArrayBase<Derived>& a) {
  return 1.0 - 2.0 / ((2.0 * a).exp() + 1.0);
}

/// y = A x for a column-major dense A (rows x cols). y must not alias x.
/// Uses AVX2 + FMA when the CPU has them (summation order then differs from
/// Eigen's in the last bits; results are deterministic on one machine).
void DenseMatVec(const Eigen::MatrixXd& A, const Eigen::Ref<const Eigen::VectorXd>& x,
                 Eigen::Ref<Eigen::VectorXd> y);

/// y = A x for a compressed row-major sparse A (Eigen::SparseMatrix<double,
/// RowMajor>). y must not alias x. For finite x, bit for bit the result of
/// SparseMatVec(PadSparse(A), ...) on the same machine (slower: it loads
/// 32-bit columns one by one).
void SparseMatVec(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A,
                  const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y);

/// A row-major sparse matrix re-laid-out once for the fast mat-vec below:
/// each row's entries padded with zeros to a multiple of 4 (a padding entry
/// repeats a column of its own row, so a non-finite x only reaches rows that
/// use it), and 16-bit column indices. The kernel is bound by loads on x86
/// (one per non-zero for x, plus indices and values); 16-bit indices halve
/// the index loads, and padding makes every row a whole number of 4-wide
/// steps. Empty (rows = 0) if the matrix has more than 65536 columns.
struct PaddedSparse {
  Eigen::Index rows = 0;
  Eigen::Index cols = 0;
  Eigen::Index non_zeros = 0;         ///< Of the source matrix (without padding).
  std::vector<int> row_start;         ///< rows + 1 offsets into column/value.
  std::vector<std::uint16_t> column;  ///< Column of each (padded) entry.
  std::vector<double> value;          ///< Value of each (padded) entry; 0 for padding.
};

/// Builds the padded layout of A (compressed or not).
PaddedSparse PadSparse(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A);

/// True if `P` was built from a matrix of A's shape and number of non-zeros
/// (a cheap check that it is not stale or empty, not a comparison of values).
bool Matches(const PaddedSparse& P, const Eigen::SparseMatrix<double, Eigen::RowMajor>& A);

/// y = P x (AVX2 + FMA when the CPU has them). Per row, entry k goes to
/// partial sum k mod 16 and the 16 partial sums are added in a fixed tree
/// (summation order differs from Eigen's). x and y have P.cols and P.rows
/// entries and must not alias.
void SparseMatVec(const PaddedSparse& P, const double* x, double* y);

/// The portable kernel of SparseMatVec(PaddedSparse), used without AVX2;
/// public so that tests can compare it on any CPU.
void SparseMatVecPortable(const PaddedSparse& P, const double* x, double* y);

/// y = A x for a dense A whose entries are floats (the reservoirs of
/// MakeReservoir are: see esn.h), read at half the memory traffic of a
/// double matrix. With AVX2 + FMA, bit for bit DenseMatVec of A.cast<double>().
void DenseMatVec(const Eigen::MatrixXf& A, const Eigen::Ref<const Eigen::VectorXd>& x,
                 Eigen::Ref<Eigen::VectorXd> y);

/// True if every value is a float converted to double (no bits lost by
/// storing it as float).
bool IsFloatExact(const double* value, Eigen::Index count);

/// A sparse matrix laid out for the AVX-512 mat-vec, which keeps x in
/// registers instead of loading it once per non-zero (the load-bound cost
/// of the padded layout above). Columns are cut into windows of 16, rows into
/// chunks of 8; for each window and chunk, kSlots slots of 8 lanes (lane l =
/// row 8 chunk + l) hold the column within the window (8 bits) and the value
/// (float) of the row's first kSlots entries in the window, or value 0 in a
/// pad lane. A slot is one permute of the 16 x values and one FMA for 8 rows.
/// Entries past the kSlots-th of their window (about 5 % at 10 % density)
/// are kept per row, in column order, in `overflow_*`. Only for matrices
/// whose values are floats (IsFloatExact); empty (rows = 0) otherwise.
///
/// Summation order, the same in every kernel of this layout: per row, one
/// running FMA sum over the slot entries in column order, then over the
/// overflow entries in column order.
struct WindowedSparse {
  static constexpr int kWindow = 16;
  static constexpr int kChunk = 8;
  static constexpr int kSlots = 3;
  Eigen::Index rows = 0;
  Eigen::Index cols = 0;
  Eigen::Index non_zeros = 0;  ///< Of the source matrix.
  Eigen::Index windows = 0;    ///< ceil(cols / kWindow).
  Eigen::Index chunks = 0;     ///< ceil(rows / kChunk).
  /// Column within the window of each lane, window-major, then chunk, slot, lane.
  std::vector<std::uint8_t> lane_column;
  std::vector<float> lane_value;    ///< Value of each lane; 0 in a pad lane.
  std::vector<int> overflow_start;  ///< rows + 1 offsets into overflow_column/value.
  std::vector<int> overflow_column;
  std::vector<float> overflow_value;
};

/// Builds the windowed layout of A, or an empty one if A's values are not
/// all floats. Stored zeros count as absent.
WindowedSparse WindowSparse(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A);

/// True if `P` was built from a matrix of A's shape and number of non-zeros.
bool Matches(const WindowedSparse& P, const Eigen::SparseMatrix<double, Eigen::RowMajor>& A);

/// y = P x: AVX-512 when the CPU has it and x is finite, otherwise the
/// portable kernel below (same bits for finite x). x and y have P.cols and
/// P.rows entries and must not alias.
void SparseMatVec(const WindowedSparse& P, const double* x, double* y);

/// The portable kernel of the windowed layout: the summation order above,
/// with std::fma, skipping pad lanes (so a non-finite x reaches only the rows
/// that use it).
void SparseMatVecPortable(const WindowedSparse& P, const double* x, double* y);

/// True if the CPU has AVX2 and FMA (checked once).
bool HasAvx2Fma();

namespace avx2 {
/// The ridge solve of RidgeSolve (esn.h) on raw column-major arrays, built
/// for AVX2 + FMA. Call only if HasAvx2Fma(). Returns false if LDLT fails.
bool RidgeSolve(const double* features, long f, long t, const double* targets, long l, double ridge,
                bool unregularised_first, double* w_out);
/// The reservoir update of Step (esn.h) on raw arrays, built for AVX2 + FMA:
/// pre += W_in u + b, then x = (1 - leak) x + leak tanh(pre) with FastTanh's
/// formula. W_in is n x k column-major. Call only if HasAvx2Fma().
void LeakyTanhUpdate(long n, long k, const double* w_in, const double* u, const double* b,
                     double leak, double* pre, double* x);
}  // namespace avx2

/// True if the CPU has AVX-512 F, VL and DQ besides AVX2 and FMA (checked once).
bool HasAvx512();

namespace avx512 {
/// avx2::LeakyTanhUpdate built for AVX-512 (same results bit for bit).
/// Call only if HasAvx512().
void LeakyTanhUpdate(long n, long k, const double* w_in, const double* u, const double* b,
                     double leak, double* pre, double* x);
}  // namespace avx512

}  // namespace direx::learner
