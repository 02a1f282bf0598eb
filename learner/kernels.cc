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
__attribute__((target("avx2,fma"))) void MatVecAvx2(const double* a, long rows, long cols, const double* x,
                                                    double* y) {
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
    for (long i = r4; i < rows; ++i) y[i] += c0[i] * x[j] + c1[i] * x[j + 1] + c2[i] * x[j + 2] + c3[i] * x[j + 3];
  }
  for (; j < cols; ++j) {
    const double* c = a + j * rows;
    for (long i = 0; i < rows; ++i) y[i] += c[i] * x[j];
  }
}

// One dot product per row over its non-zeros, 4 at a time with gathers.
__attribute__((target("avx2,fma"))) void SparseMatVecAvx2(const int* outer, const int* inner, const double* values,
                                                          long rows, const double* x, double* y) {
  for (long r = 0; r < rows; ++r) {
    int k = outer[r];
    const int end = outer[r + 1];
    __m256d acc = _mm256_setzero_pd();
    // The masked gather with a zero source avoids GCC's uninitialised-source warning.
    const __m256d zero = _mm256_setzero_pd();
    const __m256d all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    for (; k + 4 <= end; k += 4) {
      const __m128i idx = _mm_loadu_si128(reinterpret_cast<const __m128i*>(inner + k));
      acc = _mm256_fmadd_pd(_mm256_loadu_pd(values + k), _mm256_mask_i32gather_pd(zero, x, idx, all, 8), acc);
    }
    const __m128d lo = _mm256_castpd256_pd128(acc), hi = _mm256_extractf128_pd(acc, 1);
    const __m128d s2 = _mm_add_pd(lo, hi);
    double sum = _mm_cvtsd_f64(_mm_add_sd(s2, _mm_unpackhi_pd(s2, s2)));
    for (; k < end; ++k) sum += values[k] * x[inner[k]];
    y[r] = sum;
  }
}
#endif

}  // namespace

void SparseMatVec(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A, const Eigen::Ref<const Eigen::VectorXd>& x,
                  Eigen::Ref<Eigen::VectorXd> y) {
  assert(A.cols() == x.size() && A.rows() == y.size());
#ifdef DIREX_HAVE_AVX2_PATH
  if (HasAvx2Fma() && A.isCompressed() && x.innerStride() == 1) {
    SparseMatVecAvx2(A.outerIndexPtr(), A.innerIndexPtr(), A.valuePtr(), static_cast<long>(A.rows()), x.data(),
                     y.data());
    return;
  }
#endif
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

void DenseMatVec(const Eigen::MatrixXd& A, const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) {
  assert(A.cols() == x.size() && A.rows() == y.size());
#ifdef DIREX_HAVE_AVX2_PATH
  if (HasAvx2Fma() && x.innerStride() == 1 && y.innerStride() == 1) {
    MatVecAvx2(A.data(), static_cast<long>(A.rows()), static_cast<long>(A.cols()), x.data(), y.data());
    return;
  }
#endif
  y.noalias() = A * x;
}

}  // namespace direx::learner
