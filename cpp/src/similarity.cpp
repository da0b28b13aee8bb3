// Similarity between a preference and a value vector: Psi (eq. 8), its gradients, Psi' and cosine.
#include "pcrl/similarity.hpp"

#include <cmath>

#include "pcrl/check.hpp"
#include "pcrl/simplex.hpp"

namespace pcrl {
namespace detail {
namespace {

// Validates p (a preference) and v (finite, same length).
void check_pair(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v) {
  check_preference(p, "p");
  PCRL_CHECK(v.size() == p.size(), "v: expected ", p.size(), " entries (one per objective, like p), got ", v.size());
  PCRL_CHECK(v.allFinite(), "v: expected finite entries, got ", format_vector(v));
}

// Validates the output length.
void check_out(const Eigen::Ref<Eigen::VectorXd>& out, Eigen::Index m) {
  PCRL_CHECK(out.size() == m, "out: expected ", m, " entries, got ", out.size());
}

// d(v, p) = max over the support of v_i / p_i, and its argmax (smallest index on ties).
double ratio_max(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                 Eigen::Index* argmax) {
  double best = 0.0;
  Eigen::Index k = -1;
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    if (p[i] > 0.0) {
      const double r = v[i] / p[i];
      if (k < 0 || r > best) {
        best = r;
        k = i;
      }
    }
  }
  *argmax = k;
  return best;
}

// r = d(v, p) p - v (eq. 44), written into out; returns the argmax k.
Eigen::Index residual(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                      Eigen::Ref<Eigen::VectorXd> out) {
  Eigen::Index k = 0;
  const double d = ratio_max(p, v, &k);
  for (Eigen::Index i = 0; i < p.size(); ++i) out[i] = d * p[i] - v[i];
  // The argmax component is exactly zero by construction; remove its rounding error.
  out[k] = 0.0;
  return k;
}

// The power of two at or just above |x| (x > 0): dividing by it is exact.
double pow2_scale(double x) {
  int e = 0;
  std::frexp(x, &e);
  return std::ldexp(1.0, e);
}

// Cosine similarity of validated inputs, 0 when v = 0. Both vectors are divided by a power of
// two near their largest magnitude first: the cosine is scale invariant and the division is
// exact, so ordinary inputs give the same bits as the unscaled formula, while no square
// overflows whatever the magnitudes (found by tests/fuzz: |v| ~ 1e160 gave a cosine of 0).
double cosine(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v) {
  const double mv = v.cwiseAbs().maxCoeff();
  const double mp = p.cwiseAbs().maxCoeff();
  if (mv == 0.0 || mp == 0.0) return 0.0;
  const double sv = pow2_scale(mv), sp = pow2_scale(mp);
  const Eigen::VectorXd ps = p / sp, vs = v / sv;
  const double c = ps.dot(vs) / (ps.norm() * vs.norm());
  return std::min(1.0, std::max(-1.0, c));
}

// Throws the error of a similarity whose result left double's range for finite p and v.
[[noreturn]] void throw_overflow(const char* what, const Eigen::Ref<const Eigen::VectorXd>& p,
                                 const Eigen::Ref<const Eigen::VectorXd>& v) {
  throw_invalid("v: expected value estimates for which ", what,
                " fits in double (no |v_i / p_i| near 1e154 or above; for the cosine gradient, no |v| near 1e-308), "
                "got p = ",
                format_vector(p), ", v = ", format_vector(v));
}

// Throws throw_overflow's error unless every entry of out is finite.
void check_finite_result(const char* what, const Eigen::Ref<const Eigen::VectorXd>& p,
                         const Eigen::Ref<const Eigen::VectorXd>& v, const Eigen::Ref<const Eigen::VectorXd>& out) {
  if (!out.allFinite()) throw_overflow(what, p, v);
}

}  // namespace

void psi_grad_unchecked(const double* p, const double* v, Eigen::Index m, double* out) {
  Eigen::Map<const Eigen::VectorXd> pm(p, m), vm(v, m);
  Eigen::Map<Eigen::VectorXd> om(out, m);
  residual(pm, vm, om);
}

double cosine_unchecked(const double* p, const double* v, Eigen::Index m) {
  Eigen::Map<const Eigen::VectorXd> pm(p, m), vm(v, m);
  return cosine(pm, vm);
}

void psi_prime_grad_unchecked(const double* p, const double* v, Eigen::Index m, double eta, double* out) {
  Eigen::Map<const Eigen::VectorXd> pm(p, m), vm(v, m);
  Eigen::Map<Eigen::VectorXd> om(out, m);
  const double a = std::exp(-(1.0 - cosine(pm, vm)) / eta);
  // r+ = eq. 44 with negative components (only where p_i = 0) clipped, normalised in l1.
  residual(pm, vm, om);
  double l1 = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    om[i] = std::max(om[i], 0.0);
    l1 += om[i];
  }
  if (!(l1 > 0.0)) {
    om = pm;
    return;
  }
  // Convex combination of p and r+ / ||r+||_1.
  for (Eigen::Index i = 0; i < m; ++i) om[i] = a * pm[i] + (1.0 - a) * (om[i] / l1);
}

}  // namespace detail

double psi(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v) {
  detail::check_pair(p, v);
  Eigen::Index k = 0;
  const double d = detail::ratio_max(p, v, &k);
  // -1/2 ||d p - v||^2 summed directly (the argmax term is zero).
  double s = 0.0;
  double largest = 0.0;
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    if (i == k) continue;
    const double r = d * p[i] - v[i];
    s += r * r;
    largest = std::max(largest, std::fabs(r));
  }
  if (std::isfinite(s)) return -0.5 * s;
  // A square overflowed: the same sum scaled by the largest residual, when it fits at all.
  if (std::isfinite(largest) && largest > 0.0) {
    double t = 0.0;
    for (Eigen::Index i = 0; i < p.size(); ++i) {
      if (i == k) continue;
      const double r = (d * p[i] - v[i]) / largest;
      t += r * r;
    }
    const double scaled = -(0.5 * largest) * largest * t;
    if (std::isfinite(scaled)) return scaled;
  }
  detail::throw_overflow("Psi", p, v);
}

void psi_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
              Eigen::Ref<Eigen::VectorXd> out) {
  detail::check_pair(p, v);
  detail::check_out(out, p.size());
  detail::residual(p, v, out);
  detail::check_finite_result("psi_grad", p, v, out);
}

Eigen::VectorXd psi_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v) {
  Eigen::VectorXd out(p.size());
  psi_grad(p, v, out);
  return out;
}

void psi_exact_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                    Eigen::Ref<Eigen::VectorXd> out) {
  detail::check_pair(p, v);
  detail::check_out(out, p.size());
  // d Psi / d v_j = r_j - (r.p) (d d / d v_j), and d d / d v_j = [j == k] / p_k.
  const Eigen::Index k = detail::residual(p, v, out);
  const double rp = out.dot(p);
  out[k] -= rp / p[k];
  detail::check_finite_result("psi_exact_grad", p, v, out);
}

Eigen::VectorXd psi_exact_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v) {
  Eigen::VectorXd out(p.size());
  psi_exact_grad(p, v, out);
  return out;
}

void psi_prime_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v, double eta,
                    Eigen::Ref<Eigen::VectorXd> out) {
  detail::check_pair(p, v);
  detail::check_out(out, p.size());
  PCRL_CHECK(std::isfinite(eta) && eta > 0.0, "eta: expected a finite temperature > 0, got ", eta);
  // Eigen::Ref<VectorXd> is contiguous (inner stride 1), so the raw pointers are the vectors.
  detail::psi_prime_grad_unchecked(p.data(), v.data(), p.size(), eta, out.data());
  detail::check_finite_result("psi_prime_grad", p, v, out);
}

Eigen::VectorXd psi_prime_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                               double eta) {
  Eigen::VectorXd out(p.size());
  psi_prime_grad(p, v, eta, out);
  return out;
}

double cosine_similarity(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v) {
  detail::check_pair(p, v);
  return detail::cosine(p, v);
}

void cosine_similarity_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                            Eigen::Ref<Eigen::VectorXd> out) {
  detail::check_pair(p, v);
  detail::check_out(out, p.size());
  const double mv = v.cwiseAbs().maxCoeff();
  const double mp = p.cwiseAbs().maxCoeff();
  if (mv == 0.0 || mp == 0.0) {
    out.setZero();
    return;
  }
  const double sv = detail::pow2_scale(mv), sp = detail::pow2_scale(mp);
  // d/dv (p.v / (|p| |v|)) = p / (|p| |v|) - (p.v / (|p| |v|)) v / |v|^2, computed on v / sv and
  // p / sp (powers of two: exact; no square can overflow), then divided by sv (it scales as 1 / |v|).
  const Eigen::VectorXd ps = p / sp, vs = v / sv;
  const double np = ps.norm(), nv = vs.norm();
  const double cs = ps.dot(vs) / (np * nv);
  for (Eigen::Index i = 0; i < p.size(); ++i) out[i] = (ps[i] / (np * nv) - cs * vs[i] / (nv * nv)) / sv;
  detail::check_finite_result("cosine_similarity_grad", p, v, out);
}

Eigen::VectorXd cosine_similarity_grad(const Eigen::Ref<const Eigen::VectorXd>& p,
                                       const Eigen::Ref<const Eigen::VectorXd>& v) {
  Eigen::VectorXd out(p.size());
  cosine_similarity_grad(p, v, out);
  return out;
}

}  // namespace pcrl
