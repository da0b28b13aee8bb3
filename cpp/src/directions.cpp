// The method registry and the update directions of PCRL: PreCo, LS, MGDA, SDMGrad, EPO and CAGrad,
// per batch and per group.
#include "pcrl/directions.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "pcrl/check.hpp"
#include "pcrl/gram.hpp"
#include "pcrl/parallel.hpp"
#include "pcrl/similarity.hpp"

namespace pcrl {
namespace detail {
namespace {

// Objectives up to which the m x m work lives on the stack.
constexpr Eigen::Index kStackM = 16;

// Checks the scalar parameters the method reads (the registry says which).
void check_params(Method method, const DirectionParams& params) {
  const MethodInfo& info = method_info(method);
  if (info.reads(Param::lam))
    PCRL_CHECK(std::isfinite(params.lam) && params.lam >= 0.0, "lam: expected a finite weight >= 0, got ", params.lam);
  if (info.reads(Param::eps))
    PCRL_CHECK(std::isfinite(params.eps) && params.eps >= 0.0, "eps: expected a finite threshold >= 0, got ",
               params.eps);
  if (info.reads(Param::c))
    PCRL_CHECK(std::isfinite(params.c) && params.c >= 0.0, "c: expected a finite ball radius factor >= 0, got ",
               params.c);
  if (info.reads(Param::eta))
    PCRL_CHECK(std::isfinite(params.eta) && params.eta >= 0.0,
               "eta: expected 0 (the eq. 44 similarity gradient) or a finite temperature > 0 (eq. 38), got ",
               params.eta);
  PCRL_CHECK(std::isfinite(params.solver.tol) && params.solver.tol >= 0.0,
             "tol: expected a finite tolerance >= 0, got ", params.solver.tol);
  PCRL_CHECK(params.solver.max_iter >= 1, "max_iter: expected at least 1 iteration, got ", params.solver.max_iter);
}

// Checks p (a preference of m entries) and v (m finite entries) where the method reads them; a p
// or v it does not read may be empty, or else must still have m entries.
void check_pv(Method method, Eigen::Index m, const Eigen::Ref<const Eigen::VectorXd>& p,
              const Eigen::Ref<const Eigen::VectorXd>& v, const char* pname, const char* vname) {
  const MethodInfo& info = method_info(method);
  if (info.uses_preference || p.size() != 0)
    PCRL_CHECK(p.size() == m, pname, ": expected ", m, " entries (one per objective, like the rows of J), got ",
               p.size());
  if (info.uses_preference) check_preference(p, pname);
  if (info.uses_values || v.size() != 0)
    PCRL_CHECK(v.size() == m, vname, ": expected ", m, " value estimates (one per objective), got ", v.size());
  if (info.uses_values) PCRL_CHECK(v.allFinite(), vname, ": expected finite entries, got ", format_vector(v));
}

// ||J^T w||^2 = w^T G w for a contiguous row-major G.
double quad(const double* G, Eigen::Index m, const double* x, const double* y) {
  double s = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    double gi = 0.0;
    for (Eigen::Index j = 0; j < m; ++j) gi += G[i * m + j] * y[j];
    s += x[i] * gi;
  }
  return s;
}

// CAGrad (eq. 19) through its dual min_w w^T G u + rho ||J^T w||, with rho = c ||g_s||. For the
// smoothed form min_w [w^T G w + 2 lam w^T G u] / (2 lam) + rho^2 lam / 2 (jointly convex), the
// optimal lam solves rho lam = ||J^T w(lam)||; the sign of rho lam - ||J^T w(lam)|| changes once,
// so bisection on [0, max_i ||g_i|| / rho] finds it. Then c = u + (rho / ||J^T w||) w.
MinNormStats cagrad_coeffs(const double* G, Eigen::Index m, const double* u, double cball, const MinNormOptions& opt,
                           double* w, double* c) {
  MinNormStats st;
  const double rho = cball * std::sqrt(std::max(0.0, quad(G, m, u, u)));
  if (!(rho > 0.0)) {
    // The ball is the single point g_s (c = 0) or the origin (g_s = 0): d = g_s.
    for (Eigen::Index i = 0; i < m; ++i) c[i] = u[i];
    st.converged = true;
    return st;
  }
  double gmax = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) gmax = std::max(gmax, G[i * m + i]);
  double lo = 0.0;
  double hi = std::sqrt(gmax) / rho;
  int total = 0;
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    const MinNormStats s = min_norm_unchecked(G, m, u, mid, w, opt);
    total += s.iterations;
    const double norm = std::sqrt(std::max(0.0, quad(G, m, w, w)));
    if (rho * mid >= norm) {
      hi = mid;
    } else {
      lo = mid;
    }
  }
  const double lam = 0.5 * (lo + hi);
  st = min_norm_unchecked(G, m, u, lam, w, opt);
  st.iterations += total;
  const double norm = std::sqrt(std::max(0.0, quad(G, m, w, w)));
  const double mu = norm > 0.0 ? rho / norm : 1.0 / lam;
  for (Eigen::Index i = 0; i < m; ++i) c[i] = u[i] + mu * w[i];
  return st;
}

// The similarity gradient u the methods that read v use: eq. 44 (eta = 0) or App. F.2's eq. 38 (eta > 0).
void similarity_grad(const double* p, const double* v, Eigen::Index m, const DirectionParams& params, double* u) {
  if (params.eta > 0.0)
    psi_prime_grad_unchecked(p, v, m, params.eta, u);
  else
    psi_grad_unchecked(p, v, m, u);
}

}  // namespace

// The m x m step on validated inputs: G contiguous row-major m x m, p and v of m entries.
MinNormStats coeffs_unchecked(Method method, const double* G, Eigen::Index m, const double* p, const double* v,
                              const DirectionParams& params, double* c) {
  double u_stack[kStackM], w_stack[kStackM];
  std::vector<double> heap;
  double* u = u_stack;
  double* w = w_stack;
  if (m > kStackM) {
    heap.resize(static_cast<size_t>(2 * m));
    u = heap.data();
    w = heap.data() + m;
  }
  MinNormStats st;
  switch (method) {
    case Method::ls:
      // Linear scalarisation: c = p.
      for (Eigen::Index i = 0; i < m; ++i) c[i] = p[i];
      st.converged = true;
      break;
    case Method::mgda:
      // c = argmin_w ||J^T w||.
      std::fill(u, u + m, 0.0);
      st = min_norm_unchecked(G, m, u, 0.0, c, params.solver);
      break;
    case Method::preco:
      // c = w* + lam u, w* = argmin ||J^T (w + lam u)||, u = the similarity gradient.
      similarity_grad(p, v, m, params, u);
      st = min_norm_unchecked(G, m, u, params.lam, w, params.solver);
      for (Eigen::Index i = 0; i < m; ++i) c[i] = w[i] + params.lam * u[i];
      break;
    case Method::sdmgrad:
      // c = w* + lam p, w* = argmin ||J^T (w + lam p)||.
      st = min_norm_unchecked(G, m, p, params.lam, w, params.solver);
      for (Eigen::Index i = 0; i < m; ++i) c[i] = w[i] + params.lam * p[i];
      break;
    case Method::epo:
      // Similarity gradient while 1 - CS(p, v) > eps, the MGDA weights once aligned.
      if (1.0 - cosine_unchecked(p, v, m) > params.eps) {
        similarity_grad(p, v, m, params, c);
        st.converged = true;
      } else {
        std::fill(u, u + m, 0.0);
        st = min_norm_unchecked(G, m, u, 0.0, c, params.solver);
      }
      break;
    case Method::cagrad:
      similarity_grad(p, v, m, params, u);
      st = cagrad_coeffs(G, m, u, params.c, params.solver, w, c);
      break;
  }
  return st;
}

namespace {

// The common body of the float32 and float64 single-batch directions.
template <typename T, typename JRef, typename DRef>
MinNormStats direction_impl(Method method, const JRef& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                            const Eigen::Ref<const Eigen::VectorXd>& v, const DirectionParams& params, DRef& d,
                            Eigen::Ref<Eigen::VectorXd> c) {
  const Eigen::Index m = J.rows();
  const Eigen::Index B = J.cols();
  PCRL_CHECK(m >= 2, "J: expected m >= 2 rows (one per objective), got ", m);
  PCRL_CHECK(B >= 1, "J: expected B >= 1 columns, got ", B);
  check_jacobian_orientation(m, B, p.size(), "the length of p");
  PCRL_CHECK(d.size() == B, "d: expected ", B, " entries, got ", d.size());
  PCRL_CHECK(c.size() == m, "c: expected ", m, " entries, got ", c.size());
  check_params(method, params);
  check_pv(method, m, p, v, "p", "v");
  const MethodInfo& info = method_info(method);
  // Contiguous copies of the tiny vectors (they may come strided).
  double buf[3 * kStackM];
  std::vector<double> heap;
  double* pp = buf;
  if (m > kStackM) {
    heap.resize(static_cast<size_t>(3 * m + m * m));
    pp = heap.data();
  }
  double* vp = pp + m;
  double* cp = pp + 2 * m;
  for (Eigen::Index i = 0; i < m; ++i) {
    pp[i] = info.uses_preference ? p[i] : 0.0;
    vp[i] = info.uses_values ? v[i] : 0.0;
  }
  // Pass 1: G = J J^T (LS needs no Gram matrix, but still gets J's finiteness checked).
  double g_stack[kStackM * kStackM];
  double* gp = m > kStackM ? heap.data() + 3 * m : g_stack;
  Eigen::Map<RowMatrixXd> G(gp, m, m);
  gram(J, G);
  const MinNormStats st = coeffs_unchecked(method, gp, m, pp, vp, params, cp);
  // Pass 2: d = J^T c.
  Eigen::Map<const Eigen::VectorXd> cmap(cp, m);
  combine_rows(J, cmap, d);
  for (Eigen::Index i = 0; i < m; ++i) c[i] = cp[i];
  return st;
}

// Thread-local scratch of group_directions (grows once, then reused: no allocation per call).
std::vector<double>& group_scratch() {
  thread_local std::vector<double> buf;
  return buf;
}

// The common body of the float32 and float64 grouped directions.
template <typename T, typename JRef, typename DRef>
void group_impl(Method method, const JRef& J,
                const Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>& groups,
                const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const RowMatrixXd>& V,
                const DirectionParams& params, DRef& d, Eigen::Ref<RowMatrixXd> C) {
  const Eigen::Index m = J.rows();
  const Eigen::Index B = J.cols();
  const Eigen::Index ng = P.rows();
  PCRL_CHECK(m >= 2, "J: expected m >= 2 rows (one per objective), got ", m);
  PCRL_CHECK(B >= 1, "J: expected B >= 1 columns, got ", B);
  check_jacobian_orientation(m, B, P.cols(), "the columns of P");
  PCRL_CHECK(groups.size() == B, "groups: expected ", B, " group ids (one per column of J), got ", groups.size());
  PCRL_CHECK(ng >= 1 && P.cols() == m, "P: expected a G x ", m, " array of preferences with G >= 1, got ", P.rows(),
             " x ", P.cols());
  const MethodInfo& info = method_info(method);
  const bool uses_v = info.uses_values;
  if (uses_v || V.size() != 0)
    PCRL_CHECK(V.rows() == ng && V.cols() == m, "V: expected a ", ng, " x ", m,
               " array of value estimates (one row per group, like P), got ", V.rows(), " x ", V.cols());
  PCRL_CHECK(d.size() == B, "d: expected ", B, " entries, got ", d.size());
  PCRL_CHECK(C.rows() == ng && C.cols() == m, "C: expected a ", ng, " x ", m, " output, got ", C.rows(), " x ",
             C.cols());
  check_params(method, params);
  for (Eigen::Index g = 0; g < ng; ++g) {
    const Eigen::VectorXd pg = P.row(g).transpose();
    if (info.uses_preference) {
      PCRL_CHECK(pg.size() >= 2, "P: expected m >= 2 columns");
      try {
        check_preference(pg, "P");
      } catch (const std::invalid_argument& e) {
        throw_invalid("P[", g, "]", std::string(e.what()).substr(1));
      }
    }
    if (uses_v)
      PCRL_CHECK(V.row(g).allFinite(), "V[", g, "]: expected finite entries, got ",
                 format_vector(V.row(g).transpose()));
  }
  const T* Jp = J.data();
  const Eigen::Index stride = J.outerStride();
  const std::int64_t* gid = groups.data();
  const Eigen::Index gstride = groups.innerStride();
  const Eigen::Index mm = m * m;
  // Pass 1: the upper triangles of all G Gram matrices, one run of equal ids at a time.
  const bool parallel = m * B >= kGramParallelMinElements && max_threads() > 1;
  const int threads = parallel ? max_threads() : 1;
  std::vector<double>& scratch = group_scratch();
  const size_t need = static_cast<size_t>((threads + 1) * ng * mm + 3 * m);
  if (scratch.size() < need) scratch.resize(need);
  std::fill(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(threads * ng * mm), 0.0);
  Eigen::Index bad = -1;
  auto accumulate = [&](Eigen::Index lo, Eigen::Index hi, double* acc) -> Eigen::Index {
    Eigen::Index b = lo;
    while (b < hi) {
      const std::int64_t g = gid[b * gstride];
      if (g < 0 || g >= ng) return b;
      Eigen::Index e = b + 1;
      while (e < hi && gid[e * gstride] == g) ++e;
      gram_accumulate(Jp, stride, m, b, e, acc + g * mm);
      b = e;
    }
    return -1;
  };
  const int used = threads;
  if (!parallel) {
    bad = accumulate(0, B, scratch.data());
  } else {
    // Share t of `threads` contiguous shares of the columns goes to worker t.
    std::vector<Eigen::Index> bad_at(static_cast<size_t>(threads), -1);
    parallel_run(threads, [&](int t) {
      const Eigen::Index per = (B + threads - 1) / threads;
      const Eigen::Index lo = std::min(B, per * t);
      const Eigen::Index hi = std::min(B, lo + per);
      bad_at[static_cast<size_t>(t)] = accumulate(lo, hi, scratch.data() + static_cast<size_t>(t) * ng * mm);
    });
    for (int t = 0; t < used && bad < 0; ++t) bad = bad_at[static_cast<size_t>(t)];
    // Thread partial sums combined in thread order.
    for (int t = 1; t < used; ++t)
      for (Eigen::Index k = 0; k < ng * mm; ++k)
        scratch[static_cast<size_t>(k)] += scratch[static_cast<size_t>(t * ng * mm + k)];
  }
  PCRL_CHECK(bad < 0, "groups: expected group ids in [0, ", ng, "), got ", bad >= 0 ? gid[bad * gstride] : 0,
             " at column ", bad);
  // The m x m step of every group.
  double* cp = scratch.data() + static_cast<size_t>(threads) * ng * mm;
  double* pv = cp + ng * mm;
  bool finite = true;
  for (Eigen::Index g = 0; g < ng; ++g) {
    double* Gg = scratch.data() + g * mm;
    for (Eigen::Index i = 0; i < m; ++i)
      for (Eigen::Index j = i; j < m; ++j) {
        finite = finite && std::isfinite(Gg[i * m + j]);
        Gg[j * m + i] = Gg[i * m + j];
      }
    if (!finite) throw_nonfinite_jacobian<T>(Jp, stride, m, B, "J");
    for (Eigen::Index i = 0; i < m; ++i) {
      pv[i] = info.uses_preference ? P(g, i) : 0.0;
      pv[m + i] = uses_v ? V(g, i) : 0.0;
    }
    coeffs_unchecked(method, Gg, m, pv, pv + m, params, cp + g * m);
  }
  // Pass 2: d[b] = J[:, b]^T c_{groups[b]}, run by run.
  T* dp = d.data();
  auto combine = [&](Eigen::Index lo, Eigen::Index hi) {
    Eigen::Index b = lo;
    while (b < hi) {
      const std::int64_t g = gid[b * gstride];
      Eigen::Index e = b + 1;
      while (e < hi && gid[e * gstride] == g) ++e;
      combine_range(Jp, stride, m, cp + g * m, b, e, dp);
      b = e;
    }
  };
  if (!parallel) {
    combine(0, B);
  } else {
    parallel_run(threads, [&](int t) {
      const Eigen::Index per = (B + threads - 1) / threads;
      const Eigen::Index lo = std::min(B, per * t);
      combine(lo, std::min(B, lo + per));
    });
  }
  for (Eigen::Index g = 0; g < ng; ++g)
    for (Eigen::Index i = 0; i < m; ++i) C(g, i) = cp[g * m + i];
}

}  // namespace
}  // namespace detail

namespace {

// The parameter bit of the registry's MethodInfo::params.
constexpr unsigned bit(Param param) { return 1u << static_cast<unsigned>(param); }

}  // namespace

const std::vector<MethodInfo>& method_registry() {
  // The one table of the methods: name, whether it reads p and v, which scalar parameters.
  static const std::vector<MethodInfo> registry = {
      {Method::preco, "preco", true, true, bit(Param::lam) | bit(Param::eta)},
      {Method::ls, "ls", true, false, 0u},
      {Method::sdmgrad, "sdmgrad", true, false, bit(Param::lam)},
      {Method::epo, "epo", true, true, bit(Param::eps) | bit(Param::eta)},
      {Method::cagrad, "cagrad", true, true, bit(Param::c) | bit(Param::eta)},
      {Method::mgda, "mgda", false, false, 0u},
  };
  return registry;
}

const std::vector<std::string>& method_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const MethodInfo& info : method_registry()) out.emplace_back(info.name);
    return out;
  }();
  return names;
}

const MethodInfo& method_info(Method method) {
  for (const MethodInfo& info : method_registry())
    if (info.method == method) return info;
  detail::throw_invalid("method: expected a pcrl::Method, got the value ", static_cast<int>(method));
}

Method method_from_name(const std::string& name) {
  for (const MethodInfo& info : method_registry())
    if (name == info.name) return info.method;
  // The message lists the registry's names: method: expected one of "preco", ..., got "x".
  std::string valid;
  for (const std::string& known : method_names()) valid += (valid.empty() ? "\"" : ", \"") + known + "\"";
  detail::throw_invalid("method: expected one of ", valid, ", got \"", name, "\"");
}

const char* method_name(Method method) { return method_info(method).name; }

bool method_uses_values(Method method) { return method_info(method).uses_values; }

const char* param_name(Param param) {
  switch (param) {
    case Param::lam: return "lam";
    case Param::eps: return "eps";
    case Param::c: return "c";
    case Param::eta: return "eta";
  }
  detail::throw_invalid("param: expected a pcrl::Param, got the value ", static_cast<int>(param));
}

std::vector<std::string> method_params(Method method) {
  const MethodInfo& info = method_info(method);
  std::vector<std::string> out;
  for (Param param : {Param::lam, Param::eps, Param::c, Param::eta})
    if (info.reads(param)) out.emplace_back(param_name(param));
  return out;
}

void check_jacobian_orientation(Eigen::Index rows, Eigen::Index cols, Eigen::Index m, const char* source) {
  PCRL_CHECK(!(cols == m && rows != m), "J: expected an m x B array with one row per objective (m = ", m, ", ", source,
             "), got ", rows, " x ", cols, "; pass J.T");
}

MinNormStats direction_coeffs(Method method, const Eigen::Ref<const RowMatrixXd>& G,
                              const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                              const DirectionParams& params, Eigen::Ref<Eigen::VectorXd> c) {
  const Eigen::Index m = G.rows();
  PCRL_CHECK(m >= 2 && G.cols() == m, "G: expected a square m x m Gram matrix with m >= 2, got ", G.rows(), " x ",
             G.cols());
  PCRL_CHECK(G.allFinite(), "G: expected finite entries");
  PCRL_CHECK(c.size() == m, "c: expected ", m, " entries, got ", c.size());
  detail::check_params(method, params);
  detail::check_pv(method, m, p, v, "p", "v");
  const MethodInfo& info = method_info(method);
  // Contiguous copies of G, p and v: on the stack for m <= 16 (the toy and small-batch loops
  // call this per step), on the heap beyond.
  double stack[detail::kStackM * detail::kStackM + 3 * detail::kStackM];
  std::vector<double> heap;
  double* buf = stack;
  if (m > detail::kStackM) {
    heap.resize(static_cast<size_t>(m * m + 3 * m));
    buf = heap.data();
  }
  double* gp = buf;
  double* pp = gp + m * m;
  double* vp = pp + m;
  double* cp = vp + m;
  for (Eigen::Index i = 0; i < m; ++i) {
    for (Eigen::Index j = 0; j < m; ++j) gp[i * m + j] = G(i, j);
    pp[i] = info.uses_preference ? p[i] : 0.0;
    vp[i] = info.uses_values ? v[i] : 0.0;
  }
  const MinNormStats st = detail::coeffs_unchecked(method, gp, m, pp, vp, params, cp);
  for (Eigen::Index i = 0; i < m; ++i) c[i] = cp[i];
  return st;
}

MinNormStats direction(Method method, const Eigen::Ref<const RowMatrixXd>& J,
                       const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                       const DirectionParams& params, Eigen::Ref<Eigen::VectorXd> d, Eigen::Ref<Eigen::VectorXd> c) {
  return detail::direction_impl<double>(method, J, p, v, params, d, c);
}

MinNormStats direction(Method method, const Eigen::Ref<const RowMatrixXf>& J,
                       const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                       const DirectionParams& params, Eigen::Ref<Eigen::VectorXf> d, Eigen::Ref<Eigen::VectorXd> c) {
  return detail::direction_impl<float>(method, J, p, v, params, d, c);
}

Direction direction(Method method, const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                    const Eigen::Ref<const Eigen::VectorXd>& v, const DirectionParams& params) {
  Direction out;
  out.d.resize(J.cols());
  out.c.resize(J.rows());
  direction(method, J, p, v, params, out.d, out.c);
  return out;
}

Direction preco_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                          double lam, const Eigen::Ref<const Eigen::VectorXd>& v) {
  DirectionParams params;
  params.lam = lam;
  return direction(Method::preco, J, p, v, params);
}

Direction ls_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p) {
  return direction(Method::ls, J, p, Eigen::VectorXd::Zero(J.rows()));
}

Direction mgda_direction(const Eigen::Ref<const RowMatrixXd>& J) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(J.rows());
  return direction(Method::mgda, J, zero, zero);
}

Direction sdmgrad_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                            double lam) {
  DirectionParams params;
  params.lam = lam;
  return direction(Method::sdmgrad, J, p, Eigen::VectorXd::Zero(J.rows()), params);
}

Direction epo_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                        const Eigen::Ref<const Eigen::VectorXd>& v, double eps) {
  DirectionParams params;
  params.eps = eps;
  return direction(Method::epo, J, p, v, params);
}

Direction cagrad_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                           const Eigen::Ref<const Eigen::VectorXd>& v, double c) {
  DirectionParams params;
  params.c = c;
  return direction(Method::cagrad, J, p, v, params);
}

void group_directions(Method method, const Eigen::Ref<const RowMatrixXd>& J,
                      const Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>& groups,
                      const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const RowMatrixXd>& V,
                      const DirectionParams& params, Eigen::Ref<Eigen::VectorXd> d, Eigen::Ref<RowMatrixXd> C) {
  detail::group_impl<double>(method, J, groups, P, V, params, d, C);
}

void group_directions(Method method, const Eigen::Ref<const RowMatrixXf>& J,
                      const Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>& groups,
                      const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const RowMatrixXd>& V,
                      const DirectionParams& params, Eigen::Ref<Eigen::VectorXf> d, Eigen::Ref<RowMatrixXd> C) {
  detail::group_impl<float>(method, J, groups, P, V, params, d, C);
}

GroupDirections group_directions(Method method, const Eigen::Ref<const RowMatrixXd>& J,
                                 const Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>& groups,
                                 const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const RowMatrixXd>& V,
                                 const DirectionParams& params) {
  GroupDirections out;
  out.d.resize(J.cols());
  out.C.resize(P.rows(), J.rows());
  group_directions(method, J, groups, P, V, params, out.d, out.C);
  return out;
}

}  // namespace pcrl
