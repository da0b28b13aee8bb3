// libFuzzer target: min_norm on arbitrary Gram matrices and every direction method on
// arbitrary Jacobians, preferences, values and parameters (float64 and float32 J). Bad input
// must be a std::invalid_argument; otherwise w lies on the simplex, the reported objective is
// f(w), and d = J^T c with finite entries.
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "fuzz_input.hpp"
#include "pcrl/directions.hpp"
#include "pcrl/gram.hpp"
#include "pcrl/min_norm.hpp"

namespace {

// Reports a violated property and stops the fuzzer.
void fail(const char* what, double a, double b) {
  std::fprintf(stderr, "property violated: %s (%.17g vs %.17g)\n", what, a, b);
  __builtin_trap();
}

// min_norm on G = J J^T (+ arbitrary entries when asked), with u and lam from the input.
void fuzz_min_norm(pcrl::fuzz::Input& in, int m, bool raw) {
  pcrl::RowMatrixXd J(m, 1 + in.integer(0, 5));
  for (Eigen::Index k = 0; k < J.size(); ++k) J.data()[k] = in.finite(3.0);
  pcrl::RowMatrixXd G = J * J.transpose();
  if (raw) {
    for (Eigen::Index k = 0; k < G.size(); ++k) G.data()[k] = in.real();
  }
  Eigen::VectorXd u(m);
  for (int i = 0; i < m; ++i) u[i] = raw ? in.real() : in.finite(2.0);
  const double lam = raw ? in.real() : std::fabs(in.finite(3.0));
  pcrl::MinNormOptions options;
  options.max_iter = in.integer(1, 400);
  const pcrl::MinNormResult r = pcrl::min_norm(G, u, lam, options);
  if (raw) return;
  // w on the simplex and the objective recomputed from w.
  double sum = 0.0;
  for (int i = 0; i < m; ++i) {
    if (!(r.w[i] >= 0.0)) fail("min_norm w has a negative entry", r.w[i], 0.0);
    sum += r.w[i];
  }
  if (std::fabs(sum - 1.0) > 1e-9) fail("min_norm w does not sum to 1", sum, 1.0);
  const double f = r.w.dot(G * r.w) + 2.0 * lam * r.w.dot(G * u);
  const double scale = 1.0 + G.cwiseAbs().maxCoeff() * (1.0 + lam * u.cwiseAbs().maxCoeff()) * (1.0 + lam);
  if (std::fabs(f - r.objective) > 1e-8 * scale) fail("min_norm objective is not f(w)", r.objective, f);
}

// One direction of a method chosen by the input.
template <typename Matrix>
void fuzz_direction(pcrl::fuzz::Input& in, int m, bool raw) {
  const auto& methods = pcrl::method_registry();
  const pcrl::Method method =
      methods[static_cast<std::size_t>(in.integer(0, static_cast<int>(methods.size()) - 1))].method;
  const int B = in.integer(1, 40);
  Matrix J(m, B);
  for (Eigen::Index k = 0; k < J.size(); ++k)
    J.data()[k] = static_cast<typename Matrix::Scalar>(raw ? in.real() : in.finite(5.0));
  Eigen::VectorXd p(m), v(m);
  for (int i = 0; i < m; ++i) p[i] = raw ? in.real() : std::fabs(in.finite(1.0));
  if (!raw && p.sum() > 0) p /= p.sum();
  for (int i = 0; i < m; ++i) v[i] = raw ? in.real() : in.finite(10.0);
  pcrl::DirectionParams params;
  params.lam = raw ? in.real() : std::fabs(in.finite(3.0));
  params.eps = raw ? in.real() : std::fabs(in.finite(1.0));
  params.c = raw ? in.real() : std::fabs(in.finite(1.0));
  params.eta = raw ? in.real() : std::fabs(in.finite(2.0));
  Eigen::Matrix<typename Matrix::Scalar, Eigen::Dynamic, 1> d(B);
  Eigen::VectorXd c(m);
  pcrl::direction(method, J, p, v, params, d, c);
  if (raw) return;
  // d = J^T c, finite.
  for (int i = 0; i < m; ++i) {
    if (!std::isfinite(c[i])) fail("direction coefficient not finite", c[i], i);
  }
  const Eigen::VectorXd expect = J.template cast<double>().transpose() * c;
  for (int b = 0; b < B; ++b) {
    // A float32 d is J^T c rounded to float32: beyond its range, +-inf (documented).
    if (sizeof(typename Matrix::Scalar) == sizeof(float) && std::fabs(expect[b]) > 3.0e38) {
      if (!(std::isinf(static_cast<double>(d[b])) || std::fabs(static_cast<double>(d[b])) > 3.0e38)) {
        fail("float32 d beyond float32's range is not +-inf", static_cast<double>(d[b]), expect[b]);
      }
      continue;
    }
    const double tol = 1e-4 * (1.0 + std::fabs(expect[b])) * (1.0 + c.cwiseAbs().sum());
    if (!std::isfinite(static_cast<double>(d[b])) || std::fabs(static_cast<double>(d[b]) - expect[b]) > tol) {
      fail("d != J^T c", static_cast<double>(d[b]), expect[b]);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pcrl::fuzz::Input in(data, size);
  const int what = in.integer(0, 2);
  const int m = in.integer(0, 7);
  const bool raw = in.byte() % 4 == 0;
  try {
    if (what == 0) {
      fuzz_min_norm(in, m, raw);
    } else if (what == 1) {
      fuzz_direction<pcrl::RowMatrixXd>(in, m, raw);
    } else {
      fuzz_direction<pcrl::RowMatrixXf>(in, m, raw);
    }
  } catch (const std::invalid_argument&) {
    // Documented: NaN / inf, bad shapes, off-simplex p, negative parameters.
  }
  return 0;
}
