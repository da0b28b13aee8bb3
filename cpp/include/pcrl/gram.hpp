#pragma once
/// \file gram.hpp
/// The Gram matrix G = J J^T of a Jacobian J (m x B, one row per objective).
///
/// Every direction pcrl computes needs only inner products of the objective gradients,
/// so one fused pass over J (all m(m+1)/2 products of a column block at once, the block
/// kept in cache) gives everything the tiny m x m problem needs. float32 Jacobians are
/// accumulated in float64 (each product is formed in double), so G is float64 for both.
/// pcrl's thread pool splits the columns across threads only when m * B is large enough to pay for
/// the fork (kGramParallelMinElements): fixed chunks of columns handed out dynamically, with
/// partial sums per chunk added in chunk order, so G depends on J only, not on the thread
/// count. The kernels are built for AVX-512 (all pairs of 8 columns per register load, 2 <= m <= 6),
/// AVX2 and the baseline target, and picked at run time; they sum in the same order and none
/// contracts products into FMA, so all give the same bits.

#include <Eigen/Core>

#include "pcrl/simplex.hpp"

namespace pcrl {

/// m * B from which gram, the direction passes and group_directions use threads
/// (2^23 entries, e.g. B >= 1.4e6 for m = 6: below it a fork costs more than it saves on a
/// loaded machine, where waking the worker threads can take milliseconds).
constexpr Eigen::Index kGramParallelMinElements = Eigen::Index(1) << 23;

/// Writes G = J J^T (m x m) into `G`; J must have m >= 2 rows and B >= 1 columns.
/// Throws std::invalid_argument when J holds NaN or inf (detected from G, at no extra pass)
/// or when the products overflow double.
void gram(const Eigen::Ref<const RowMatrixXd>& J, Eigen::Ref<RowMatrixXd> G);

/// Writes G = J J^T for a float32 J, accumulating in float64 (see the double overload).
void gram(const Eigen::Ref<const RowMatrixXf>& J, Eigen::Ref<RowMatrixXd> G);

/// Returns G = J J^T (m x m, float64) of a float64 Jacobian.
RowMatrixXd gram(const Eigen::Ref<const RowMatrixXd>& J);

/// Returns G = J J^T (m x m, float64) of a float32 Jacobian.
RowMatrixXd gram(const Eigen::Ref<const RowMatrixXf>& J);

/// Writes d = J^T c (B entries) into `d`: the second pass of every direction.
/// c has m finite entries; the sum is formed in double and rounded to J's type once.
void combine_rows(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& c,
                  Eigen::Ref<Eigen::VectorXd> d);

/// Writes d = J^T c for a float32 J (see the double overload).
void combine_rows(const Eigen::Ref<const RowMatrixXf>& J, const Eigen::Ref<const Eigen::VectorXd>& c,
                  Eigen::Ref<Eigen::VectorXf> d);

namespace detail {

/// The builds of the Gram and combine kernels, from the most portable up. They give the same
/// bits; best (the default) picks the highest this CPU runs.
enum class KernelLevel { baseline, avx2, avx512, best };

/// Caps the kernel build used from now on, in every thread (best restores the automatic choice);
/// the tests use it to compare the builds bit for bit. A level the CPU lacks falls back to the
/// highest one it has.
void set_kernel_level(KernelLevel level);

/// Returns the kernel build the Gram and combine passes use now.
KernelLevel kernel_level();

/// Adds the upper triangle (i <= j) of J[:, begin:end] J[:, begin:end]^T into the row-major
/// m x m array acc; J is row-major with `stride` elements between rows. No allocation.
void gram_accumulate(const double* J, Eigen::Index stride, Eigen::Index m, Eigen::Index begin, Eigen::Index end,
                     double* acc);

/// Adds the upper triangle of a float32 block's Gram matrix into acc (products in float64).
void gram_accumulate(const float* J, Eigen::Index stride, Eigen::Index m, Eigen::Index begin, Eigen::Index end,
                     double* acc);

/// Writes d[b] = sum_i c[i] J[i, b] for b in [begin, end) (summed in double, in row order; serial).
void combine_range(const double* J, Eigen::Index stride, Eigen::Index m, const double* c, Eigen::Index begin,
                   Eigen::Index end, double* d);

/// Writes d[b] = sum_i c[i] J[i, b] for a float32 J (summed in double, rounded once).
void combine_range(const float* J, Eigen::Index stride, Eigen::Index m, const double* c, Eigen::Index begin,
                   Eigen::Index end, float* d);

/// Throws the ValueError-style message for a non-finite Gram matrix of J (names the first
/// non-finite entry of J, or reports overflow when J itself is finite).
template <typename T>
[[noreturn]] void throw_nonfinite_jacobian(const T* J, Eigen::Index stride, Eigen::Index m, Eigen::Index B,
                                           const char* arg);

}  // namespace detail

}  // namespace pcrl
