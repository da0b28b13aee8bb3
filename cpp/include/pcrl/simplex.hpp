#pragma once
/// \file simplex.hpp
/// Preferences: the probability simplex {p in R^m : p_i >= 0, sum_i p_i = 1}.
///
/// Euclidean projection onto the simplex, uniform sampling of preferences (the training
/// distribution of PCRL) and the regular test grid of the paper's App. D
/// (resolution 0.1: 66 / 286 / 1001 / 3003 points for m = 3..6, zeros included).
/// Every function here requires m >= 2, like the rest of pcrl's multi-objective core.

#include <Eigen/Core>

#include <cstdint>
#include <string>

namespace pcrl {

/// Row-major dynamic double matrix: the layout of every 2-D array that crosses into Python.
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Row-major dynamic float matrix (float32 Jacobians).
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Absolute tolerance on |sum_i p_i - 1| used when a preference is validated.
constexpr double kSimplexTolerance = 1e-6;

/// Throws std::invalid_argument naming `arg` unless p has m >= 2 finite entries, each
/// >= 0, whose sum is within kSimplexTolerance of 1.
void check_preference(const Eigen::Ref<const Eigen::VectorXd>& p, const char* arg = "p");

/// Writes into `out` (same length as x) the Euclidean projection of x onto the simplex,
/// argmin_{y in simplex} ||y - x||; x needs m >= 2 finite entries; x and out may alias.
void project_simplex(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> out);

/// Returns the Euclidean projection of x onto the simplex (see the overload above).
Eigen::VectorXd project_simplex(const Eigen::Ref<const Eigen::VectorXd>& x);

/// Writes n preferences drawn uniformly on the (m-1)-simplex (Dirichlet(1, ..., 1)) into the
/// rows of `out` (n x m); the stream is fully determined by `seed` (same seed, same rows,
/// on every platform). Entries are > 0 with probability one, so samples lie in the open simplex.
void sample_preferences(std::uint64_t seed, Eigen::Ref<RowMatrixXd> out);

/// Returns n preferences drawn uniformly on the simplex of dimension m (n >= 0, m >= 2).
RowMatrixXd sample_preferences(Eigen::Index n, Eigen::Index m, std::uint64_t seed);

/// Number of points of preference_grid(m, resolution): C(k + m - 1, m - 1) with k = 1/resolution.
Eigen::Index preference_grid_size(Eigen::Index m, double resolution = 0.1);

/// Returns every preference whose entries are multiples of `resolution` (which must be 1/k
/// for an integer k >= 1, within 1e-9), one per row, in ascending lexicographic order of the
/// entries; zeros are included. m = 3..6 at 0.1 gives 66 / 286 / 1001 / 3003 rows (App. D).
/// Throws when the grid would exceed 10^7 rows.
RowMatrixXd preference_grid(Eigen::Index m, double resolution = 0.1);

namespace detail {
/// Formats a vector as "[a, b, ...]" (long ones elided) for the messages of failed checks.
std::string format_vector(const Eigen::Ref<const Eigen::VectorXd>& x);
}  // namespace detail

}  // namespace pcrl
