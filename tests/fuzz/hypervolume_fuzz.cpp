// libFuzzer target: hypervolume, hv_contributions and non_dominated on arbitrary point sets.
// Bad input must be a std::invalid_argument; on moderate finite input the results must be
// the same for 1 and 2 threads, HV(P) = HV(non_dominated(P)), and 0 <= contribution <= HV.
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "fuzz_input.hpp"
#include "pcrl/hypervolume.hpp"
#include "pcrl/pareto.hpp"

namespace {

// Reports a violated property and stops the fuzzer.
void fail(const char* what, double a, double b) {
  std::fprintf(stderr, "property violated: %s (%.17g vs %.17g)\n", what, a, b);
  __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pcrl::fuzz::Input in(data, size);
  const int n = in.integer(0, 48);
  const int d = in.integer(0, 7);
  const bool moderate = in.byte() % 4 != 0;
  pcrl::PointMatrix points(n, d);
  Eigen::VectorXd ref(d);
  bool bounded = true;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < d; ++j) {
      points(i, j) = moderate ? in.finite(4.0) : in.real();
      bounded = bounded && std::fabs(points(i, j)) < 1e6;
    }
  }
  for (int j = 0; j < d; ++j) {
    ref[j] = moderate ? in.finite(1.0) - 1.0 : in.real();
    bounded = bounded && std::fabs(ref[j]) < 1e6;
  }
  try {
    const double hv1 = pcrl::hypervolume(points, ref, 1);
    const double hv2 = pcrl::hypervolume(points, ref, 2);
    if (!(hv1 == hv2 || (std::isnan(hv1) && std::isnan(hv2)))) fail("HV differs for 1 and 2 threads", hv1, hv2);
    if (!bounded) return 0;
    if (!(hv1 >= 0.0) || !std::isfinite(hv1)) fail("HV is negative or not finite", hv1, 0.0);
    // The non-dominated subset has the same HV.
    const pcrl::IndexVector keep = pcrl::non_dominated(points);
    pcrl::PointMatrix front(keep.size(), d);
    for (Eigen::Index r = 0; r < keep.size(); ++r) front.row(r) = points.row(keep[r]);
    const double hv3 = pcrl::hypervolume(front, ref, 1);
    if (std::fabs(hv3 - hv1) > 1e-9 * std::fmax(1.0, hv1)) fail("HV(non_dominated(P)) != HV(P)", hv3, hv1);
    // Contributions: thread independent, between 0 and the HV.
    if (n <= 24) {
      const Eigen::VectorXd c1 = pcrl::hv_contributions(points, ref, 1);
      const Eigen::VectorXd c2 = pcrl::hv_contributions(points, ref, 2);
      for (int i = 0; i < n; ++i) {
        if (!(c1[i] == c2[i])) fail("contribution differs for 1 and 2 threads", c1[i], c2[i]);
        if (!(c1[i] >= 0.0 && c1[i] <= hv1 * (1 + 1e-9) + 1e-12)) fail("contribution outside [0, HV]", c1[i], hv1);
      }
    }
  } catch (const std::invalid_argument&) {
    // Documented: NaN / inf, wrong shapes, bad threads.
  }
  return 0;
}
