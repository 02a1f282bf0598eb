// Hot-path dense kernels. Built without special compiler flags: the AVX2/FMA
// path is selected at run time (the rest of direx keeps the baseline ISA, so
// Eigen's ABI is the same in every translation unit).
#pragma once

#include <Eigen/Dense>
#include <Eigen/SparseCore>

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
/// RowMajor>). y must not alias x.
void SparseMatVec(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A,
                  const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y);

/// True if the CPU has AVX2 and FMA (checked once).
bool HasAvx2Fma();

namespace avx2 {
/// The ridge solve of RidgeSolve (esn.h) on raw column-major arrays, built
/// for AVX2 + FMA. Call only if HasAvx2Fma(). Returns false if LDLT fails.
bool RidgeSolve(const double* features, long f, long t, const double* targets, long l, double ridge,
                bool unregularised_first, double* w_out);
}  // namespace avx2

}  // namespace direx::learner
