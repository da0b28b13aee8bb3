// libFuzzer target: Psi, its gradients (eq. 44, exact, Psi'), cosine similarity and its
// gradient on arbitrary p and v. Bad input must be a std::invalid_argument; otherwise the
// outputs are finite, Psi and the cosine lie in [-1, 1] (up to rounding), psi_prime_grad on
// the simplex, and the exact gradient agrees with a central finite difference where Psi is smooth.
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "fuzz_input.hpp"
#include "pcrl/similarity.hpp"

namespace {

// The input of the current run, printed when a property fails.
Eigen::VectorXd g_p, g_v;

// Reports a violated property with the input and stops the fuzzer.
void fail(const char* what, double a, double b) {
  std::fprintf(stderr, "property violated: %s (%.17g vs %.17g)\np =", what, a, b);
  for (Eigen::Index i = 0; i < g_p.size(); ++i) std::fprintf(stderr, " %.17g", g_p[i]);
  std::fprintf(stderr, "\nv =");
  for (Eigen::Index i = 0; i < g_v.size(); ++i) std::fprintf(stderr, " %.17g", g_v[i]);
  std::fprintf(stderr, "\n");
  __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pcrl::fuzz::Input in(data, size);
  const int m = in.integer(0, 8);
  const bool raw = in.byte() % 4 == 0;
  Eigen::VectorXd p(m), v(m);
  for (int i = 0; i < m; ++i) p[i] = raw ? in.real() : std::fabs(in.finite(1.0)) * (in.byte() % 5 != 0);
  if (!raw && p.sum() > 0) p /= p.sum();
  for (int i = 0; i < m; ++i) v[i] = raw ? in.real() : in.finite(10.0);
  const double eta = raw ? in.real() : std::fabs(in.finite(3.0));
  g_p = p;
  g_v = v;
  try {
    const double s = pcrl::psi(p, v);
    const Eigen::VectorXd g = pcrl::psi_grad(p, v);
    const Eigen::VectorXd ge = pcrl::psi_exact_grad(p, v);
    const Eigen::VectorXd gp = pcrl::psi_prime_grad(p, v, eta);
    const double cs = pcrl::cosine_similarity(p, v);
    const Eigen::VectorXd gc = pcrl::cosine_similarity_grad(p, v);
    if (raw) return 0;
    if (!std::isfinite(s) || !std::isfinite(cs)) fail("psi or cosine not finite", s, cs);
    if (!(cs >= -1.0 - 1e-12 && cs <= 1.0 + 1e-12)) fail("cosine outside [-1, 1]", cs, 0.0);
    for (int i = 0; i < m; ++i) {
      if (!std::isfinite(g[i]) || !std::isfinite(ge[i]) || !std::isfinite(gp[i]) || !std::isfinite(gc[i])) {
        fail("a gradient entry is not finite", g[i], ge[i]);
      }
      if (!(gp[i] >= 0.0)) fail("psi_prime_grad has a negative entry", gp[i], 0.0);
    }
    if (m > 0 && std::fabs(gp.sum() - 1.0) > 1e-9) fail("psi_prime_grad does not sum to 1", gp.sum(), 1.0);
    // Finite difference of Psi along the exact gradient's coordinates, where v is not tiny and
    // the argmax of v_i / p_i is not tied (a tie is a kink of Psi: no derivative there).
    double best = -INFINITY, second = -INFINITY;
    for (int i = 0; i < m; ++i) {
      if (!(p[i] > 0.0)) continue;
      const double r = v[i] / p[i];
      if (r > best) {
        second = best;
        best = r;
      } else if (r > second) {
        second = r;
      }
    }
    const bool tied = std::isfinite(second) && best - second <= 1e-4 * (1.0 + std::fabs(best));
    if (v.norm() > 0.5 && !tied) {
      for (int i = 0; i < m; ++i) {
        const double h = 1e-6 * (1.0 + std::fabs(v[i]));
        Eigen::VectorXd vp = v, vm = v;
        vp[i] += h;
        vm[i] -= h;
        const double fd = (pcrl::psi(p, vp) - pcrl::psi(p, vm)) / (2 * h);
        // Psi is a max over i with p_i > 0: skip points near a kink (the one-sided slopes differ).
        const double left = (s - pcrl::psi(p, vm)) / h, right = (pcrl::psi(p, vp) - s) / h;
        if (std::fabs(left - right) > 1e-3 * (1.0 + std::fabs(fd))) continue;
        // Psi is piecewise quadratic, so the central difference is exact up to rounding: allow
        // that rounding (64 ulps of Psi over 2h) on top of a relative 1e-4.
        const double noise = 64 * 2.2e-16 * (1.0 + std::fabs(s)) / h;
        if (std::fabs(fd - ge[i]) > 1e-4 * (1.0 + std::fabs(fd)) + noise) {
          fail("psi_exact_grad != finite difference", ge[i], fd);
        }
      }
    }
  } catch (const std::invalid_argument&) {
    // Documented: NaN / inf, wrong sizes, p off the simplex, negative eta.
  }
  return 0;
}
