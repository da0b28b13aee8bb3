#pragma once
/// \file toy_problem.hpp
/// The two-objective MOO toy problem of the paper's App. G (the CAGrad / SDMGrad toy),
/// with noisy objective gradients and an Adam loop that steers x with any pcrl direction.
///
/// The problem is stated as two losses L1, L2 on x = (x1, x2) in R^2, to be minimized.
/// pcrl maximizes, so the toy's objective values are v = -L (v_i = -L_i): on the Pareto
/// front L lies in about [-20, -0.4]^2, so v is positive there and the ray of a preference
/// p through the origin meets the front where v2 / v1 = p2 / p1 (App. G, Fig. 12).
///
/// The losses are, with f1 = max(tanh(x2 / 2), 0) and f2 = max(tanh(-x2 / 2), 0):
///   L_i = f1 * g_i + f2 * h_i
///   g1 = log(max(|0.5 (-x1 - 7) - tanh(-x2)|, 5e-6)) + 6
///   g2 = log(max(|0.5 (-x1 + 3) + tanh(-x2) + 2|, 5e-6)) + 6
///   h1 = ((-x1 + 7)^2 + 0.1 (-x2 - 8)^2) / 10 - 20
///   h2 = ((-x1 - 7)^2 + 0.1 (-x2 - 8)^2) / 10 - 20
/// Two places differ from the text of App. G, which prints "-tanh(-x2) + 2" in g2 and
/// "0.1 (-x1 - 8)^2" in h1, h2. As printed, h would not depend on x2, so the losses would
/// keep falling as x2 -> -inf and the "gray horizontal line" Pareto set of Fig. 11 would not
/// exist. pcrl uses the problem of the setting App. G says it reuses (CAGrad / SDMGrad):
/// x2 in h, and "+tanh(-x2)" in g2, which makes the problem mirror-symmetric,
/// L1(x1, x2) = L2(-x1, x2), as its h1 / h2 already are.
///
/// Non-smooth points (the clamps, |.|, max(., 0)) take the derivative of the branch that
/// is active for a strict inequality: d|s|/ds = sign(s) (0 at s = 0), the log clamp passes
/// no gradient where |s| <= 5e-6, and f1 (f2) passes gradient only where x2 > 0 (x2 < 0).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace pcrl::toy {

/// A (n, 2) row-major matrix of doubles: n points x or n loss pairs (L1, L2).
using Points = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
/// A 2 x 2 row-major Jacobian: row i is the gradient of objective i with respect to x.
using Jacobian = Eigen::Matrix<double, 2, 2, Eigen::RowMajor>;

/// The lower clamp of the log terms g1, g2 (App. G).
inline constexpr double kLogFloor = 5e-6;

/// The three initial points of App. G: (-8.5, 7.5), (-8.5, 5) and (9, 9).
std::vector<Eigen::Vector2d> initial_points();

/// Writes the losses (L1(x), L2(x)) of one point x into `out`.
void losses(const Eigen::Ref<const Eigen::Vector2d>& x, Eigen::Ref<Eigen::Vector2d> out);
/// Returns the losses (L1(x), L2(x)) of one point x.
Eigen::Vector2d losses(const Eigen::Ref<const Eigen::Vector2d>& x);

/// Writes the losses of each row of `x` (n, 2) into the matching row of `out` (n, 2).
void losses_batch(const Eigen::Ref<const Points>& x, Eigen::Ref<Points> out);
/// Returns the losses of each row of `x` (n, 2) as an (n, 2) matrix.
Points losses_batch(const Eigen::Ref<const Points>& x);

/// Writes the Jacobian of the losses at x into `out`: out(i, j) = dL_i / dx_j.
void loss_jacobian(const Eigen::Ref<const Eigen::Vector2d>& x, Eigen::Ref<Jacobian> out);
/// Returns the Jacobian of the losses at x: row i is the gradient of L_i.
Jacobian loss_jacobian(const Eigen::Ref<const Eigen::Vector2d>& x);

/// The Pareto set of the problem, a curve over x1 in [-7, 7] just below x2 = -8.
struct ParetoSet {
  /// Pareto-optimal points (n, 2), x1 increasing from -7 to 7.
  Points x;
  /// Their losses (n, 2); the front is the curve through these rows.
  Points losses;
};

/// Traces n >= 2 points of the Pareto set. For each x1 on a uniform grid of [-7, 7], the
/// weight w = (7 + x1) / 14 zeroes the x1-part of w * grad L1 + (1 - w) * grad L2, and x2
/// minimizes w * L1 + (1 - w) * L2 on [-12, 0] by golden-section search to `tol`.
ParetoSet pareto_set(int n, double tol = 1e-10);

/// Settings of one optimization run (defaults follow App. G where it gives them).
struct OptimizeOptions {
  /// Number of Adam steps (App. G: 70 000). Must be positive.
  int iterations = 70000;
  /// Adam learning rate (App. G: 0.002). Must be positive.
  double lr = 0.002;
  /// Adam's first-moment decay.
  double beta1 = 0.9;
  /// Adam's second-moment decay.
  double beta2 = 0.999;
  /// Adam's denominator offset.
  double adam_eps = 1e-8;
  /// Standard deviation of the zero-mean Gaussian noise added to each entry of each
  /// objective gradient at every step (0 turns the noise off). App. G gives no value;
  /// pcrl's 0.05 keeps the problem noisy without drowning the tiny x2-gradients of the
  /// saturated upper half-plane (|dL/dx2| ~ 1e-3 near x2 = 9), where larger noise leaves
  /// every method random-walking for the whole run.
  double noise_std = 0.05;
  /// Seed of the noise stream (std::mt19937_64 with Box-Muller, portable across platforms).
  std::uint64_t seed = 0;
  /// Weight lambda of PreCo's similarity gradient and SDMGrad's LS gradient at step 1.
  /// Both methods share the schedule, so SDMGrad is the ablation of PreCo's similarity term
  /// (App. B.1).
  double lam_start = 0.0;
  /// Weight lambda at the last step; lambda rises linearly from lam_start in between, so
  /// PreCo first reaches the front and then moves along it to the ray of p (App. G, Fig. 13;
  /// the residual distance to the ray shrinks like 1 / lambda).
  double lam_end = 100.0;
  /// EPO's similarity threshold epsilon (App. B.2, eq. 16-17).
  double epo_eps = 1e-4;
  /// CAGrad's constraint constant c in (0, 1) (App. B.2, eq. 19).
  double cagrad_c = 0.5;
  /// Keep every record_every-th iterate (the start and the last iterate are always kept).
  int record_every = 100;
};

/// The methods optimize() accepts, all of pcrl::method_names() in the toy's order: preco, mgda,
/// sdmgrad, cagrad, ls, epo.
const std::vector<std::string>& methods();

/// Throws std::invalid_argument listing methods() unless `method` is one of them.
void check_method(const std::string& method);

/// Returns how many rows optimize() records for `iterations` and `record_every`.
int num_records(int iterations, int record_every);

/// Runs Adam from `start` for options.iterations steps along the ascent direction d of
/// v = -L that `method` computes from the noisy Jacobian of v (rows -grad L_i + noise),
/// the preference p and the exact values v(x). Adam is fed -d as the gradient of x.
/// Writes the recorded iterates (num_records rows) into `trajectory` and their step
/// indices into `steps`. Throws std::invalid_argument for an unknown method, a p that is
/// not on the simplex, non-finite inputs, or non-positive iterations / lr / record_every.
void optimize(const std::string& method, const Eigen::Ref<const Eigen::Vector2d>& start,
              const Eigen::Ref<const Eigen::Vector2d>& p, const OptimizeOptions& options, Eigen::Ref<Points> trajectory,
              Eigen::Ref<Eigen::VectorXi> steps);

/// What the convenience optimize() returns.
struct Trajectory {
  /// Step index of each recorded iterate (0 = the start, the last = options.iterations).
  Eigen::VectorXi steps;
  /// Recorded iterates x (K, 2).
  Points x;
  /// Losses L(x) of the recorded iterates (K, 2).
  Points losses;
};

/// Runs optimize() and returns the recorded trajectory with its losses.
Trajectory optimize(const std::string& method, const Eigen::Ref<const Eigen::Vector2d>& start,
                    const Eigen::Ref<const Eigen::Vector2d>& p, const OptimizeOptions& options);

}  // namespace pcrl::toy
