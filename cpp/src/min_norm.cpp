// The min-norm problem on the simplex: closed form for m = 2, Wolfe's fully corrective
// Frank-Wolfe method otherwise.
#include "pcrl/min_norm.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "pcrl/check.hpp"

namespace pcrl {
namespace detail {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
// Objectives up to which all scratch lives on the stack.
constexpr Eigen::Index kStackM = 16;

// Scratch arrays of one solve (pointers into stack or heap storage).
struct Scratch {
  double* q;      // q = G w + b, half the gradient of f
  double* alpha;  // affine minimiser over the active set, indexed like S
  double* L;      // Cholesky factor of the reduced system, (m-1) x (m-1)
  double* rhs;    // reduced right-hand side, then its solution
  Eigen::Index* S;
};

// Minimiser of w^T G w + 2 b^T w over the affine hull {sum w = 1} of the active set S (k
// vertices), written into alpha. Parametrises w = e_{s0} + sum_i beta_i (e_{si} - e_{s0}), whose
// Hessian D is positive definite exactly when the shifted points are affinely independent.
// Returns false when the Cholesky pivot of the last vertex shows it is (numerically) dependent.
bool affine_minimiser(Eigen::Index m, const double* G, const double* b, const Eigen::Index* S, Eigen::Index k,
                      double scale, Scratch& s) {
  if (k == 1) {
    s.alpha[0] = 1.0;
    return true;
  }
  const Eigen::Index n = k - 1;
  const Eigen::Index s0 = S[0];
  const double g00 = G[s0 * m + s0];
  // D_ij = G_ij - G_i0 - G_0j + G_00 and e_i = (G_i0 - G_00) + (b_i - b_0), Cholesky in place.
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index si = S[i + 1];
    for (Eigen::Index j = 0; j <= i; ++j) {
      const Eigen::Index sj = S[j + 1];
      double v = G[si * m + sj] - G[si * m + s0] - G[s0 * m + sj] + g00;
      for (Eigen::Index t = 0; t < j; ++t) v -= s.L[i * n + t] * s.L[j * n + t];
      if (j < i) {
        s.L[i * n + j] = v / s.L[j * n + j];
      } else {
        if (!(v > 1e-13 * scale)) return false;
        s.L[i * n + i] = std::sqrt(v);
      }
    }
    s.rhs[i] = -((G[si * m + s0] - g00) + (b[si] - b[s0]));
  }
  // Forward then backward substitution: D beta = -e.
  for (Eigen::Index i = 0; i < n; ++i) {
    double v = s.rhs[i];
    for (Eigen::Index t = 0; t < i; ++t) v -= s.L[i * n + t] * s.rhs[t];
    s.rhs[i] = v / s.L[i * n + i];
  }
  for (Eigen::Index i = n - 1; i >= 0; --i) {
    double v = s.rhs[i];
    for (Eigen::Index t = i + 1; t < n; ++t) v -= s.L[t * n + i] * s.rhs[t];
    s.rhs[i] = v / s.L[i * n + i];
  }
  double rest = 1.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    s.alpha[i + 1] = s.rhs[i];
    rest -= s.rhs[i];
  }
  s.alpha[0] = rest;
  return true;
}

// q = G w + b over the active set; returns (w^T q, argmin_i q_i, min q).
struct Gradient {
  double wq;
  Eigen::Index argmin;
  double qmin;
};
Gradient gradient(Eigen::Index m, const double* G, const double* b, const double* w, const Eigen::Index* S,
                  Eigen::Index k, double* q) {
  Gradient out{0.0, 0, std::numeric_limits<double>::infinity()};
  for (Eigen::Index i = 0; i < m; ++i) {
    double v = b[i];
    for (Eigen::Index t = 0; t < k; ++t) v += G[i * m + S[t]] * w[S[t]];
    q[i] = v;
    if (v < out.qmin) {
      out.qmin = v;
      out.argmin = i;
    }
  }
  for (Eigen::Index t = 0; t < k; ++t) out.wq += w[S[t]] * q[S[t]];
  return out;
}

// Wolfe's method on f(w) = w^T G w + 2 b^T w, b in the range of G; w has m entries.
MinNormStats wolfe(Eigen::Index m, const double* G, const double* b, double scale, double* w, const MinNormOptions& opt,
                   Scratch& s) {
  MinNormStats st;
  const double tol = std::max(opt.tol, 64.0 * kEps) * scale;
  // Start at the vertex of smallest shifted norm, H_ii = G_ii + 2 b_i + const (smallest index on ties).
  Eigen::Index j0 = 0;
  for (Eigen::Index i = 1; i < m; ++i)
    if (G[i * m + i] + 2.0 * b[i] < G[j0 * m + j0] + 2.0 * b[j0]) j0 = i;
  std::fill(w, w + m, 0.0);
  w[j0] = 1.0;
  s.S[0] = j0;
  Eigen::Index k = 1;
  Gradient gr = gradient(m, G, b, w, s.S, k, s.q);
  bool stalled = false;
  while (!stalled) {
    // Frank-Wolfe vertex and gap; stop when the gap is within tolerance.
    st.gap = gr.wq - gr.qmin;
    if (st.gap <= tol || st.iterations >= opt.max_iter) break;
    const Eigen::Index j = gr.argmin;
    if (std::find(s.S, s.S + k, j) != s.S + k) break;
    s.S[k++] = j;
    // Minor cycle: move to the affine minimiser, or by exact line search to the face it leaves.
    bool first = true;
    while (true) {
      ++st.iterations;
      if (!affine_minimiser(m, G, b, s.S, k, scale, s)) {
        // The new vertex is affinely dependent on the active set: no further progress possible.
        if (first) --k;
        stalled = true;
        break;
      }
      bool interior = true;
      for (Eigen::Index t = 0; t < k; ++t) interior = interior && s.alpha[t] > 0.0;
      if (interior) {
        for (Eigen::Index t = 0; t < k; ++t) w[s.S[t]] = s.alpha[t];
        break;
      }
      // Largest step from w towards alpha that keeps every weight >= 0.
      double theta = 1.0;
      Eigen::Index leave = -1;
      for (Eigen::Index t = 0; t < k; ++t) {
        if (s.alpha[t] <= 0.0) {
          const double wt = w[s.S[t]];
          const double r = wt / (wt - s.alpha[t]);
          if (r < theta || leave < 0) {
            theta = r;
            leave = t;
          }
        }
      }
      for (Eigen::Index t = 0; t < k; ++t) w[s.S[t]] += theta * (s.alpha[t] - w[s.S[t]]);
      // Drop the vertex that hit zero (and any other at or below zero).
      if (first && s.S[leave] == j) stalled = true;
      Eigen::Index kept = 0;
      for (Eigen::Index t = 0; t < k; ++t) {
        const Eigen::Index idx = s.S[t];
        if (t == leave || w[idx] <= 0.0) {
          w[idx] = 0.0;
        } else {
          s.S[kept++] = idx;
        }
      }
      k = kept;
      first = false;
      if (stalled || st.iterations >= opt.max_iter) break;
    }
    // Remove rounding drift from the weights.
    double sum = 0.0;
    for (Eigen::Index t = 0; t < k; ++t) sum += w[s.S[t]];
    for (Eigen::Index t = 0; t < k; ++t) w[s.S[t]] /= sum;
    gr = gradient(m, G, b, w, s.S, k, s.q);
  }
  st.gap = std::max(0.0, gr.wq - gr.qmin);
  st.converged = st.gap <= tol;
  return st;
}

// The m = 2 closed form: minimise over t = w_0 in [0, 1].
MinNormStats closed_form_two(const double* G, const double* b, double scale, double* w, const MinNormOptions& opt) {
  MinNormStats st;
  // f(t) = t^2 den - 2 t (G_11 - G_01 + b_1 - b_0) + const with den = G_00 - 2 G_01 + G_11.
  const double den = G[0] - 2.0 * G[1] + G[3];
  const double num = G[3] - G[1] + b[1] - b[0];
  double t;
  if (den > 1e-15 * scale) {
    t = std::min(1.0, std::max(0.0, num / den));
  } else {
    t = (G[0] + 2.0 * b[0] <= G[3] + 2.0 * b[1]) ? 1.0 : 0.0;
  }
  w[0] = t;
  w[1] = 1.0 - t;
  const double q0 = G[0] * w[0] + G[1] * w[1] + b[0];
  const double q1 = G[2] * w[0] + G[3] * w[1] + b[1];
  st.gap = std::max(0.0, w[0] * q0 + w[1] * q1 - std::min(q0, q1));
  st.converged = st.gap <= std::max(opt.tol, 64.0 * kEps) * scale;
  return st;
}

// Checks that G is an m x m symmetric positive semi-definite matrix (pivoted Cholesky on a copy).
void check_gram_matrix(const Eigen::Ref<const RowMatrixXd>& G) {
  const Eigen::Index m = G.rows();
  PCRL_CHECK(m >= 2 && G.cols() == m, "G: expected a square m x m Gram matrix with m >= 2, got ", G.rows(), " x ",
             G.cols());
  PCRL_CHECK(G.allFinite(), "G: expected finite entries");
  const double scale = std::max(G.diagonal().cwiseAbs().maxCoeff(), std::numeric_limits<double>::min());
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = i + 1; j < m; ++j)
      PCRL_CHECK(std::abs(G(i, j) - G(j, i)) <= 1e-9 * scale, "G: expected a symmetric matrix, got G[", i, ", ", j,
                 "] = ", G(i, j), " != G[", j, ", ", i, "] = ", G(j, i));
  RowMatrixXd A = G;
  const double tol = 1e-9 * scale;
  for (Eigen::Index c = 0; c < m; ++c) {
    Eigen::Index piv = c;
    for (Eigen::Index i = c + 1; i < m; ++i)
      if (A(i, i) > A(piv, piv)) piv = i;
    if (A(piv, piv) <= tol) {
      // Remaining Schur complement must vanish for a PSD matrix.
      for (Eigen::Index i = c; i < m; ++i)
        for (Eigen::Index j = c; j < m; ++j)
          PCRL_CHECK(A(i, j) >= -tol && std::abs(A(i, j)) <= tol,
                     "G: expected a positive semi-definite matrix (a Gram matrix J J^T), got one with a negative "
                     "direction");
      break;
    }
    A.row(c).swap(A.row(piv));
    A.col(c).swap(A.col(piv));
    const double d = std::sqrt(A(c, c));
    for (Eigen::Index i = c + 1; i < m; ++i) A(i, c) /= d;
    for (Eigen::Index i = c + 1; i < m; ++i)
      for (Eigen::Index j = c + 1; j <= i; ++j) {
        A(i, j) -= A(i, c) * A(j, c);
        A(j, i) = A(i, j);
      }
  }
}

}  // namespace

MinNormStats min_norm_unchecked(const double* G, Eigen::Index m, const double* u, double lam, double* w,
                                const MinNormOptions& opt) {
  double b_stack[kStackM];
  std::vector<double> b_heap;
  double* b = b_stack;
  if (m > kStackM) {
    b_heap.resize(static_cast<size_t>(m));
    b = b_heap.data();
  }
  // b = lam G u; H_ii = G_ii + 2 b_i + lam^2 u^T G u sets the scale of the tolerance.
  double ugu = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    double gu = 0.0;
    if (lam != 0.0)
      for (Eigen::Index j = 0; j < m; ++j) gu += G[i * m + j] * u[j];
    b[i] = lam * gu;
    ugu += u[i] * gu;
  }
  double scale = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    scale = std::max(scale, G[i * m + i]);
    scale = std::max(scale, G[i * m + i] + 2.0 * b[i] + lam * ugu);
  }
  MinNormStats st;
  if (!(scale > std::numeric_limits<double>::min())) {
    // Every shifted point is the origin: any w is optimal, take the first vertex.
    std::fill(w, w + m, 0.0);
    w[0] = 1.0;
    st.converged = true;
  } else if (m == 2) {
    st = closed_form_two(G, b, scale, w, opt);
  } else if (m <= kStackM) {
    double q[kStackM], alpha[kStackM], L[kStackM * kStackM], rhs[kStackM];
    Eigen::Index S[kStackM];
    Scratch s{q, alpha, L, rhs, S};
    st = wolfe(m, G, b, scale, w, opt, s);
  } else {
    std::vector<double> buf(static_cast<size_t>(3 * m + m * m));
    std::vector<Eigen::Index> S(static_cast<size_t>(m));
    Scratch s{buf.data(), buf.data() + m, buf.data() + 2 * m, buf.data() + 2 * m + m * m, S.data()};
    st = wolfe(m, G, b, scale, w, opt, s);
  }
  // f(w) = w^T G w + 2 lam w^T G u, from G directly.
  double f = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    if (w[i] == 0.0) continue;
    double gw = 0.0;
    for (Eigen::Index j = 0; j < m; ++j) gw += G[i * m + j] * w[j];
    f += w[i] * (gw + 2.0 * b[i]);
  }
  st.objective = f;
  return st;
}

}  // namespace detail

MinNormStats min_norm(const Eigen::Ref<const RowMatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& u, double lam,
                      Eigen::Ref<Eigen::VectorXd> w, const MinNormOptions& options) {
  detail::check_gram_matrix(G);
  const Eigen::Index m = G.rows();
  PCRL_CHECK(u.size() == m, "u: expected ", m, " entries (one per objective), got ", u.size());
  PCRL_CHECK(u.allFinite(), "u: expected finite entries, got ", detail::format_vector(u));
  PCRL_CHECK(std::isfinite(lam) && lam >= 0.0, "lam: expected a finite weight >= 0, got ", lam);
  PCRL_CHECK(w.size() == m, "w: expected ", m, " entries, got ", w.size());
  PCRL_CHECK(std::isfinite(options.tol) && options.tol >= 0.0, "tol: expected a finite tolerance >= 0, got ",
             options.tol);
  PCRL_CHECK(options.max_iter >= 1, "max_iter: expected at least 1 iteration, got ", options.max_iter);
  // Contiguous row-major copies only when the caller's layout differs (G is tiny).
  RowMatrixXd Gc;
  const double* gp = G.data();
  if (G.outerStride() != m) {
    Gc = G;
    gp = Gc.data();
  }
  Eigen::VectorXd uc;
  const double* up = u.data();
  if (u.innerStride() != 1) {
    uc = u;
    up = uc.data();
  }
  double w_stack[16];
  std::vector<double> w_heap;
  double* wp = w_stack;
  if (m > 16) {
    w_heap.resize(static_cast<size_t>(m));
    wp = w_heap.data();
  }
  const MinNormStats st = detail::min_norm_unchecked(gp, m, up, lam, wp, options);
  for (Eigen::Index i = 0; i < m; ++i) w[i] = wp[i];
  return st;
}

MinNormResult min_norm(const Eigen::Ref<const RowMatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& u, double lam,
                       const MinNormOptions& options) {
  MinNormResult r;
  r.w.resize(G.rows());
  const MinNormStats st = min_norm(G, u, lam, r.w, options);
  r.iterations = st.iterations;
  r.converged = st.converged;
  r.objective = st.objective;
  r.gap = st.gap;
  return r;
}

MinNormResult min_norm(const Eigen::Ref<const RowMatrixXd>& G, const MinNormOptions& options) {
  return min_norm(G, Eigen::VectorXd::Zero(G.rows()), 0.0, options);
}

}  // namespace pcrl
