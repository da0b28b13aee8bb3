// The App. G toy problem: losses, their exact Jacobian, the Pareto set, and the Adam loop.
#include "pcrl/toy_problem.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "pcrl/check.hpp"
#include "pcrl/directions.hpp"
#include "pcrl/parallel.hpp"
#include "pcrl/simplex.hpp"

namespace pcrl::toy {
namespace detail {

/// The pieces of the losses at one point and their derivatives (see toy_problem.hpp).
struct Pieces {
  double f1, f2, df1, df2;  // gates and their d/dx2
  double g1, g2, h1, h2;    // the four branch losses
  double dg1[2], dg2[2], dh1[2], dh2[2];
};

/// Evaluates the gates, the branch losses and their gradients at (x1, x2).
inline Pieces pieces(double x1, double x2) {
  Pieces q{};
  // Gates: f1 is on above the x1-axis, f2 below it.
  const double t_half = std::tanh(0.5 * x2);
  const double sech2_half = 1.0 - t_half * t_half;
  q.f1 = t_half > 0.0 ? t_half : 0.0;
  q.f2 = t_half < 0.0 ? -t_half : 0.0;
  q.df1 = t_half > 0.0 ? 0.5 * sech2_half : 0.0;
  q.df2 = t_half < 0.0 ? -0.5 * sech2_half : 0.0;

  // Log valleys: g_i = log(max(|s_i|, floor)) + 6 with s1 = 0.5(-x1-7) - tanh(-x2),
  // s2 = 0.5(-x1+3) + tanh(-x2) + 2; d log|s| = ds / s where the clamp is inactive.
  const double t = std::tanh(x2);
  const double sech2 = 1.0 - t * t;
  const double s1 = 0.5 * (-x1 - 7.0) + t;
  const double s2 = 0.5 * (-x1 + 3.0) - t + 2.0;
  const double a1 = std::abs(s1), a2 = std::abs(s2);
  q.g1 = std::log(std::max(a1, kLogFloor)) + 6.0;
  q.g2 = std::log(std::max(a2, kLogFloor)) + 6.0;
  const double r1 = a1 > kLogFloor ? 1.0 / s1 : 0.0;
  const double r2 = a2 > kLogFloor ? 1.0 / s2 : 0.0;
  q.dg1[0] = -0.5 * r1;
  q.dg1[1] = sech2 * r1;
  q.dg2[0] = -0.5 * r2;
  q.dg2[1] = -sech2 * r2;

  // Quadratic bowls: h_i = ((x1 -+ 7)^2 + 0.1 (x2 + 8)^2) / 10 - 20.
  const double e1 = x1 - 7.0, e2 = x1 + 7.0, e3 = x2 + 8.0;
  q.h1 = (e1 * e1 + 0.1 * e3 * e3) / 10.0 - 20.0;
  q.h2 = (e2 * e2 + 0.1 * e3 * e3) / 10.0 - 20.0;
  q.dh1[0] = 0.2 * e1;
  q.dh1[1] = 0.02 * e3;
  q.dh2[0] = 0.2 * e2;
  q.dh2[1] = 0.02 * e3;
  return q;
}

/// Writes L(x) into l[0..1].
inline void eval_losses(double x1, double x2, double* l) {
  const Pieces q = pieces(x1, x2);
  l[0] = q.f1 * q.g1 + q.f2 * q.h1;
  l[1] = q.f1 * q.g2 + q.f2 * q.h2;
}

/// Writes L(x) into l[0..1] and the Jacobian row-major into jac[0..3].
inline void eval_losses_and_jacobian(double x1, double x2, double* l, double* jac) {
  const Pieces q = pieces(x1, x2);
  l[0] = q.f1 * q.g1 + q.f2 * q.h1;
  l[1] = q.f1 * q.g2 + q.f2 * q.h2;
  // Product rule; the gates depend on x2 only.
  jac[0] = q.f1 * q.dg1[0] + q.f2 * q.dh1[0];
  jac[1] = q.df1 * q.g1 + q.f1 * q.dg1[1] + q.df2 * q.h1 + q.f2 * q.dh1[1];
  jac[2] = q.f1 * q.dg2[0] + q.f2 * q.dh2[0];
  jac[3] = q.df1 * q.g2 + q.f1 * q.dg2[1] + q.df2 * q.h2 + q.f2 * q.dh2[1];
}

/// Standard normal draws from std::mt19937_64 by Box-Muller, the same on every platform
/// (std::normal_distribution is implementation-defined).
class NormalStream {
 public:
  explicit NormalStream(std::uint64_t seed) : rng_(seed) {}
  /// Returns the next N(0, 1) draw.
  double next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    // Two uniforms in (0, 1] and [0, 1) from the top 53 bits of two draws.
    const double u1 = (static_cast<double>(rng_() >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng_() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double a = 2.0 * 3.14159265358979323846 * u2;
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }

 private:
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// Checks that x holds finite numbers.
inline void check_point(const Eigen::Ref<const Eigen::Vector2d>& x, const char* name) {
  PCRL_CHECK(std::isfinite(x[0]) && std::isfinite(x[1]), name, ": expected finite coordinates, got (", x[0], ", ", x[1],
             ")");
}

}  // namespace detail

std::vector<Eigen::Vector2d> initial_points() {
  return {Eigen::Vector2d(-8.5, 7.5), Eigen::Vector2d(-8.5, 5.0), Eigen::Vector2d(9.0, 9.0)};
}

void losses(const Eigen::Ref<const Eigen::Vector2d>& x, Eigen::Ref<Eigen::Vector2d> out) {
  detail::check_point(x, "x");
  double l[2];
  detail::eval_losses(x[0], x[1], l);
  out[0] = l[0];
  out[1] = l[1];
}

Eigen::Vector2d losses(const Eigen::Ref<const Eigen::Vector2d>& x) {
  Eigen::Vector2d out;
  losses(x, out);
  return out;
}

void losses_batch(const Eigen::Ref<const Points>& x, Eigen::Ref<Points> out) {
  PCRL_CHECK(out.rows() == x.rows(), "out: expected ", x.rows(), " rows, got ", out.rows());
  PCRL_CHECK(x.allFinite(), "x: expected finite coordinates, got a NaN or inf");
  // Rows are independent; the loop is cheap enough that threads only pay for big grids.
  const Eigen::Index n = x.rows();
  const auto rows = [&](std::int64_t begin, std::int64_t end, int) {
    for (Eigen::Index i = begin; i < end; ++i) {
      double l[2];
      detail::eval_losses(x(i, 0), x(i, 1), l);
      out(i, 0) = l[0];
      out(i, 1) = l[1];
    }
  };
  if (n > 20000) {
    pcrl::detail::parallel_for(0, n, 4096, rows);
  } else {
    rows(0, n, 0);
  }
}

Points losses_batch(const Eigen::Ref<const Points>& x) {
  Points out(x.rows(), 2);
  losses_batch(x, out);
  return out;
}

void loss_jacobian(const Eigen::Ref<const Eigen::Vector2d>& x, Eigen::Ref<Jacobian> out) {
  detail::check_point(x, "x");
  double l[2], jac[4];
  detail::eval_losses_and_jacobian(x[0], x[1], l, jac);
  out << jac[0], jac[1], jac[2], jac[3];
}

Jacobian loss_jacobian(const Eigen::Ref<const Eigen::Vector2d>& x) {
  Jacobian out;
  loss_jacobian(x, out);
  return out;
}

ParetoSet pareto_set(int n, double tol) {
  PCRL_CHECK(n >= 2, "n: expected at least 2 points, got ", n);
  PCRL_CHECK(tol > 0.0 && std::isfinite(tol), "tol: expected a positive finite number, got ", tol);
  ParetoSet set;
  set.x.resize(n, 2);
  set.losses.resize(n, 2);
  const double inv_phi = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int k = 0; k < n; ++k) {
    // The weight that makes x1 stationary for w L1 + (1 - w) L2.
    const double x1 = -7.0 + 14.0 * k / (n - 1);
    const double w = (7.0 + x1) / 14.0;
    auto weighted = [&](double x2) {
      double l[2];
      detail::eval_losses(x1, x2, l);
      return w * l[0] + (1.0 - w) * l[1];
    };
    // Golden-section search for the best x2 below the axis.
    double lo = -12.0, hi = 0.0;
    double c = hi - inv_phi * (hi - lo), d = lo + inv_phi * (hi - lo);
    double fc = weighted(c), fd = weighted(d);
    while (hi - lo > tol) {
      if (fc < fd) {
        hi = d;
        d = c;
        fd = fc;
        c = hi - inv_phi * (hi - lo);
        fc = weighted(c);
      } else {
        lo = c;
        c = d;
        fc = fd;
        d = lo + inv_phi * (hi - lo);
        fd = weighted(d);
      }
    }
    const double x2 = 0.5 * (lo + hi);
    double l[2];
    detail::eval_losses(x1, x2, l);
    set.x.row(k) << x1, x2;
    set.losses.row(k) << l[0], l[1];
  }
  return set;
}

const std::vector<std::string>& methods() {
  // Every method of the core's registry, in the toy's own order (its figures and legends).
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (Method method : {Method::preco, Method::mgda, Method::sdmgrad, Method::cagrad, Method::ls, Method::epo})
      out.emplace_back(method_name(method));
    return out;
  }();
  return names;
}

void check_method(const std::string& method) {
  const std::vector<std::string>& names = methods();
  if (std::find(names.begin(), names.end(), method) != names.end()) return;
  std::string valid;
  for (const std::string& name : names) valid += (valid.empty() ? "" : ", ") + name;
  pcrl::detail::throw_invalid("method: expected one of ", valid, ", got '", method, "'");
}

int num_records(int iterations, int record_every) {
  PCRL_CHECK(iterations > 0, "iterations: expected a positive count, got ", iterations);
  PCRL_CHECK(record_every > 0, "record_every: expected a positive count, got ", record_every);
  return iterations / record_every + 1 + (iterations % record_every != 0 ? 1 : 0);
}

void optimize(const std::string& method, const Eigen::Ref<const Eigen::Vector2d>& start,
              const Eigen::Ref<const Eigen::Vector2d>& p, const OptimizeOptions& options, Eigen::Ref<Points> trajectory,
              Eigen::Ref<Eigen::VectorXi> steps) {
  // Validate everything before the loop starts.
  check_method(method);
  const Method kind = method_from_name(method);
  detail::check_point(start, "start");
  check_preference(p, "p");
  const int records = num_records(options.iterations, options.record_every);
  PCRL_CHECK(trajectory.rows() == records, "trajectory: expected ", records, " rows, got ", trajectory.rows());
  PCRL_CHECK(steps.size() == records, "steps: expected ", records, " entries, got ", steps.size());
  PCRL_CHECK(options.lr > 0.0 && std::isfinite(options.lr), "lr: expected a positive finite number, got ", options.lr);
  PCRL_CHECK(options.beta1 >= 0.0 && options.beta1 < 1.0, "beta1: expected a number in [0, 1), got ", options.beta1);
  PCRL_CHECK(options.beta2 >= 0.0 && options.beta2 < 1.0, "beta2: expected a number in [0, 1), got ", options.beta2);
  PCRL_CHECK(options.adam_eps > 0.0 && std::isfinite(options.adam_eps),
             "adam_eps: expected a positive finite number, got ", options.adam_eps);
  PCRL_CHECK(options.noise_std >= 0.0 && std::isfinite(options.noise_std),
             "noise_std: expected a finite number >= 0, got ", options.noise_std);
  PCRL_CHECK(options.lam_start >= 0.0 && std::isfinite(options.lam_start),
             "lam_start: expected a finite number >= 0, got ", options.lam_start);
  PCRL_CHECK(options.lam_end >= 0.0 && std::isfinite(options.lam_end), "lam_end: expected a finite number >= 0, got ",
             options.lam_end);
  PCRL_CHECK(options.epo_eps >= 0.0 && std::isfinite(options.epo_eps), "epo_eps: expected a finite number >= 0, got ",
             options.epo_eps);
  PCRL_CHECK(options.cagrad_c >= 0.0 && std::isfinite(options.cagrad_c),
             "cagrad_c: expected a finite number >= 0, got ", options.cagrad_c);

  DirectionParams params;
  params.eps = options.epo_eps;
  params.c = options.cagrad_c;
  detail::NormalStream noise(options.seed);
  Eigen::Vector2d x = start, m = Eigen::Vector2d::Zero(), s = Eigen::Vector2d::Zero();
  Eigen::Vector2d pref = p, v, c, grad;
  Eigen::Matrix<double, 2, 2, Eigen::RowMajor> J, G;
  double l[2], jac[4];
  double beta1_t = 1.0, beta2_t = 1.0;
  int row = 0;
  trajectory.row(row) = x.transpose();
  steps[row++] = 0;
  const int n = options.iterations;

  for (int t = 1; t <= n; ++t) {
    // Noisy Jacobian of v = -L and the exact values at the current x.
    detail::eval_losses_and_jacobian(x[0], x[1], l, jac);
    v << -l[0], -l[1];
    for (int k = 0; k < 4; ++k) {
      const double e = options.noise_std > 0.0 ? options.noise_std * noise.next() : 0.0;
      J.data()[k] = -jac[k] + e;
    }
    // lambda rises linearly from lam_start (step 1) to lam_end (step n).
    const double frac = n > 1 ? static_cast<double>(t - 1) / (n - 1) : 1.0;
    params.lam = options.lam_start + (options.lam_end - options.lam_start) * frac;
    // The method's coefficients from the 2 x 2 Gram matrix; d = J^T c ascends v.
    G.noalias() = J * J.transpose();
    direction_coeffs(kind, G, pref, v, params, c);
    grad.noalias() = -(J.transpose() * c);
    // Adam on x with gradient -d.
    m = options.beta1 * m + (1.0 - options.beta1) * grad;
    s = options.beta2 * s + (1.0 - options.beta2) * grad.cwiseProduct(grad);
    beta1_t *= options.beta1;
    beta2_t *= options.beta2;
    const Eigen::Vector2d m_hat = m / (1.0 - beta1_t);
    const Eigen::Vector2d s_hat = s / (1.0 - beta2_t);
    x.array() -= options.lr * m_hat.array() / (s_hat.array().sqrt() + options.adam_eps);
    // Keep every record_every-th iterate and the last one.
    if (t % options.record_every == 0 || t == n) {
      trajectory.row(row) = x.transpose();
      steps[row++] = t;
    }
  }
  PCRL_ASSERT(row == records);
  PCRL_CHECK(x.allFinite(), "optimize: the iterate became non-finite (method '", method, "'); lower lr");
}

Trajectory optimize(const std::string& method, const Eigen::Ref<const Eigen::Vector2d>& start,
                    const Eigen::Ref<const Eigen::Vector2d>& p, const OptimizeOptions& options) {
  const int records = num_records(options.iterations, options.record_every);
  Trajectory out;
  out.steps.resize(records);
  out.x.resize(records, 2);
  optimize(method, start, p, options, out.x, out.steps);
  out.losses = losses_batch(out.x);
  return out;
}

}  // namespace pcrl::toy
