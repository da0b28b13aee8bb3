// The Gram matrix G = J J^T in one fused pass, and the combine pass d = J^T c.
#include "pcrl/gram.hpp"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <vector>

#include "pcrl/check.hpp"
#include "pcrl/parallel.hpp"

namespace pcrl {
namespace detail {
namespace {

// Lanes of the independent partial sums (the compiler maps them to SIMD registers).
constexpr Eigen::Index kLanes = 8;
// Doubles of the stack buffer a float32 block is widened into (16 KiB, half a typical L1).
constexpr Eigen::Index kWideBuffer = 2048;
// Columns per block of the double kernel: the m rows of a block take about 16 KiB, so they stay
// in L1 (also with a busy hyper-thread sibling) while all m(m+1)/2 pairs are formed.
constexpr Eigen::Index kBlockBytes = 16384;
// A multiple of every block width, so threaded chunks split at block boundaries.
constexpr Eigen::Index kBlockColumns = 2048;
// Columns per chunk of the threaded passes (a multiple of kBlockColumns). Partial Gram sums are
// kept per chunk and added in chunk order, so G does not depend on the number of threads.
constexpr Eigen::Index kChunkColumns = Eigen::Index(1) << 15;

#define PCRL_INLINE inline __attribute__((always_inline))

// Dot product of two double runs of length n with kLanes partial sums.
PCRL_INLINE double dot_lanes(const double* a, const double* b, Eigen::Index n) {
  double lane[kLanes] = {0, 0, 0, 0, 0, 0, 0, 0};
  Eigen::Index t = 0;
  for (; t + kLanes <= n; t += kLanes) {
    for (Eigen::Index l = 0; l < kLanes; ++l) lane[l] += a[t + l] * b[t + l];
  }
  double s = ((lane[0] + lane[1]) + (lane[2] + lane[3])) + ((lane[4] + lane[5]) + (lane[6] + lane[7]));
  for (; t < n; ++t) s += a[t] * b[t];
  return s;
}

// Adds the upper triangle of the products of m double rows (row r at rows + r * stride), n columns.
PCRL_INLINE void pairs_accumulate(const double* rows, Eigen::Index stride, Eigen::Index m, Eigen::Index n,
                                  double* acc) {
  for (Eigen::Index i = 0; i < m; ++i) {
    const double* a = rows + i * stride;
    for (Eigen::Index j = i; j < m; ++j) acc[i * m + j] += dot_lanes(a, rows + j * stride, n);
  }
}

// Columns per block of the Gram pass for m rows of T (the block sums, and so the bits, depend on it).
template <typename T>
constexpr Eigen::Index block_width(Eigen::Index m) {
  if constexpr (sizeof(T) == sizeof(double)) {
    return std::max<Eigen::Index>(kLanes,
                                  std::min<Eigen::Index>(kBlockColumns, kBlockBytes / (8 * m)) / kLanes * kLanes);
  } else {
    return (kWideBuffer / m) / kLanes * kLanes;
  }
}

// The fused Gram pass over columns [begin, end): blocks of columns, all m(m+1)/2 products of a
// block while it is in cache.
PCRL_INLINE void gram_body(const double* J, Eigen::Index stride, Eigen::Index m, Eigen::Index begin, Eigen::Index end,
                           double* acc) {
  const Eigen::Index width = block_width<double>(m);
  for (Eigen::Index b = begin; b < end; b += width) {
    const Eigen::Index n = std::min(width, end - b);
    pairs_accumulate(J + b, stride, m, n, acc);
  }
}

// The float32 pass: each block is widened to double once, then every pair is formed from the copy.
PCRL_INLINE void gram_body(const float* J, Eigen::Index stride, Eigen::Index m, Eigen::Index begin, Eigen::Index end,
                           double* acc) {
  const Eigen::Index width = block_width<float>(m);
  if (width < kLanes) {
    // Very many objectives: widen on the fly, pair by pair.
    for (Eigen::Index i = 0; i < m; ++i) {
      for (Eigen::Index j = i; j < m; ++j) {
        double s = 0.0;
        for (Eigen::Index b = begin; b < end; ++b)
          s += static_cast<double>(J[i * stride + b]) * static_cast<double>(J[j * stride + b]);
        acc[i * m + j] += s;
      }
    }
    return;
  }
  double wide[kWideBuffer];
  for (Eigen::Index b = begin; b < end; b += width) {
    const Eigen::Index n = std::min(width, end - b);
    for (Eigen::Index i = 0; i < m; ++i) {
      const float* src = J + i * stride + b;
      double* dst = wide + i * n;
      for (Eigen::Index t = 0; t < n; ++t) dst[t] = static_cast<double>(src[t]);
    }
    pairs_accumulate(wide, n, m, n, acc);
  }
}

// d[b] = sum_i c_i J[i, b] over [begin, end), accumulated in double blocks in row order.
template <typename T>
PCRL_INLINE void combine_body(const T* J, Eigen::Index stride, Eigen::Index m, const double* c, Eigen::Index begin,
                              Eigen::Index end, T* d) {
  constexpr Eigen::Index kChunk = 1024;
  double buf[kChunk];
  for (Eigen::Index b = begin; b < end; b += kChunk) {
    const Eigen::Index n = std::min(kChunk, end - b);
    const T* r0 = J + b;
    const double c0 = c[0];
    for (Eigen::Index t = 0; t < n; ++t) buf[t] = c0 * static_cast<double>(r0[t]);
    for (Eigen::Index i = 1; i < m; ++i) {
      const T* ri = J + i * stride + b;
      const double ci = c[i];
      for (Eigen::Index t = 0; t < n; ++t) buf[t] += ci * static_cast<double>(ri[t]);
    }
    for (Eigen::Index t = 0; t < n; ++t) d[b + t] = static_cast<T>(buf[t]);
  }
}

// The kernels compiled for AVX2 (chosen at run time when the CPU has it) and for the baseline
// target. Neither contracts a * b + c into FMA (GCC does not vectorise explicit FMA in these
// loops, and plain multiply-add keeps both builds bit-identical).
__attribute__((target("avx2"))) void gram_d_avx2(const double* J, Eigen::Index s, Eigen::Index m, Eigen::Index b,
                                                 Eigen::Index e, double* acc) {
  gram_body(J, s, m, b, e, acc);
}
void gram_d_base(const double* J, Eigen::Index s, Eigen::Index m, Eigen::Index b, Eigen::Index e, double* acc) {
  gram_body(J, s, m, b, e, acc);
}
__attribute__((target("avx2"))) void gram_f_avx2(const float* J, Eigen::Index s, Eigen::Index m, Eigen::Index b,
                                                 Eigen::Index e, double* acc) {
  gram_body(J, s, m, b, e, acc);
}
void gram_f_base(const float* J, Eigen::Index s, Eigen::Index m, Eigen::Index b, Eigen::Index e, double* acc) {
  gram_body(J, s, m, b, e, acc);
}
__attribute__((target("avx2"))) void combine_d_avx2(const double* J, Eigen::Index s, Eigen::Index m, const double* c,
                                                    Eigen::Index b, Eigen::Index e, double* d) {
  combine_body<double>(J, s, m, c, b, e, d);
}
void combine_d_base(const double* J, Eigen::Index s, Eigen::Index m, const double* c, Eigen::Index b, Eigen::Index e,
                    double* d) {
  combine_body<double>(J, s, m, c, b, e, d);
}
__attribute__((target("avx2"))) void combine_f_avx2(const float* J, Eigen::Index s, Eigen::Index m, const double* c,
                                                    Eigen::Index b, Eigen::Index e, float* d) {
  combine_body<float>(J, s, m, c, b, e, d);
}
void combine_f_base(const float* J, Eigen::Index s, Eigen::Index m, const double* c, Eigen::Index b, Eigen::Index e,
                    float* d) {
  combine_body<float>(J, s, m, c, b, e, d);
}

// ---- AVX-512 kernels: the same sums in the same order, with the accumulators in registers ----
// The kernels above form one pair (i, j) at a time, so a column block is loaded (and, for
// float32, widened into a buffer) once per pair: m(m+1)/2 loads per entry, which made the
// float32 pass compute-bound at m = 4. These load 8 columns of every row once, widen them in
// registers and update all pairs' 8 lanes. Lane l of pair (i, j) still sums J[i, t + l] J[j, t + l]
// over t = 0, 8, 16, ... of the block, the lanes are reduced in dot_lanes' order, the tail and
// the block sum are added as there, and nothing is contracted into FMA: the bits are those of
// the kernels above (tested against the baseline build).

// GCC 12 warns that _mm512_cvtps_pd's internal _mm512_undefined_pd() "may be used uninitialized"
// (a false positive in its own header): silenced for these kernels only.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// The AVX-512 target brings FMA, and GCC contracts a * b + c (intrinsics included: they are plain
// vector arithmetic to it) by default: fp-contract=off keeps every product rounded before its sum.
// Clang contracts only within one expression; STDC FP_CONTRACT OFF stops that for this file.
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#define PCRL_AVX512 __attribute__((target("avx512f")))
#else
#define PCRL_AVX512 __attribute__((target("avx512f"), optimize("fp-contract=off")))
#endif

// Objectives up to which the pairs' accumulators stay in the 32 zmm registers (21 pairs + 6 rows).
constexpr int kRegisterMaxM = 6;

// 8 entries of a row, widened to double.
PCRL_AVX512 inline __m512d load8(const float* p) { return _mm512_cvtps_pd(_mm256_loadu_ps(p)); }
PCRL_AVX512 inline __m512d load8(const double* p) { return _mm512_loadu_pd(p); }

// 8 doubles stored in J's type (float32: rounded to nearest, as static_cast<float> does).
PCRL_AVX512 inline void store8(float* p, __m512d x) { _mm256_storeu_ps(p, _mm512_cvtpd_ps(x)); }
PCRL_AVX512 inline void store8(double* p, __m512d x) { _mm512_storeu_pd(p, x); }

// Adds the upper triangle of one block's products (n columns from J) into acc, M rows.
template <int M, typename T>
PCRL_AVX512 void pairs_block_avx512(const T* J, Eigen::Index stride, Eigen::Index n, double* acc) {
  constexpr int kPairs = M * (M + 1) / 2;
  __m512d lane[kPairs];
  for (int p = 0; p < kPairs; ++p) lane[p] = _mm512_setzero_pd();
  Eigen::Index t = 0;
  for (; t + kLanes <= n; t += kLanes) {
    // Every row's 8 columns once, then every pair.
    __m512d x[M];
    for (int i = 0; i < M; ++i) x[i] = load8(J + i * stride + t);
    int p = 0;
    for (int i = 0; i < M; ++i)
      for (int j = i; j < M; ++j, ++p) lane[p] = _mm512_add_pd(lane[p], _mm512_mul_pd(x[i], x[j]));
  }
  // Each pair's lanes reduced as dot_lanes reduces them, then its tail, then into acc.
  int p = 0;
  for (int i = 0; i < M; ++i) {
    for (int j = i; j < M; ++j, ++p) {
      alignas(64) double l[kLanes];
      _mm512_store_pd(l, lane[p]);
      double s = ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]));
      for (Eigen::Index u = t; u < n; ++u)
        s += static_cast<double>(J[i * stride + u]) * static_cast<double>(J[j * stride + u]);
      acc[i * M + j] += s;
    }
  }
}

// The Gram pass over [begin, end) in the blocks of gram_body (same widths, so the same sums).
template <int M, typename T>
PCRL_AVX512 void gram_blocks_avx512(const T* J, Eigen::Index stride, Eigen::Index begin, Eigen::Index end,
                                    double* acc) {
  const Eigen::Index width = block_width<T>(M);
  for (Eigen::Index b = begin; b < end; b += width)
    pairs_block_avx512<M, T>(J + b, stride, std::min(width, end - b), acc);
}

// The AVX-512 Gram pass for 2 <= m <= kRegisterMaxM; returns false for other m.
template <typename T>
PCRL_AVX512 bool gram_avx512(const T* J, Eigen::Index s, Eigen::Index m, Eigen::Index b, Eigen::Index e, double* acc) {
  if (m > kRegisterMaxM) return false;
  switch (m) {
    case 2: gram_blocks_avx512<2, T>(J, s, b, e, acc); return true;
    case 3: gram_blocks_avx512<3, T>(J, s, b, e, acc); return true;
    case 4: gram_blocks_avx512<4, T>(J, s, b, e, acc); return true;
    case 5: gram_blocks_avx512<5, T>(J, s, b, e, acc); return true;
    case 6: gram_blocks_avx512<6, T>(J, s, b, e, acc); return true;
    default: return false;
  }
}

// d[b] = sum_i c_i J[i, b] over [begin, end), 8 columns at a time: c_0 J[0, b], then + c_i J[i, b]
// in row order, as combine_body sums, without its buffer round trips.
template <typename T>
PCRL_AVX512 void combine_avx512(const T* J, Eigen::Index stride, Eigen::Index m, const double* c, Eigen::Index begin,
                                Eigen::Index end, T* d) {
  Eigen::Index b = begin;
  for (; b + kLanes <= end; b += kLanes) {
    __m512d s = _mm512_mul_pd(_mm512_set1_pd(c[0]), load8(J + b));
    for (Eigen::Index i = 1; i < m; ++i)
      s = _mm512_add_pd(s, _mm512_mul_pd(_mm512_set1_pd(c[i]), load8(J + i * stride + b)));
    store8(d + b, s);
  }
  for (; b < end; ++b) {
    double s = c[0] * static_cast<double>(J[b]);
    for (Eigen::Index i = 1; i < m; ++i) s += c[i] * static_cast<double>(J[i * stride + b]);
    d[b] = static_cast<T>(s);
  }
}

// Rows up to which the AVX-512 combine reads all rows per 8 columns (beyond, the row-wise
// buffered pass keeps fewer streams open).
constexpr Eigen::Index kCombineMaxRowsAvx512 = 16;

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

// The kernel build forced by set_kernel_level (tests), or best.
std::atomic<int> g_kernel_level{static_cast<int>(KernelLevel::best)};

// The best build this CPU runs (asked once), capped by set_kernel_level.
KernelLevel level() {
  static const KernelLevel cpu = __builtin_cpu_supports("avx512f") ? KernelLevel::avx512
                                 : __builtin_cpu_supports("avx2")  ? KernelLevel::avx2
                                                                   : KernelLevel::baseline;
  const auto forced = static_cast<KernelLevel>(g_kernel_level.load(std::memory_order_relaxed));
  return forced == KernelLevel::best ? cpu : std::min(forced, cpu);
}

// Dispatch of one kernel call to the best build for this CPU.
template <typename T>
void gram_range(const T* J, Eigen::Index s, Eigen::Index m, Eigen::Index b, Eigen::Index e, double* acc) {
  const KernelLevel l = level();
  if (l == KernelLevel::avx512 && gram_avx512<T>(J, s, m, b, e, acc)) return;
  if constexpr (sizeof(T) == sizeof(double)) {
    l >= KernelLevel::avx2 ? gram_d_avx2(J, s, m, b, e, acc) : gram_d_base(J, s, m, b, e, acc);
  } else {
    l >= KernelLevel::avx2 ? gram_f_avx2(J, s, m, b, e, acc) : gram_f_base(J, s, m, b, e, acc);
  }
}
template <typename T>
void combine_block_range(const T* J, Eigen::Index s, Eigen::Index m, const double* c, Eigen::Index b, Eigen::Index e,
                         T* d) {
  const KernelLevel l = level();
  if (l == KernelLevel::avx512 && m <= kCombineMaxRowsAvx512) {
    combine_avx512<T>(J, s, m, c, b, e, d);
  } else if constexpr (sizeof(T) == sizeof(double)) {
    l >= KernelLevel::avx2 ? combine_d_avx2(J, s, m, c, b, e, d) : combine_d_base(J, s, m, c, b, e, d);
  } else {
    l >= KernelLevel::avx2 ? combine_f_avx2(J, s, m, c, b, e, d) : combine_f_base(J, s, m, c, b, e, d);
  }
}

// Full G: serial for small batches, OpenMP with per-thread partial sums otherwise.
template <typename T>
void gram_impl(const T* J, Eigen::Index stride, Eigen::Index m, Eigen::Index B, Eigen::Ref<RowMatrixXd> G) {
  // Upper-triangle accumulator: on the stack for m <= 16, else on the heap.
  double small[256];
  std::vector<double> heap;
  double* acc = small;
  if (m * m > 256) {
    heap.assign(static_cast<size_t>(m * m), 0.0);
    acc = heap.data();
  }
  std::fill(acc, acc + m * m, 0.0);
  if (m * B < kGramParallelMinElements) {
    gram_range(J, stride, m, 0, B, acc);
  } else {
    // Fixed chunks handed out dynamically (a descheduled thread delays no one), partial sums
    // per chunk, added in chunk order: the result is independent of the thread count.
    const Eigen::Index chunks = (B + kChunkColumns - 1) / kChunkColumns;
    std::vector<double> partial(static_cast<size_t>(chunks * m * m), 0.0);
    parallel_for(0, chunks, 1, [&](std::int64_t begin, std::int64_t end, int) {
      for (Eigen::Index k = begin; k < end; ++k) {
        const Eigen::Index lo = k * kChunkColumns;
        gram_range(J, stride, m, lo, std::min(B, lo + kChunkColumns), partial.data() + k * m * m);
      }
    });
    for (Eigen::Index k = 0; k < chunks; ++k)
      for (Eigen::Index t = 0; t < m * m; ++t) acc[t] += partial[static_cast<size_t>(k * m * m + t)];
  }
  // Mirror the upper triangle and check finiteness.
  bool finite = true;
  for (Eigen::Index i = 0; i < m; ++i) {
    for (Eigen::Index j = i; j < m; ++j) {
      const double g = acc[i * m + j];
      finite = finite && std::isfinite(g);
      G(i, j) = g;
      G(j, i) = g;
    }
  }
  if (!finite) throw_nonfinite_jacobian<T>(J, stride, m, B, "J");
}

// Shape checks shared by both Gram overloads.
void check_gram_shapes(Eigen::Index m, Eigen::Index B, Eigen::Index gr, Eigen::Index gc) {
  PCRL_CHECK(m >= 2, "J: expected m >= 2 rows (one per objective), got ", m);
  PCRL_CHECK(B >= 1, "J: expected B >= 1 columns, got ", B);
  PCRL_CHECK(gr == m && gc == m, "G: expected a ", m, " x ", m, " output, got ", gr, " x ", gc);
}

// d = J^T c, threaded for large batches (each entry's sum order is independent of threads).
template <typename T, typename DRef>
void combine_impl(const T* J, Eigen::Index stride, Eigen::Index m, Eigen::Index B,
                  const Eigen::Ref<const Eigen::VectorXd>& c, DRef& d) {
  PCRL_CHECK(m >= 2, "J: expected m >= 2 rows (one per objective), got ", m);
  PCRL_CHECK(B >= 1, "J: expected B >= 1 columns, got ", B);
  PCRL_CHECK(c.size() == m, "c: expected ", m, " coefficients, got ", c.size());
  PCRL_CHECK(c.allFinite(), "c: expected finite coefficients, got ", format_vector(c));
  PCRL_CHECK(d.size() == B, "d: expected ", B, " entries, got ", d.size());
  double cbuf[64];
  std::vector<double> cheap;
  const double* cp = cbuf;
  if (m <= 64) {
    for (Eigen::Index i = 0; i < m; ++i) cbuf[i] = c[i];
  } else {
    cheap.assign(c.data(), c.data() + m);
    cp = cheap.data();
  }
  T* out = d.data();
  if (m * B < kGramParallelMinElements) {
    combine_block_range(J, stride, m, cp, 0, B, out);
    return;
  }
  // Chunks handed out dynamically; each entry's sum is independent of the split.
  const Eigen::Index chunks = (B + kChunkColumns - 1) / kChunkColumns;
  parallel_for(0, chunks, 1, [&](std::int64_t begin, std::int64_t end, int) {
    for (Eigen::Index k = begin; k < end; ++k) {
      const Eigen::Index lo = k * kChunkColumns;
      combine_block_range(J, stride, m, cp, lo, std::min(B, lo + kChunkColumns), out);
    }
  });
}

}  // namespace

void set_kernel_level(KernelLevel level) { g_kernel_level.store(static_cast<int>(level), std::memory_order_relaxed); }

KernelLevel kernel_level() { return level(); }

void gram_accumulate(const double* J, Eigen::Index stride, Eigen::Index m, Eigen::Index begin, Eigen::Index end,
                     double* acc) {
  gram_range(J, stride, m, begin, end, acc);
}

void gram_accumulate(const float* J, Eigen::Index stride, Eigen::Index m, Eigen::Index begin, Eigen::Index end,
                     double* acc) {
  gram_range(J, stride, m, begin, end, acc);
}

void combine_range(const double* J, Eigen::Index stride, Eigen::Index m, const double* c, Eigen::Index begin,
                   Eigen::Index end, double* d) {
  combine_block_range(J, stride, m, c, begin, end, d);
}

void combine_range(const float* J, Eigen::Index stride, Eigen::Index m, const double* c, Eigen::Index begin,
                   Eigen::Index end, float* d) {
  combine_block_range(J, stride, m, c, begin, end, d);
}

template <typename T>
void throw_nonfinite_jacobian(const T* J, Eigen::Index stride, Eigen::Index m, Eigen::Index B, const char* arg) {
  // Name the first non-finite entry; a finite J whose products overflow is reported as such.
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index b = 0; b < B; ++b)
      PCRL_CHECK(std::isfinite(static_cast<double>(J[i * stride + b])), arg, ": expected finite entries, got ",
                 static_cast<double>(J[i * stride + b]), " at [", i, ", ", b, "]");
  throw_invalid(arg, ": expected entries whose products fit in double, got a Gram matrix J J^T that overflows");
}

template void throw_nonfinite_jacobian<double>(const double*, Eigen::Index, Eigen::Index, Eigen::Index, const char*);
template void throw_nonfinite_jacobian<float>(const float*, Eigen::Index, Eigen::Index, Eigen::Index, const char*);

}  // namespace detail

void gram(const Eigen::Ref<const RowMatrixXd>& J, Eigen::Ref<RowMatrixXd> G) {
  detail::check_gram_shapes(J.rows(), J.cols(), G.rows(), G.cols());
  detail::gram_impl<double>(J.data(), J.outerStride(), J.rows(), J.cols(), G);
}

void gram(const Eigen::Ref<const RowMatrixXf>& J, Eigen::Ref<RowMatrixXd> G) {
  detail::check_gram_shapes(J.rows(), J.cols(), G.rows(), G.cols());
  detail::gram_impl<float>(J.data(), J.outerStride(), J.rows(), J.cols(), G);
}

RowMatrixXd gram(const Eigen::Ref<const RowMatrixXd>& J) {
  RowMatrixXd G(J.rows(), J.rows());
  gram(J, G);
  return G;
}

RowMatrixXd gram(const Eigen::Ref<const RowMatrixXf>& J) {
  RowMatrixXd G(J.rows(), J.rows());
  gram(J, G);
  return G;
}

void combine_rows(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& c,
                  Eigen::Ref<Eigen::VectorXd> d) {
  detail::combine_impl(J.data(), J.outerStride(), J.rows(), J.cols(), c, d);
}

void combine_rows(const Eigen::Ref<const RowMatrixXf>& J, const Eigen::Ref<const Eigen::VectorXd>& c,
                  Eigen::Ref<Eigen::VectorXf> d) {
  detail::combine_impl(J.data(), J.outerStride(), J.rows(), J.cols(), c, d);
}

}  // namespace pcrl
