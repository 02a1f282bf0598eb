#include "learner/kernels.h"

#include <cassert>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define DIREX_HAVE_AVX2_PATH 1
#endif

namespace direx::learner {
namespace {

#ifdef DIREX_HAVE_AVX2_PATH
// Axpy form over 4 columns at a time: y stays in L1, W streams once.
__attribute__((target("avx2,fma"))) void MatVecAvx2(const double* a, long rows, long cols,
                                                    const double* x, double* y) {
  const long r4 = rows & ~3L;
  for (long i = 0; i < rows; ++i) y[i] = 0.0;
  long j = 0;
  for (; j + 4 <= cols; j += 4) {
    const double* c0 = a + j * rows;
    const double* c1 = c0 + rows;
    const double* c2 = c1 + rows;
    const double* c3 = c2 + rows;
    const __m256d x0 = _mm256_set1_pd(x[j]), x1 = _mm256_set1_pd(x[j + 1]);
    const __m256d x2 = _mm256_set1_pd(x[j + 2]), x3 = _mm256_set1_pd(x[j + 3]);
    for (long i = 0; i < r4; i += 4) {
      __m256d acc = _mm256_loadu_pd(y + i);
      acc = _mm256_fmadd_pd(_mm256_loadu_pd(c0 + i), x0, acc);
      acc = _mm256_fmadd_pd(_mm256_loadu_pd(c1 + i), x1, acc);
      acc = _mm256_fmadd_pd(_mm256_loadu_pd(c2 + i), x2, acc);
      acc = _mm256_fmadd_pd(_mm256_loadu_pd(c3 + i), x3, acc);
      _mm256_storeu_pd(y + i, acc);
    }
    for (long i = r4; i < rows; ++i)
      y[i] += c0[i] * x[j] + c1[i] * x[j + 1] + c2[i] * x[j + 2] + c3[i] * x[j + 3];
  }
  for (; j < cols; ++j) {
    const double* c = a + j * rows;
    for (long i = 0; i < rows; ++i) y[i] += c[i] * x[j];
  }
}

#endif

// One dot product per row with four independent accumulators: the loop is
// bound by the FMA latency otherwise (measured faster than AVX2 gathers here).
void SparseMatVecUnrolled(const int* outer, const int* inner, const double* values, long rows,
                          const double* x, double* y) {
  for (long r = 0; r < rows; ++r) {
    int k = outer[r];
    const int end = outer[r + 1];
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    for (; k + 4 <= end; k += 4) {
      s0 += values[k] * x[inner[k]];
      s1 += values[k + 1] * x[inner[k + 1]];
      s2 += values[k + 2] * x[inner[k + 2]];
      s3 += values[k + 3] * x[inner[k + 3]];
    }
    for (; k < end; ++k) s0 += values[k] * x[inner[k]];
    y[r] = (s0 + s1) + (s2 + s3);
  }
}

}  // namespace

void SparseMatVec(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A,
                  const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) {
  assert(A.cols() == x.size() && A.rows() == y.size());
  if (A.isCompressed() && x.innerStride() == 1 && y.innerStride() == 1) {
    SparseMatVecUnrolled(A.outerIndexPtr(), A.innerIndexPtr(), A.valuePtr(),
                         static_cast<long>(A.rows()), x.data(), y.data());
    return;
  }
  y.noalias() = A * x;
}

bool HasAvx2Fma() {
#ifdef DIREX_HAVE_AVX2_PATH
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
#else
  return false;
#endif
}

void DenseMatVec(const Eigen::MatrixXd& A, const Eigen::Ref<const Eigen::VectorXd>& x,
                 Eigen::Ref<Eigen::VectorXd> y) {
  assert(A.cols() == x.size() && A.rows() == y.size());
#ifdef DIREX_HAVE_AVX2_PATH
  if (HasAvx2Fma() && x.innerStride() == 1 && y.innerStride() == 1) {
    MatVecAvx2(A.data(), static_cast<long>(A.rows()), static_cast<long>(A.cols()), x.data(),
               y.data());
    return;
  }
#endif
  y.noalias() = A * x;
}

}  // namespace direx::learner
