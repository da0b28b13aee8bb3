#pragma once
/// \file hypervolume.hpp
/// Exact hypervolume (HV) of a point set, and the exclusive contribution of each point.
///
/// Objectives are maximized: HV(P, ref) is the Lebesgue measure of the union of the boxes
/// [ref, p] over the points p of P that strictly dominate ref (p > ref in every objective);
/// any other point adds nothing. Duplicates and dominated points are allowed and change
/// nothing, so HV(P) = HV(non_dominated(P)). The algorithm is WFG (While, Bradstreet and
/// Barone 2012) with exact sweeps for two, three and four objectives as its base cases; from
/// five objectives on, the points of a limit set that a face of its box covers (a point equal
/// to the box's corner in all coordinates but one) leave before the dominance filter. The
/// top-level terms run in parallel on pcrl's thread pool and are summed in a fixed order, so the result
/// does not depend on the number of threads, bit for bit.

#include <Eigen/Core>

#include "pcrl/pareto.hpp"

namespace pcrl {

/// Returns the exact hypervolume of the rows of `points` (n x d, maximized) with respect to
/// the reference point `ref` (d entries). n = 0 gives 0; d = 1 gives max(points) - ref when
/// positive. `threads` is the number of threads of pcrl's pool, 0 meaning max_threads()
/// (OpenMP's default count). Throws std::invalid_argument on NaN or infinite entries,
/// ref.size() != d, d < 1 or threads < 0. Finite coordinates whose volume exceeds double's
/// range (about 1.8e308; the sweeps' intermediate sums can overflow a few times below it)
/// give +inf, never NaN; so do such contributions in hv_contributions().
double hypervolume(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref, int threads = 0);

/// Writes into out[i] the exclusive contribution of row i, HV(P) - HV(P without row i):
/// zero for a point that does not strictly dominate ref, that is weakly dominated by another
/// row, or that has a duplicate; never negative (a rounding below zero is reported as 0).
/// `out` must have points.rows() entries. Same checks and `threads` meaning as hypervolume().
void hv_contributions(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref, Eigen::Ref<Eigen::VectorXd> out,
                      int threads = 0);

/// Returns the exclusive contribution of each row; see the overload above.
Eigen::VectorXd hv_contributions(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref, int threads = 0);

}  // namespace pcrl
