#include "learner/kernels.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define DIREX_HAVE_AVX2_PATH 1
#endif

namespace direx::learner {
namespace {

#ifdef DIREX_HAVE_AVX2_PATH
// Four elements of a column of A as doubles (a float column is converted
// exactly, so both element types give the same arithmetic).
__attribute__((target("avx2,fma"))) inline __m256d Load4(const double* p) {
  return _mm256_loadu_pd(p);
}
__attribute__((target("avx2,fma"))) inline __m256d Load4(const float* p) {
  return _mm256_cvtps_pd(_mm_loadu_ps(p));
}

// Axpy form over 4 columns at a time: y stays in L1, A streams once.
template <class T>
__attribute__((target("avx2,fma"))) void MatVecAvx2(const T* a, long rows, long cols,
                                                    const double* x, double* y) {
  const long r4 = rows & ~3L;
  for (long i = 0; i < rows; ++i) y[i] = 0.0;
  long j = 0;
  for (; j + 4 <= cols; j += 4) {
    const T* c0 = a + j * rows;
    const T* c1 = c0 + rows;
    const T* c2 = c1 + rows;
    const T* c3 = c2 + rows;
    const __m256d x0 = _mm256_set1_pd(x[j]), x1 = _mm256_set1_pd(x[j + 1]);
    const __m256d x2 = _mm256_set1_pd(x[j + 2]), x3 = _mm256_set1_pd(x[j + 3]);
    for (long i = 0; i < r4; i += 4) {
      __m256d acc = _mm256_loadu_pd(y + i);
      acc = _mm256_fmadd_pd(Load4(c0 + i), x0, acc);
      acc = _mm256_fmadd_pd(Load4(c1 + i), x1, acc);
      acc = _mm256_fmadd_pd(Load4(c2 + i), x2, acc);
      acc = _mm256_fmadd_pd(Load4(c3 + i), x3, acc);
      _mm256_storeu_pd(y + i, acc);
    }
    for (long i = r4; i < rows; ++i) {
      double s = y[i];
      s = __builtin_fma(static_cast<double>(c0[i]), x[j], s);
      s = __builtin_fma(static_cast<double>(c1[i]), x[j + 1], s);
      s = __builtin_fma(static_cast<double>(c2[i]), x[j + 2], s);
      y[i] = __builtin_fma(static_cast<double>(c3[i]), x[j + 3], s);
    }
  }
  for (; j < cols; ++j) {
    const T* c = a + j * rows;
    for (long i = 0; i < rows; ++i) y[i] = __builtin_fma(static_cast<double>(c[i]), x[j], y[i]);
  }
}

// GCC 12's own AVX-512 intrinsics start from _mm512_undefined_*(), which its
// -Wmaybe-uninitialized reports as a use of an uninitialised value.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

// Windowed layout (kernels.h), AVX-512: for each window, its 16 x values sit
// in two registers; each slot permutes them into the 8 lanes of a chunk and
// adds value * x to the chunk's running sums, which live in y.
__attribute__((target("avx512f,avx512vl,avx512dq,avx2,fma"))) void WindowedMatVecAvx512(
    const WindowedSparse& P, const double* x, double* y) {
  constexpr int kSlots = WindowedSparse::kSlots;
  const long rows = static_cast<long>(P.rows), cols = static_cast<long>(P.cols);
  const long full_chunks = rows / 8;  // the last chunk may be partial
  const __mmask8 tail = static_cast<__mmask8>((1u << (rows % 8)) - 1u);
  for (long i = 0; i < rows; ++i) y[i] = 0.0;
  const std::uint8_t* column = P.lane_column.data();
  const float* value = P.lane_value.data();
  for (long w = 0; w < static_cast<long>(P.windows); ++w) {
    const long first = 16 * w, width = std::min(16L, cols - first);
    const __m512d lo =
        _mm512_maskz_loadu_pd(static_cast<__mmask8>((1u << std::min(8L, width)) - 1u), x + first);
    const __m512d hi = _mm512_maskz_loadu_pd(
        static_cast<__mmask8>((1u << std::max(0L, width - 8)) - 1u), x + first + 8);
    for (long c = 0; c < static_cast<long>(P.chunks); ++c) {
      const __mmask8 lanes = c < full_chunks ? static_cast<__mmask8>(0xFF) : tail;
      __m512d acc = _mm512_maskz_loadu_pd(lanes, y + 8 * c);
#pragma GCC unroll 4
      for (int s = 0; s < kSlots; ++s) {
        const __m512i at =
            _mm512_cvtepu8_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(column)));
        const __m512d v = _mm512_cvtps_pd(_mm256_loadu_ps(value));
        acc = _mm512_fmadd_pd(v, _mm512_permutex2var_pd(lo, at, hi), acc);
        column += 8;
        value += 8;
      }
      _mm512_mask_storeu_pd(y + 8 * c, lanes, acc);
    }
  }
  const int* start = P.overflow_start.data();
  const int* over_column = P.overflow_column.data();
  const float* over_value = P.overflow_value.data();
  for (long r = 0; r < rows; ++r) {
    double s = y[r];
    for (int k = start[r]; k < start[r + 1]; ++k)
      s = __builtin_fma(static_cast<double>(over_value[k]), x[over_column[k]], s);
    y[r] = s;
  }
}

// True if no x is Inf or NaN.
__attribute__((target("avx512f,avx512vl,avx512dq,avx2,fma"))) bool AllFiniteAvx512(const double* x,
                                                                                   long n) {
  const __m512d inf = _mm512_set1_pd(std::numeric_limits<double>::infinity());
  __mmask8 ok = 0xFF;
  long i = 0;
  for (; i + 8 <= n; i += 8)
    ok &= _mm512_cmp_pd_mask(_mm512_abs_pd(_mm512_loadu_pd(x + i)), inf, _CMP_LT_OQ);
  for (; i < n; ++i)
    if (!(std::abs(x[i]) < std::numeric_limits<double>::infinity())) return false;
  return ok == 0xFF;
}

#pragma GCC diagnostic pop

// Four x entries named by four 16-bit columns: one 64-bit load of the
// columns (instead of four index loads), split with one bit-field extract
// each, then four scalar loads of x.
__attribute__((target("avx2,fma,bmi"))) inline __m256d LoadX4(const double* x,
                                                              const std::uint16_t* column) {
  std::uint64_t c;
  std::memcpy(&c, column, sizeof c);
  const __m128d lo =
      _mm_loadh_pd(_mm_load_sd(x + static_cast<std::uint16_t>(c)), x + _bextr_u64(c, 16, 16));
  const __m128d hi = _mm_loadh_pd(_mm_load_sd(x + _bextr_u64(c, 32, 16)), x + (c >> 48));
  return _mm256_set_m128d(hi, lo);
}

// Four x entries named by four 32-bit columns (Eigen's compressed rows).
__attribute__((target("avx2,fma"))) inline __m256d LoadX4(const double* x, const int* column) {
  const __m128d lo = _mm_loadh_pd(_mm_load_sd(x + column[0]), x + column[1]);
  const __m128d hi = _mm_loadh_pd(_mm_load_sd(x + column[2]), x + column[3]);
  return _mm256_set_m128d(hi, lo);
}

// The main loop of both sparse layouts: whole groups of 16 entries of a row
// from k on, entry k to lane k mod 4 of accumulator (k / 4) mod 4. Returns
// the first entry left over. Inlined, so the accumulators stay in registers.
template <class Column>
__attribute__((target("avx2,fma,bmi"), always_inline)) inline int Accumulate16(
    const Column* column, const double* value, int k, int end, const double* x, __m256d& a0,
    __m256d& a1, __m256d& a2, __m256d& a3) {
  for (; k + 16 <= end; k += 16) {
    a0 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k), LoadX4(x, column + k), a0);
    a1 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k + 4), LoadX4(x, column + k + 4), a1);
    a2 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k + 8), LoadX4(x, column + k + 8), a2);
    a3 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k + 12), LoadX4(x, column + k + 12), a3);
  }
  return k;
}

// Four accumulators of four lanes: entry k of a row goes to lane k mod 4 of
// accumulator (k / 4) mod 4, so the FMA latency is hidden.
__attribute__((target("avx2,fma,bmi"))) void PaddedMatVecAvx2(const int* row_start,
                                                              const std::uint16_t* column,
                                                              const double* value, long rows,
                                                              const double* x, double* y) {
  for (long r = 0; r < rows; ++r) {
    int k = row_start[r];
    const int end = row_start[r + 1];
    __m256d a0 = _mm256_setzero_pd(), a1 = a0, a2 = a0, a3 = a0;
    k = Accumulate16(column, value, k, end, x, a0, a1, a2, a3);
    // 0..3 remaining groups of four (rows are padded to a multiple of 4).
    if (k < end) a0 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k), LoadX4(x, column + k), a0);
    if (k + 4 < end)
      a1 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k + 4), LoadX4(x, column + k + 4), a1);
    if (k + 8 < end)
      a2 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k + 8), LoadX4(x, column + k + 8), a2);
    const __m256d s = _mm256_add_pd(_mm256_add_pd(a0, a1), _mm256_add_pd(a2, a3));
    const __m128d h = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd(s, 1));
    y[r] = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
  }
}

// The arithmetic of PaddedMatVecAvx2 on Eigen's compressed rows, bit for
// bit: a row's last, partial group of four is completed as PadSparse pads
// it (value 0, the row's last column), so both layouts give the same y.
__attribute__((target("avx2,fma,bmi"))) void CsrMatVecAvx2(const int* outer, const int* inner,
                                                           const double* value, long rows,
                                                           const double* x, double* y) {
  for (long r = 0; r < rows; ++r) {
    int k = outer[r];
    const int end = outer[r + 1];
    __m256d a0 = _mm256_setzero_pd(), a1 = a0, a2 = a0, a3 = a0;
    k = Accumulate16(inner, value, k, end, x, a0, a1, a2, a3);
    // Remaining groups q = 0..3 go to accumulator q; only the last is partial.
    const int full = (end - k) / 4;
    if (full > 0) a0 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k), LoadX4(x, inner + k), a0);
    if (full > 1)
      a1 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k + 4), LoadX4(x, inner + k + 4), a1);
    if (full > 2)
      a2 = _mm256_fmadd_pd(_mm256_loadu_pd(value + k + 8), LoadX4(x, inner + k + 8), a2);
    k += 4 * full;
    if (k < end) {
      alignas(32) double v4[4] = {0.0, 0.0, 0.0, 0.0};
      alignas(32) double x4[4];
      for (int l = 0; l < 4; ++l) x4[l] = x[inner[end - 1]];
      for (int l = 0; k + l < end; ++l) {
        v4[l] = value[k + l];
        x4[l] = x[inner[k + l]];
      }
      const __m256d v = _mm256_load_pd(v4), xv = _mm256_load_pd(x4);
      if (full == 0) a0 = _mm256_fmadd_pd(v, xv, a0);
      if (full == 1) a1 = _mm256_fmadd_pd(v, xv, a1);
      if (full == 2) a2 = _mm256_fmadd_pd(v, xv, a2);
      if (full == 3) a3 = _mm256_fmadd_pd(v, xv, a3);
    }
    const __m256d s = _mm256_add_pd(_mm256_add_pd(a0, a1), _mm256_add_pd(a2, a3));
    const __m128d h = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd(s, 1));
    y[r] = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
  }
}

// Dot product with four 4-lane accumulators: element j goes to lane j mod 4
// of accumulator (j / 4) mod 4.
__attribute__((target("avx2,fma"))) double DotAvx2(const double* a, const double* b, long n) {
  __m256d s0 = _mm256_setzero_pd(), s1 = s0, s2 = s0, s3 = s0;
  long j = 0;
  for (; j + 16 <= n; j += 16) {
    s0 = _mm256_fmadd_pd(_mm256_loadu_pd(a + j), _mm256_loadu_pd(b + j), s0);
    s1 = _mm256_fmadd_pd(_mm256_loadu_pd(a + j + 4), _mm256_loadu_pd(b + j + 4), s1);
    s2 = _mm256_fmadd_pd(_mm256_loadu_pd(a + j + 8), _mm256_loadu_pd(b + j + 8), s2);
    s3 = _mm256_fmadd_pd(_mm256_loadu_pd(a + j + 12), _mm256_loadu_pd(b + j + 12), s3);
  }
  if (j + 4 <= n) s0 = _mm256_fmadd_pd(_mm256_loadu_pd(a + j), _mm256_loadu_pd(b + j), s0);
  if (j + 8 <= n) s1 = _mm256_fmadd_pd(_mm256_loadu_pd(a + j + 4), _mm256_loadu_pd(b + j + 4), s1);
  if (j + 12 <= n) s2 = _mm256_fmadd_pd(_mm256_loadu_pd(a + j + 8), _mm256_loadu_pd(b + j + 8), s2);
  const __m256d s = _mm256_add_pd(_mm256_add_pd(s0, s1), _mm256_add_pd(s2, s3));
  const __m128d h = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd(s, 1));
  double sum = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
  for (j += 4 * ((n - j) / 4); j < n; ++j) sum += a[j] * b[j];
  return sum;
}

#endif

// The same layout without AVX2: four scalar partial sums per row.
void PaddedMatVecScalar(const int* row_start, const std::uint16_t* column, const double* value,
                        long rows, const double* x, double* y) {
  for (long r = 0; r < rows; ++r) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    for (int k = row_start[r]; k < row_start[r + 1]; k += 4) {
      s0 += value[k] * x[column[k]];
      s1 += value[k + 1] * x[column[k + 1]];
      s2 += value[k + 2] * x[column[k + 2]];
      s3 += value[k + 3] * x[column[k + 3]];
    }
    y[r] = (s0 + s1) + (s2 + s3);
  }
}

// One dot product per row with four independent accumulators: the loop is
// bound by the FMA latency otherwise (measured faster than AVX2 gathers here).
// Entry k of a row goes to partial sum k mod 4, as in PaddedMatVecScalar.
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
    // A partial group as PadSparse pads it, so that this equals
    // PaddedMatVecScalar bit for bit.
    if (k < end) {
      const double pad = 0.0 * x[inner[end - 1]];
      s0 += values[k] * x[inner[k]];
      s1 += k + 1 < end ? values[k + 1] * x[inner[k + 1]] : pad;
      s2 += k + 2 < end ? values[k + 2] * x[inner[k + 2]] : pad;
      s3 += pad;
    }
    y[r] = (s0 + s1) + (s2 + s3);
  }
}

// Both sparse layouts take the AVX2 kernels under the same condition, so
// that they agree bit for bit on any one machine.
bool UseAvx2Sparse() {
#ifdef DIREX_HAVE_AVX2_PATH
  static const bool use = HasAvx2Fma() && __builtin_cpu_supports("bmi");
  return use;
#else
  return false;
#endif
}

}  // namespace

void SparseMatVec(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A,
                  const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) {
  assert(A.cols() == x.size() && A.rows() == y.size());
  if (A.isCompressed() && x.innerStride() == 1 && y.innerStride() == 1) {
#ifdef DIREX_HAVE_AVX2_PATH
    if (UseAvx2Sparse()) {
      CsrMatVecAvx2(A.outerIndexPtr(), A.innerIndexPtr(), A.valuePtr(), static_cast<long>(A.rows()),
                    x.data(), y.data());
      return;
    }
#endif
    SparseMatVecUnrolled(A.outerIndexPtr(), A.innerIndexPtr(), A.valuePtr(),
                         static_cast<long>(A.rows()), x.data(), y.data());
    return;
  }
  y.noalias() = A * x;
}

PaddedSparse PadSparse(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A) {
  PaddedSparse p;
  if (A.cols() > std::numeric_limits<std::uint16_t>::max() + 1L) return p;
  p.rows = A.rows();
  p.cols = A.cols();
  p.non_zeros = A.nonZeros();
  p.row_start.reserve(static_cast<std::size_t>(A.rows()) + 1);
  p.column.reserve(static_cast<std::size_t>(A.nonZeros() + 3 * A.rows()));
  p.value.reserve(p.column.capacity());
  p.row_start.push_back(0);
  for (Eigen::Index r = 0; r < A.rows(); ++r) {
    std::uint16_t last = 0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(A, r); it; ++it) {
      last = static_cast<std::uint16_t>(it.col());
      p.column.push_back(last);
      p.value.push_back(it.value());
    }
    while ((p.column.size() - static_cast<std::size_t>(p.row_start.back())) % 4 != 0) {
      p.column.push_back(last);
      p.value.push_back(0.0);
    }
    p.row_start.push_back(static_cast<int>(p.column.size()));
  }
  return p;
}

namespace {

// A layout of `rows` x `cols` with `non_zeros` entries and a vector of
// row offsets was built from a matrix of A's shape and non-zero count.
bool SameShape(Eigen::Index rows, Eigen::Index cols, Eigen::Index non_zeros,
               const std::vector<int>& row_offsets,
               const Eigen::SparseMatrix<double, Eigen::RowMajor>& A) {
  return rows == A.rows() && cols == A.cols() && non_zeros == A.nonZeros() &&
         static_cast<Eigen::Index>(row_offsets.size()) == A.rows() + 1;
}

}  // namespace

bool Matches(const PaddedSparse& P, const Eigen::SparseMatrix<double, Eigen::RowMajor>& A) {
  return SameShape(P.rows, P.cols, P.non_zeros, P.row_start, A);
}

void SparseMatVec(const PaddedSparse& P, const double* x, double* y) {
#ifdef DIREX_HAVE_AVX2_PATH
  if (UseAvx2Sparse()) {
    PaddedMatVecAvx2(P.row_start.data(), P.column.data(), P.value.data(), static_cast<long>(P.rows),
                     x, y);
    return;
  }
#endif
  SparseMatVecPortable(P, x, y);
}

void SparseMatVecPortable(const PaddedSparse& P, const double* x, double* y) {
  PaddedMatVecScalar(P.row_start.data(), P.column.data(), P.value.data(), static_cast<long>(P.rows),
                     x, y);
}

bool HasAvx2Fma() {
#ifdef DIREX_HAVE_AVX2_PATH
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
#else
  return false;
#endif
}

bool HasAvx512() {
#ifdef DIREX_HAVE_AVX2_PATH
  static const bool has = HasAvx2Fma() && __builtin_cpu_supports("avx512f") &&
                          __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq");
  return has;
#else
  return false;
#endif
}

bool IsFloatExact(const double* value, Eigen::Index count) {
  for (Eigen::Index i = 0; i < count; ++i)
    if (static_cast<double>(static_cast<float>(value[i])) != value[i]) return false;
  return true;
}

WindowedSparse WindowSparse(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A) {
  if (!A.isCompressed()) {
    Eigen::SparseMatrix<double, Eigen::RowMajor> compressed = A;
    compressed.makeCompressed();
    return WindowSparse(compressed);
  }
  WindowedSparse p;
  if (A.rows() == 0 || A.cols() == 0 || !IsFloatExact(A.valuePtr(), A.nonZeros())) return p;
  constexpr int kW = WindowedSparse::kWindow, kC = WindowedSparse::kChunk;
  constexpr int kS = WindowedSparse::kSlots;
  p.rows = A.rows();
  p.cols = A.cols();
  p.non_zeros = A.nonZeros();
  p.windows = (A.cols() + kW - 1) / kW;
  p.chunks = (A.rows() + kC - 1) / kC;
  const auto lanes = static_cast<std::size_t>(p.windows * p.chunks * kS * kC);
  p.lane_column.assign(lanes, 0);
  p.lane_value.assign(lanes, 0.0f);
  p.overflow_start.reserve(static_cast<std::size_t>(A.rows()) + 1);
  p.overflow_start.push_back(0);
  std::vector<int> used(static_cast<std::size_t>(p.windows));
  for (Eigen::Index r = 0; r < A.rows(); ++r) {
    std::fill(used.begin(), used.end(), 0);
    const Eigen::Index chunk = r / kC, lane = r % kC;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(A, r); it; ++it) {
      if (it.value() == 0.0) continue;
      const Eigen::Index w = it.col() / kW;
      const int slot = used[static_cast<std::size_t>(w)]++;
      if (slot < kS) {
        const auto at = static_cast<std::size_t>(((w * p.chunks + chunk) * kS + slot) * kC + lane);
        p.lane_column[at] = static_cast<std::uint8_t>(it.col() % kW);
        p.lane_value[at] = static_cast<float>(it.value());
      } else {
        p.overflow_column.push_back(static_cast<int>(it.col()));
        p.overflow_value.push_back(static_cast<float>(it.value()));
      }
    }
    p.overflow_start.push_back(static_cast<int>(p.overflow_column.size()));
  }
  return p;
}

bool Matches(const WindowedSparse& P, const Eigen::SparseMatrix<double, Eigen::RowMajor>& A) {
  return SameShape(P.rows, P.cols, P.non_zeros, P.overflow_start, A);
}

void SparseMatVec(const WindowedSparse& P, const double* x, double* y) {
#ifdef DIREX_HAVE_AVX2_PATH
  if (HasAvx512() && AllFiniteAvx512(x, static_cast<long>(P.cols))) {
    WindowedMatVecAvx512(P, x, y);
    return;
  }
#endif
  SparseMatVecPortable(P, x, y);
}

void SparseMatVecPortable(const WindowedSparse& P, const double* x, double* y) {
  constexpr int kW = WindowedSparse::kWindow, kC = WindowedSparse::kChunk;
  constexpr int kS = WindowedSparse::kSlots;
  std::fill(y, y + P.rows, 0.0);
  std::size_t at = 0;
  for (Eigen::Index w = 0; w < P.windows; ++w)
    for (Eigen::Index c = 0; c < P.chunks; ++c)
      for (int s = 0; s < kS; ++s)
        for (int l = 0; l < kC; ++l, ++at) {
          const Eigen::Index r = c * kC + l;
          if (P.lane_value[at] == 0.0f || r >= P.rows) continue;
          y[r] =
              std::fma(static_cast<double>(P.lane_value[at]), x[w * kW + P.lane_column[at]], y[r]);
        }
  for (Eigen::Index r = 0; r < P.rows; ++r)
    for (int k = P.overflow_start[static_cast<std::size_t>(r)];
         k < P.overflow_start[static_cast<std::size_t>(r) + 1]; ++k)
      y[r] = std::fma(static_cast<double>(P.overflow_value[static_cast<std::size_t>(k)]),
                      x[P.overflow_column[static_cast<std::size_t>(k)]], y[r]);
}

void DenseMatVec(const Eigen::MatrixXf& A, const Eigen::Ref<const Eigen::VectorXd>& x,
                 Eigen::Ref<Eigen::VectorXd> y) {
  assert(A.cols() == x.size() && A.rows() == y.size());
#ifdef DIREX_HAVE_AVX2_PATH
  if (HasAvx2Fma() && x.innerStride() == 1 && y.innerStride() == 1) {
    MatVecAvx2(A.data(), static_cast<long>(A.rows()), static_cast<long>(A.cols()), x.data(),
               y.data());
    return;
  }
#endif
  y.noalias() = A.cast<double>() * x;
}

void DenseMatVec(const Eigen::MatrixXd& A, const Eigen::Ref<const Eigen::VectorXd>& x,
                 Eigen::Ref<Eigen::VectorXd> y) {
  assert(A.cols() == x.size() && A.rows() == y.size());
#ifdef DIREX_HAVE_AVX2_PATH
  if (HasAvx2Fma() && A.rows() == 1 && x.innerStride() == 1) {
    // A readout of one output: one dot product (the axpy form has no lanes here).
    y(0) = DotAvx2(A.data(), x.data(), static_cast<long>(A.cols()));
    return;
  }
  if (HasAvx2Fma() && x.innerStride() == 1 && y.innerStride() == 1) {
    MatVecAvx2(A.data(), static_cast<long>(A.rows()), static_cast<long>(A.cols()), x.data(),
               y.data());
    return;
  }
#endif
  y.noalias() = A * x;
}

}  // namespace direx::learner
