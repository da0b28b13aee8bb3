// Exact hypervolume of pcrl: the WFG recursion with exact 2-D, 3-D and 4-D sweeps as base
// cases.
//
// Internal orientation, set once in prepare(): a point p becomes x = p - ref and is kept only
// when x > 0 in every coordinate, so every box is [0, x] and the HV is the volume of a union
// of boxes anchored at the origin. Everything below works in that orientation.
//
// The recursion (the "slicing by the last coordinate" form of WFG): for a set sorted by its
// last coordinate ascending, HV_k(S) = sum_i x_i[k-1] * ExclHV_{k-1}(x_i, {x_j : j > i}),
// where the exclusive HV of x against T is vol(x) - HV(limit(T, x)), limit taking the
// componentwise minimum with x and then dropping dominated points.
//
// Most points of a limit set are covered by a face of its box: a limited point equal to x in
// every coordinate but c covers every limited point whose coordinate c is at or below its own
// (they all lie under x elsewhere). The 4-D and 5-D limit sets of the top level (d = 5 and 6)
// and the larger 5-D ones further down drop those points first, in one or two linear passes
// (gather_limit_set(), drop_face_covered()), before the quadratic dominance filter: at d = 5,
// n = 2000 that takes a set from 570 points to about 100, of which about 30 are
// non-dominated.
#include "pcrl/hypervolume.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>
#include <utility>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "pcrl/check.hpp"
#include "pcrl/parallel.hpp"

// The 4-D sweeps start on a 64-byte boundary: their timing at d = 4, n = 200 moved by 15 %
// with where unrelated code placed them (loop alignment), with the same instructions.
#if defined(__GNUC__)
#define PCRL_HV_ALIGNED __attribute__((aligned(64)))
#else
#define PCRL_HV_ALIGNED
#endif

namespace pcrl {
namespace detail {
namespace {

// One scratch buffer of a workspace: a view into the workspace's single allocation (null
// when the call cannot touch it).
struct Slot {
  double* ptr = nullptr;
  double* data() const { return ptr; }
};

// Scratch buffers of one thread, one set per dimension k so the recursion never allocates.
// All of them live in one uninitialized allocation: every buffer of the recursion is written
// before it is read, so zero-filling is wasted work, and at d = 4, n = 200 a dozen separate
// allocations were a measurable part of a call. Only the buffers a d-dimensional call can
// touch get space: the sorted (filtered) sets from k = 4 on and the 5-D filter's columns when
// d >= 5, the slicing sets from k = 5 on, and the limit sets of dimension 0 (sort scratch),
// 3 (the 4-D sweeps' scratch), 4 and up, and d (the prepared input).
struct HvWorkspace {
  HvWorkspace(Eigen::Index n, int d) : slots(4 * static_cast<std::size_t>(d + 1)), keys(static_cast<std::size_t>(n)) {
    const std::size_t ks_count = static_cast<std::size_t>(d + 1);
    raw = slots.data();
    sorted = raw + ks_count;
    set_lo = sorted + ks_count;
    set_hi = set_lo + ks_count;
    const std::size_t rows = static_cast<std::size_t>(n) + 1;
    // Two passes over the same plan: the first only counts, the second places.
    auto layout = [&](double* base) {
      std::size_t total = 0;
      auto take = [&](Slot& slot, std::size_t count) {
        if (base != nullptr) slot.ptr = base + total;
        total += count;
      };
      take(stair_x, rows);
      take(stair_y, rows);
      if (d >= 4) {
        take(set_a, 3 * rows);
        take(set_b, 3 * rows);
        take(set_c, 3 * rows);
      }
      if (d >= 5) take(columns, rows * 4);
      for (int k = 0; k <= d; ++k) {
        const std::size_t kd = static_cast<std::size_t>(std::max(k, 1));
        const std::size_t ks = static_cast<std::size_t>(k);
        // raw[3] also serves the 4-D sweeps as scratch of three doubles per row.
        if (k == 0) {
          take(raw[ks], rows * static_cast<std::size_t>(std::max(d, 1)));
        } else if (k == d || k >= 3) {
          take(raw[ks], rows * std::max<std::size_t>(kd, 3));
        }
        if (k >= 4 && d >= 5) take(sorted[ks], rows * kd);
        if (k >= 5) {
          take(set_lo[ks], rows * kd);
          take(set_hi[ks], rows * kd);
        }
      }
      return total;
    };
    arena.reset(new double[layout(nullptr)]);
    layout(arena.get());
  }
  std::unique_ptr<double[]> arena;  // the memory of every buffer below
  std::vector<Slot> slots;          // raw, sorted, set_lo and set_hi, d + 1 each
  Slot* raw = nullptr;              // limit sets of dimension k (raw[0]: sort scratch)
  Slot* sorted = nullptr;           // the same, sorted and filtered
  Slot* set_lo = nullptr;           // the sets of hv_slices, per dimension
  Slot* set_hi = nullptr;
  std::vector<std::pair<double, int>> keys;  // (sort key, row) pairs
  Slot stair_x, stair_y;                     // a 2-D staircase
  Slot set_a, set_b, set_c;                  // the 4-D sweep's two copies of its set, scratch
  Slot columns;                              // the 5-D filter's kept points, by column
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

// Inserts (px, py) into a 2-D staircase of s points (x ascending, y descending, mutually
// non-dominated) and returns the area the union of boxes [0, q] gains. Sets *covered (when
// given) if a point of the staircase already covers the new one.
inline double stair_insert(double* sx, double* sy, int& s, double px, double py, bool* covered = nullptr) {
  // First point with x >= px; if it also has y >= py, the new point adds nothing. Small
  // staircases (the common case) are searched by a branch-free count.
  int pos = 0;
  if (s <= 32) {
    for (int r = 0; r < s; ++r) pos += sx[r] < px;
  } else {
    pos = static_cast<int>(std::lower_bound(sx, sx + s, px) - sx);
  }
  if (pos < s && sy[pos] >= py) {
    if (covered != nullptr) *covered = true;
    return 0.0;
  }
  // The points in [lo, hi) are weakly dominated by the new one and leave the staircase
  // (y descends along the staircase, so those with y <= py before pos are a suffix).
  int hi = pos;
  if (hi < s && sx[hi] == px) ++hi;
  int lo = pos;
  if (pos <= 32) {
    for (int r = 0; r < pos; ++r) lo -= sy[r] <= py;
  } else {
    while (lo > 0 && sy[lo - 1] <= py) --lo;
  }
  // Gain: the part of [0, px] x [0, py] above the old staircase height.
  const double y_right = hi < s ? sy[hi] : 0.0;
  double x_prev = lo > 0 ? sx[lo - 1] : 0.0;
  double gain = 0.0;
  for (int r = lo; r < hi; ++r) {
    gain += (sx[r] - x_prev) * (py - sy[r]);
    x_prev = sx[r];
  }
  gain += (px - x_prev) * (py - y_right);
  // Replace [lo, hi) by the new point; one loop moves both arrays (the staircases are
  // short, a library call per array costs more than the move).
  if (hi == lo) {
    for (int r = s; r > lo; --r) {
      sx[r] = sx[r - 1];
      sy[r] = sy[r - 1];
    }
  } else if (hi - lo > 1) {
    const int shift = hi - lo - 1;
    for (int r = hi; r < s; ++r) {
      sx[r - shift] = sx[r];
      sy[r - shift] = sy[r];
    }
  }
  sx[lo] = px;
  sy[lo] = py;
  s += 1 - (hi - lo);
  return gain;
}

// HV of m points in 3-D sorted by z ascending: sweep down in z, inserting each point into a
// 2-D staircase whose area is updated by the exact gain.
double hv3(const double* x, int m, HvWorkspace& ws) {
  double* sx = ws.stair_x.data();
  double* sy = ws.stair_y.data();
  int s = 0;
  double area = 0.0;
  double volume = 0.0;
  for (int i = m - 1; i >= 0; --i) {
    area += stair_insert(sx, sy, s, x[3 * i], x[3 * i + 1]);
    // The slab between this point's z and the next lower one has the current area.
    const double z_low = i > 0 ? x[3 * (i - 1) + 2] : 0.0;
    volume += area * (x[3 * i + 2] - z_low);
  }
  return volume;
}

// Largest set the 4-D sweep hands to hv4_scan() rather than hv4() (measured on the bench
// fronts: the scan is faster on the small limit sets of the 5-D and 6-D recursion).
constexpr int kHv4ScanMax = 64;

// HV of m points in 4-D sorted by the 4th coordinate ascending, for small sets. Sweeping
// down in the 4th coordinate, each point's 3-D exclusive volume against the points above it
// is found by one z-descending walk over the set of those points, with a 2-D staircase
// clipped to the point's box. The set is kept as three contiguous arrays (x, y, z) sorted by
// z descending, so the walk over the points with z >= pz is a plain scan and the walk below
// is a linear pass; the same pass drops the points the new one dominates and the new point
// is inserted in place by one shift of the tail. No sorting, no allocation.
PCRL_HV_ALIGNED double hv4_scan(const double* x, int m, HvWorkspace& ws) {
  const std::size_t cap = static_cast<std::size_t>(m) + 1;
  double* sxs = ws.set_a.data();  // x of the set, then y, then z, each `cap` long
  double* sys = sxs + cap;
  double* szs = sys + cap;
  double* tx = ws.set_b.data();  // the kept points of the lower walk, same layout
  double* ty = tx + cap;
  double* tz = ty + cap;
  int size = 0;
  double* sx = ws.stair_x.data();
  double* sy = ws.stair_y.data();
  double* inner = ws.raw[3].data();
  double volume = 0.0;
  // The top block of points sharing the largest 4th coordinate (in limit sets, often more
  // than half of them) is one slab: that coordinate times the 3-D HV of the block. One
  // z-descending staircase sweep over the block gives that HV and, as it goes, the set:
  // a point the staircase already covers is dominated in 3-D and stays out.
  const double top = x[4 * (m - 1) + 3];
  int t = m - 1;
  while (t > 0 && x[4 * (t - 1) + 3] == top) --t;
  {
    const int nb = m - t;
    std::pair<double, int>* order = ws.keys.data();
    for (int r = 0; r < nb; ++r) order[r] = {-x[4 * (t + r) + 2], t + r};
    if (nb <= 16) {
      // Small blocks: each point's rank is the number of points before it in the order
      // (smaller key, or equal key and smaller index), counted without branches; indices
      // rise, so this is the same order as sorting the pairs.
      double key[16];
      for (int r = 0; r < nb; ++r) key[r] = -x[4 * (t + r) + 2];
      for (int r = 0; r < nb; ++r) {
        int rank = 0;
        for (int j = 0; j < nb; ++j) rank += (key[j] < key[r]) | ((key[j] == key[r]) & (j < r));
        order[rank] = {key[r], t + r};
      }
    } else if (nb <= 32) {
      // Small blocks: a stable insertion sort on the key (indices rise, so this is the same
      // order as sorting the pairs).
      for (int r = 1; r < nb; ++r) {
        const std::pair<double, int> item = order[r];
        int j = r;
        for (; j > 0 && order[j - 1].first > item.first; --j) order[j] = order[j - 1];
        order[j] = item;
      }
    } else {
      std::sort(order, order + nb);
    }
    int s = 0;
    double area = 0.0;
    double block = 0.0;
    for (int r = 0; r < nb; ++r) {
      const double* q = x + 4 * order[r].second;
      bool hidden = false;
      area += stair_insert(sx, sy, s, q[0], q[1], &hidden);
      if (!hidden) {
        sxs[size] = q[0], sys[size] = q[1], szs[size] = q[2];
        ++size;
      }
      const double z_low = r + 1 < nb ? -order[r + 1].first : 0.0;
      block += area * (q[2] - z_low);
    }
    volume += top * block;
  }
  for (int i = t - 1; i >= 0; --i) {
    const double* p = x + 4 * i;
    const double px = p[0], py = p[1], pz = p[2];
    const double full = px * py;
    // Scan of the points with z >= pz (they cover the whole z-range [0, pz]). If one of them
    // covers the new point in x and y, it is weakly dominated in 3-D and adds nothing, now or
    // later. Otherwise their clipped footprints form the starting staircase: a footprint
    // clipped at x = px (or y = py) matters only through the largest such y (or x); the
    // unclipped ones are buffered and inserted after the scan.
    int b = 0;
    bool covered = false;
    double right_y = 0.0;
    double top_x = 0.0;
    int n_inner = 0;
    int n_tied = 0;  // points with z == pz the new one dominates
    for (; b < size && szs[b] >= pz; ++b) {
      const double qx = sxs[b], qy = sys[b];
      const bool gx = qx >= px, gy = qy >= py;
      covered |= gx & gy;
      right_y = std::max(right_y, gx ? qy : 0.0);
      top_x = std::max(top_x, gy ? qx : 0.0);
      inner[2 * n_inner] = qx;
      inner[2 * n_inner + 1] = qy;
      n_inner += !gx & !gy;
      n_tied += szs[b] == pz && qx <= px && qy <= py;
    }
    if (covered) continue;
    // Drop the tied points the new one dominates (ties are common in limit sets).
    if (n_tied > 0) {
      int w = 0;
      for (int r = 0; r < size; ++r) {
        const bool drop = (r < b) & (szs[r] == pz) & (sxs[r] <= px) & (sys[r] <= py);
        sxs[w] = sxs[r], sys[w] = sys[r], szs[w] = szs[r];
        w += !drop;
      }
      b -= n_tied;
      size = w;
    }
    int s = 0;
    double area = 0.0;
    if (n_inner == 0) {
      // Only clipped footprints (the common case): the staircase is (top_x, py) and
      // (px, right_y), each where positive, with the area the two inserts would give.
      sx[0] = top_x, sy[0] = py;
      s = top_x > 0.0;
      sx[s] = px, sy[s] = right_y;
      s += right_y > 0.0;
      area = px * right_y;
      area += top_x * (py - right_y);
    } else {
      for (int r = 0; r < n_inner; ++r) {
        area += stair_insert(sx, sy, s, inner[2 * r], inner[2 * r + 1]);
      }
      if (right_y > 0.0) area += stair_insert(sx, sy, s, px, right_y);
      if (top_x > 0.0) area += stair_insert(sx, sy, s, top_x, py);
    }
    // The lower points, slab by slab, until one covers the box in x and y (no point below it
    // can be dominated by the new one). Points the new one dominates leave; the kept ones go
    // to the t buffers.
    double contribution = 0.0;
    double z_prev = pz;
    bool saturated = false;
    int e = b;
    int kept = 0;
    while (e < size && !saturated) {
      const double qx = sxs[e], qy = sys[e], qz = szs[e];
      ++e;
      contribution += (full - area) * (z_prev - qz);
      z_prev = qz;
      area += stair_insert(sx, sy, s, std::min(qx, px), std::min(qy, py));
      saturated = qx >= px && qy >= py;
      tx[kept] = qx, ty[kept] = qy, tz[kept] = qz;
      kept += !(qx <= px && qy <= py);
    }
    if (!saturated) contribution += (full - area) * z_prev;
    volume += p[3] * contribution;
    // New layout: [0, b), the new point, the kept lower points, then [e, size). The sets
    // are small, so plain loops move the three arrays together (no library calls).
    const int tail = size - e;
    const int dest = b + 1 + kept;
    if (dest > e) {
      for (int r = tail - 1; r >= 0; --r) {
        sxs[dest + r] = sxs[e + r], sys[dest + r] = sys[e + r], szs[dest + r] = szs[e + r];
      }
    } else if (dest < e) {
      for (int r = 0; r < tail; ++r) {
        sxs[dest + r] = sxs[e + r], sys[dest + r] = sys[e + r], szs[dest + r] = szs[e + r];
      }
    }
    sxs[b] = px, sys[b] = py, szs[b] = pz;
    for (int r = 0; r < kept; ++r) {
      sxs[b + 1 + r] = tx[r], sys[b + 1 + r] = ty[r], szs[b + 1 + r] = tz[r];
    }
    size = dest + tail;
  }
  return volume;
}

// HV of m points in 4-D sorted by the 4th coordinate ascending. Sweeping down in the 4th
// coordinate, each point's 3-D exclusive volume against the set of points above it is an
// integral over z of the part of its x-y box not covered by the footprints of the points at
// least that high. The set (3-D non-dominated) is kept twice, as contiguous arrays sorted by
// x ascending and by z descending. The x-ordered copy gives the starting staircase (the
// footprints of the points with z >= pz, clipped to the box) in one x-descending walk with
// no insertions; the z-ordered copy is then walked below pz slab by slab, inserting clipped
// footprints until one covers the box. Points the new one dominates leave both copies and
// the new point is inserted in place by one shift of each tail. No sorting, no allocation.
PCRL_HV_ALIGNED double hv4(const double* x, int m, HvWorkspace& ws) {
  const std::size_t cap = static_cast<std::size_t>(m) + 1;
  double* zx = ws.set_a.data();  // the z-ordered copy: x, then y, then z, each `cap` long
  double* zy = zx + cap;
  double* zz = zy + cap;
  double* xx = ws.set_c.data();  // the x-ordered copy, same layout
  double* xy = xx + cap;
  double* xz = xy + cap;
  double* tx = ws.set_b.data();  // the kept points of the walk below pz
  double* ty = tx + cap;
  double* tz = ty + cap;
  double* steps = ws.raw[3].data();  // the starting staircase, x descending, as (x, y) pairs
  int size = 0;
  double* sx = ws.stair_x.data();
  double* sy = ws.stair_y.data();
  double volume = 0.0;
  // The top block of points sharing the largest 4th coordinate only builds the set; its
  // slab is that coordinate times the 3-D HV of the set, taken once.
  const double top = x[4 * (m - 1) + 3];
  int t = m - 1;
  while (t > 0 && x[4 * (t - 1) + 3] == top) --t;
  auto block_volume = [&]() {
    double* asc = ws.raw[3].data();
    for (int r = 0; r < size; ++r) {
      const int v = size - 1 - r;
      asc[3 * r] = zx[v], asc[3 * r + 1] = zy[v], asc[3 * r + 2] = zz[v];
    }
    return top * hv3(asc, size, ws);
  };
  for (int i = m - 1; i >= 0; --i) {
    if (i == t - 1) volume += block_volume();
    const double* p = x + 4 * i;
    const double px = p[0], py = p[1], pz = p[2];
    const double full = px * py;
    // The points with x >= px and z >= pz: one covering the new point in y makes it weakly
    // dominated in 3-D (it adds nothing, now or later); the others' clipped footprints
    // reduce to the one with the largest y.
    const int right = static_cast<int>(std::lower_bound(xx, xx + size, px) - xx);
    bool covered = false;
    double right_y = 0.0;
    for (int r = right; r < size; ++r) {
      const bool high = xz[r] >= pz;
      if (high && xy[r] >= py) {
        covered = true;
        break;
      }
      right_y = std::max(right_y, high ? xy[r] : 0.0);
    }
    if (covered) continue;
    const int old_size = size;
    // The points with x < px and z >= pz, x descending: a footprint is a step of the
    // staircase when it rises above the steps to its right; one reaching y = py hides
    // everything to its left.
    int n_steps = 0;
    double height = right_y;
    double area = px * right_y;
    if (right_y > 0.0) {
      steps[0] = px, steps[1] = right_y;
      n_steps = 1;
    }
    for (int r = right - 1; r >= 0; --r) {
      if (xz[r] >= pz && xy[r] > height) {
        const double qx = xx[r];
        const double qy = std::min(xy[r], py);
        area += qx * (qy - height);
        height = qy;
        // A step at the same x as the last one replaces it.
        if (n_steps > 0 && steps[2 * n_steps - 2] == qx) --n_steps;
        steps[2 * n_steps] = qx, steps[2 * n_steps + 1] = qy;
        ++n_steps;
        if (qy >= py) break;
      }
    }
    int s = n_steps;
    for (int r = 0; r < s; ++r) {
      sx[r] = steps[2 * (s - 1 - r)];
      sy[r] = steps[2 * (s - 1 - r) + 1];
    }
    // In the z-ordered copy, [0, b) holds the points with z >= pz; those at z == pz that
    // the new one dominates (ties are common in limit sets) leave.
    int b = static_cast<int>(std::partition_point(zz, zz + size, [pz](double z) { return z >= pz; }) - zz);
    int removed = 0;
    {
      int r0 = b;
      while (r0 > 0 && zz[r0 - 1] == pz) --r0;
      int w = r0;
      for (int r = r0; r < b; ++r) {
        if (zx[r] <= px && zy[r] <= py) continue;
        zx[w] = zx[r], zy[w] = zy[r], zz[w] = zz[r];
        ++w;
      }
      removed = b - w;
      if (removed > 0) {
        const int tail = size - b;
        std::memmove(zx + w, zx + b, sizeof(double) * static_cast<std::size_t>(tail));
        std::memmove(zy + w, zy + b, sizeof(double) * static_cast<std::size_t>(tail));
        std::memmove(zz + w, zz + b, sizeof(double) * static_cast<std::size_t>(tail));
        size -= removed;
        b = w;
      }
    }
    const bool sweep = i < t;
    // The lower points, slab by slab, until one covers the box in x and y (no point below it
    // can be dominated by the new one). Points the new one dominates leave; the kept ones go
    // to the t buffers.
    double contribution = 0.0;
    double z_prev = pz;
    bool saturated = false;
    int e = b;
    int kept = 0;
    while (e < size && !saturated) {
      const double qx = zx[e], qy = zy[e], qz = zz[e];
      ++e;
      if (sweep) {
        contribution += (full - area) * (z_prev - qz);
        z_prev = qz;
        area += stair_insert(sx, sy, s, std::min(qx, px), std::min(qy, py));
      }
      saturated = (qx >= px) & (qy >= py);
      tx[kept] = qx, ty[kept] = qy, tz[kept] = qz;
      kept += !((qx <= px) & (qy <= py));
    }
    if (sweep) {
      if (!saturated) contribution += (full - area) * z_prev;
      volume += p[3] * contribution;
    }
    removed += e - b - kept;
    // The z-ordered copy becomes [0, b), the new point, the kept lower points, [e, size).
    {
      const int tail = size - e;
      const int dest = b + 1 + kept;
      if (tail > 0 && dest != e) {
        std::memmove(zx + dest, zx + e, sizeof(double) * static_cast<std::size_t>(tail));
        std::memmove(zy + dest, zy + e, sizeof(double) * static_cast<std::size_t>(tail));
        std::memmove(zz + dest, zz + e, sizeof(double) * static_cast<std::size_t>(tail));
      }
      zx[b] = px, zy[b] = py, zz[b] = pz;
      std::copy(tx, tx + kept, zx + b + 1);
      std::copy(ty, ty + kept, zy + b + 1);
      std::copy(tz, tz + kept, zz + b + 1);
    }
    // The x-ordered copy: the dominated points (all with x <= px) leave and the new point
    // goes after the last point with x <= px.
    {
      const int split = static_cast<int>(std::upper_bound(xx, xx + old_size, px) - xx);
      int w = split;
      if (removed > 0) {
        w = 0;
        for (int r = 0; r < split; ++r) {
          const bool keep = !((xy[r] <= py) & (xz[r] <= pz));
          xx[w] = xx[r], xy[w] = xy[r], xz[w] = xz[r];
          w += keep;
        }
        PCRL_ASSERT(split - w == removed);  // both copies drop the same points
      }
      const int tail = old_size - split;
      if (tail > 0 && w + 1 != split) {
        std::memmove(xx + w + 1, xx + split, sizeof(double) * static_cast<std::size_t>(tail));
        std::memmove(xy + w + 1, xy + split, sizeof(double) * static_cast<std::size_t>(tail));
        std::memmove(xz + w + 1, xz + split, sizeof(double) * static_cast<std::size_t>(tail));
      }
      xx[w] = px, xy[w] = py, xz[w] = pz;
    }
    size = old_size + 1 - removed;
  }
  if (t == 0) volume += block_volume();
  return volume;
}

double hv_sorted(const double* x, int m, int k, HvWorkspace& ws);

// Copies the k coordinates of one point. With k fixed at compile time this is a few moves;
// std::copy became a library call (memmove) per point in the 5-D loops.
template <int K>
inline void copy_point(const double* from, int k_runtime, double* to) {
  if (K > 0) {
    for (int c = 0; c < K; ++c) to[c] = from[c];
  } else {
    std::copy(from, from + k_runtime, to);
  }
}

// covers() without early exit: every coordinate is compared, so the test is one branch.
inline bool covers_all(const double* a, const double* b, int k) {
  bool all = true;
  for (int c = 0; c < k; ++c) all &= a[c] >= b[c];
  return all;
}

// True when the first k coordinates of a are >= those of b.
inline bool covers(const double* a, const double* b, int k) {
  for (int c = 0; c < k; ++c) {
    if (a[c] < b[c]) return false;
  }
  return true;
}

// Drops weakly dominated points (and repeated copies) of m k-dimensional points sorted by
// the last coordinate ascending. Scanning from the largest last coordinate, a point can only
// be dominated by a kept point with a larger or equal one. Points sharing a last coordinate
// (many, after limiting) are visited by decreasing sum of their other coordinates, so a
// dominator comes first there too; a dominated point is missed only on an exact tie of those
// sums, and then it changes no volume. Writes the kept points, still sorted, ending at
// out + m * k; returns the first kept point and sets m to the number kept. `scratch` holds m
// pairs and `columns` 4 * m doubles. K > 0 fixes k at compile time (the hot 5-D case).
template <int K>
double* filter_sorted_impl(const double* in, int& m, int k_runtime, double* out, std::pair<double, int>* scratch,
                           double* columns) {
  const int k = K > 0 ? K : k_runtime;
  const int last = k - 1;
  double* const end = out + m * k;
  double* kept_begin = end;
  // Keeps p unless a kept point covers it; checked in groups of four without early exit
  // inside a group, which the compiler turns into straight code.
  auto visit_rows = [&](const double* p) {
    bool dominated = false;
    const double* q = kept_begin;
    for (; q + 4 * k <= end && !dominated; q += 4 * k) {
      bool any = false;
      for (int g = 0; g < 4; ++g) {
        bool all = true;
        for (int c = 0; c < last; ++c) all &= q[g * k + c] >= p[c];
        any |= all;
      }
      dominated = any;
    }
    for (; q < end && !dominated; q += k) dominated = covers(q, p, last);
    if (dominated) return;
    kept_begin -= k;
    std::copy(p, p + k, kept_begin);
  };
#if defined(__SSE2__)
  // The hot 4-D and 5-D cases on x86-64: the kept points' first four coordinates are also
  // stored by column (coordinate c of the j-th kept point at columns[c * m + j]), so four
  // kept points are checked with eight vector compares (six at K = 4, where the first three
  // are compared); newest kept points first, as above.
  const int cap = m;
  const double* c0 = columns;
  double* const col = columns;
  int n_kept = 0;
  auto visit_columns = [&](const double* p) {
    const __m128d p0 = _mm_set1_pd(p[0]), p1 = _mm_set1_pd(p[1]);
    const __m128d p2 = _mm_set1_pd(p[2]), p3 = _mm_set1_pd(p[3]);
    const double* c1 = c0 + cap;
    const double* c2 = c1 + cap;
    const double* c3 = c2 + cap;
    // Coordinates 0 to K-2 are compared (the last one orders the points); at K = 4 the
    // fourth column is not read.
    auto pair_covers = [&](int j) {
      const __m128d g01 = _mm_and_pd(_mm_cmpge_pd(_mm_loadu_pd(c0 + j), p0), _mm_cmpge_pd(_mm_loadu_pd(c1 + j), p1));
      __m128d g23 = _mm_cmpge_pd(_mm_loadu_pd(c2 + j), p2);
      if (K == 5) g23 = _mm_and_pd(g23, _mm_cmpge_pd(_mm_loadu_pd(c3 + j), p3));
      return _mm_and_pd(g01, g23);
    };
    int j = n_kept;
    bool dominated = false;
    while (j >= 4 && !dominated) {
      j -= 4;
      dominated = _mm_movemask_pd(_mm_or_pd(pair_covers(j), pair_covers(j + 2))) != 0;
    }
    for (int r = j - 1; r >= 0 && !dominated; --r) {
      dominated = (c0[r] >= p[0]) & (c1[r] >= p[1]) & (c2[r] >= p[2]) & (K == 4 || c3[r] >= p[3]);
    }
    if (dominated) return;
    for (int c = 0; c < 4; ++c) col[c * cap + n_kept] = p[c];
    ++n_kept;
    kept_begin -= k;
    copy_point<K>(p, k, kept_begin);
  };
  auto visit = [&](const double* p) {
    if (K == 4 || K == 5) {
      visit_columns(p);
    } else {
      visit_rows(p);
    }
  };
#else
  (void)columns;
  auto visit = visit_rows;
#endif
  for (int r = m - 1; r >= 0;) {
    // The block [r0, r] of points sharing this last coordinate.
    int r0 = r;
    while (r0 > 0 && in[(r0 - 1) * k + last] == in[r * k + last]) --r0;
    if (r0 == r) {
      visit(in + r * k);
    } else {
      const int nb = r - r0 + 1;
      for (int j = 0; j < nb; ++j) {
        const double* p = in + (r0 + j) * k;
        double sum = 0.0;
        for (int c = 0; c < last; ++c) sum += p[c];
        scratch[j] = {-sum, r0 + j};
      }
      std::sort(scratch, scratch + nb);
      for (int j = 0; j < nb; ++j) visit(in + scratch[j].second * k);
    }
    r = r0 - 1;
  }
  m = static_cast<int>((end - kept_begin) / k);
  return kept_begin;
}

// Dispatches filter_sorted_impl() on the dimension.
double* filter_sorted(const double* in, int& m, int k, double* out, std::pair<double, int>* scratch, double* columns) {
  if (k == 4) return filter_sorted_impl<4>(in, m, k, out, scratch, columns);
  if (k == 5) return filter_sorted_impl<5>(in, m, k, out, scratch, columns);
  if (k == 6) return filter_sorted_impl<6>(in, m, k, out, scratch, columns);
  return filter_sorted_impl<0>(in, m, k, out, scratch, columns);
}

// Sorts the m k-dimensional points in ws.raw[k] by their last coordinate ascending, then
// (for k >= 5; the sweeps below skip dominated points themselves) filters them as
// filter_sorted() does into ws.sorted[k].
const double* sort_and_filter(int& m, int k, HvWorkspace& ws) {
  const double* raw = ws.raw[static_cast<std::size_t>(k)].data();
  double* sorted = ws.raw[0].data();
  std::pair<double, int>* keys = ws.keys.data();
  for (int j = 0; j < m; ++j) keys[j] = {raw[j * k + k - 1], j};
  std::sort(keys, keys + m);
  for (int j = 0; j < m; ++j) {
    std::copy(raw + keys[j].second * k, raw + keys[j].second * k + k, sorted + j * k);
  }
  if (k < 5) return sorted;
  return filter_sorted(sorted, m, k, ws.sorted[static_cast<std::size_t>(k)].data(), ws.keys.data(), ws.columns.data());
}

// Drops from a limit set (m points limited to the box [0, p], in any order) the points that
// a "nearly clipped" point weakly dominates, keeping the order of the others. A point equal
// to p in every coordinate but c is the box's face at height x[c] in coordinate c; the highest
// such face per c, a[c], covers every limited point whose coordinate c is at most a[c]. So a
// point goes when some coordinate c is below a[c], or equal to it while the point is not
// itself a face (a face equal to a[c] is the one defining it, or a copy, and stays). Faces
// of different coordinates never cover each other, so what is left has the same HV. One pass
// finds the faces, one compacts. The rule takes most points out of a limit set before the
// quadratic filter: hv_top()'s 4-D sets at d = 5, n = 2000 go from 570 points to about 100
// on average (gather_limit_set() applies it there). Returns the new count.
template <int K>
int drop_face_covered(double* x, int m, const double* p) {
  double a[K];
  for (int c = 0; c < K; ++c) a[c] = 0.0;
  // The faces: points equal to p in all coordinates but one.
  for (int j = 0; j < m; ++j) {
    const double* l = x + j * K;
    int n_eq = 0;
    for (int c = 0; c < K; ++c) n_eq += l[c] == p[c];
    if (n_eq == K - 1) {
      for (int c = 0; c < K; ++c) a[c] = l[c] < p[c] ? std::max(a[c], l[c]) : a[c];
    }
  }
  // The compaction, in order; every point is written, a dropped one is overwritten next.
  int w = 0;
  for (int j = 0; j < m; ++j) {
    const double* l = x + j * K;
    int n_eq = 0;
    bool below = false;
    bool level = false;
    for (int c = 0; c < K; ++c) {
      n_eq += l[c] == p[c];
      below |= l[c] < a[c];
      level |= l[c] == a[c];
    }
    const bool drop = below | (level & (n_eq != K - 1));
    copy_point<K>(l, K, x + w * K);
    w += !drop;
  }
  return w;
}

// What hv_top()'s terms read: its m points by row (point j at rows + j * row_stride) and by
// column (coordinate c of point j at col[c * stride + j]); for each point the first term whose limit set holds it as a
// double (its death, or m when it is covered and in no set; term i holds point j > i when first[j] <= i); and its rank
// in the order of coordinate d-2, in which every limit set is listed.
struct TermInput {
  const double* rows = nullptr;
  int row_stride = 0;
  const double* col = nullptr;
  const double* first = nullptr;
  const int* rank = nullptr;
  std::size_t stride = 0;
  int m = 0;
};

// The candidates gather_limit_set() walks: positions [begin, end) of a by-column set
// (coordinate c of position t at col[c * stride + t]) with each one's first term, and the
// row of each position (null: the position is the row).
struct Candidates {
  const double* col = nullptr;
  const double* first = nullptr;
  const int* row = nullptr;
  std::size_t stride = 0;
  int begin = 0;
  int end = 0;
};

// The candidates of one worker's run of terms, walked from the highest term down: the points
// above the current term that belong to its set or did to a higher one's, by column. Going
// down one term adds at most one point (the one just above it); a point whose first term is
// above the current one has left for good, so it is skipped by the walk and compacted away
// once such points are the majority.
struct MemberList {
  MemberList(int m, int k)
      : cap(static_cast<std::size_t>(m) + 1), col(static_cast<std::size_t>(k) * cap), first(cap), row(cap) {}
  // Appends point j of `in` (k coordinates).
  void push(const TermInput& in, int j, int k) {
    for (int c = 0; c < k; ++c) col[static_cast<std::size_t>(c) * cap + size] = in.col[c * in.stride + j];
    first[size] = in.first[j];
    row[size] = j;
    ++size;
  }
  // Keeps the points whose first term is at most i, in order.
  void compact(int i, int k) {
    std::size_t w = 0;
    for (std::size_t t = 0; t < size; ++t) {
      if (first[t] > i) continue;
      for (int c = 0; c < k; ++c)
        col[static_cast<std::size_t>(c) * cap + w] = col[static_cast<std::size_t>(c) * cap + t];
      first[w] = first[t];
      row[w] = row[t];
      ++w;
    }
    size = w;
  }
  // The list as gather_limit_set() walks it.
  Candidates view() const {
    Candidates v;
    v.col = col.data();
    v.first = first.data();
    v.row = row.data();
    v.stride = cap;
    v.begin = 0;
    v.end = static_cast<int>(size);
    return v;
  }
  std::size_t cap;
  std::vector<double> col;
  std::vector<double> first;
  std::vector<int> row;
  std::size_t size = 0;
};

// Scratch of one worker for gather_limit_set(): the member list, the kept points placed by
// rank, and a bitmap of the ranks taken (all zero between calls).
struct GatherScratch {
  GatherScratch(int m, int k)
      : members(static_cast<std::size_t>(m) + 1),
        by_rank(static_cast<std::size_t>(m) * static_cast<std::size_t>(k)),
        taken(static_cast<std::size_t>(m) / 64 + 1, 0) {}
  std::vector<int> members;
  std::vector<double> by_rank;
  std::vector<std::uint64_t> taken;
};

// Builds the limit set of term i of hv_top(): its members (the points j > i with
// first[j] <= i) limited to the box [0, p], with the highest face of each coordinate c
// (height a[c], see drop_face_covered()) taken out of the problem: the set keeps only the
// points above every a[c], shifted by -a, and `corner` gets p - a, so that the term's
// exclusive volume is vol(corner) - HV(set) (the slabs at or below a face are covered).
// The candidates are `cand` (the points above i, or a worker's list of them). Pass one lists
// the members and finds the faces, on x86-64 two points at a time with SSE2 and no
// branches; pass two limits, tests and shifts the members and places the kept ones by rank;
// a walk over the bitmap of taken ranks writes them to `limit` (K doubles a point) in rank
// order. Sets *valid to the number of members. Returns the set's size.
template <int K>
int gather_limit_set(const TermInput& in, const Candidates& cand, int i, const double* p, double* limit,
                     GatherScratch& scratch, int* valid, double* corner) {
  const double* col = cand.col;
  const double* first = cand.first;
  const std::size_t stride = cand.stride;
  const int m = cand.end;
  const double term = static_cast<double>(i);
  int* members = scratch.members.data();
  double a[K];
  for (int c = 0; c < K; ++c) a[c] = 0.0;
  int n_members = 0;
  int n_valid = 0;
  int j = cand.begin;
#if defined(__SSE2__)
  {
    __m128d pc[K], face_max[K];
    for (int c = 0; c < K; ++c) {
      pc[c] = _mm_set1_pd(p[c]);
      face_max[c] = _mm_setzero_pd();
    }
    const __m128d t = _mm_set1_pd(term);
    for (; j + 1 < m; j += 2) {
      const __m128d member = _mm_cmple_pd(_mm_loadu_pd(first + j), t);
      __m128d q[K], ge[K];
      __m128d below = _mm_setzero_pd();
      for (int c = 0; c < K; ++c) {
        q[c] = _mm_loadu_pd(col + c * stride + j);
        ge[c] = _mm_cmpge_pd(q[c], pc[c]);
        below = _mm_or_pd(below, _mm_cmplt_pd(q[c], face_max[c]));
      }
      // A member below a face found so far (in its lane) is covered: it is not listed.
      const int all_bits = _mm_movemask_pd(member);
      n_valid += (all_bits & 1) + (all_bits >> 1);
      const int bits = _mm_movemask_pd(_mm_andnot_pd(below, member));
      members[n_members] = j;
      n_members += bits & 1;
      members[n_members] = j + 1;
      n_members += bits >> 1;
      // A face of coordinate c: below p in c, at or above it in every other coordinate.
      for (int c = 0; c < K; ++c) {
        __m128d face = _mm_andnot_pd(ge[c], member);
        for (int o = 0; o < K; ++o) {
          if (o != c) face = _mm_and_pd(face, ge[o]);
        }
        face_max[c] = _mm_max_pd(face_max[c], _mm_and_pd(face, q[c]));
      }
    }
    for (int c = 0; c < K; ++c) {
      double two[2];
      _mm_storeu_pd(two, face_max[c]);
      a[c] = std::max(two[0], two[1]);
    }
  }
#endif
  // The rest (all of it without SSE2), one point at a time.
  for (; j < m; ++j) {
    const bool member = first[j] <= term;
    members[n_members] = j;
    n_members += member;
    n_valid += member;
    int n_ge = 0;
    for (int c = 0; c < K; ++c) n_ge += col[c * stride + j] >= p[c];
    if (member & (n_ge == K - 1)) {
      for (int c = 0; c < K; ++c) {
        const double v = col[c * stride + j];
        a[c] = v < p[c] ? std::max(a[c], v) : a[c];
      }
    }
  }
  // Limit and test the members (read by row: one or two cache lines a point); a kept one
  // goes to its rank's slot. On x86-64 the coordinates go in SSE2 pairs.
  double* by_rank = scratch.by_rank.data();
  std::uint64_t* taken = scratch.taken.data();
  *valid = n_valid;
  // The faces cover every point of the box at or below a[c] in some coordinate c, so what is
  // left to measure is the box (a, p] and the parts of the kept points' boxes inside it: the
  // corner becomes p - a and every kept point l becomes l - a (the faces themselves, and every
  // point at or below a face, drop out: their part has no width). That is done at K = 4
  // (d = 5: 8-15 % faster); at K = 5 the faces that define a height stay and nothing is
  // shifted, which keeps the d = 6 values as they were (a shift moves them in the last bits,
  // and tests/python/data/golden_runs.json pins Fruit-Tree 6's HV bit for bit).
  constexpr bool shift = K == 4;
  for (int c = 0; c < K; ++c) corner[c] = shift ? p[c] - a[c] : p[c];
  for (int u = 0; u < n_members; ++u) {
    const int row = cand.row != nullptr ? cand.row[members[u]] : members[u];
    const double* q = in.rows + row * in.row_stride;
    double* l = by_rank + in.rank[row] * K;
    int n_eq = 0;
    bool below = false;
    bool level = false;
    int c = 0;
#if defined(__SSE2__)
    for (; c + 1 < K; c += 2) {
      const __m128d pv = _mm_loadu_pd(p + c);
      const __m128d v = _mm_min_pd(_mm_loadu_pd(q + c), pv);
      const __m128d av = _mm_set_pd(a[c + 1], a[c]);
      _mm_storeu_pd(l + c, shift ? _mm_sub_pd(v, av) : v);
      const int eq = _mm_movemask_pd(_mm_cmpeq_pd(v, pv));
      n_eq += (eq & 1) + (eq >> 1);
      below |= _mm_movemask_pd(_mm_cmplt_pd(v, av)) != 0;
      level |= _mm_movemask_pd(_mm_cmpeq_pd(v, av)) != 0;
    }
#endif
    for (; c < K; ++c) {
      const double v = std::min(q[c], p[c]);
      l[c] = shift ? v - a[c] : v;
      n_eq += v == p[c];
      below |= v < a[c];
      level |= v == a[c];
    }
    // Shifted, a point level with a face has no width there either.
    if (below | (level & (shift | (n_eq != K - 1)))) continue;
    const int r = in.rank[row];
    taken[r >> 6] |= std::uint64_t{1} << (r & 63);
  }
  // The kept points in rank order; the bitmap is cleared on the way.
  int w = 0;
  const int words = in.m / 64 + 1;
  for (int word = 0; word < words; ++word) {
    std::uint64_t bits = taken[word];
    taken[word] = 0;
    while (bits != 0) {
#if defined(__GNUC__)
      const int bit = __builtin_ctzll(bits);
#else
      int bit = 0;
      while (((bits >> bit) & 1) == 0) ++bit;
#endif
      bits &= bits - 1;
      copy_point<K>(by_rank + (word * 64 + bit) * K, K, limit + w * K);
      ++w;
    }
  }
  return w;
}

// HV of a limit set: m k-dimensional points sorted by the last coordinate ascending, not yet
// filtered, all inside the box [0, p]. At k = 5 the points a face of the box covers leave
// first when there are more than 24 (see drop_face_covered(); measured on the bench fronts:
// d = 7 3-4 % faster with it, d = 8 4-5 % slower when it also ran on the small sets deep in
// the recursion; on the small inner 4-D sets of the 6-D and 7-D recursion it was slower than
// leaving them to the sweep, d = 7 linear n = 500 by 4 %). The 2-D, 3-D and 4-D sweeps ignore dominated points by
// themselves; higher dimensions are filtered first so the recursion sees a non-dominated set, and so are large 4-D sets
// (measured: filtering pays off there, not for the small inner 4-D sets). `faces_dropped` says the caller has already
// dropped the face-covered points (gather_limit_set() does, in the same passes that build the set).
double hv_limited(double* x, int m, int k, const double* p, HvWorkspace& ws, bool faces_dropped = false) {
  if (k == 5 && !faces_dropped && m > 24) m = drop_face_covered<5>(x, m, p);
  if ((k >= 5 && m > 2) || (k == 4 && m > 64)) {
    const double* kept =
        filter_sorted(x, m, k, ws.sorted[static_cast<std::size_t>(k)].data(), ws.keys.data(), ws.columns.data());
    return hv_sorted(kept, m, k, ws);
  }
  return hv_sorted(x, m, k, ws);
}

// Exclusive HV of the first k coordinates of p against the t points of `others` (stored with
// stride `stride`, using their first k coordinates, in any order).
double exclusive(const double* p, const double* others, int t, int stride, int k, HvWorkspace& ws) {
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

// HV of m k-dimensional points (k >= 5) sorted by the last coordinate ascending, by slicing:
// sweeping down in the last coordinate, each point's exclusive (k-1)-D volume against the
// points above it. Those points are kept as a (k-1)-D non-dominated set sorted by coordinate
// k-2, so one fused pass limits them to the new point (the limit set comes out sorted, as
// the next level needs), detects a point that covers it, drops the points it covers, and
// inserts it.
template <int K>
double hv_slices_impl(const double* x, int m, int k_runtime, HvWorkspace& ws) {
  const int k = K > 0 ? K : k_runtime;
  const int kk = k - 1;
  const int key = kk - 1;
  double* cur = ws.set_lo[static_cast<std::size_t>(k)].data();
  double* nxt = ws.set_hi[static_cast<std::size_t>(k)].data();
  double* limit = ws.raw[static_cast<std::size_t>(kk)].data();
  int size = 0;
  double volume = 0.0;
  // The top block of points sharing the largest last coordinate is one slab: that
  // coordinate times the (k-1)-D HV of the block, taken once. The input is filtered, so the
  // block is already non-dominated (a point the filter missed changes no volume): it only
  // needs sorting by the key to become the set.
  const double top = x[k * (m - 1) + k - 1];
  int t = m - 1;
  while (t > 0 && x[k * (t - 1) + k - 1] == top) --t;
  {
    std::pair<double, int>* order = ws.keys.data();
    const int nb = m - t;
    for (int r = 0; r < nb; ++r) order[r] = {x[(t + r) * k + key], t + r};
    std::sort(order, order + nb);
    for (int r = 0; r < nb; ++r) {
      const double* q = x + order[r].second * k;
      copy_point<K - (K > 0)>(q, kk, cur + r * kk);
    }
    size = nb;
    volume += top * hv_sorted(cur, size, kk, ws);
  }
  for (int i = t - 1; i >= 0; --i) {
    const double* p = x + i * k;
    int nl = 0;
    int out = 0;
    bool placed = false;
    bool covered = false;
#if defined(__SSE2__)
    const __m128d p01 = _mm_loadu_pd(p), p23 = _mm_loadu_pd(p + 2);
#endif
    for (int r = 0; r < size; ++r) {
      const double* q = cur + r * kk;
      // Insert the new point before the first one with a larger key.
      if (!placed && q[key] > p[key]) {
        copy_point<K - (K > 0)>(p, kk, nxt + out * kk);
        ++out;
        placed = true;
      }
      bool ge = true;
      bool le = true;
      double* l = limit + nl * kk;
#if defined(__SSE2__)
      if (K == 5) {
        // The hot 5-D case on x86-64: the four coordinates as two vector pairs (the values
        // are positive, so the vector minimum equals std::min bit for bit).
        const __m128d q01 = _mm_loadu_pd(q), q23 = _mm_loadu_pd(q + 2);
        _mm_storeu_pd(l, _mm_min_pd(q01, p01));
        _mm_storeu_pd(l + 2, _mm_min_pd(q23, p23));
        ge = _mm_movemask_pd(_mm_and_pd(_mm_cmpge_pd(q01, p01), _mm_cmpge_pd(q23, p23))) == 3;
        le = _mm_movemask_pd(_mm_and_pd(_mm_cmple_pd(q01, p01), _mm_cmple_pd(q23, p23))) == 3;
      } else
#endif
      {
        for (int c = 0; c < kk; ++c) {
          ge = ge && q[c] >= p[c];
          le = le && q[c] <= p[c];
          l[c] = std::min(q[c], p[c]);
        }
      }
      if (ge) {
        covered = true;
        break;
      }
      ++nl;
      // Every point is written; the ones the new point covers are overwritten next.
      copy_point<K - (K > 0)>(q, kk, nxt + out * kk);
      out += !le;
    }
    // A covered point has no exclusive volume and leaves the set as it was.
    if (covered) continue;
    if (!placed) {
      copy_point<K - (K > 0)>(p, kk, nxt + out * kk);
      ++out;
    }
    std::swap(cur, nxt);
    size = out;
    const double excl = box_volume(p, kk) - (nl > 0 ? hv_limited(limit, nl, kk, p, ws) : 0.0);
    volume += p[k - 1] * excl;
  }
  return volume;
}

// Dispatches hv_slices_impl() on the dimension (5 and 6 fixed at compile time).
double hv_slices(const double* x, int m, int k, HvWorkspace& ws) {
  if (k == 5) return hv_slices_impl<5>(x, m, k, ws);
  if (k == 6) return hv_slices_impl<6>(x, m, k, ws);
  return hv_slices_impl<0>(x, m, k, ws);
}

// HV of m k-dimensional points sorted by their last coordinate ascending.
double hv_sorted(const double* x, int m, int k, HvWorkspace& ws) {
  if (m == 0) return 0.0;
  if (m == 1) return box_volume(x, k);
  // Two boxes: inclusion-exclusion.
  if (m == 2) {
    double both = std::min(x[0], x[k]);
    for (int c = 1; c < k; ++c) both *= std::min(x[c], x[k + c]);
    return box_volume(x, k) + box_volume(x + k, k) - both;
  }
  if (k == 2) return hv2(x, m);
  if (k == 3) return hv3(x, m, ws);
  // The two-copy 4-D sweep wins on large sets; the small limit sets of the 5-D and 6-D
  // recursion (many of them, with many ties and dominated points) are faster with the scan.
  if (k == 4) return m > kHv4ScanMax ? hv4(x, m, ws) : hv4_scan(x, m, ws);
  return hv_slices(x, m, k, ws);
}

// Validates the shapes and the thread count shared by hypervolume() and hv_contributions().
void check_hv_shapes(PointsRef points, const Eigen::Ref<const Eigen::VectorXd>& ref, int threads) {
  PCRL_CHECK(points.cols() >= 1, "points: expected at least one objective (column), got ", points.cols());
  PCRL_CHECK(ref.size() == points.cols(), "ref: expected ", points.cols(), " entries (one per column of points), got ",
             ref.size());
  PCRL_CHECK(threads >= 0, "threads: expected a positive count (or 0 for the default), got ", threads);
}

// Validates that ref is finite.
void check_finite_ref(const Eigen::Ref<const Eigen::VectorXd>& ref) {
  for (Eigen::Index c = 0; c < ref.size(); ++c) {
    PCRL_CHECK(std::isfinite(ref[c]), "ref: expected finite values, got ", ref[c], " at [", c, "]");
  }
}

// Validates every argument of hypervolume() and hv_contributions(), in this order: shapes,
// thread count, finite points, finite ref.
void check_hv_arguments(PointsRef points, const Eigen::Ref<const Eigen::VectorXd>& ref, int threads) {
  check_hv_shapes(points, ref, threads);
  check_finite_points(points, "points");
  check_finite_ref(ref);
}

// Converts to the internal orientation: rows that strictly dominate ref, shifted by ref,
// sorted by the last coordinate ascending, weakly dominated rows dropped for d >= 5. Writes
// them densely (row-major) into ws's buffers and returns them; sets m to their count. The
// same pass checks that the points are finite (x - x is 0 only for finite x): if one is
// not, the full check runs and throws its message naming the entry, and so does the check of
// ref, so the errors are those of check_hv_arguments() in the same order.
const double* prepare(PointsRef points, const Eigen::Ref<const Eigen::VectorXd>& ref, int& m, HvWorkspace& ws) {
  const Eigen::Index n = points.rows();
  const int d = static_cast<int>(points.cols());
  double* raw = ws.raw[static_cast<std::size_t>(d)].data();
  m = 0;
  bool finite = true;
  for (Eigen::Index i = 0; i < n; ++i) {
    bool inside = true;
    for (int c = 0; c < d; ++c) {
      const double q = points(i, c);
      const double v = q - ref[c];
      raw[m * d + c] = v;
      inside &= v > 0.0;
      finite &= q - q == 0.0;
    }
    m += inside;
  }
  if (!finite) check_finite_points(points, "points");
  check_finite_ref(ref);
  // Sort (and filter) with the same routine the recursion uses.
  return sort_and_filter(m, d, ws);
}

int resolve_threads(int threads) { return threads > 0 ? threads : max_threads(); }

// The top level of hv_slices() for m d-dimensional points (d >= 5) sorted by the last
// coordinate ascending, split over threads. Term i needs the (d-1)-D set of the points above
// it; instead of building those sets in sequence, each point j gets the range of i for which
// it belongs to the set: i < j, no point above j covers it (alive), and no point in (i, j)
// strictly dominates it (death <= i). The terms are independent and summed in a fixed order,
// so the result is the same for every thread count. The points must be prepare()'s output
// (sorted and filtered: the alive test relies on the filter).
double hv_top(const double* x, int m, int d, int nthreads) {
  const int kk = d - 1;
  const int key = kk - 1;
  std::vector<char> alive(static_cast<std::size_t>(m));
  std::vector<int> death(static_cast<std::size_t>(m));
  std::vector<int> order;
  std::vector<double> terms(static_cast<std::size_t>(m), 0.0);
  nthreads = std::max(1, std::min(nthreads, m));
  // Alive: no later point covers j (ties go to the later one). Death: the nearest earlier
  // point that covers j and differs from it. The death scan is quadratic, so on x86-64 it
  // tests two points at a time with SSE2 on a by-column copy of the first d-1 coordinates
  // (d = 5, n = 2000: a quarter of the time with scalar early-exit tests); a pair with a hit
  // is then resolved point by point, in scan order.
  const std::size_t stride = static_cast<std::size_t>(m) + 1;
  std::vector<double> columns(static_cast<std::size_t>(kk) * stride);
  for (int j = 0; j < m; ++j) {
    for (int c = 0; c < kk; ++c)
      columns[static_cast<std::size_t>(c) * stride + static_cast<std::size_t>(j)] = x[j * d + c];
  }
  const double* cols = columns.data();
  parallel_for(nthreads, m, 16, [&](std::int64_t begin, std::int64_t end, int) {
    for (int j = static_cast<int>(begin); j < end; ++j) {
      const double* pj = x + j * d;
      // The input comes from prepare(), whose filter dropped every point that a point with a
      // larger last coordinate covers; so only the later points with the same last
      // coordinate need a test (a filter miss on a tied coordinate sum leaves such a pair).
      bool is_alive = true;
      for (int l = j + 1; l < m && is_alive && x[l * d + kk] == pj[kk]; ++l) is_alive = !covers(x + l * d, pj, kk);
      int dies = -1;
      int l = j - 1;
#if defined(__SSE2__)
      // Pairs (l - 1, l), going down.
      for (; l >= 1 && dies < 0; l -= 2) {
        __m128d all = _mm_cmpge_pd(_mm_loadu_pd(cols + l - 1), _mm_set1_pd(pj[0]));
        for (int c = 1; c < kk; ++c) {
          all = _mm_and_pd(all, _mm_cmpge_pd(_mm_loadu_pd(cols + c * stride + l - 1), _mm_set1_pd(pj[c])));
        }
        const int hits = _mm_movemask_pd(all);
        if (hits == 0) continue;
        if ((hits & 2) && !covers(pj, x + l * d, kk)) {
          dies = l;
        } else if ((hits & 1) && !covers(pj, x + (l - 1) * d, kk)) {
          dies = l - 1;
        }
      }
#endif
      for (; l >= 0 && dies < 0; --l) {
        const double* pl = x + l * d;
        if (covers_all(pl, pj, kk) && !covers(pj, pl, kk)) dies = l;
      }
      alive[static_cast<std::size_t>(j)] = is_alive ? 1 : 0;
      death[static_cast<std::size_t>(j)] = dies;
    }
  });
  // The alive points ordered by coordinate d-2, so every limit set comes out sorted.
  for (int j = 0; j < m; ++j) {
    if (alive[static_cast<std::size_t>(j)]) order.push_back(j);
  }
  std::stable_sort(order.begin(), order.end(), [x, d, key](int a, int b) { return x[a * d + key] < x[b * d + key]; });
  // Each point's rank in that order, and the first term whose set holds it.
  std::vector<int> rank(static_cast<std::size_t>(m), -1);
  for (std::size_t r = 0; r < order.size(); ++r) rank[static_cast<std::size_t>(order[r])] = static_cast<int>(r);
  std::vector<double> first(stride);
  for (int j = 0; j < m; ++j) {
    first[static_cast<std::size_t>(j)] = alive[static_cast<std::size_t>(j)] ? death[static_cast<std::size_t>(j)] : m;
  }
  TermInput input;
  input.rows = x;
  input.row_stride = d;
  input.col = cols;
  input.first = first.data();
  input.rank = rank.data();
  input.stride = stride;
  input.m = m;
  // The terms: a covered point (not alive) has none. Each worker makes its workspace once
  // and takes runs of consecutive terms, walked from the top down so that its candidate list
  // is kept up to date instead of rebuilt (one run for one thread; for more, runs of an
  // eighth of each thread's share). A term's set does not depend on the run it falls in.
  // The list pays off on large sets (d = 5 random n = 4000: 23 % faster); below about a
  // thousand points the walk over all points above the term measured faster (n = 100-500: 4-8 %).
  const bool use_list = (kk == 4 || kk == 5) && m > 1000;
  const int run = nthreads == 1 ? m : std::max(16, m / (8 * nthreads));
  TaskQueue queue(m, run);
  parallel_run(nthreads, [&](int) {
    HvWorkspace ws(m, d);
    GatherScratch scratch(m, kk);
    MemberList list(use_list ? m : 0, kk);
    double* limit = ws.raw[static_cast<std::size_t>(kk)].data();
    double corner[5];
    std::int64_t begin = 0, end = 0;
    while (queue.next(begin, end)) {
      const int top = static_cast<int>(end) - 1;
      if (use_list) {
        list.size = 0;
        for (int j = top + 1; j < m; ++j) {
          if (first[static_cast<std::size_t>(j)] <= top) list.push(input, j, kk);
        }
      }
      for (int i = top; i >= begin; --i) {
        if (use_list && i < top && first[static_cast<std::size_t>(i) + 1] <= i) list.push(input, i + 1, kk);
        if (!alive[static_cast<std::size_t>(i)]) continue;
        const double* p = x + i * d;
        int nl = 0;
        bool faces_dropped = false;
        int valid = 0;
        // The candidates: the list, or every point above the term.
        Candidates above;
        above.col = input.col;
        above.first = input.first;
        above.stride = input.stride;
        above.begin = i + 1;
        above.end = m;
        const Candidates cand = use_list ? list.view() : above;
        if (kk == 4) {
          nl = gather_limit_set<4>(input, cand, i, p, limit, scratch, &valid, corner);
          faces_dropped = true;
        } else if (kk == 5) {
          nl = gather_limit_set<5>(input, cand, i, p, limit, scratch, &valid, corner);
          faces_dropped = true;
        } else {
          for (const int j : order) {
            if (j <= i || death[static_cast<std::size_t>(j)] > i) continue;
            const double* q = x + j * d;
            double* l = limit + nl * kk;
            for (int c = 0; c < kk; ++c) l[c] = std::min(q[c], p[c]);
            ++nl;
          }
        }
        if (use_list && list.size > 2 * static_cast<std::size_t>(valid) + 64) list.compact(i, kk);
        // With the faces out, the exclusive volume is that of the shrunk corner's box minus
        // the shifted set's HV.
        const double* box = faces_dropped ? corner : p;
        const double excl = box_volume(box, kk) - (nl > 0 ? hv_limited(limit, nl, kk, box, ws, faces_dropped) : 0.0);
        terms[static_cast<std::size_t>(i)] = p[d - 1] * excl;
      }
    }
  });
  double volume = 0.0;
  for (int i = m - 1; i >= 0; --i) volume += terms[static_cast<std::size_t>(i)];
  return volume;
}

}  // namespace
}  // namespace detail

double hypervolume(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref, int threads) {
  // The shapes first; finiteness is checked inside prepare()'s pass over the points.
  detail::check_hv_shapes(points, ref, threads);
  const int d = static_cast<int>(points.cols());
  int m = 0;
  // One workspace serves the preparation and, up to four objectives, the sweep itself: the
  // prepared set lives in buffers (raw[0], sorted[d]) the 2-D to 4-D sweeps do not use.
  detail::HvWorkspace ws(points.rows(), d);
  const double* x = detail::prepare(points, ref, m, ws);
  if (m == 0) return 0.0;
  // One objective: the longest segment.
  if (d == 1) return x[m - 1];
  double volume = 0.0;
  if (d <= 4 || m <= 2) {
    // Up to four objectives (or a tiny set) the serial sweeps are fast enough.
    volume = detail::hv_sorted(x, m, d, ws);
  } else {
    // The threads of hv_top() make their own workspaces, so it gets its own copy of the set.
    const std::vector<double> set(x, x + static_cast<std::size_t>(m) * d);
    volume = detail::hv_top(set.data(), m, d, detail::resolve_threads(threads));
  }
  // Finite coordinates whose boxes exceed double's range give +inf; a sweep that subtracted
  // two overflowed terms would give NaN instead (found by tests/fuzz), so NaN is +inf too.
  return std::isnan(volume) ? std::numeric_limits<double>::infinity() : volume;
}

void hv_contributions(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref, Eigen::Ref<Eigen::VectorXd> out,
                      int threads) {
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
  detail::TaskQueue queue(m, 1);
  detail::parallel_run(nthreads, [&](int) {
    detail::HvWorkspace ws(m, d);
    std::vector<double> others(static_cast<std::size_t>(m) * d);
    std::int64_t begin = 0, end = 0;
    while (queue.next(begin, end)) {
      const int r = static_cast<int>(begin);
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
        // A contribution is never negative; the box-minus-overlap sum can round a zero one
        // to about -1e-16 of the HV (found by tests/fuzz), which is reported as 0.
        value = std::max(0.0, detail::exclusive(in.row(r).data(), others.data(), t, d, d, ws));
      }
      out[inside[static_cast<std::size_t>(r)]] = value;
    }
  });
  // As in hypervolume(): a contribution beyond double's range is +inf, never NaN.
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isnan(out[i])) out[i] = std::numeric_limits<double>::infinity();
  }
}

Eigen::VectorXd hv_contributions(PointsRef points, Eigen::Ref<const Eigen::VectorXd> ref, int threads) {
  Eigen::VectorXd out(points.rows());
  hv_contributions(points, ref, out, threads);
  return out;
}

}  // namespace pcrl
