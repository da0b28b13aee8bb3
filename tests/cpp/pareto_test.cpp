// Tests of pcrl's Pareto utilities (cpp/src/pareto.cpp): non_dominated against a brute-force
// definition, duplicates, and ONR (paper eq. 22) by hand and against the definition.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "pcrl/pareto.hpp"

namespace {

using pcrl::PointMatrix;

// Brute force: row i is kept when no row strictly dominates it and no earlier row equals it.
std::vector<std::int64_t> non_dominated_brute(const PointMatrix& p) {
  std::vector<std::int64_t> out;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    bool keep = true;
    for (Eigen::Index j = 0; j < p.rows() && keep; ++j) {
      if (j == i) continue;
      const bool ge = (p.row(j).array() >= p.row(i).array()).all();
      const bool gt = (p.row(j).array() > p.row(i).array()).any();
      if (ge && gt) keep = false;
      if (j < i && (p.row(j).array() == p.row(i).array()).all()) keep = false;
    }
    if (keep) out.push_back(i);
  }
  return out;
}

// Brute-force ONR: share of each front's points that no pooled point strictly dominates.
std::vector<double> onr_brute(const std::vector<PointMatrix>& fronts) {
  std::vector<double> out;
  for (const PointMatrix& f : fronts) {
    int count = 0;
    for (Eigen::Index i = 0; i < f.rows(); ++i) {
      bool dominated = false;
      for (const PointMatrix& g : fronts) {
        for (Eigen::Index j = 0; j < g.rows() && !dominated; ++j) {
          dominated = (g.row(j).array() >= f.row(i).array()).all() && (g.row(j).array() > f.row(i).array()).any();
        }
      }
      count += dominated ? 0 : 1;
    }
    out.push_back(static_cast<double>(count) / static_cast<double>(f.rows()));
  }
  return out;
}

}  // namespace

TEST_CASE("non_dominated: hand cases", "[pareto]") {
  PointMatrix p(5, 2);
  p << 1, 3,  // kept
      2, 2,   // kept
      1, 1,   // dominated by (2, 2)
      2, 2,   // copy of row 1: dropped
      3, 0;   // kept
  const pcrl::IndexVector k = pcrl::non_dominated(p);
  REQUIRE(k.size() == 3);
  CHECK(k[0] == 0);
  CHECK(k[1] == 1);
  CHECK(k[2] == 4);
  // Empty input and one objective (only the first maximum survives).
  CHECK(pcrl::non_dominated(PointMatrix(0, 3)).size() == 0);
  PointMatrix one(4, 1);
  one << 2, 5, 5, 1;
  const pcrl::IndexVector k1 = pcrl::non_dominated(one);
  REQUIRE(k1.size() == 1);
  CHECK(k1[0] == 1);
}

TEST_CASE("non_dominated: matches the definition on random sets with ties", "[pareto]") {
  for (int d = 1; d <= 6; ++d) {
    for (unsigned seed = 0; seed < 15; ++seed) {
      std::mt19937_64 rng(91u * d + seed);
      std::uniform_int_distribution<int> u(0, 4);
      const int n = 1 + static_cast<int>(seed * 9 % 80);
      PointMatrix p(n, d);
      for (int i = 0; i < n; ++i) {
        for (int c = 0; c < d; ++c) p(i, c) = u(rng);
      }
      const pcrl::IndexVector got = pcrl::non_dominated(p);
      const std::vector<std::int64_t> expected = non_dominated_brute(p);
      INFO("d = " << d << ", seed = " << seed);
      REQUIRE(got.size() == static_cast<Eigen::Index>(expected.size()));
      for (std::size_t r = 0; r < expected.size(); ++r) {
        CHECK(got[static_cast<Eigen::Index>(r)] == expected[r]);
      }
    }
  }
}

TEST_CASE("onr: hand cases and the duplicate convention", "[pareto]") {
  PointMatrix a(3, 2), b(2, 2);
  a << 3, 1,  // not dominated
      1, 1,   // dominated by (3, 1) and by b's (2, 2)
      2, 2;   // equal to b's first point: not dominated
  b << 2, 2,  // not dominated
      0, 3;   // not dominated
  const Eigen::VectorXd r = pcrl::onr({a, b});
  REQUIRE(r.size() == 2);
  CHECK(r[0] == Approx(2.0 / 3.0));
  CHECK(r[1] == 1.0);
  // An empty front has ratio NaN; the other is unaffected.
  const Eigen::VectorXd e = pcrl::onr({a, PointMatrix(0, 2)});
  CHECK(e[0] == Approx(2.0 / 3.0));
  CHECK(std::isnan(e[1]));
  CHECK(pcrl::onr(std::vector<pcrl::PointsRef>{}).size() == 0);
}

TEST_CASE("onr: matches the definition on random fronts", "[pareto]") {
  for (int d = 2; d <= 5; ++d) {
    for (unsigned seed = 0; seed < 10; ++seed) {
      std::mt19937_64 rng(13u * d + seed);
      std::uniform_int_distribution<int> u(0, 5);
      std::vector<PointMatrix> fronts;
      for (int j = 0; j < 3; ++j) {
        PointMatrix f(5 + j * 4, d);
        for (Eigen::Index i = 0; i < f.rows(); ++i) {
          for (int c = 0; c < d; ++c) f(i, c) = u(rng);
        }
        fronts.push_back(f);
      }
      const std::vector<pcrl::PointsRef> views(fronts.begin(), fronts.end());
      const Eigen::VectorXd got = pcrl::onr(views);
      const std::vector<double> expected = onr_brute(fronts);
      INFO("d = " << d << ", seed = " << seed);
      for (int j = 0; j < 3; ++j) CHECK(got[j] == expected[static_cast<std::size_t>(j)]);
    }
  }
}

TEST_CASE("pareto: bad input throws std::invalid_argument", "[pareto]") {
  PointMatrix nan(2, 2);
  nan << 1, std::numeric_limits<double>::quiet_NaN(), 2, 2;
  CHECK_THROWS_AS(pcrl::non_dominated(nan), std::invalid_argument);
  pcrl::IndexVector small(1);
  PointMatrix good(2, 2);
  good << 1, 2, 2, 1;
  CHECK_THROWS_AS(pcrl::non_dominated(good, small), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::onr({good, nan}), std::invalid_argument);
  PointMatrix three(1, 3);
  three << 1, 2, 3;
  CHECK_THROWS_AS(pcrl::onr({good, three}), std::invalid_argument);
  CHECK_THROWS_WITH(pcrl::onr({good, three}), Catch::Contains("fronts[1]"));
}
