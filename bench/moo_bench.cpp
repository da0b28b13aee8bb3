// Benchmark of the MOO core: gram, min_norm and preco_direction against the memory floor.
//
// The floor of a direction is two reads of J plus one write of d, measured in the same run on
// J's own memory with the same OpenMP threading as the kernels. Every figure is a median over
// repetitions; run with `moo_bench [--quick]`. `moo_bench --kernels` instead times the AVX-512 Gram and
// combine kernels against the AVX2 build on the same data, call by call.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "pcrl/directions.hpp"
#include "pcrl/gram.hpp"
#include "pcrl/min_norm.hpp"
#include "pcrl/similarity.hpp"
#include "pcrl/simplex.hpp"

namespace {

using Clock = std::chrono::steady_clock;

// Median wall time in seconds of `reps` batches of `inner` calls, per call.
template <typename F>
double median_time(F&& f, int reps, int inner) {
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto a = Clock::now();
    for (int i = 0; i < inner; ++i) f();
    const auto b = Clock::now();
    t.push_back(std::chrono::duration<double>(b - a).count() / inner);
  }
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

// Chooses inner repetitions so one batch takes about `target` seconds.
template <typename F>
int calibrate(F&& f, double target) {
  const auto a = Clock::now();
  f();
  const double one = std::chrono::duration<double>(Clock::now() - a).count();
  return std::max(1, static_cast<int>(target / std::max(one, 1e-9)));
}

volatile double g_sink = 0.0;

// One streaming read of n elements: a SIMD sum (reassociation allowed, so it runs at memory
// speed), threaded with OpenMP when the kernels would thread too.
template <typename T>
double time_read(const T* p, long n, bool threaded) {
  const auto a = Clock::now();
  T s = 0;
#pragma omp parallel for simd reduction(+ : s) schedule(static) if (threaded)
  for (long i = 0; i < n; ++i) s += p[i];
  g_sink = static_cast<double>(s);
  return std::chrono::duration<double>(Clock::now() - a).count();
}

// One streaming write of n elements.
template <typename T>
double time_write(T* p, long n, bool threaded, T value) {
  const auto a = Clock::now();
#pragma omp parallel for schedule(static) if (threaded)
  for (long i = 0; i < n; ++i) p[i] = value;
  g_sink = static_cast<double>(p[n / 2]);
  return std::chrono::duration<double>(Clock::now() - a).count();
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

template <typename T>
using RowMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

// Times gram, min_norm and preco_direction for one (dtype, m, B). The floor is measured in the
// same loop, on J's own memory: per repetition, one streaming read of J (the gram floor) and
// two reads of J plus one write of B elements (the direction floor); ratios are medians of
// per-repetition ratios, so drifting load on a shared machine cancels.
template <typename T>
void bench_case(Eigen::Index m, Eigen::Index B, bool quick) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(m * 1000003 + B));
  std::normal_distribution<T> n(0, 1);
  RowMatrix<T> J(m, B);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index b = 0; b < B; ++b) J(i, b) = n(rng);
  const Eigen::VectorXd p = pcrl::sample_preferences(1, m, 1).row(0).transpose();
  Eigen::VectorXd v(m);
  for (Eigen::Index i = 0; i < m; ++i) v[i] = 1.0 + 0.5 * static_cast<double>(i);
  pcrl::RowMatrixXd G(m, m);
  Vector<T> d(B), scratch(B);
  Eigen::VectorXd c(m), w(m);
  const Eigen::VectorXd u = pcrl::psi_grad(p, v);
  pcrl::DirectionParams params;
  const bool big = B >= 1000000;
  const bool threaded = m * B >= pcrl::kGramParallelMinElements;
  const int reps = big ? (quick ? 3 : 7) : (quick ? 5 : 11);
  const double target = quick ? 0.02 : 0.05;
  auto f_gram = [&] { pcrl::gram(J, G); };
  auto f_min = [&] { pcrl::min_norm(G, u, 1.0, w); };
  auto f_dir = [&] { pcrl::direction(pcrl::Method::preco, J, p, v, params, d, c); };
  f_gram();
  f_dir();
  const int in_gram = big ? 1 : calibrate(f_gram, target);
  const int in_dir = big ? 1 : calibrate(f_dir, target);
  const long elems = static_cast<long>(m * B);
  std::vector<double> t_gram, t_dir, r_gram, r_dir;
  for (int r = 0; r < reps; ++r) {
    // The floor on this repetition's machine state.
    double t_read = 0.0, t_write = 0.0;
    for (int i = 0; i < in_dir; ++i) {
      t_read += time_read(J.data(), elems, threaded);
      t_write += time_write(scratch.data(), static_cast<long>(B), threaded, static_cast<T>(r));
    }
    t_read /= in_dir;
    t_write /= in_dir;
    const double tg = median_time(f_gram, 1, in_gram);
    const double td = median_time(f_dir, 1, in_dir);
    t_gram.push_back(tg);
    t_dir.push_back(td);
    r_gram.push_back(tg / t_read);
    r_dir.push_back(td / (2.0 * t_read + t_write));
  }
  const double t_min = median_time(f_min, reps, calibrate(f_min, target));
  std::printf("%-7s %2ld %9ld  %11.3f %7.2f  %9.3f  %11.3f %7.2f\n", sizeof(T) == 4 ? "float32" : "float64",
              static_cast<long>(m), static_cast<long>(B), median(t_gram) * 1e6, median(r_gram), t_min * 1e6,
              median(t_dir) * 1e6, median(r_dir));
  std::fflush(stdout);
}

// The AVX-512 register kernels (level best on an AVX-512 CPU) against the AVX2 build (the
// kernels before issue 20) on the same J, alternating call by call: gram and combine_rows times
// and the median of the per-pair ratios, so load drifting between calls cancels.
template <typename T>
void bench_levels(Eigen::Index m, Eigen::Index B, int reps) {
  using pcrl::detail::KernelLevel;
  std::mt19937_64 rng(static_cast<std::uint64_t>(m * 7 + B));
  std::normal_distribution<T> n(0, 1);
  RowMatrix<T> J(m, B);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index b = 0; b < B; ++b) J(i, b) = n(rng);
  pcrl::RowMatrixXd G(m, m), G2(m, m);
  Vector<T> d(B), d2(B);
  const Eigen::VectorXd c = Eigen::VectorXd::LinSpaced(m, -1.0, 1.5);
  std::vector<double> tg[2], tc[2], rg, rc;
  for (int r = 0; r <= reps; ++r) {
    double g[2], k[2];
    for (int which = 0; which < 2; ++which) {
      pcrl::detail::set_kernel_level(which == 0 ? KernelLevel::avx2 : KernelLevel::best);
      g[which] = median_time([&] { pcrl::gram(J, which == 0 ? G : G2); }, 1, 1);
      k[which] = median_time([&] { pcrl::combine_rows(J, c, which == 0 ? d : d2); }, 1, 1);
    }
    // The first round warms both up.
    if (r == 0) continue;
    for (int which = 0; which < 2; ++which) {
      tg[which].push_back(g[which]);
      tc[which].push_back(k[which]);
    }
    rg.push_back(g[0] / g[1]);
    rc.push_back(k[0] / k[1]);
  }
  pcrl::detail::set_kernel_level(KernelLevel::best);
  const bool same = G == G2 && d == d2;
  std::printf("%-7s %2ld %9ld  %9.1f %9.1f %6.2f  %9.1f %9.1f %6.2f  %s\n", sizeof(T) == 4 ? "float32" : "float64",
              static_cast<long>(m), static_cast<long>(B), median(tg[0]) * 1e6, median(tg[1]) * 1e6, median(rg),
              median(tc[0]) * 1e6, median(tc[1]) * 1e6, median(rc), same ? "yes" : "NO");
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  if (argc > 1 && std::strcmp(argv[1], "--kernels") == 0) {
    // Only the kernel-build comparison (issue 20 item 4).
    std::printf("# kernel level in use: %d (0 baseline, 1 avx2, 2 avx512); threads %d, threaded from m*B >= %ld\n",
                static_cast<int>(pcrl::detail::kernel_level()), omp_get_max_threads(),
                static_cast<long>(pcrl::kGramParallelMinElements));
    std::printf("%-7s %2s %9s  %9s %9s %6s  %9s %9s %6s  %s\n", "dtype", "m", "B", "gram_avx2", "gram_new", "ratio",
                "comb_avx2", "comb_new", "ratio", "same bits");
    for (Eigen::Index m : {2, 4, 6}) {
      for (Eigen::Index B : {10000, 1000000}) {
        const int reps = B >= 1000000 ? 31 : 301;
        bench_levels<float>(m, B, reps);
        bench_levels<double>(m, B, reps);
      }
    }
    return 0;
  }
  std::printf("# OpenMP threads: %d; threaded kernels from m*B >= %ld\n", omp_get_max_threads(),
              static_cast<long>(pcrl::kGramParallelMinElements));
  std::printf(
      "# xfloor(gram) = time / one streaming read of J; xfloor(preco) = time / (two reads of J + one\n"
      "# write of B elements), the reads and writes timed in the same repetition on the same memory\n");
  std::printf("%-7s %2s %9s  %11s %7s  %9s  %11s %7s\n", "dtype", "m", "B", "gram_us", "xfloor", "minnorm_us",
              "preco_us", "xfloor");
  const Eigen::Index Bs[] = {256, 10000, 1000000, 10000000};
  for (Eigen::Index m : {2, 4, 6})
    for (Eigen::Index B : Bs) {
      bench_case<float>(m, B, quick);
      bench_case<double>(m, B, quick);
    }
  return 0;
}
