// Exact hypervolume of pcrl: the WFG recursion with exact 2-D and 3-D sweeps as base cases.
//
// Internal orientation, set once in prepare(): a point p becomes x = p - ref and is kept only
// when x > 0 in every coordinate, so every box is [0, x] and the HV is the volume of a union
// of boxes anchored at the origin. Everything below works in that orientation.
//
// The recursion (the "slicing by the last coordinate" form of WFG): for a set sorted by its
// last coordinate ascending, HV_k(S) = sum_i x_i[k-1] * ExclHV_{k-1}(x_i, {x_j : j > i}),
// where the exclusive HV of x against T is vol(x) - HV(limit(T, x)), limit taking the
// componentwise minimum with x and then dropping dominated points.
#include "pcrl/hypervolume.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include <omp.h>

#include "pcrl/check.hpp"

namespace pcrl {
namespace detail {
namespace {

// Scratch buffers of one thread, one set per dimension k so the recursion never allocates.
struct HvWorkspace {
  HvWorkspace(Eigen::Index n, int d)
      : raw(static_cast<std::size_t>(d + 1)),
        sorted(static_cast<std::size_t>(d + 1)),
        order(static_cast<std::size_t>(n)),
        stair_x(static_cast<std::size_t>(n) + 1),
        stair_y(static_cast<std::size_t>(n) + 1) {
    for (int k = 1; k <= d; ++k) {
      raw[static_cast<std::size_t>(k)].resize(static_cast<std::size_t>(n * k));
      sorted[static_cast<std::size_t>(k)].resize(static_cast<std::size_t>(n * k));
    }
  }
  std::vector<std::vector<double>> raw;     // limit sets of dimension k, unsorted
  std::vector<std::vector<double>> sorted;  // the same, sorted and filtered
  std::vector<int> order;                   // sort permutation
  std::vector<double> stair_x, stair_y;     // the 2-D staircase of the 3-D sweep
};

// Product of the first k coordinates: the volume of the box [0, x].
inline double box_volume(const double* x, int k) {
  double v = x[0];
  for (int c = 1; c < k; ++c) v *= x[c];
  return v;
}

// HV of m points in 2-D sorted by y ascending: sweep down in y keeping the widest x so far.
double hv2(const double* x, int m) {
  double volume = 0.0;
  double widest = 0.0;
  for (int i = m - 1; i >= 0; --i) {
    const double xi = x[2 * i];
    if (xi > widest) {
      volume += (xi - widest) * x[2 * i + 1];
      widest = xi;
    }
  }
  return volume;
}

// HV of m points in 3-D sorted by z ascending: sweep down in z, inserting each point into a
// 2-D staircase (x ascending, y descending) whose area is updated by the exact gain.
double hv3(const double* x, int m, HvWorkspace& ws) {
  double* sx = ws.stair_x.data();
  double* sy = ws.stair_y.data();
  int s = 0;
  double area = 0.0;
  double volume = 0.0;
  for (int i = m - 1; i >= 0; --i) {
    const double px = x[3 * i];
    const double py = x[3 * i + 1];
    // First staircase point with x >= px; if it also has y >= py, the new point adds nothing.
    const int pos = static_cast<int>(std::lower_bound(sx, sx + s, px) - sx);
    if (!(pos < s && sy[pos] >= py)) {
      // The points in [lo, hi) are weakly dominated by the new one and leave the staircase.
      int hi = pos;
      if (hi < s && sx[hi] == px) ++hi;
      int lo = pos;
      while (lo > 0 && sy[lo - 1] <= py) --lo;
      // Gain: the part of [0, px] x [0, py] above the old staircase height.
      const double y_right = hi < s ? sy[hi] : 0.0;
      double x_prev = lo > 0 ? sx[lo - 1] : 0.0;
      double gain = 0.0;
      for (int r = lo; r < hi; ++r) {
        gain += (sx[r] - x_prev) * (py - sy[r]);
        x_prev = sx[r];
      }
      gain += (px - x_prev) * (py - y_right);
      area += gain;
      // Replace [lo, hi) by the new point.
      if (hi == lo) {
        std::copy_backward(sx + lo, sx + s, sx + s + 1);
        std::copy_backward(sy + lo, sy + s, sy + s + 1);
      } else if (hi - lo > 1) {
        std::copy(sx + hi, sx + s, sx + lo + 1);
        std::copy(sy + hi, sy + s, sy + lo + 1);
      }
      sx[lo] = px;
      sy[lo] = py;
      s += 1 - (hi - lo);
    }
    // The slab between this point's z and the next lower one has the current area.
    const double z_low = i > 0 ? x[3 * (i - 1) + 2] : 0.0;
    volume += area * (x[3 * i + 2] - z_low);
  }
  return volume;
}

double hv_sorted(const double* x, int m, int k, HvWorkspace& ws);

// Sorts the m k-dimensional points in ws.raw[k] by their last coordinate ascending and drops
// points weakly dominated by a later one. The result is written at the end of ws.sorted[k];
// returns its first point and sets m to the number kept.
const double* sort_and_filter(int& m, int k, HvWorkspace& ws) {
  const double* raw = ws.raw[static_cast<std::size_t>(k)].data();
  double* out = ws.sorted[static_cast<std::size_t>(k)].data();
  int* order = ws.order.data();
  std::iota(order, order + m, 0);
  const int last = k - 1;
  std::sort(order, order + m,
            [raw, k, last](int a, int b) { return raw[a * k + last] < raw[b * k + last]; });
  // Scan from the largest last coordinate; kept points are written backwards from the end.
  double* kept_begin = out + m * k;
  for (int r = m - 1; r >= 0; --r) {
    const double* p = raw + order[r] * k;
    bool dominated = false;
    // Kept points have a last coordinate >= p's, so only the first k - 1 are compared.
    for (const double* q = kept_begin; q < out + m * k && !dominated; q += k) {
      bool all = true;
      for (int c = 0; c < last && all; ++c) all = q[c] >= p[c];
      dominated = all;
    }
    if (!dominated) {
      kept_begin -= k;
      std::copy(p, p + k, kept_begin);
    }
  }
  m = static_cast<int>((out + m * k - kept_begin) / k);
  return kept_begin;
}

// Exclusive HV of the first k coordinates of p against the t points of `others` (stored with
// stride `stride`, using their first k coordinates).
double exclusive(const double* p, const double* others, int t, int stride, int k,
                 HvWorkspace& ws) {
  const double volume = box_volume(p, k);
  if (t == 0) return volume;
  // Limit every other point to p's box; one that covers p leaves nothing exclusive.
  double* raw = ws.raw[static_cast<std::size_t>(k)].data();
  for (int j = 0; j < t; ++j) {
    const double* q = others + j * stride;
    double* l = raw + j * k;
    bool covers = true;
    for (int c = 0; c < k; ++c) {
      covers = covers && q[c] >= p[c];
      l[c] = std::min(q[c], p[c]);
    }
    if (covers) return 0.0;
  }
  int m = t;
  const double* limited = sort_and_filter(m, k, ws);
  return volume - hv_sorted(limited, m, k, ws);
}

// HV of m k-dimensional points sorted by their last coordinate ascending.
double hv_sorted(const double* x, int m, int k, HvWorkspace& ws) {
  if (m == 0) return 0.0;
  if (m == 1) return box_volume(x, k);
  if (k == 2) return hv2(x, m);
  if (k == 3) return hv3(x, m, ws);
  // Slice by the last coordinate; sum in descending index order.
  double volume = 0.0;
  for (int i = m - 1; i >= 0; --i) {
    const double* p = x + i * k;
    volume += p[k - 1] * exclusive(p, p + k, m - 1 - i, k, k - 1, ws);
  }
  return volume;
}

// Converts to the internal orientation: rows that strictly dominate ref, shifted by ref,
// sorted by the last coordinate ascending, weakly dominated rows dropped. Returns the
// dense row-major result.
std::vector<double> prepare(PointsRef points, const Eigen::Ref<const Eigen::VectorXd>& ref,
                            int& m) {
  const Eigen::Index n = points.rows();
  const int d = static_cast<int>(points.cols());
  HvWorkspace ws(n, d);
  double* raw = ws.raw[static_cast<std::size_t>(d)].data();
  m = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    bool inside = true;
    for (int c = 0; c < d; ++c) {
      const double v = points(i, c) - ref[c];
      raw[m * d + c] = v;
      inside = inside && v > 0.0;
    }
    if (inside) ++m;
  }
  // Sort and filter with the same routine the recursion uses.
  const double* kept = sort_and_filter(m, d, ws);
  return std::vector<double>(kept, kept + m * d);
}

// Validates the arguments shared by hypervolume() and hv_contributions().
void check_hv_arguments(PointsRef points, const Eigen::Ref<const Eigen::VectorXd>& ref,
                        int threads) {
  PCRL_CHECK(points.cols() >= 1, "points: expected at least one objective (column), got ",
             points.cols());
  PCRL_CHECK(ref.size() == points.cols(), "ref: expected ", points.cols(),
             " entries (one per column of points), got ", ref.size());
  PCRL_CHECK(threads >= 0, "threads: expected a positive count (or 0 for the default), got ",
             threads);
  check_finite_points(points, "points");
  for (Eigen::Index c = 0; c < ref.size(); ++c) {
    PCRL_CHECK(std::isfinite(ref[c]), "ref: expected finite values, got ", ref[c], " at [", c,
               "]");
  }
}

int resolve_threads(int threads) { return threads > 0 ? threads : omp_get_max_threads(); }

}  // namespace
}  // namespace detail

double hypervolume(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref, int threads) {
  detail::check_hv_arguments(points, ref, threads);
  const int d = static_cast<int>(points.cols());
  int m = 0;
  const std::vector<double> x = detail::prepare(points, ref, m);
  if (m == 0) return 0.0;
  // One objective: the longest segment.
  if (d == 1) return x[static_cast<std::size_t>(m - 1)];
  // Low dimensions and tiny sets need no parallel split.
  if (d <= 3 || m <= 2) {
    detail::HvWorkspace ws(m, d);
    return detail::hv_sorted(x.data(), m, d, ws);
  }
  // Top level: the m slice terms are independent; compute them in parallel, sum in order.
  std::vector<double> terms(static_cast<std::size_t>(m));
  const int nthreads = std::min(detail::resolve_threads(threads), m);
#pragma omp parallel num_threads(nthreads)
  {
    detail::HvWorkspace ws(m, d);
#pragma omp for schedule(dynamic, 1)
    for (int i = 0; i < m; ++i) {
      const double* p = x.data() + static_cast<std::size_t>(i) * d;
      terms[static_cast<std::size_t>(i)] =
          p[d - 1] * detail::exclusive(p, p + d, m - 1 - i, d, d - 1, ws);
    }
  }
  double volume = 0.0;
  for (int i = m - 1; i >= 0; --i) volume += terms[static_cast<std::size_t>(i)];
  return volume;
}

void hv_contributions(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref,
                      Eigen::Ref<Eigen::VectorXd> out, int threads) {
  detail::check_hv_arguments(points, ref, threads);
  const Eigen::Index n = points.rows();
  PCRL_CHECK(out.size() == n, "out: expected ", n, " entries, got ", out.size());
  const int d = static_cast<int>(points.cols());
  if (n == 0) return;
  // Shift every row by ref; rows outside the reference box contribute nothing and are not
  // part of the set the others are compared with.
  PointMatrix x = points.rowwise() - ref.transpose();
  std::vector<int> inside;
  for (Eigen::Index i = 0; i < n; ++i) {
    if ((x.row(i).array() > 0.0).all()) inside.push_back(static_cast<int>(i));
  }
  const int m = static_cast<int>(inside.size());
  PointMatrix in(m, d);
  for (int r = 0; r < m; ++r) in.row(r) = x.row(inside[static_cast<std::size_t>(r)]);
  out.setZero();
  if (m == 0) return;
  // Each contribution is the exclusive HV of one row against all other rows; rows are
  // independent, so they split across threads.
  const int nthreads = std::min(detail::resolve_threads(threads), m);
#pragma omp parallel num_threads(nthreads)
  {
    detail::HvWorkspace ws(m, d);
    std::vector<double> others(static_cast<std::size_t>(m) * d);
#pragma omp for schedule(dynamic, 1)
    for (int r = 0; r < m; ++r) {
      // Pack the other rows densely, then take the exclusive HV in all d coordinates.
      int t = 0;
      for (int j = 0; j < m; ++j) {
        if (j == r) continue;
        std::copy(in.row(j).data(), in.row(j).data() + d, others.data() + t * d);
        ++t;
      }
      double value = 0.0;
      if (d == 1) {
        double best_other = 0.0;
        for (int j = 0; j < t; ++j) best_other = std::max(best_other, others[j]);
        value = std::max(0.0, in(r, 0) - best_other);
      } else {
        value = detail::exclusive(in.row(r).data(), others.data(), t, d, d, ws);
      }
      out[inside[static_cast<std::size_t>(r)]] = value;
    }
  }
}

Eigen::VectorXd hv_contributions(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref,
                                 int threads) {
  Eigen::VectorXd out(points.rows());
  hv_contributions(points, ref, out, threads);
  return out;
}

}  // namespace pcrl
