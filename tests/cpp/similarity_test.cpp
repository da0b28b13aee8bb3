// Tests of the similarity concept: Psi (eq. 8), eq. 44, the exact derivative, Psi' and cosine.
#include <catch2/catch.hpp>

#include "test_util.hpp"

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "pcrl/similarity.hpp"
#include "pcrl/simplex.hpp"

namespace {

using pcrl::test::throws_with;

// Central finite difference of a scalar function of v.
template <typename F>
Eigen::VectorXd fd_grad(F&& f, const Eigen::VectorXd& v, double h) {
  Eigen::VectorXd g(v.size());
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    Eigen::VectorXd a = v, b = v;
    a[i] += h;
    b[i] -= h;
    g[i] = (f(a) - f(b)) / (2.0 * h);
  }
  return g;
}

// Whether v has a unique argmax of v_i / p_i with a clear margin (away from the non-smooth set).
bool clear_argmax(const Eigen::VectorXd& p, const Eigen::VectorXd& v, double margin) {
  double best = -1e300, second = -1e300;
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    if (p[i] <= 0) continue;
    const double r = v[i] / p[i];
    if (r > best) {
      second = best;
      best = r;
    } else if (r > second) {
      second = r;
    }
  }
  return best - second > margin;
}

}  // namespace

TEST_CASE("psi and psi_grad: hand-computed values", "[similarity]") {
  // p = (0.2, 0.3, 0.5), v = (1, 2, 0.5): ratios 5, 20/3, 1, so d = 20/3, argmax 1.
  Eigen::Vector3d p(0.2, 0.3, 0.5), v(1.0, 2.0, 0.5);
  const double d = 20.0 / 3.0;
  const Eigen::Vector3d r(d * 0.2 - 1.0, 0.0, d * 0.5 - 0.5);  // (1/3, 0, 17/6)
  CHECK(pcrl::psi(p, v) == Approx(-0.5 * r.squaredNorm()).epsilon(1e-14));
  const Eigen::VectorXd g = pcrl::psi_grad(p, v);
  CHECK(g[0] == Approx(1.0 / 3.0).epsilon(1e-14));
  CHECK(g[1] == 0.0);
  CHECK(g[2] == Approx(17.0 / 6.0).epsilon(1e-14));
  // Exact derivative: the argmax component gets -(r.p)/p_1 = -(1/15 + 17/12)/0.3.
  const Eigen::VectorXd e = pcrl::psi_exact_grad(p, v);
  CHECK(e[0] == Approx(1.0 / 3.0).epsilon(1e-14));
  CHECK(e[1] == Approx(-(1.0 / 15.0 + 17.0 / 12.0) / 0.3).epsilon(1e-13));
  CHECK(e[2] == Approx(17.0 / 6.0).epsilon(1e-14));
  // On the ray: Psi = 0 and every gradient vanishes.
  const Eigen::Vector3d on_ray = 4.0 * p;
  CHECK(pcrl::psi(p, on_ray) == Approx(0.0).margin(1e-15));
  CHECK(pcrl::psi_grad(p, on_ray).cwiseAbs().maxCoeff() < 1e-14);
}

TEST_CASE("psi_grad is eq. 44 and non-negative on the open simplex", "[similarity]") {
  for (std::uint64_t seed = 0; seed < 300; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 5.0);
    const int m = 2 + static_cast<int>(seed % 5);
    const Eigen::VectorXd p = pcrl::sample_preferences(1, m, seed).row(0).transpose();
    Eigen::VectorXd v(m);
    for (int i = 0; i < m; ++i) v[i] = n(rng);
    double d = -1e300;
    for (int i = 0; i < m; ++i) d = std::max(d, v[i] / p[i]);
    const Eigen::VectorXd expected = d * p - v;
    const Eigen::VectorXd g = pcrl::psi_grad(p, v);
    CHECK((g - expected).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + expected.cwiseAbs().maxCoeff()));
    CHECK(g.minCoeff() >= 0.0);
    CHECK(pcrl::psi(p, v) == Approx(-0.5 * expected.squaredNorm()).epsilon(1e-12));
  }
}

TEST_CASE("psi_exact_grad matches finite differences of psi", "[similarity]") {
  int checked = 0;
  for (std::uint64_t seed = 0; seed < 300; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 2.0);
    const int m = 2 + static_cast<int>(seed % 5);
    const Eigen::VectorXd p = pcrl::sample_preferences(1, m, seed + 1000).row(0).transpose();
    Eigen::VectorXd v(m);
    for (int i = 0; i < m; ++i) v[i] = n(rng);
    if (!clear_argmax(p, v, 1e-3)) continue;
    ++checked;
    const double h = 1e-6;
    const Eigen::VectorXd fd = fd_grad([&](const Eigen::VectorXd& x) { return pcrl::psi(p, x); }, v, h);
    const Eigen::VectorXd g = pcrl::psi_exact_grad(p, v);
    CHECK((g - fd).cwiseAbs().maxCoeff() <= 1e-6 * (1.0 + g.cwiseAbs().maxCoeff()));
    // eq. 44 agrees with the exact derivative everywhere except at the argmax component.
    const Eigen::VectorXd r = pcrl::psi_grad(p, v);
    int differing = 0;
    for (int i = 0; i < m; ++i) differing += std::abs(r[i] - g[i]) > 1e-12 * (1.0 + std::abs(g[i]));
    CHECK(differing <= 1);
  }
  CHECK(checked > 200);
}

TEST_CASE("zero preference entries and v = 0 follow the documented convention", "[similarity]") {
  // p = (0.5, 0.5, 0), v = (1, 3, 2): max over the support is 6, r = (2, 0, -2).
  Eigen::Vector3d p(0.5, 0.5, 0.0), v(1.0, 3.0, 2.0);
  const Eigen::VectorXd g = pcrl::psi_grad(p, v);
  CHECK(g[0] == Approx(2.0));
  CHECK(g[1] == 0.0);
  CHECK(g[2] == Approx(-2.0));
  CHECK(pcrl::psi(p, v) == Approx(-0.5 * 8.0));
  // The exact derivative there still matches finite differences.
  const Eigen::VectorXd fd =
      fd_grad([&](const Eigen::VectorXd& x) { return pcrl::psi(p, x); }, Eigen::VectorXd(v), 1e-6);
  CHECK((pcrl::psi_exact_grad(p, v) - fd).cwiseAbs().maxCoeff() < 1e-6);
  // A vertex preference: only the ratio of its own objective counts.
  Eigen::Vector3d e0(1.0, 0.0, 0.0);
  CHECK(pcrl::psi(e0, v) == Approx(-0.5 * (9.0 + 4.0)));
  // v = 0: Psi = 0, gradients 0, Psi' = p, cosine 0.
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  Eigen::Vector3d q(0.2, 0.3, 0.5);
  CHECK(pcrl::psi(q, zero) == 0.0);
  CHECK(pcrl::psi_grad(q, zero).cwiseAbs().maxCoeff() == 0.0);
  CHECK(pcrl::psi_exact_grad(q, zero).cwiseAbs().maxCoeff() == 0.0);
  CHECK((pcrl::psi_prime_grad(q, zero, 0.5) - q).cwiseAbs().maxCoeff() == 0.0);
  CHECK(pcrl::cosine_similarity(q, zero) == 0.0);
  CHECK(pcrl::cosine_similarity_grad(q, zero).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("psi_prime_grad: hand value, on the simplex, weight -> p as CS -> 1", "[similarity]") {
  // p = (0.5, 0.5), v = (1, 3): r = (2, 0), r/|r|_1 = (1, 0); CS = 2 / (sqrt(0.5) sqrt(10)).
  Eigen::Vector2d p(0.5, 0.5), v(1.0, 3.0);
  const double cs = 2.0 / (std::sqrt(0.5) * std::sqrt(10.0));
  const double a = std::exp(-(1.0 - cs) / 0.2);
  const Eigen::VectorXd g = pcrl::psi_prime_grad(p, v, 0.2);
  CHECK(g[0] == Approx(0.5 * a + (1.0 - a)).epsilon(1e-14));
  CHECK(g[1] == Approx(0.5 * a).epsilon(1e-14));
  // Aligned v: exactly p.
  CHECK((pcrl::psi_prime_grad(p, Eigen::Vector2d(2.0, 2.0), 0.2) - p).cwiseAbs().maxCoeff() < 1e-15);
  // Random points, including zero preference entries: always on the simplex.
  const pcrl::RowMatrixXd grid = pcrl::preference_grid(3);
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 3.0);
    const Eigen::VectorXd pp = grid.row(static_cast<Eigen::Index>(seed % grid.rows())).transpose();
    const Eigen::Vector3d vv(n(rng), n(rng), n(rng));
    const Eigen::VectorXd s = pcrl::psi_prime_grad(pp, vv, 0.1 + 0.01 * static_cast<double>(seed % 50));
    CHECK(s.minCoeff() >= 0.0);
    CHECK(std::abs(s.sum() - 1.0) < 1e-12);
  }
}

TEST_CASE("cosine similarity: hand values and finite-difference gradient", "[similarity]") {
  Eigen::Vector2d p(0.5, 0.5);
  CHECK(pcrl::cosine_similarity(p, Eigen::Vector2d(1.0, 1.0)) == Approx(1.0));
  CHECK(pcrl::cosine_similarity(p, Eigen::Vector2d(1.0, -1.0)) == Approx(0.0).margin(1e-15));
  CHECK(pcrl::cosine_similarity(p, Eigen::Vector2d(-2.0, -2.0)) == Approx(-1.0));
  CHECK(pcrl::cosine_similarity(p, Eigen::Vector2d(3.0, 0.0)) == Approx(std::sqrt(0.5)));
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 2.0);
    const int m = 2 + static_cast<int>(seed % 5);
    const Eigen::VectorXd pp = pcrl::sample_preferences(1, m, seed).row(0).transpose();
    Eigen::VectorXd v(m);
    for (int i = 0; i < m; ++i) v[i] = n(rng);
    const Eigen::VectorXd fd =
        fd_grad([&](const Eigen::VectorXd& x) { return pcrl::cosine_similarity(pp, x); }, v, 1e-6);
    const Eigen::VectorXd g = pcrl::cosine_similarity_grad(pp, v);
    CHECK((g - fd).cwiseAbs().maxCoeff() < 1e-7 * (1.0 + 1.0 / v.norm()));
    // The gradient is orthogonal to v (CS is scale invariant).
    CHECK(std::abs(g.dot(v)) < 1e-12 * (1.0 + g.norm() * v.norm()));
  }
}

TEST_CASE("similarity functions do not mutate their inputs", "[similarity]") {
  Eigen::Vector3d p(0.2, 0.3, 0.5), v(1.0, -2.0, 0.5);
  const Eigen::Vector3d p0 = p, v0 = v;
  (void)pcrl::psi(p, v);
  (void)pcrl::psi_grad(p, v);
  (void)pcrl::psi_exact_grad(p, v);
  (void)pcrl::psi_prime_grad(p, v, 0.3);
  (void)pcrl::cosine_similarity(p, v);
  (void)pcrl::cosine_similarity_grad(p, v);
  CHECK(p == p0);
  CHECK(v == v0);
}

TEST_CASE("similarity functions reject bad input", "[similarity]") {
  Eigen::Vector3d p(0.2, 0.3, 0.5), v(1.0, 2.0, 0.5);
  CHECK(throws_with([&] { pcrl::psi(Eigen::Vector3d(0.2, 0.3, 0.6), v); }, "p: expected a preference"));
  CHECK(throws_with([&] { pcrl::psi(Eigen::Vector3d(-0.2, 0.7, 0.5), v); }, "p: expected"));
  CHECK(throws_with([&] { pcrl::psi(p, Eigen::Vector2d(1.0, 2.0)); }, "v: expected 3 entries"));
  CHECK(throws_with([&] { pcrl::psi_grad(p, Eigen::Vector3d(1.0, INFINITY, 0.0)); }, "v: expected finite"));
  CHECK(throws_with([&] { pcrl::psi_exact_grad(Eigen::VectorXd::Ones(1), Eigen::VectorXd::Ones(1)); }, "m >= 2"));
  CHECK(throws_with([&] { pcrl::psi_prime_grad(p, v, 0.0); }, "eta: expected"));
  CHECK(throws_with([&] { pcrl::psi_prime_grad(p, v, std::nan("")); }, "eta: expected"));
  CHECK(throws_with([&] { pcrl::cosine_similarity(p, Eigen::Vector3d(std::nan(""), 0, 0)); }, "v: expected finite"));
  CHECK(throws_with([&] { pcrl::cosine_similarity_grad(Eigen::Vector3d(1, 1, 1), v); }, "p: expected"));
}

// Regression tests for what tests/fuzz found: results that left double's range for finite input.
TEST_CASE("extreme magnitudes: exact results where they fit, a clear error where they do not", "[similarity]") {
  const Eigen::Vector2d p(0.5, 0.5);
  // Psi = -1/2 r^2 with r = 1.34e154: r^2 overflows, Psi (about -9e307) does not.
  const double big = 1.3407807929942596e154;
  const double s = pcrl::psi(p, Eigen::Vector2d(big, 0.0));
  CHECK(std::isfinite(s));
  CHECK(s == Approx(-0.5 * big * big * (1.0 - 1e-15)).epsilon(1e-12));
  // Psi beyond -DBL_MAX, and gradients whose entries overflow: errors naming v.
  CHECK(
      throws_with([&] { pcrl::psi(p, Eigen::Vector2d(1e300, -1e300)); }, "v: expected value estimates for which Psi"));
  const Eigen::Vector2d tiny_p(1.0 - 1e-300, 1e-300);
  CHECK(throws_with([&] { pcrl::psi_grad(tiny_p, Eigen::Vector2d(1.0, 1e10)); }, "psi_grad fits in double"));
  CHECK(throws_with([&] { pcrl::psi_exact_grad(tiny_p, Eigen::Vector2d(1.0, 1e10)); }, "fits in double"));
  CHECK(throws_with([&] { pcrl::psi_prime_grad(tiny_p, Eigen::Vector2d(1.0, 1e10), 0.5); }, "fits in double"));
  // The cosine of huge or tiny vectors is scale invariant (|v| ~ 1e160 used to give 0).
  CHECK(pcrl::cosine_similarity(p, Eigen::Vector2d(1e160, 1e160)) == Approx(1.0));
  CHECK(pcrl::cosine_similarity(p, Eigen::Vector2d(1e-170, 0.0)) == Approx(std::sqrt(0.5)));
  const Eigen::VectorXd g = pcrl::cosine_similarity_grad(p, Eigen::Vector2d(3e200, 1e200));
  CHECK(g.allFinite());
  CHECK(g.cwiseAbs().maxCoeff() > 0.0);
  // Ordinary inputs give the same bits as the unscaled formula (the scaling is by powers of two).
  const Eigen::Vector3d q(0.2, 0.3, 0.5), v(1.7, -0.4, 2.9);
  CHECK(pcrl::cosine_similarity(q, v) == q.dot(v) / (q.norm() * v.norm()));
  // The gradient of the cosine at a denormal v overflows: an error, not inf.
  CHECK(throws_with([&] { pcrl::cosine_similarity_grad(p, Eigen::Vector2d(2.2250738585e-311, 0.0)); },
                    "cosine_similarity_grad fits in double"));
}
