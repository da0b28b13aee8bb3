// Tests of the min-norm solver: m = 2 closed form, KKT conditions, degenerate instances, options.
#include <catch2/catch.hpp>

#include "test_util.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "pcrl/gram.hpp"
#include "pcrl/min_norm.hpp"
#include "pcrl/simplex.hpp"

namespace {

using pcrl::test::throws_with;

pcrl::RowMatrixXd random_jacobian(Eigen::Index m, Eigen::Index B, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  pcrl::RowMatrixXd J(m, B);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index b = 0; b < B; ++b) J(i, b) = n(rng);
  return J;
}

// KKT residual of w for min w^T G w + 2 lam w^T G u over the simplex: feasibility violations and
// the Frank-Wolfe gap (the largest decrease of q = G w + lam G u against w^T q, q_i >= w^T q),
// plus complementarity (q_i = w^T q where w_i > 1e-9), all relative to the scale of the problem.
double kkt_residual(const pcrl::RowMatrixXd& G, const Eigen::VectorXd& u, double lam, const Eigen::VectorXd& w) {
  const Eigen::VectorXd q = G * w + lam * (G * u);
  const double mu = w.dot(q);
  const double scale = std::max(
      1e-300, std::max(G.diagonal().maxCoeff(), (G * u).cwiseAbs().maxCoeff() * lam + lam * lam * u.dot(G * u)));
  double res = std::abs(w.sum() - 1.0) + std::max(0.0, -w.minCoeff());
  res = std::max(res, (mu - q.minCoeff()) / scale);
  for (Eigen::Index i = 0; i < w.size(); ++i)
    if (w[i] > 1e-9) res = std::max(res, std::abs(q[i] - mu) / scale);
  return res;
}

// The objective f(w) = w^T G w + 2 lam w^T G u.
double objective(const pcrl::RowMatrixXd& G, const Eigen::VectorXd& u, double lam, const Eigen::VectorXd& w) {
  return w.dot(G * w) + 2.0 * lam * w.dot(G * u);
}

}  // namespace

TEST_CASE("min_norm m = 2: closed form against hand values and a fine 1-D search", "[min_norm]") {
  // g1 = (1, 0), g2 = (0, 1): w = (1/2, 1/2), objective 1/2.
  pcrl::RowMatrixXd G(2, 2);
  G << 1, 0, 0, 1;
  pcrl::MinNormResult r = pcrl::min_norm(G);
  CHECK(r.w[0] == Approx(0.5));
  CHECK(r.objective == Approx(0.5));
  CHECK(r.iterations == 0);
  CHECK(r.converged);
  // g1 = (1, 0), g2 = (3, 0): the first vertex is the min-norm point.
  G << 1, 3, 3, 9;
  r = pcrl::min_norm(G);
  CHECK(r.w[0] == 1.0);
  // g1 = (2, 0), g2 = (-1, 0): w = (1/3, 2/3) reaches the origin.
  G << 4, -2, -2, 1;
  r = pcrl::min_norm(G);
  CHECK(r.w[0] == Approx(1.0 / 3.0).epsilon(1e-14));
  CHECK(r.objective == Approx(0.0).margin(1e-14));
  // Random instances with a linear term: compare with a dense search on t in [0, 1].
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    const pcrl::RowMatrixXd J = random_jacobian(2, 5, rng);
    const pcrl::RowMatrixXd Gs = pcrl::gram(J);
    const Eigen::Vector2d u(std::abs(J(0, 0)), std::abs(J(1, 1)));
    const double lam = 0.1 * static_cast<double>(seed % 20);
    const pcrl::MinNormResult s = pcrl::min_norm(Gs, u, lam);
    double best = 1e300;
    for (int k = 0; k <= 20000; ++k) {
      const double t = k / 20000.0;
      best = std::min(best, objective(Gs, u, lam, Eigen::Vector2d(t, 1 - t)));
    }
    CHECK(s.objective <= best + 1e-12 * (1.0 + std::abs(best)));
    CHECK(kkt_residual(Gs, u, lam, s.w) < 1e-12);
  }
}

TEST_CASE("min_norm: KKT conditions on random instances", "[min_norm]") {
  for (std::uint64_t seed = 0; seed < 400; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    const Eigen::Index m = 2 + static_cast<Eigen::Index>(seed % 7);
    const Eigen::Index B = (seed % 3 == 0) ? m - 1 : 3 + static_cast<Eigen::Index>(seed % 40);
    pcrl::RowMatrixXd J = random_jacobian(m, B, rng);
    // Correlated gradients are the common case in RL: add a shared component half the time.
    if (seed % 2) J.rowwise() += 2.0 * J.row(0);
    const pcrl::RowMatrixXd G = pcrl::gram(J);
    const Eigen::VectorXd u = pcrl::sample_preferences(1, m, seed).row(0).transpose();
    const double lam = (seed % 4 == 0) ? 0.0 : 0.05 * static_cast<double>(seed % 37);
    const pcrl::MinNormResult r = pcrl::min_norm(G, u, lam);
    CHECK(r.converged);
    CHECK(kkt_residual(G, u, lam, r.w) < 1e-10);
    CHECK(r.objective == Approx(objective(G, u, lam, r.w)).epsilon(1e-12).margin(1e-12));
    // No random simplex point does better.
    for (int t = 0; t < 30; ++t) {
      const Eigen::VectorXd z = pcrl::sample_preferences(1, m, seed * 31 + t).row(0).transpose();
      CHECK(r.objective <= objective(G, u, lam, z) + 1e-10 * (1.0 + std::abs(r.objective)));
    }
  }
}

TEST_CASE("min_norm: degenerate instances reach the optimum", "[min_norm]") {
  SECTION("collinear gradients: the origin is in the hull") {
    pcrl::RowMatrixXd J(4, 3);
    J.row(0) << 1, 2, 3;
    J.row(1) = 2.0 * J.row(0);
    J.row(2) = -0.5 * J.row(0);
    J.row(3) = 3.0 * J.row(0);
    const pcrl::MinNormResult r = pcrl::min_norm(pcrl::gram(J));
    CHECK(r.converged);
    CHECK(r.objective == Approx(0.0).margin(1e-12));
    CHECK((J.transpose() * r.w).norm() < 1e-7);
  }
  SECTION("collinear, same direction: the shortest one") {
    pcrl::RowMatrixXd J(3, 2);
    J << 3, 4, 1.5, 2, 6, 8;
    const pcrl::MinNormResult r = pcrl::min_norm(pcrl::gram(J));
    CHECK(r.w[1] == Approx(1.0));
    CHECK(r.objective == Approx(6.25));
  }
  SECTION("a zero gradient: weight one on it") {
    pcrl::RowMatrixXd J(3, 4);
    J << 1, 2, 0, 1, 0, 0, 0, 0, -1, 3, 2, 0;
    const pcrl::MinNormResult r = pcrl::min_norm(pcrl::gram(J));
    CHECK(r.objective == Approx(0.0).margin(1e-15));
    CHECK(r.w[1] == Approx(1.0));
  }
  SECTION("all gradients zero") {
    const pcrl::MinNormResult r = pcrl::min_norm(pcrl::RowMatrixXd::Zero(5, 5));
    CHECK(r.converged);
    CHECK(r.w.sum() == Approx(1.0));
    CHECK(r.objective == 0.0);
  }
  SECTION("duplicated gradients") {
    std::mt19937_64 rng(3);
    pcrl::RowMatrixXd J = random_jacobian(6, 10, rng);
    J.row(3) = J.row(1);
    J.row(4) = J.row(1);
    J.row(5) = J.row(0);
    const pcrl::RowMatrixXd G = pcrl::gram(J);
    const pcrl::MinNormResult r = pcrl::min_norm(G);
    CHECK(r.converged);
    CHECK(kkt_residual(G, Eigen::VectorXd::Zero(6), 0.0, r.w) < 1e-12);
    // The same optimum as without the duplicates.
    const pcrl::MinNormResult small = pcrl::min_norm(pcrl::gram(J.topRows(3)));
    CHECK(r.objective == Approx(small.objective).epsilon(1e-12));
  }
  SECTION("rank one Jacobian with m = 6 and a linear term") {
    std::mt19937_64 rng(4);
    const pcrl::RowMatrixXd x = random_jacobian(1, 20, rng);
    pcrl::RowMatrixXd J(6, 20);
    const double s[] = {1.0, 0.5, -0.2, 2.0, -1.0, 0.7};
    for (int i = 0; i < 6; ++i) J.row(i) = s[i] * x;
    const pcrl::RowMatrixXd G = pcrl::gram(J);
    const Eigen::VectorXd u = pcrl::sample_preferences(1, 6, 9).row(0).transpose();
    const pcrl::MinNormResult r = pcrl::min_norm(G, u, 0.3);
    CHECK(r.converged);
    CHECK(kkt_residual(G, u, 0.3, r.w) < 1e-10);
  }
  SECTION("nearly collinear gradients") {
    std::mt19937_64 rng(5);
    pcrl::RowMatrixXd J = random_jacobian(4, 8, rng);
    const pcrl::RowMatrixXd noise = random_jacobian(4, 8, rng);
    for (int i = 1; i < 4; ++i) J.row(i) = (1.0 + i) * J.row(0) + 1e-7 * noise.row(i);
    const pcrl::RowMatrixXd G = pcrl::gram(J);
    const pcrl::MinNormResult r = pcrl::min_norm(G);
    CHECK(kkt_residual(G, Eigen::VectorXd::Zero(4), 0.0, r.w) < 1e-9);
  }
  SECTION("a dominant linear term (lam up to 1e8) keeps the KKT conditions") {
    std::mt19937_64 rng(8);
    for (double lam : {1e2, 1e5, 1e8}) {
      CAPTURE(lam);
      const pcrl::RowMatrixXd J = random_jacobian(5, 12, rng);
      const pcrl::RowMatrixXd G = pcrl::gram(J);
      const Eigen::VectorXd u = pcrl::sample_preferences(1, 5, 4).row(0).transpose();
      const pcrl::MinNormResult r = pcrl::min_norm(G, u, lam);
      CHECK(r.converged);
      CHECK(kkt_residual(G, u, lam, r.w) < 1e-12);
    }
  }
  SECTION("many objectives (heap path, m = 20)") {
    std::mt19937_64 rng(6);
    const pcrl::RowMatrixXd J = random_jacobian(20, 40, rng);
    const pcrl::RowMatrixXd G = pcrl::gram(J);
    const pcrl::MinNormResult r = pcrl::min_norm(G);
    CHECK(r.converged);
    CHECK(kkt_residual(G, Eigen::VectorXd::Zero(20), 0.0, r.w) < 1e-10);
  }
}

TEST_CASE("min_norm: the allocation-free overload, options and no input mutation", "[min_norm]") {
  std::mt19937_64 rng(11);
  const pcrl::RowMatrixXd J = random_jacobian(5, 30, rng);
  const pcrl::RowMatrixXd G = pcrl::gram(J);
  const pcrl::RowMatrixXd G0 = G;
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(5, 0.2);
  const Eigen::VectorXd u0 = u;
  Eigen::VectorXd w(5);
  const pcrl::MinNormStats st = pcrl::min_norm(G, u, 0.5, w);
  const pcrl::MinNormResult r = pcrl::min_norm(G, u, 0.5);
  CHECK(w == r.w);
  CHECK(st.objective == r.objective);
  CHECK(st.iterations == r.iterations);
  CHECK(G == G0);
  CHECK(u == u0);
  // A one-iteration cap on a problem that needs more reports converged = false.
  const pcrl::MinNormResult full = pcrl::min_norm(G);
  REQUIRE(full.converged);
  REQUIRE(full.iterations > 1);
  pcrl::MinNormOptions opt;
  opt.max_iter = 1;
  const pcrl::MinNormResult capped = pcrl::min_norm(G, opt);
  CHECK_FALSE(capped.converged);
  CHECK(capped.iterations == 1);
  CHECK(capped.gap > 0.0);
  CHECK(capped.w.minCoeff() >= 0.0);
  CHECK(capped.w.sum() == Approx(1.0));
  // Stopped early, it is no better than the converged point.
  CHECK(capped.objective >= full.objective);
}

TEST_CASE("min_norm rejects bad input", "[min_norm]") {
  pcrl::RowMatrixXd G(2, 2);
  G << 2, 1, 1, 2;
  const Eigen::Vector2d u(0.5, 0.5);
  CHECK(throws_with([&] { pcrl::min_norm(pcrl::RowMatrixXd::Identity(1, 1)); }, "G: expected a square m x m"));
  CHECK(throws_with([&] { pcrl::min_norm(pcrl::RowMatrixXd::Identity(2, 3)); }, "G: expected a square"));
  pcrl::RowMatrixXd bad = G;
  bad(0, 1) = NAN;
  CHECK(throws_with([&] { pcrl::min_norm(bad); }, "G: expected finite"));
  bad = G;
  bad(0, 1) = 3.0;
  CHECK(throws_with([&] { pcrl::min_norm(bad); }, "G: expected a symmetric"));
  bad << 1, 2, 2, 1;  // eigenvalues 3 and -1
  CHECK(throws_with([&] { pcrl::min_norm(bad); }, "positive semi-definite"));
  CHECK(throws_with([&] { pcrl::min_norm(G, Eigen::Vector3d(1, 1, 1), 1.0); }, "u: expected 2"));
  CHECK(throws_with([&] { pcrl::min_norm(G, Eigen::Vector2d(1, NAN), 1.0); }, "u: expected finite"));
  CHECK(throws_with([&] { pcrl::min_norm(G, u, -1.0); }, "lam: expected"));
  CHECK(throws_with([&] { pcrl::min_norm(G, u, NAN); }, "lam: expected"));
  pcrl::MinNormOptions opt;
  opt.max_iter = 0;
  CHECK(throws_with([&] { pcrl::min_norm(G, opt); }, "max_iter"));
  opt.max_iter = 10;
  opt.tol = -1;
  CHECK(throws_with([&] { pcrl::min_norm(G, opt); }, "tol"));
}
