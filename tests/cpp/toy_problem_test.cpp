// Tests of the App. G toy problem: losses, Jacobian, Pareto set and the Adam loop.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

#include "pcrl/toy_problem.hpp"

using pcrl::toy::Jacobian;
using pcrl::toy::Points;

namespace {

// Central finite-difference Jacobian of the losses.
Jacobian fd_jacobian(const Eigen::Vector2d& x, double h) {
  Jacobian out;
  for (int j = 0; j < 2; ++j) {
    Eigen::Vector2d a = x, b = x;
    a[j] += h;
    b[j] -= h;
    out.col(j) = (pcrl::toy::losses(a) - pcrl::toy::losses(b)) / (2.0 * h);
  }
  return out;
}

}  // namespace

TEST_CASE("toy losses match hand-computed values", "[toy]") {
  // Below the axis at x2 = -8, tanh(4) gates the quadratic bowls: h1 = 0.1*0 - 20 at x1 = 7.
  const double f2 = std::tanh(4.0);
  Eigen::Vector2d l = pcrl::toy::losses(Eigen::Vector2d(7.0, -8.0));
  CHECK(l[0] == Approx(f2 * -20.0).epsilon(1e-14));
  CHECK(l[1] == Approx(f2 * (196.0 / 10.0 - 20.0)).epsilon(1e-14));
  // Above the axis at (9, 9): g1 = log|0.5*(-16) + tanh 9| + 6, g2 = log|-3 - tanh 9 + 2| + 6.
  const double f1 = std::tanh(4.5);
  l = pcrl::toy::losses(Eigen::Vector2d(9.0, 9.0));
  CHECK(l[0] == Approx(f1 * (std::log(8.0 - std::tanh(9.0)) + 6.0)).epsilon(1e-14));
  CHECK(l[1] == Approx(f1 * (std::log(1.0 + std::tanh(9.0)) + 6.0)).epsilon(1e-14));
  // On the axis both gates are closed.
  l = pcrl::toy::losses(Eigen::Vector2d(1.5, 0.0));
  CHECK(l[0] == 0.0);
  CHECK(l[1] == 0.0);
  // Inside the log clamp: s1 = 0 at x1 = -7 + 2 tanh(x2).
  const double x2 = 1.0;
  l = pcrl::toy::losses(Eigen::Vector2d(-7.0 + 2.0 * std::tanh(x2), x2));
  CHECK(l[0] == Approx(std::tanh(0.5) * (std::log(5e-6) + 6.0)).epsilon(1e-9));
}

TEST_CASE("toy losses are mirror symmetric: L1(x1, x2) = L2(-x1, x2)", "[toy]") {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-11.0, 11.0);
    const Eigen::Vector2d x(u(rng), u(rng));
    const Eigen::Vector2d l = pcrl::toy::losses(x);
    const Eigen::Vector2d m = pcrl::toy::losses(Eigen::Vector2d(-x[0], x[1]));
    INFO("seed " << seed << " x = (" << x[0] << ", " << x[1] << ")");
    CHECK(l[0] == Approx(m[1]).epsilon(1e-12).margin(1e-12));
    CHECK(l[1] == Approx(m[0]).epsilon(1e-12).margin(1e-12));
  }
}

TEST_CASE("toy Jacobian matches central finite differences", "[toy]") {
  // Random points away from the kinks (x2 = 0 and the log valleys).
  int checked = 0;
  for (std::uint64_t seed = 0; checked < 200; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-11.0, 11.0);
    const Eigen::Vector2d x(u(rng), u(rng));
    const double s1 = 0.5 * (-x[0] - 7.0) + std::tanh(x[1]);
    const double s2 = 0.5 * (-x[0] + 3.0) - std::tanh(x[1]) + 2.0;
    if (std::abs(x[1]) < 1e-3 || std::abs(s1) < 1e-2 || std::abs(s2) < 1e-2) continue;
    ++checked;
    const Jacobian jac = pcrl::toy::loss_jacobian(x);
    const Jacobian fd = fd_jacobian(x, 1e-6);
    INFO("seed " << seed << " x = (" << x[0] << ", " << x[1] << ")\njac\n" << jac << "\nfd\n" << fd);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) CHECK(jac(i, j) == Approx(fd(i, j)).epsilon(1e-6).margin(1e-6));
  }
}

TEST_CASE("toy Jacobian is zero inside the log clamp and on the axis", "[toy]") {
  // Inside the clamp g1 is constant, so row 0 only has the gate's x2-derivative.
  const double x2 = 1.0;
  const Eigen::Vector2d x(-7.0 + 2.0 * std::tanh(x2), x2);
  const Jacobian jac = pcrl::toy::loss_jacobian(x);
  CHECK(jac(0, 0) == 0.0);
  const double t = std::tanh(0.5 * x2);
  CHECK(jac(0, 1) == Approx(0.5 * (1.0 - t * t) * (std::log(5e-6) + 6.0)).epsilon(1e-9));
  // On the axis both gates are closed and have zero one-sided derivative by convention.
  const Jacobian axis = pcrl::toy::loss_jacobian(Eigen::Vector2d(0.3, 0.0));
  CHECK(axis.isZero(0.0));
}

TEST_CASE("toy batch losses agree with the single-point losses and keep the input", "[toy]") {
  Points x(50, 2);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-11.0, 11.0);
  for (int i = 0; i < x.rows(); ++i) x.row(i) << u(rng), u(rng);
  const Points before = x;
  const Points l = pcrl::toy::losses_batch(x);
  CHECK(x == before);
  for (int i = 0; i < x.rows(); ++i) {
    const Eigen::Vector2d single = pcrl::toy::losses(x.row(i).transpose());
    CHECK(l(i, 0) == single[0]);
    CHECK(l(i, 1) == single[1]);
  }
}

TEST_CASE("toy bad inputs throw invalid_argument", "[toy]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(pcrl::toy::losses(Eigen::Vector2d(nan, 0.0)), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::toy::loss_jacobian(Eigen::Vector2d(0.0, INFINITY)), std::invalid_argument);
  Points x(2, 2);
  x << 0.0, 1.0, nan, 2.0;
  CHECK_THROWS_AS(pcrl::toy::losses_batch(x), std::invalid_argument);
  Points out(3, 2);
  Points ok = Points::Zero(2, 2);
  CHECK_THROWS_AS(pcrl::toy::losses_batch(ok, out), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::toy::pareto_set(1), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::toy::pareto_set(10, 0.0), std::invalid_argument);
}

TEST_CASE("toy Pareto set is Pareto stationary and mutually non-dominated", "[toy]") {
  const auto set = pcrl::toy::pareto_set(201);
  for (int k = 0; k < set.x.rows(); ++k) {
    // The convex weight w = (7 + x1) / 14 zeroes the combined gradient.
    const double w = (7.0 + set.x(k, 0)) / 14.0;
    const Jacobian jac = pcrl::toy::loss_jacobian(set.x.row(k).transpose());
    const Eigen::RowVector2d comb = w * jac.row(0) + (1.0 - w) * jac.row(1);
    INFO("k " << k << " x = " << set.x.row(k) << " combined gradient " << comb);
    CHECK(comb.norm() < 1e-6);
    CHECK(set.x(k, 1) < -8.0);
    CHECK(set.x(k, 1) > -9.0);
  }
  // As x1 grows L1 falls and L2 rises strictly, so no point dominates another.
  for (int k = 1; k < set.losses.rows(); ++k) {
    CHECK(set.losses(k, 0) < set.losses(k - 1, 0));
    CHECK(set.losses(k, 1) > set.losses(k - 1, 1));
  }
}
