// Non-dominated filtering and the overall non-dominated ratio (ONR) of pcrl.
#include "pcrl/pareto.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "pcrl/check.hpp"
#include "pcrl/parallel.hpp"

namespace pcrl {
namespace detail {

void check_finite_points(PointsRef points, const char* name) {
  // One pass over the entries; report the first bad one by position.
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    for (Eigen::Index c = 0; c < points.cols(); ++c) {
      PCRL_CHECK(std::isfinite(points(i, c)), name, ": expected finite values, got ", points(i, c), " at [", i, ", ", c,
                 "]");
    }
  }
}

namespace {

// True when row a of `x` is >= row b in every column (weak dominance, maximized).
inline bool weakly_dominates(const double* a, const double* b, Eigen::Index d) {
  for (Eigen::Index c = 0; c < d; ++c) {
    if (a[c] < b[c]) return false;
  }
  return true;
}

// True when a >= b in every column and a != b (strict Pareto dominance, maximized).
inline bool dominates(const double* a, const double* b, Eigen::Index d) {
  bool better = false;
  for (Eigen::Index c = 0; c < d; ++c) {
    if (a[c] < b[c]) return false;
    better = better || a[c] > b[c];
  }
  return better;
}

// Orders row indices lexicographically descending, ties by ascending index. A row that
// weakly dominates another and differs from it always comes first.
template <typename Index>
void sort_lex_descending(const double* x, Eigen::Index d, Index* first, Index* last) {
  std::sort(first, last, [x, d](Index a, Index b) {
    const double* pa = x + a * d;
    const double* pb = x + b * d;
    for (Eigen::Index c = 0; c < d; ++c) {
      if (pa[c] != pb[c]) return pa[c] > pb[c];
    }
    return a < b;
  });
}

}  // namespace
}  // namespace detail

Eigen::Index non_dominated(PointsRef points, Eigen::Ref<IndexVector> out) {
  const Eigen::Index n = points.rows();
  const Eigen::Index d = points.cols();
  PCRL_CHECK(out.size() == n, "out: expected ", n, " entries, got ", out.size());
  detail::check_finite_points(points, "points");
  if (n == 0) return 0;
  // Copying into a dense row-major buffer is avoided: a Ref of a row-major matrix with unit
  // inner stride is addressed through its outer stride.
  const Eigen::Index stride = points.outerStride();
  const double* x = points.data();
  // Sort so that every dominator of a row precedes it; identical rows keep index order.
  std::int64_t* idx = out.data();
  std::iota(idx, idx + n, std::int64_t{0});
  std::sort(idx, idx + n, [x, d, stride](std::int64_t a, std::int64_t b) {
    const double* pa = x + a * stride;
    const double* pb = x + b * stride;
    for (Eigen::Index c = 0; c < d; ++c) {
      if (pa[c] != pb[c]) return pa[c] > pb[c];
    }
    return a < b;
  });
  // One pass: a row is dropped when an earlier kept row weakly dominates it (this also drops
  // later copies of a kept row). Kept rows are compacted into the prefix of `out`.
  Eigen::Index kept = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    const std::int64_t i = idx[r];
    const double* p = x + i * stride;
    bool dominated = false;
    for (Eigen::Index k = 0; k < kept && !dominated; ++k) {
      dominated = detail::weakly_dominates(x + idx[k] * stride, p, d);
    }
    if (!dominated) idx[kept++] = i;
  }
  // Report the kept indices in ascending order.
  std::sort(idx, idx + kept);
  return kept;
}

IndexVector non_dominated(PointsRef points) {
  IndexVector buffer(points.rows());
  const Eigen::Index k = non_dominated(points, buffer);
  return buffer.head(k);
}

void onr(const std::vector<PointsRef>& fronts, Eigen::Ref<Eigen::VectorXd> out) {
  const Eigen::Index m = static_cast<Eigen::Index>(fronts.size());
  PCRL_CHECK(out.size() == m, "out: expected ", m, " entries, got ", out.size());
  if (m == 0) return;
  // All fronts share one dimension d >= 1 and hold finite values.
  const Eigen::Index d = fronts[0].cols();
  PCRL_CHECK(d >= 1, "fronts[0]: expected at least one objective (column), got ", d);
  Eigen::Index total = 0;
  for (Eigen::Index j = 0; j < m; ++j) {
    PCRL_CHECK(fronts[j].cols() == d, "fronts[", j, "]: expected ", d, " columns, got ", fronts[j].cols());
    const std::string name = "fronts[" + std::to_string(j) + "]";
    detail::check_finite_points(fronts[j], name.c_str());
    total += fronts[j].rows();
  }
  // Pool every point (dense, row-major) and remember which method it came from.
  PointMatrix pool(total, d);
  std::vector<Eigen::Index> owner(static_cast<std::size_t>(total));
  Eigen::Index row = 0;
  for (Eigen::Index j = 0; j < m; ++j) {
    for (Eigen::Index i = 0; i < fronts[j].rows(); ++i, ++row) {
      pool.row(row) = fronts[j].row(i);
      owner[static_cast<std::size_t>(row)] = j;
    }
  }
  // After a lexicographic descending sort every strict dominator of a point precedes it, so
  // each point is checked against the points before it (copied contiguously in that order).
  // The checks are independent, run in parallel, and give the same flags for any thread count.
  std::vector<Eigen::Index> order(static_cast<std::size_t>(total));
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  detail::sort_lex_descending(pool.data(), d, order.data(), order.data() + total);
  std::vector<double> sorted(static_cast<std::size_t>(total * d));
  for (Eigen::Index r = 0; r < total; ++r) {
    std::copy(pool.data() + order[static_cast<std::size_t>(r)] * d,
              pool.data() + order[static_cast<std::size_t>(r)] * d + d, sorted.data() + r * d);
  }
  std::vector<char> dominated(static_cast<std::size_t>(total), 0);
  detail::parallel_for(0, total, 64, [&](std::int64_t begin, std::int64_t end, int) {
    for (Eigen::Index r = begin; r < end; ++r) {
      const double* p = sorted.data() + r * d;
      bool found = false;
      Eigen::Index k = 0;
      // Groups of four without early exit inside a group: straight code.
      for (; k + 4 <= r && !found; k += 4) {
        bool any = false;
        for (int g = 0; g < 4; ++g) {
          const double* q = sorted.data() + (k + g) * d;
          bool ge = true;
          bool gt = false;
          for (Eigen::Index c = 0; c < d; ++c) {
            ge &= q[c] >= p[c];
            gt |= q[c] > p[c];
          }
          any |= ge && gt;
        }
        found = any;
      }
      for (; k < r && !found; ++k) found = detail::dominates(sorted.data() + k * d, p, d);
      dominated[static_cast<std::size_t>(r)] = found ? 1 : 0;
    }
  });
  std::vector<Eigen::Index> count(static_cast<std::size_t>(m), 0);
  for (Eigen::Index r = 0; r < total; ++r) {
    if (!dominated[static_cast<std::size_t>(r)]) {
      ++count[static_cast<std::size_t>(owner[static_cast<std::size_t>(order[static_cast<std::size_t>(r)])])];
    }
  }
  // Each method's ratio; 0 / 0 is NaN for an empty front.
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::Index n = fronts[j].rows();
    out[j] = n == 0 ? std::numeric_limits<double>::quiet_NaN()
                    : static_cast<double>(count[static_cast<std::size_t>(j)]) / static_cast<double>(n);
  }
}

Eigen::VectorXd onr(const std::vector<PointsRef>& fronts) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(fronts.size()));
  onr(fronts, out);
  return out;
}

}  // namespace pcrl
