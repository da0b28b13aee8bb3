// Tests of pcrl's exact hypervolume (cpp/src/hypervolume.cpp): hand-checked golden values,
// closed forms, an independent inclusion-exclusion oracle, invariances, thread determinism,
// contributions and bad input.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "pcrl/hypervolume.hpp"
#include "pcrl/pareto.hpp"

namespace {

using Eigen::VectorXd;
using pcrl::PointMatrix;

// Builds a row-major matrix from rows written inline.
PointMatrix rows(std::initializer_list<std::initializer_list<double>> r) {
  PointMatrix m(static_cast<Eigen::Index>(r.size()), static_cast<Eigen::Index>(r.begin()->size()));
  Eigen::Index i = 0;
  for (const auto& row : r) {
    Eigen::Index c = 0;
    for (const double v : row) m(i, c++) = v;
    ++i;
  }
  return m;
}

// Independent oracle: inclusion-exclusion over all non-empty subsets of the points that
// strictly dominate ref (only for small n).
double hv_inclusion_exclusion(const PointMatrix& p, const VectorXd& ref) {
  std::vector<Eigen::Index> in;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    if ((p.row(i).transpose().array() > ref.array()).all()) in.push_back(i);
  }
  const int n = static_cast<int>(in.size());
  double total = 0.0;
  for (unsigned mask = 1; mask < (1u << n); ++mask) {
    VectorXd corner = VectorXd::Constant(p.cols(), std::numeric_limits<double>::infinity());
    int bits = 0;
    for (int b = 0; b < n; ++b) {
      if (mask & (1u << b)) {
        corner = corner.cwiseMin(p.row(in[static_cast<std::size_t>(b)]).transpose());
        ++bits;
      }
    }
    const double vol = (corner - ref).prod();
    total += (bits % 2 == 1) ? vol : -vol;
  }
  return total;
}

// Random points in [0, 1)^d, coarsely rounded when `ties` so duplicates and ties appear.
PointMatrix random_points(std::mt19937_64& rng, int n, int d, bool ties) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  PointMatrix p(n, d);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < d; ++c) p(i, c) = ties ? std::round(u(rng) * 4.0) / 4.0 : u(rng);
  }
  return p;
}

// Points on the positive part of the simplex (a mutually non-dominated set).
PointMatrix simplex_points(std::mt19937_64& rng, int n, int d) {
  std::exponential_distribution<double> e(1.0);
  PointMatrix p(n, d);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < d; ++c) p(i, c) = e(rng);
    p.row(i) /= p.row(i).sum();
  }
  return p;
}

// Relative difference, guarded for zero.
double rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

}  // namespace

TEST_CASE("hypervolume: hand-checked golden values", "[hypervolume]") {
  // The 2-D staircase of the issue: 3 + 2 + 1.
  CHECK(pcrl::hypervolume(rows({{1, 3}, {2, 2}, {3, 1}}), VectorXd::Zero(2)) == 6.0);
  // Two 3-D boxes 2x1x1 and 1x2x1 overlapping in a unit cube: 2 + 2 - 1.
  CHECK(pcrl::hypervolume(rows({{2, 1, 1}, {1, 2, 1}}), VectorXd::Zero(3)) == 3.0);
  // Three such boxes, one per axis: 3 * 2 - 3 * 1 + 1.
  CHECK(pcrl::hypervolume(rows({{2, 1, 1}, {1, 2, 1}, {1, 1, 2}}), VectorXd::Zero(3)) == 4.0);
  // The same three boxes in 4-D with a unit fourth side, and a 4-D/5-D/6-D cross.
  CHECK(pcrl::hypervolume(rows({{2, 1, 1, 1}, {1, 2, 1, 1}, {1, 1, 2, 1}}), VectorXd::Zero(4)) == 4.0);
  for (int d = 4; d <= 6; ++d) {
    // d boxes, each 2 long on its own axis and 1 elsewhere: d * 2 - (d - 1) overlap.
    PointMatrix cross = PointMatrix::Ones(d, d) + PointMatrix::Identity(d, d);
    CHECK(pcrl::hypervolume(cross, VectorXd::Zero(d)) == Approx(static_cast<double>(d + 1)));
  }
  // A non-zero reference point only shifts: the box [1, 3] x [1, 4] has area 6.
  CHECK(pcrl::hypervolume(rows({{3, 4}}), VectorXd::Ones(2)) == 6.0);
}

TEST_CASE("hypervolume: one point is the product of its box, for every d", "[hypervolume]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.5, 2.0);
  for (int d = 1; d <= 8; ++d) {
    PointMatrix p(1, d);
    VectorXd ref(d);
    for (int c = 0; c < d; ++c) {
      ref[c] = u(rng) - 1.0;
      p(0, c) = ref[c] + u(rng);
    }
    INFO("d = " << d);
    CHECK(pcrl::hypervolume(p, ref) == Approx((p.row(0).transpose() - ref).prod()).epsilon(1e-14));
  }
}

TEST_CASE("hypervolume: 1-D and 2-D closed forms", "[hypervolume]") {
  // 1-D: the longest segment above ref; points at or below ref count for nothing.
  CHECK(pcrl::hypervolume(rows({{0.5}, {2.5}, {-1.0}, {2.5}}), VectorXd::Constant(1, 0.5)) == 2.0);
  CHECK(pcrl::hypervolume(rows({{-3.0}}), VectorXd::Constant(1, 0.0)) == 0.0);
  // 2-D: for a staircase sorted by x ascending, sum (x_i - x_{i-1}) * y_i.
  for (unsigned seed = 0; seed < 20; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int n = 1 + static_cast<int>(seed % 15);
    std::vector<double> xs(n), ys(n);
    for (int i = 0; i < n; ++i) xs[i] = u(rng), ys[i] = u(rng);
    std::sort(xs.begin(), xs.end());
    std::sort(ys.begin(), ys.end(), std::greater<double>());
    PointMatrix p(n, 2);
    double expected = 0.0;
    for (int i = 0; i < n; ++i) {
      p(i, 0) = xs[i];
      p(i, 1) = ys[i];
      expected += (xs[i] - (i > 0 ? xs[i - 1] : 0.0)) * ys[i];
    }
    INFO("seed = " << seed);
    CHECK(rel(pcrl::hypervolume(p, VectorXd::Zero(2)), expected) < 1e-14);
  }
}

TEST_CASE("hypervolume: empty sets and points that do not strictly dominate ref", "[hypervolume]") {
  CHECK(pcrl::hypervolume(PointMatrix(0, 3), VectorXd::Zero(3)) == 0.0);
  // Equal to ref in one coordinate: no volume.
  CHECK(pcrl::hypervolume(rows({{1, 0, 1}, {0, 2, 2}}), VectorXd::Zero(3)) == 0.0);
  // Mixed: only the first point counts.
  CHECK(pcrl::hypervolume(rows({{1, 2, 3, 1}, {5, 5, -1, 5}}), VectorXd::Zero(4)) == 6.0);
}

TEST_CASE("hypervolume: agrees with inclusion-exclusion for d = 2..7", "[hypervolume]") {
  for (int d = 2; d <= 7; ++d) {
    for (unsigned seed = 0; seed < 40; ++seed) {
      std::mt19937_64 rng(1000u * d + seed);
      const int n = 1 + static_cast<int>(seed % 11);
      const PointMatrix p = random_points(rng, n, d, seed % 2 == 0);
      const VectorXd ref = VectorXd::Constant(d, seed % 3 == 0 ? 0.1 : 0.0);
      INFO("d = " << d << ", seed = " << seed << ", n = " << n);
      const double expected = hv_inclusion_exclusion(p, ref);
      const double got = pcrl::hypervolume(p, ref);
      if (expected == 0.0) {
        CHECK(got == 0.0);
      } else {
        CHECK(rel(got, expected) < 1e-12);
      }
    }
  }
}

// Independent oracle for points on the grid of step 1/g in [0, 1]^d with ref = 0: the HV
// is 1/g^d times the number of grid cells whose upper corner some point weakly dominates.
double hv_grid_cells(const PointMatrix& p, int g) {
  const int d = static_cast<int>(p.cols());
  int cells = 1;
  for (int c = 0; c < d; ++c) cells *= g;
  long covered = 0;
  std::vector<double> corner(static_cast<std::size_t>(d));
  for (int cell = 0; cell < cells; ++cell) {
    int rest = cell;
    for (int c = 0; c < d; ++c) {
      corner[static_cast<std::size_t>(c)] = static_cast<double>(rest % g + 1) / g;
      rest /= g;
    }
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      bool dominates = true;
      for (int c = 0; c < d && dominates; ++c) {
        dominates = p(i, c) >= corner[static_cast<std::size_t>(c)];
      }
      if (dominates) {
        ++covered;
        break;
      }
    }
  }
  return static_cast<double>(covered) / cells;
}

TEST_CASE("hypervolume: larger tied sets agree with grid-cell counting for d = 3..5", "[hypervolume]") {
  // n from 20 to 400 crosses the size at which the 4-D sweep changes method; the points lie
  // on a grid of step 1/8, so ties in every coordinate, duplicates and dominated points are
  // common. Odd seeds use points near a scaled simplex (mostly non-dominated), even seeds
  // uniform ones.
  const int g = 8;
  for (int d = 3; d <= 5; ++d) {
    for (unsigned seed = 0; seed < 16; ++seed) {
      std::mt19937_64 rng(9000u + 100u * d + seed);
      const int n = 20 + static_cast<int>((seed * 97) % 381);
      PointMatrix p = seed % 2 == 1 ? simplex_points(rng, n, d) : random_points(rng, n, d, false);
      if (seed % 2 == 1) p *= 0.6 * d;
      for (Eigen::Index i = 0; i < p.rows(); ++i) {
        for (int c = 0; c < d; ++c) p(i, c) = std::min(1.0, std::round(p(i, c) * g) / g);
      }
      INFO("d = " << d << ", seed = " << seed << ", n = " << n);
      const double expected = hv_grid_cells(p, g);
      CHECK(rel(pcrl::hypervolume(p, VectorXd::Zero(d)), expected) < 1e-12);
    }
  }
}

TEST_CASE("hypervolume: 4-D top blocks of 1 to 40 points agree with grid-cell counting", "[hypervolume]") {
  // The small-set 4-D sweep orders the block of points sharing the largest 4th coordinate
  // by counting ranks up to 16 points, by insertion up to 32 and by std::sort beyond; on a
  // grid of step 1/8 the block has many ties in its sort key. The other points lie below
  // the block; every set stays under the size at which the sweep changes method.
  const int g = 8;
  for (int nb = 1; nb <= 40; ++nb) {
    std::mt19937_64 rng(9900u + static_cast<unsigned>(nb));
    const int n = nb + (nb % 7) * 3;
    PointMatrix p = random_points(rng, n, 4, false);
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      for (int c = 0; c < 4; ++c) p(i, c) = std::max(1.0, std::round(p(i, c) * g)) / g;
      p(i, 3) = i < nb ? 1.0 : std::min(p(i, 3), 7.0 / g);
    }
    INFO("nb = " << nb << ", n = " << n);
    CHECK(rel(pcrl::hypervolume(p, VectorXd::Zero(4)), hv_grid_cells(p, g)) < 1e-12);
  }
}

TEST_CASE("hypervolume: tied 6-D sets agree with grid-cell counting", "[hypervolume]") {
  // d = 6 runs every 5-D limit set through the dominance filter (vector compares on x86-64,
  // four kept points at a time, a scalar tail for the rest); a grid of step 1/6 gives ties in
  // every coordinate, so kept counts of every size and exact-tie dominators occur. One and
  // two threads must agree bit for bit as well.
  const int g = 6;
  const int d = 6;
  for (unsigned seed = 0; seed < 12; ++seed) {
    std::mt19937_64 rng(9700u + seed);
    const int n = 10 + static_cast<int>((seed * 53) % 241);
    PointMatrix p = seed % 2 == 1 ? simplex_points(rng, n, d) : random_points(rng, n, d, false);
    if (seed % 2 == 1) p *= 0.6 * d;
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      for (int c = 0; c < d; ++c) p(i, c) = std::min(1.0, std::round(p(i, c) * g) / g);
    }
    INFO("d = 6, seed = " << seed << ", n = " << n);
    const double expected = hv_grid_cells(p, g);
    const double one = pcrl::hypervolume(p, VectorXd::Zero(d), 1);
    CHECK(rel(one, expected) < 1e-12);
    CHECK(pcrl::hypervolume(p, VectorXd::Zero(d), 2) == one);
  }
}

// Points on the grid of step 1/g in (0, 1]^d where each coordinate is 1 (the top) with
// probability `top`: their limit sets are full of points equal to the box corner in all
// coordinates but one (faces), of ties at a face's height and of copies of faces.
PointMatrix face_rich_points(std::mt19937_64& rng, int n, int d, int g, double top) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<int> level(1, g);
  PointMatrix p(n, d);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < d; ++c) p(i, c) = u(rng) < top ? 1.0 : static_cast<double>(level(rng)) / g;
  }
  return p;
}

TEST_CASE("hypervolume: face-rich limit sets agree with inclusion-exclusion and grid cells, d = 5..8",
          "[hypervolume]") {
  // The d >= 5 recursion drops the points of a limit set that a face of its box covers
  // (a point equal to the corner in all coordinates but one) before filtering; on a grid,
  // with many coordinates at the top, faces, points level with a face and copies of faces
  // are common. Small sets are checked against inclusion-exclusion (d = 5..8), larger ones
  // (past the 24-point threshold of the 5-D face pass and the 64-point 4-D filter) against
  // grid-cell counting (d = 5..7); one and two threads must agree bit for bit.
  for (int d = 5; d <= 8; ++d) {
    for (unsigned seed = 0; seed < 24; ++seed) {
      std::mt19937_64 rng(31000u + 100u * d + seed);
      const int n = 2 + static_cast<int>(seed % 10);
      const PointMatrix p = face_rich_points(rng, n, d, 4, 0.2 + 0.05 * (seed % 8));
      INFO("inclusion-exclusion, d = " << d << ", seed = " << seed << ", n = " << n);
      CHECK(rel(pcrl::hypervolume(p, VectorXd::Zero(d)), hv_inclusion_exclusion(p, VectorXd::Zero(d))) < 1e-12);
    }
  }
  for (int d = 5; d <= 7; ++d) {
    const int g = d == 7 ? 3 : 4;
    for (unsigned seed = 0; seed < 10; ++seed) {
      std::mt19937_64 rng(32000u + 100u * d + seed);
      const int n = 30 + static_cast<int>((seed * 71) % 270);
      const PointMatrix p = face_rich_points(rng, n, d, g, 0.15 + 0.05 * (seed % 5));
      INFO("grid cells, d = " << d << ", seed = " << seed << ", n = " << n);
      const double one = pcrl::hypervolume(p, VectorXd::Zero(d), 1);
      CHECK(rel(one, hv_grid_cells(p, g)) < 1e-12);
      CHECK(pcrl::hypervolume(p, VectorXd::Zero(d), 2) == one);
    }
  }
}

TEST_CASE("hypervolume: over a thousand 5-D points (the candidate-list path) agree with grid-cell counting",
          "[hypervolume]") {
  // Above 1000 points after the input filter, hv_top() keeps each run of terms' candidates in
  // a list updated term by term (and compacted) instead of walking every point above; the
  // points of {1..8}^5 / 8 whose coordinates sum to 22 / 8 are mutually non-dominated, so a
  // random 1100 to 1500 of them keep the set that large. One and two threads (runs of
  // different lengths) must agree bit for bit.
  const int g = 8;
  const int d = 5;
  std::vector<std::vector<int>> layer;
  std::vector<int> v(d, 1);
  for (int code = 0; code < 32768; ++code) {
    int rest = code, sum = 0;
    for (int c = 0; c < d; ++c) {
      v[static_cast<std::size_t>(c)] = rest % g + 1;
      sum += v[static_cast<std::size_t>(c)];
      rest /= g;
    }
    if (sum == 22) layer.push_back(v);
  }
  REQUIRE(layer.size() > 1500);
  for (unsigned seed = 0; seed < 3; ++seed) {
    std::mt19937_64 rng(33000u + seed);
    std::shuffle(layer.begin(), layer.end(), rng);
    const int n = 1100 + 200 * static_cast<int>(seed);
    PointMatrix p(n, d);
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < d; ++c)
        p(i, c) = static_cast<double>(layer[static_cast<std::size_t>(i)][static_cast<std::size_t>(c)]) / g;
    }
    INFO("seed = " << seed << ", n = " << n);
    const double one = pcrl::hypervolume(p, VectorXd::Zero(d), 1);
    CHECK(rel(one, hv_grid_cells(p, g)) < 1e-12);
    CHECK(pcrl::hypervolume(p, VectorXd::Zero(d), 2) == one);
  }
}

TEST_CASE("hypervolume: a dominated point that the input filter keeps on a tied coordinate sum", "[hypervolume]") {
  // prepare()'s filter visits points sharing the last coordinate by decreasing sum of the
  // others; q = p + one ulp in coordinate 0 has the same rounded sum, so p (the earlier row)
  // is visited first and both are kept, and hv_top()'s alive test only looks at the tie
  // block. The HV must still be that of the set without p.
  const double up = std::nextafter(1.0, 2.0);
  const PointMatrix with_p = rows({{1.0, 1.0, 1.0, 1.0, 0.5},
                                   {up, 1.0, 1.0, 1.0, 0.5},
                                   {0.5, 2.0, 0.7, 1.2, 0.9},
                                   {1.5, 0.6, 1.8, 0.4, 0.3},
                                   {0.9, 0.8, 0.6, 1.9, 0.2}});
  REQUIRE(1.0 + 1.0 + 1.0 + 1.0 == up + 1.0 + 1.0 + 1.0);
  const PointMatrix without_p = with_p.bottomRows(4);
  const VectorXd ref = VectorXd::Zero(5);
  const double expected = hv_inclusion_exclusion(without_p, ref);
  for (int threads : {1, 2}) {
    INFO("threads = " << threads);
    CHECK(rel(pcrl::hypervolume(with_p, ref, threads), expected) < 1e-14);
    CHECK(rel(pcrl::hypervolume(without_p, ref, threads), expected) < 1e-14);
  }
}

TEST_CASE("hypervolume: HV(P) = HV(non_dominated(P)), order and duplicates do not matter", "[hypervolume]") {
  for (int d = 2; d <= 6; ++d) {
    for (unsigned seed = 0; seed < 10; ++seed) {
      std::mt19937_64 rng(77u * d + seed);
      const int n = 20 + static_cast<int>(seed) * 7;
      const PointMatrix p = random_points(rng, n, d, seed % 2 == 1);
      const VectorXd ref = VectorXd::Zero(d);
      const double hv = pcrl::hypervolume(p, ref);
      INFO("d = " << d << ", seed = " << seed);
      // The non-dominated subset.
      const pcrl::IndexVector keep = pcrl::non_dominated(p);
      PointMatrix nd(keep.size(), d);
      for (Eigen::Index r = 0; r < keep.size(); ++r) nd.row(r) = p.row(keep[r]);
      CHECK(rel(pcrl::hypervolume(nd, ref), hv) < 1e-12);
      // A shuffled copy with every row repeated.
      std::vector<Eigen::Index> perm(static_cast<std::size_t>(2 * n));
      for (Eigen::Index i = 0; i < 2 * n; ++i) perm[static_cast<std::size_t>(i)] = i % n;
      std::shuffle(perm.begin(), perm.end(), rng);
      PointMatrix doubled(2 * n, d);
      for (Eigen::Index i = 0; i < 2 * n; ++i) doubled.row(i) = p.row(perm[static_cast<std::size_t>(i)]);
      CHECK(rel(pcrl::hypervolume(doubled, ref), hv) < 1e-12);
    }
  }
}

TEST_CASE("hypervolume: one and several threads agree bit for bit", "[hypervolume]") {
  for (int d = 3; d <= 7; ++d) {
    std::mt19937_64 rng(500u + d);
    const PointMatrix p = simplex_points(rng, 120, d);
    const VectorXd ref = VectorXd::Constant(d, -0.1);
    INFO("d = " << d);
    // hypervolume() splits its top level over threads from d = 5 on (d <= 4 sweeps serially):
    // 120 mutually non-dominated points give every thread work there.
    if (d >= 5) {
      REQUIRE(pcrl::non_dominated(p).size() == p.rows());
      const double one = pcrl::hypervolume(p, ref, 1);
      for (int threads : {2, 3, 4}) {
        INFO("threads = " << threads);
        CHECK(pcrl::hypervolume(p, ref, threads) == one);
      }
    }
    // hv_contributions() splits its points over threads at every d.
    const VectorXd c1 = pcrl::hv_contributions(p.topRows(40), ref, 1);
    const VectorXd c2 = pcrl::hv_contributions(p.topRows(40), ref, 2);
    CHECK((c1.array() == c2.array()).all());
  }
}

TEST_CASE("hv_contributions: HV(P) - HV(P without i), zero for duplicates and dominated", "[hypervolume]") {
  // Hand case: the 2-D staircase; each step owns a unit square.
  const VectorXd c = pcrl::hv_contributions(rows({{1, 3}, {2, 2}, {3, 1}}), VectorXd::Zero(2));
  CHECK(c[0] == 1.0);
  CHECK(c[1] == 1.0);
  CHECK(c[2] == 1.0);
  // A duplicate, a dominated point and one outside the reference box all get zero.
  const VectorXd z = pcrl::hv_contributions(rows({{2, 2}, {2, 2}, {1, 1}, {5, -1}, {3, 1}}), VectorXd::Zero(2));
  CHECK(z[0] == 0.0);
  CHECK(z[1] == 0.0);
  CHECK(z[2] == 0.0);
  CHECK(z[3] == 0.0);
  CHECK(z[4] == 1.0);
  // 1-D: only the strict maximum contributes, by its lead over the runner-up.
  const VectorXd one = pcrl::hv_contributions(rows({{1.0}, {3.0}, {2.5}}), VectorXd::Zero(1));
  CHECK(one[1] == 0.5);
  CHECK(one[0] == 0.0);
  // Random sets against the definition.
  for (int d = 2; d <= 6; ++d) {
    for (unsigned seed = 0; seed < 4; ++seed) {
      std::mt19937_64 rng(31u * d + seed);
      const int n = 12;
      const PointMatrix p = random_points(rng, n, d, seed % 2 == 1);
      const VectorXd ref = VectorXd::Zero(d);
      const double hv = pcrl::hypervolume(p, ref);
      const VectorXd got = pcrl::hv_contributions(p, ref);
      for (int i = 0; i < n; ++i) {
        PointMatrix rest(n - 1, d);
        for (int j = 0, r = 0; j < n; ++j) {
          if (j != i) rest.row(r++) = p.row(j);
        }
        INFO("d = " << d << ", seed = " << seed << ", i = " << i);
        CHECK(got[i] == Approx(hv - pcrl::hypervolume(rest, ref)).margin(1e-12));
      }
    }
  }
}

TEST_CASE("hv_contributions: a contribution that rounding puts below zero is 0 (found by tests/fuzz)",
          "[hypervolume]") {
  // 18 points in 7-D (the fuzzer's input, decoded): the exclusive volume of one row came out as
  // -3.6e-12 against an HV of 16442, a rounding of the box-minus-overlap sum.
  const PointMatrix p = rows(
      {{3.9998779296875, 3.96875, -3.99951171875, -4, -3.9971923828125, -4, -3.9365234375},
       {-4, -4, -4, 3.9998779296875, 3.9998779296875, 3.96875, -4},
       {-4, -3.4998779296875, -4, -3.9365234375, -4, -4, -4},
       {3.9998779296875, 3.9998779296875, -0.03125, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.7498779296875},
       {3.9998779296875, 3.9998779296875, 3.9989013671875, 3.9998779296875, 3.9998779296875, 3.9969482421875,
        3.9998779296875},
       {3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9842529296875,
        3.9998779296875},
       {3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9698486328125, 3.9998779296875,
        3.9998779296875},
       {3.9998779296875, 3.970703125, -0.6251220703125, 3.9998779296875, 3.9998779296875, 3.9998779296875,
        3.9998779296875},
       {3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9989013671875, 3.9998779296875,
        3.9998779296875},
       {3.9969482421875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875,
        3.9998779296875},
       {3.9842529296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875,
        3.9698486328125},
       {3.9998779296875, 3.9998779296875, 3.9998779296875, 3.970703125, 3.9998779296875, 3.9998779296875,
        3.9998779296875},
       {3.9998779296875, 3.9989013671875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875,
        3.9998779296875},
       {3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875,
        -0.0001220703125},
       {3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9998779296875, -3.6876220703125,
        3.9998779296875},
       {3.9998779296875, 3.9998779296875, 3.9771728515625, -1.182373046875, -3.1640625, -3.1578369140625,
        -2.0006103515625},
       {3.9989013671875, 3.9998779296875, 3.9998779296875, 3.9969482421875, 3.9998779296875, 3.9998779296875,
        3.9998779296875},
       {3.9998779296875, 3.9998779296875, 3.9998779296875, 3.9842529296875, 3.9998779296875, 3.9998779296875,
        3.9998779296875}});
  VectorXd ref(7);
  ref << -3.0517578125e-05, -3.0517578125e-05, -0.007537841796875, -3.0517578125e-05, -3.0517578125e-05,
      -3.0517578125e-05, -0.00732421875;
  for (int threads : {1, 2}) {
    const double hv = pcrl::hypervolume(p, ref, threads);
    const VectorXd c = pcrl::hv_contributions(p, ref, threads);
    for (Eigen::Index i = 0; i < c.size(); ++i) {
      INFO("threads = " << threads << ", row " << i);
      CHECK(c[i] >= 0.0);
      CHECK(c[i] <= hv);
    }
  }
}

TEST_CASE("hypervolume: bad input throws std::invalid_argument", "[hypervolume]") {
  const PointMatrix good = rows({{1, 2}, {2, 1}});
  PointMatrix nan = good;
  nan(1, 0) = std::numeric_limits<double>::quiet_NaN();
  PointMatrix inf = good;
  inf(0, 1) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(pcrl::hypervolume(nan, VectorXd::Zero(2)), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::hypervolume(inf, VectorXd::Zero(2)), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::hypervolume(good, VectorXd::Constant(2, std::nan(""))), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::hypervolume(good, VectorXd::Zero(3)), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::hypervolume(PointMatrix(2, 0), VectorXd::Zero(0)), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::hypervolume(good, VectorXd::Zero(2), -1), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::hv_contributions(nan, VectorXd::Zero(2)), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::hv_contributions(good, VectorXd::Zero(1)), std::invalid_argument);
  VectorXd wrong(3);
  CHECK_THROWS_AS(pcrl::hv_contributions(good, VectorXd::Zero(2), wrong), std::invalid_argument);
  // The message names the argument.
  CHECK_THROWS_WITH(pcrl::hypervolume(good, VectorXd::Zero(3)), Catch::Contains("ref"));
  CHECK_THROWS_WITH(pcrl::hypervolume(nan, VectorXd::Zero(2)), Catch::Contains("points"));
}

TEST_CASE("hypervolume: the finiteness check inside the preparation pass", "[hypervolume]") {
  // Every d: a non-finite entry is reported by position even in a row outside the reference
  // box (which the preparation drops), and before a bad ref, as the separate check did.
  std::mt19937_64 rng(7);
  for (int d = 1; d <= 6; ++d) {
    INFO("d = " << d);
    PointMatrix p = random_points(rng, 30, d, false);
    p.row(29).setConstant(-1.0);
    p(29, d - 1) = std::numeric_limits<double>::quiet_NaN();
    const std::string at = "[29, " + std::to_string(d - 1) + "]";
    CHECK_THROWS_WITH(pcrl::hypervolume(p, VectorXd::Zero(d)), Catch::Contains("points") && Catch::Contains(at));
    CHECK_THROWS_WITH(pcrl::hypervolume(p, VectorXd::Constant(d, std::nan(""))), Catch::Contains("points"));
    p(29, d - 1) = -std::numeric_limits<double>::infinity();
    CHECK_THROWS_WITH(pcrl::hypervolume(p, VectorXd::Zero(d)), Catch::Contains("points"));
    p(29, d - 1) = -1.0;
    CHECK_THROWS_WITH(pcrl::hypervolume(p, VectorXd::Constant(d, std::nan(""))), Catch::Contains("ref"));
    CHECK(pcrl::hypervolume(p, VectorXd::Zero(d)) > 0.0);
  }
  // Finite entries whose difference with ref overflows are valid input (the box is infinite).
  const double big = std::numeric_limits<double>::max();
  const VectorXd low = (VectorXd(2) << -big, 0.0).finished();
  CHECK(std::isinf(pcrl::hypervolume(rows({{big, 1.0}}), low)));
}

TEST_CASE("a volume beyond double's range is +inf, never NaN (found by tests/fuzz)", "[hv][errors]") {
  // Points at the origin, ref at -5.6e102 in 3-D: one box is DBL_MAX, two overlapping ones made
  // the sweep subtract overflowed terms (NaN); 10 % further the single box overflows too.
  const double inf = std::numeric_limits<double>::infinity();
  PointMatrix huge = PointMatrix::Zero(2, 3);
  PointMatrix one = PointMatrix::Zero(1, 3);
  const Eigen::Vector3d far_ref = Eigen::Vector3d::Constant(-5.64380309e102);
  for (int threads : {1, 2}) {
    CHECK(pcrl::hypervolume(huge, far_ref, threads) == inf);
    CHECK(pcrl::hypervolume(one, 1.1 * far_ref, threads) == inf);
    const VectorXd c = pcrl::hv_contributions(one, 1.1 * far_ref, threads);
    CHECK(c[0] == inf);
    const VectorXd c2 = pcrl::hv_contributions(huge, far_ref, threads);
    CHECK_FALSE(c2.array().isNaN().any());
  }
  // 5-D (the threaded top level) too.
  PointMatrix five = PointMatrix::Zero(3, 5);
  five(1, 0) = 1.0;
  for (int threads : {1, 2}) CHECK(pcrl::hypervolume(five, VectorXd::Constant(5, -1e62), threads) == inf);
  // Inside the range the volume is finite.
  CHECK(pcrl::hypervolume(one, Eigen::Vector3d::Constant(-5.0e102), 1) == Approx(1.25e308));
  CHECK(pcrl::hypervolume(huge, Eigen::Vector3d::Constant(-4.0e102), 1) == Approx(6.4e307));
}
