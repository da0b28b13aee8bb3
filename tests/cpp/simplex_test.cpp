// Tests of the simplex concept: projection, uniform sampling, the App. D grid, preference checks.
#include <catch2/catch.hpp>

#include "test_util.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <vector>

#include "pcrl/simplex.hpp"

namespace {

using pcrl::test::throws_with;

}  // namespace

TEST_CASE("project_simplex: hand-computed projections", "[simplex]") {
  // A point already on the simplex is its own projection.
  Eigen::Vector3d x(0.2, 0.3, 0.5);
  CHECK((pcrl::project_simplex(x) - x).cwiseAbs().maxCoeff() < 1e-15);
  // (0.5, 0.9, -1): active set {0, 1}, theta = (1.4 - 1) / 2 = 0.2, projection (0.3, 0.7, 0).
  Eigen::VectorXd y = pcrl::project_simplex(Eigen::Vector3d(0.5, 0.9, -1.0));
  CHECK(y[0] == Approx(0.3).margin(1e-15));
  CHECK(y[1] == Approx(0.7).margin(1e-15));
  CHECK(y[2] == 0.0);
  // A uniform shift is removed: (5, 5) -> (0.5, 0.5); a dominant entry takes everything.
  y = pcrl::project_simplex(Eigen::Vector2d(5.0, 5.0));
  CHECK(y[0] == Approx(0.5));
  y = pcrl::project_simplex(Eigen::Vector3d(10.0, 0.0, -3.0));
  CHECK(y[0] == 1.0);
  CHECK(y[1] == 0.0);
}

TEST_CASE("project_simplex: optimality conditions on random points", "[simplex]") {
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 3.0);
    const int m = 2 + static_cast<int>(seed % 7);
    Eigen::VectorXd x(m);
    for (int i = 0; i < m; ++i) x[i] = n(rng);
    const Eigen::VectorXd y = pcrl::project_simplex(x);
    REQUIRE(std::abs(y.sum() - 1.0) < 1e-12);
    REQUIRE(y.minCoeff() >= 0.0);
    // KKT: y = max(x - theta, 0), i.e. x_i - y_i equals theta on the support and is >= theta... off it x_i <= theta.
    double theta = 0.0;
    int support = 0;
    for (int i = 0; i < m; ++i)
      if (y[i] > 0) {
        theta += x[i] - y[i];
        ++support;
      }
    theta /= support;
    for (int i = 0; i < m; ++i) {
      if (y[i] > 0) {
        CHECK(x[i] - y[i] == Approx(theta).margin(1e-12));
      } else {
        CHECK(x[i] <= theta + 1e-12);
      }
    }
    // No other simplex point is closer (compare with random simplex points).
    for (int t = 0; t < 20; ++t) {
      const Eigen::VectorXd z = pcrl::sample_preferences(1, m, seed * 100 + t).row(0).transpose();
      CHECK((y - x).norm() <= (z - x).norm() + 1e-12);
    }
  }
}

TEST_CASE("project_simplex: in-place use and input preserved", "[simplex]") {
  Eigen::VectorXd x(4);
  x << 0.4, -0.2, 1.3, 0.1;
  const Eigen::VectorXd copy = x;
  const Eigen::VectorXd expected = pcrl::project_simplex(x);
  CHECK(x == copy);
  pcrl::project_simplex(x, x);
  CHECK((x - expected).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("sample_preferences: on the open simplex, deterministic, uniform", "[simplex]") {
  const pcrl::RowMatrixXd a = pcrl::sample_preferences(20000, 3, 7);
  const pcrl::RowMatrixXd b = pcrl::sample_preferences(20000, 3, 7);
  const pcrl::RowMatrixXd c = pcrl::sample_preferences(20000, 3, 8);
  CHECK(a == b);
  CHECK(a != c);
  CHECK(a.minCoeff() > 0.0);
  CHECK((a.rowwise().sum().array() - 1.0).abs().maxCoeff() < 1e-14);
  // Dirichlet(1,1,1): each marginal is Beta(1, 2) with mean 1/3 and P(p_0 < 1/2) = 3/4.
  for (int i = 0; i < 3; ++i) CHECK(a.col(i).mean() == Approx(1.0 / 3.0).margin(0.01));
  const double below = (a.col(0).array() < 0.5).cast<double>().mean();
  CHECK(below == Approx(0.75).margin(0.01));
  CHECK(pcrl::sample_preferences(0, 4, 1).rows() == 0);
}

TEST_CASE("preference_grid: the App. D sizes and contents", "[simplex]") {
  const int expected[] = {66, 286, 1001, 3003};
  for (int m = 3; m <= 6; ++m) {
    CAPTURE(m);
    const pcrl::RowMatrixXd g = pcrl::preference_grid(m);
    CHECK(g.rows() == expected[m - 3]);
    CHECK(pcrl::preference_grid_size(m) == expected[m - 3]);
    CHECK((g.rowwise().sum().array() - 1.0).abs().maxCoeff() < 1e-14);
    CHECK(g.minCoeff() == 0.0);
    // Entries are multiples of 0.1 and rows are distinct, in ascending lexicographic order.
    std::set<std::vector<long>> rows;
    for (Eigen::Index r = 0; r < g.rows(); ++r) {
      std::vector<long> k(static_cast<size_t>(m));
      for (int i = 0; i < m; ++i) {
        k[static_cast<size_t>(i)] = std::lround(g(r, i) * 10.0);
        CHECK(std::abs(g(r, i) * 10.0 - static_cast<double>(k[static_cast<size_t>(i)])) < 1e-12);
      }
      if (!rows.empty()) CHECK(*rows.rbegin() < k);
      rows.insert(k);
    }
    CHECK(static_cast<Eigen::Index>(rows.size()) == g.rows());
  }
  // m = 2 at 0.25: (0, 1), (0.25, 0.75), ..., (1, 0).
  const pcrl::RowMatrixXd g2 = pcrl::preference_grid(2, 0.25);
  REQUIRE(g2.rows() == 5);
  CHECK(g2(0, 0) == 0.0);
  CHECK(g2(1, 0) == 0.25);
  CHECK(g2(4, 0) == 1.0);
  CHECK(g2(4, 1) == 0.0);
}

TEST_CASE("simplex functions reject bad input", "[simplex]") {
  CHECK(throws_with([] { pcrl::project_simplex(Eigen::VectorXd::Ones(1)); }, "x: expected m >= 2"));
  CHECK(throws_with([] { pcrl::project_simplex(Eigen::Vector2d(1.0, std::nan(""))); }, "x: expected finite"));
  CHECK(throws_with([] { pcrl::sample_preferences(3, 1, 0); }, "m: expected m >= 2"));
  CHECK(throws_with([] { pcrl::sample_preferences(-1, 3, 0); }, "n: expected n >= 0"));
  CHECK(throws_with([] { pcrl::preference_grid(1); }, "m: expected m >= 2"));
  CHECK(throws_with([] { pcrl::preference_grid(3, 0.3); }, "resolution: expected 1/k"));
  CHECK(throws_with([] { pcrl::preference_grid(3, 0.0); }, "resolution"));
  CHECK(throws_with([] { pcrl::preference_grid(30, 0.001); }, "at most 10^7"));
  CHECK(throws_with([] { pcrl::check_preference(Eigen::Vector2d(0.5, 0.6)); }, "summing to 1"));
  CHECK(throws_with([] { pcrl::check_preference(Eigen::Vector2d(1.5, -0.5)); }, ">= 0"));
  CHECK(throws_with([] { pcrl::check_preference(Eigen::Vector2d(0.5, std::nan(""))); }, "finite"));
  CHECK(throws_with([] { pcrl::check_preference(Eigen::VectorXd::Ones(1), "P"); }, "P: expected"));
  CHECK_NOTHROW(pcrl::check_preference(Eigen::Vector2d(0.5, 0.5 + 5e-7)));
}
