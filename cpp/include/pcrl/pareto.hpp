#pragma once
/// \file pareto.hpp
/// Pareto utilities of pcrl: non-dominated filtering and the overall non-dominated ratio (ONR).
///
/// Objectives are maximized. Point a dominates point b when a >= b in every objective and
/// a > b in at least one. Points are the rows of a row-major n x d matrix.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace pcrl {

/// A row-major n x d matrix of double: one point per row, one objective per column.
using PointMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// A read-only view of a point matrix (no copy for row-major double input).
using PointsRef = Eigen::Ref<const PointMatrix>;
/// A column of int64 indices.
using IndexVector = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>;

/// Writes into out[0, k) the ascending indices of the k non-dominated rows of `points`
/// and returns k. Of several identical non-dominated rows only the first is kept.
/// `out` must have points.rows() entries; the routine allocates nothing and uses `out` as
/// scratch. Throws std::invalid_argument on NaN or infinite entries or a wrong `out` size.
Eigen::Index non_dominated(PointsRef points, Eigen::Ref<IndexVector> out);

/// Returns the ascending indices of the non-dominated rows of `points` (duplicates: the first).
IndexVector non_dominated(PointsRef points);

/// Writes into out[j] the overall non-dominated ratio (paper eq. 22) of fronts[j]: the share
/// of the points of method j that no point of any method (its own included) dominates.
/// Identical points do not dominate each other, so a point shared by two methods counts as
/// non-dominated for both. An empty front has ratio NaN (0 / 0). All fronts must have the
/// same number of columns, d >= 1, and finite entries; `out` must have fronts.size() entries.
void onr(const std::vector<PointsRef>& fronts, Eigen::Ref<Eigen::VectorXd> out);

/// Returns the overall non-dominated ratio (paper eq. 22) of each front; see the overload above.
Eigen::VectorXd onr(const std::vector<PointsRef>& fronts);

namespace detail {

/// Throws std::invalid_argument naming `name` when `points` holds a NaN or infinite entry.
void check_finite_points(PointsRef points, const char* name);

}  // namespace detail
}  // namespace pcrl
