#pragma once
/// \file min_norm.hpp
/// The min-norm problem every MGDA-type method of pcrl solves (eq. 6, 14, 17):
///
///   minimize f(w) = w^T G w + 2 lam w^T G u   over the simplex {w >= 0, sum w = 1},
///
/// i.e. ||J^T w + lam J^T u||^2 up to a constant, from the Gram matrix G = J J^T alone
/// (u = psi_grad for PreCo, u = p for SDMGrad, lam = 0 for MGDA). Because sum w = 1, it is
/// the min-norm point of the convex hull of the shifted points h_i = g_i + lam J^T u, with
/// Gram matrix H = G + lam (G u 1^T + 1 u^T G) + lam^2 (u^T G u) 1 1^T. The solver never forms
/// H: vertex choices and affine steps only need differences between vertices, in which the
/// lam-terms cancel, so it works on G and b = lam G u and keeps full accuracy for large lam.
///
/// Solver: m = 2 has a closed form. For m >= 3, Frank-Wolfe with exact line search and
/// fully corrective steps (Wolfe's min-norm-point method): each major iteration adds the
/// Frank-Wolfe vertex argmin_i (H w)_i, then minor iterations move to the minimiser over
/// the affine hull of the active vertices, or by exact line search to the face where a
/// weight hits 0 and drop that vertex. It terminates at the exact optimum in finitely many
/// steps (no slow zig-zag near faces), handles collinear, zero and duplicated gradients
/// (affinely dependent vertices are never added), and needs no heap allocation for m <= 16.

#include <Eigen/Core>

#include "pcrl/simplex.hpp"

namespace pcrl {

/// Stopping rule and iteration cap of min_norm.
struct MinNormOptions {
  /// Converged when the Frank-Wolfe gap (H w)^T w - min_i (H w)_i <= tol * max_i max(G_ii, H_ii);
  /// tol is floored at 64 machine epsilons, below which rounding decides.
  double tol = 1e-12;
  /// Cap on the number of iterations (major plus minor); the result reports converged = false if hit.
  int max_iter = 1000;
};

/// What a min_norm call reports besides the weights.
struct MinNormStats {
  /// Iterations used (major plus minor; 0 for the m = 2 closed form).
  int iterations = 0;
  /// Whether the Frank-Wolfe gap reached the tolerance.
  bool converged = false;
  /// f(w) = w^T G w + 2 lam w^T G u at the returned w.
  double objective = 0.0;
  /// The final Frank-Wolfe gap of 1/2 w^T H w (an upper bound on its suboptimality).
  double gap = 0.0;
};

/// The weights of a min_norm call together with its statistics.
struct MinNormResult {
  /// The minimiser w on the simplex (m entries).
  Eigen::VectorXd w;
  /// Iterations used (major plus minor; 0 for the m = 2 closed form).
  int iterations = 0;
  /// Whether the Frank-Wolfe gap reached the tolerance.
  bool converged = false;
  /// f(w) at the returned w.
  double objective = 0.0;
  /// The final Frank-Wolfe gap.
  double gap = 0.0;
};

/// Writes into `w` (m entries) the minimiser of w^T G w + 2 lam w^T G u over the simplex and
/// returns its statistics. G is m x m symmetric positive semi-definite (m >= 2, finite),
/// u has m finite entries, lam >= 0 is finite. Allocation-free for m <= 16.
/// Ties between equally good weights are broken towards the smallest index.
MinNormStats min_norm(const Eigen::Ref<const RowMatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& u, double lam,
                      Eigen::Ref<Eigen::VectorXd> w, const MinNormOptions& options = MinNormOptions());

/// Returns the minimiser of w^T G w + 2 lam w^T G u over the simplex with its statistics.
MinNormResult min_norm(const Eigen::Ref<const RowMatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& u, double lam,
                       const MinNormOptions& options = MinNormOptions());

/// Returns the MGDA weights: the minimiser of w^T G w over the simplex (lam = 0).
MinNormResult min_norm(const Eigen::Ref<const RowMatrixXd>& G, const MinNormOptions& options = MinNormOptions());

namespace detail {
/// The solver without argument checks: G row-major contiguous m x m PSD, u m entries, w m
/// entries written. Used by the direction routines, whose G is a Gram matrix by construction.
MinNormStats min_norm_unchecked(const double* G, Eigen::Index m, const double* u, double lam, double* w,
                                const MinNormOptions& options);
}  // namespace detail

}  // namespace pcrl
