// Tests of the App. G toy problem: losses, Jacobian, Pareto set and the Adam loop.
#include <catch2/catch.hpp>

#include "test_util.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pcrl/directions.hpp"
#include "pcrl/toy_problem.hpp"

using pcrl::test::throws_with;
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

TEST_CASE("toy optimize records the start, every record_every-th step and the last", "[toy]") {
  pcrl::toy::OptimizeOptions opt;
  opt.iterations = 1050;
  opt.record_every = 100;
  CHECK(pcrl::toy::num_records(1050, 100) == 12);
  CHECK(pcrl::toy::num_records(1000, 100) == 11);
  CHECK(pcrl::toy::num_records(1, 100) == 2);
  const auto traj = pcrl::toy::optimize("preco", Eigen::Vector2d(-8.5, 5.0), Eigen::Vector2d(0.4, 0.6), opt);
  REQUIRE(traj.steps.size() == 12);
  CHECK(traj.steps[0] == 0);
  CHECK(traj.steps[10] == 1000);
  CHECK(traj.steps[11] == 1050);
  CHECK(traj.x(0, 0) == -8.5);
  CHECK(traj.x(0, 1) == 5.0);
  CHECK(traj.losses.rows() == 12);
  CHECK(traj.losses.row(11).transpose().isApprox(pcrl::toy::losses(traj.x.row(11).transpose())));
}

TEST_CASE("toy optimize is deterministic by seed", "[toy]") {
  for (const auto& method : pcrl::toy::methods()) {
    pcrl::toy::OptimizeOptions opt;
    opt.iterations = 2000;
    opt.seed = 11;
    const Eigen::Vector2d start(9.0, 9.0), p(0.4, 0.6);
    const auto a = pcrl::toy::optimize(method, start, p, opt);
    const auto b = pcrl::toy::optimize(method, start, p, opt);
    opt.seed = 12;
    const auto c = pcrl::toy::optimize(method, start, p, opt);
    INFO("method " << method);
    CHECK(a.x == b.x);
    CHECK(a.x != c.x);
  }
}

TEST_CASE("toy optimize without noise and lambda = 0 follows MGDA to a Pareto-stationary point", "[toy]") {
  // From (-8.5, 5) the exact MGDA flow reaches the front below the axis.
  pcrl::toy::OptimizeOptions opt;
  opt.noise_std = 0.0;
  opt.lam_end = 0.0;
  const auto traj = pcrl::toy::optimize("mgda", Eigen::Vector2d(-8.5, 5.0), Eigen::Vector2d(0.5, 0.5), opt);
  const Eigen::Vector2d x = traj.x.bottomRows(1).transpose();
  INFO("final x " << x.transpose());
  CHECK(x[1] < -8.0);
  CHECK(x[1] > -9.0);
  CHECK(x[0] > -7.0);
  CHECK(x[0] < 7.0);
}

TEST_CASE("toy PreCo ends where the ray of p meets the front", "[toy]") {
  // The front point on the ray: L2 / L1 = p2 / p1 (v = -L), located on pcrl::toy::pareto_set.
  const auto set = pcrl::toy::pareto_set(2001);
  for (const Eigen::Vector2d p : {Eigen::Vector2d(0.4, 0.6), Eigen::Vector2d(0.9, 0.1)}) {
    int best = 0;
    for (int k = 0; k < set.losses.rows(); ++k) {
      const double r = set.losses(k, 1) / set.losses(k, 0), rb = set.losses(best, 1) / set.losses(best, 0);
      if (std::abs(r - p[1] / p[0]) < std::abs(rb - p[1] / p[0])) best = k;
    }
    const Eigen::Vector2d target = set.losses.row(best).transpose();
    for (const auto& start : pcrl::toy::initial_points()) {
      const auto traj = pcrl::toy::optimize("preco", start, p, pcrl::toy::OptimizeOptions());
      const Eigen::Vector2d end = traj.losses.bottomRows(1).transpose();
      INFO("p " << p.transpose() << " start " << start.transpose() << " end L " << end.transpose() << " target L "
                << target.transpose());
      CHECK((end - target).norm() < 0.25);
    }
  }
}

TEST_CASE("toy optimize rejects bad arguments", "[toy]") {
  const Eigen::Vector2d start(-8.5, 5.0), p(0.4, 0.6);
  pcrl::toy::OptimizeOptions opt;
  opt.iterations = 10;
  CHECK_THROWS_AS(pcrl::toy::optimize("adam", start, p, opt), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, Eigen::Vector2d(0.5, 0.6), opt), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, Eigen::Vector2d(-0.5, 1.5), opt), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", Eigen::Vector2d(NAN, 0.0), p, opt), std::invalid_argument);
  for (int bad : {0, -3}) {
    pcrl::toy::OptimizeOptions o = opt;
    o.iterations = bad;
    CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, p, o), std::invalid_argument);
  }
  pcrl::toy::OptimizeOptions o = opt;
  o.lr = 0.0;
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, p, o), std::invalid_argument);
  o = opt;
  o.record_every = 0;
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, p, o), std::invalid_argument);
  o = opt;
  o.noise_std = -1.0;
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, p, o), std::invalid_argument);
  o = opt;
  o.lam_end = -1.0;
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, p, o), std::invalid_argument);
  // Wrong output sizes for the allocation-free overload.
  Points traj(3, 2);
  Eigen::VectorXi steps(3);
  CHECK_THROWS_AS(pcrl::toy::optimize("preco", start, p, opt, traj, steps), std::invalid_argument);
  try {
    pcrl::toy::optimize("adam", start, p, opt);
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("method") != std::string::npos);
  }
}

TEST_CASE("toy methods are the core registry's methods, and an unknown one lists them", "[toy]") {
  // The same names as pcrl::method_names(), in the toy's order.
  const std::vector<std::string> expected = {"preco", "mgda", "sdmgrad", "cagrad", "ls", "epo"};
  CHECK(pcrl::toy::methods() == expected);
  std::vector<std::string> sorted_toy = pcrl::toy::methods(), sorted_core = pcrl::method_names();
  std::sort(sorted_toy.begin(), sorted_toy.end());
  std::sort(sorted_core.begin(), sorted_core.end());
  CHECK(sorted_toy == sorted_core);
  for (const auto& name : expected) CHECK_NOTHROW(pcrl::toy::check_method(name));
  CHECK(throws_with([] { pcrl::toy::check_method("adam"); },
                    "method: expected one of preco, mgda, sdmgrad, cagrad, ls, epo, got 'adam'"));
  pcrl::toy::OptimizeOptions opt;
  opt.iterations = 10;
  CHECK(throws_with([&] { pcrl::toy::optimize("adam", Eigen::Vector2d(0, 0), Eigen::Vector2d(0.5, 0.5), opt); },
                    "got 'adam'"));
}
