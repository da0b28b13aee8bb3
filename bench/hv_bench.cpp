// Benchmark of pcrl's exact hypervolume on the standard test fronts.
//
// For d = 3..6 and n = 50, 100, 200, 500, 1000, and d = 8 at n = 50, 100, 200 (the exact
// HV's cost grows fast with d), it generates seeded fronts (linear: points
// on the simplex; spherical: points on the positive orthant of the unit sphere; random:
// a random mutually non-dominated set), all as minimization fronts in [0, 1]^d with the
// reference point 1.1 in every coordinate, and prints the median time per call of
// pcrl::hypervolume with one thread and with two. pcrl maximizes, so it is called on the
// negated points and reference. bench/hv_compare.py times the other libraries on the same
// kinds of fronts in one process.
//
// Usage: hv_bench [--quick] [--dims 6] [--fronts linear,spherical,random] [--n 50,100]
// (--n applies to every d; without it d >= 7 runs n = 50, 100, 200)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "pcrl/hypervolume.hpp"

namespace {

// A minimization front of n points in [0, 1]^d of the named kind, from a fixed seed.
pcrl::PointMatrix make_front(const std::string& kind, int n, int d, unsigned seed) {
  std::mt19937_64 rng(seed);
  pcrl::PointMatrix x(n, d);
  if (kind == "linear") {
    // Uniform on the simplex: normalized exponentials.
    std::exponential_distribution<double> e(1.0);
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < d; ++c) x(i, c) = e(rng);
      x.row(i) /= x.row(i).sum();
    }
  } else if (kind == "spherical") {
    // Uniform on the positive orthant of the sphere: normalized absolute Gaussians.
    std::normal_distribution<double> g(0.0, 1.0);
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < d; ++c) x(i, c) = std::abs(g(rng));
      x.row(i) /= x.row(i).norm();
    }
  } else {
    // Random non-dominated: uniform positions in the first d - 1 coordinates, lifted onto a
    // random strictly decreasing surface x_d = 1 - sum_j w_j y_j^e_j (w on the simplex, e in
    // [0.3, 3], drawn from the seed), so no point dominates another.
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<double> w(static_cast<std::size_t>(d - 1)), e(static_cast<std::size_t>(d - 1));
    double total = 0.0;
    for (int c = 0; c < d - 1; ++c) {
      w[static_cast<std::size_t>(c)] = u(rng) + 0.1;
      e[static_cast<std::size_t>(c)] = 0.3 + 2.7 * u(rng);
      total += w[static_cast<std::size_t>(c)];
    }
    for (int i = 0; i < n; ++i) {
      double last = 1.0;
      for (int c = 0; c < d - 1; ++c) {
        x(i, c) = u(rng);
        last -= w[static_cast<std::size_t>(c)] / total * std::pow(x(i, c), e[static_cast<std::size_t>(c)]);
      }
      x(i, d - 1) = last;
    }
  }
  return x;
}

// Median of the per-call times (seconds) of `reps` calls.
template <typename F>
double median_time(F&& f, int reps) {
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

// Splits "a,b,c" into its parts.
std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string part;
  while (std::getline(ss, part, ',')) out.push_back(part);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  // Command line: which dimensions, fronts and sizes.
  std::vector<int> dims = {3, 4, 5, 6, 8};
  std::vector<std::string> fronts = {"linear", "spherical", "random"};
  std::vector<int> sizes = {50, 100, 200, 500, 1000};
  const std::vector<int> high_d_sizes = {50, 100, 200};  // d >= 7 without --n
  bool sizes_given = false;
  double budget = 0.5;  // seconds of timed calls per case and thread count, roughly
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--quick") {
      budget = 0.15;
    } else if (arg == "--dims" && a + 1 < argc) {
      dims.clear();
      for (const auto& s : split(argv[++a])) dims.push_back(std::atoi(s.c_str()));
    } else if (arg == "--fronts" && a + 1 < argc) {
      fronts = split(argv[++a]);
    } else if (arg == "--n" && a + 1 < argc) {
      sizes_given = true;
      sizes.clear();
      for (const auto& s : split(argv[++a])) sizes.push_back(std::atoi(s.c_str()));
    } else {
      std::fprintf(stderr, "usage: %s [--quick] [--dims 3,4] [--fronts linear] [--n 50,100]\n", argv[0]);
      return 2;
    }
  }
  std::printf("%-10s %2s %5s %14s %14s %8s %22s\n", "front", "d", "n", "pcrl 1 thr ms", "pcrl 2 thr ms", "speedup",
              "HV");
  for (const auto& kind : fronts) {
    for (const int d : dims) {
      for (const int n : d >= 7 && !sizes_given ? high_d_sizes : sizes) {
        const pcrl::PointMatrix x = make_front(kind, n, d, 12345u + 17u * d + n);
        const pcrl::PointMatrix neg = -x;
        const Eigen::VectorXd ref = Eigen::VectorXd::Constant(d, -1.1);
        // A few calls for slow cases, more for fast ones.
        double hv = 0.0;
        const auto t0 = std::chrono::steady_clock::now();
        hv = pcrl::hypervolume(neg, ref, 1);
        const double once = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const int reps = std::max(1, std::min(200, static_cast<int>(budget / std::max(once, 1e-6))));
        const double t1 = median_time([&] { hv = pcrl::hypervolume(neg, ref, 1); }, reps);
        double hv2 = 0.0;
        const double t2 = median_time([&] { hv2 = pcrl::hypervolume(neg, ref, 2); }, reps);
        if (hv2 != hv) std::printf("MISMATCH between 1 and 2 threads: %.17g vs %.17g\n", hv, hv2);
        std::printf("%-10s %2d %5d %14.3f %14.3f %8.2f %22.15g\n", kind.c_str(), d, n, t1 * 1e3, t2 * 1e3, t1 / t2, hv);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
