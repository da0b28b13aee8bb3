#pragma once
/// \file similarity.hpp
/// Similarity between a preference p and a value vector v (paper Sec. 4, App. F).
///
/// Psi(p, v) = -1/2 || d(v, p) p - v ||^2 with d(v, p) = max_i v_i / p_i (Definition 4.1, eq. 8).
///
/// Conventions pcrl fixes where the paper is silent:
/// - Zero entries of p (the test grid has them): the max in d(v, p) runs over the support
///   {i : p_i > 0} only. A component with p_i = 0 then contributes v_i^2 to ||d p - v||^2,
///   i.e. Psi pulls v_i towards 0 (the ray along p has a zero there), and that component of
///   psi_grad is -v_i. On the open simplex (how training samples p) psi_grad is >= 0
///   componentwise; with zeros in p it is >= 0 on the support and -v_i off it.
/// - Ties in the max are broken towards the smallest index (this matters only for
///   psi_exact_grad, whose value jumps across a tie; Psi itself is continuous).
/// - v = 0: Psi = 0 and every gradient below is the zero vector, except psi_prime_grad,
///   which returns p. The cosine similarity of v = 0 is defined as 0.
/// Every function validates its input (check_preference for p, finite v of the same length)
/// and throws std::invalid_argument naming the argument otherwise.

#include <Eigen/Core>

namespace pcrl {

/// Returns Psi(p, v) = -1/2 ||d(v, p) p - v||^2 (eq. 8), <= 0, with 0 iff v lies on the ray along p.
double psi(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v);

/// Writes into `out` the similarity gradient pcrl uses, eq. 44: d(v, p) p - v.
/// This is the gradient the paper's method and Lemma 4.1 use (non-negative on the open
/// simplex, so g_s = J^T psi_grad is a non-negative combination of the objective gradients).
/// It is NOT the exact derivative of eq. 8: that one has an extra -(r.p)/p_k at the argmax
/// component k (see psi_exact_grad).
void psi_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
              Eigen::Ref<Eigen::VectorXd> out);

/// Returns the eq. 44 similarity gradient d(v, p) p - v (see the overload above).
Eigen::VectorXd psi_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v);

/// Writes into `out` the exact derivative of eq. 8 with respect to v away from ties:
/// r - (r.p / p_k) e_k with r = d(v, p) p - v and k the argmax of v_i / p_i over the support.
void psi_exact_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                    Eigen::Ref<Eigen::VectorXd> out);

/// Returns the exact derivative of eq. 8 (see the overload above).
Eigen::VectorXd psi_exact_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v);

/// Writes into `out` the convex-coefficient similarity gradient of App. F.2 (eq. 38), as the
/// text intends: a p + (1 - a) r / ||r||_1 with a = exp(-(1 - CS(p, v)) / eta) in (0, 1], so the
/// weight on p goes to 1 as CS -> 1 (eq. 38 as printed has exp(+(1 - CS)/eta) >= 1, which is
/// not a convex weight). r is psi_grad with its negative components (possible only where
/// p_i = 0 and v_i > 0) clipped to 0; when r is 0 the normalised term is replaced by p.
/// The result is always on the simplex. Requires eta > 0.
void psi_prime_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v, double eta,
                    Eigen::Ref<Eigen::VectorXd> out);

/// Returns the App. F.2 convex-coefficient similarity gradient (see the overload above).
Eigen::VectorXd psi_prime_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                               double eta);

/// Returns the cosine similarity p.v / (||p|| ||v||) in [-1, 1], and 0 when v = 0.
double cosine_similarity(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v);

/// Writes into `out` the derivative of cosine_similarity(p, v) with respect to v:
/// p / (||p|| ||v||) - CS(p, v) v / ||v||^2; the zero vector when v = 0.
void cosine_similarity_grad(const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                            Eigen::Ref<Eigen::VectorXd> out);

/// Returns the derivative of cosine_similarity(p, v) with respect to v (see the overload above).
Eigen::VectorXd cosine_similarity_grad(const Eigen::Ref<const Eigen::VectorXd>& p,
                                       const Eigen::Ref<const Eigen::VectorXd>& v);

namespace detail {
/// Writes eq. 44, d(v, p) p - v, for already validated p and v of m entries (no checks).
void psi_grad_unchecked(const double* p, const double* v, Eigen::Index m, double* out);
/// Returns the cosine similarity of already validated p and v (0 when v = 0).
double cosine_unchecked(const double* p, const double* v, Eigen::Index m);
/// Writes psi_prime_grad(p, v, eta) for already validated p and v of m entries and eta > 0 (no checks).
void psi_prime_grad_unchecked(const double* p, const double* v, Eigen::Index m, double eta, double* out);
}  // namespace detail

}  // namespace pcrl
