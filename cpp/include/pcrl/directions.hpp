#pragma once
/// \file directions.hpp
/// Update directions of PCRL (paper Sec. 3.2 and App. B), all from the Gram matrix.
///
/// J is the m x B policy-level Jacobian (row i: gradient of objective i, B >= 1, m >= 2);
/// every method finds m coefficients c and returns the direction d = J^T c, so a direction
/// costs one pass over J for G = J J^T (gram.hpp), an m x m problem, and one pass for d.
/// Objectives are maximised: d is an ascent direction. u = psi_grad(p, v) (eq. 44) gives the
/// similarity gradient g_s = J^T u; with DirectionParams::eta > 0, u = psi_prime_grad(p, v, eta)
/// instead (App. F.2, eq. 38: a convex combination of p and the l1-normalised eq. 44, the
/// variant of Theorem 4.2), for every method that reads v. The coefficients of each method:
/// - preco   (eq. 6-7):   w* = argmin_w ||J^T w + lam g_s||, c = w* + lam u.
/// - ls      (App. B.1):  c = p.
/// - mgda    (eq. 17):    c = argmin_w ||J^T w|| over the simplex.
/// - sdmgrad (eq. 14-15): w* = argmin_w ||J^T w + lam J^T p||, c = w* + lam p.
/// - epo     (eq. 16-17): c = u (similarity gradient) while 1 - CS(p, v) > eps, else the MGDA
///                        weights. The switch tests the cosine similarity CS, one of the two
///                        choices eq. 16-17 allow; the direction in the first mode uses Psi (eq. 44).
///                        v = 0 has CS = 0, so it is in the first mode, where u = 0 gives d = 0.
/// - cagrad  (eq. 19):    d = argmax_d min_i g_i^T d s.t. ||d - g_s|| <= c_ball ||g_s||, solved
///                        through its dual on the simplex, min_w w^T G u + rho ||J^T w|| with
///                        rho = c_ball ||g_s||; then c = u + (rho / ||J^T w*||) w*. (eq. 19 has no
///                        1/(1 + c^2) rescaling, so pcrl applies none.) When g_s = 0 (v aligned
///                        with p, or v = 0) the ball is the point 0 and d = 0.
/// Inputs are validated (shapes, finiteness, p on the simplex, lam >= 0, eps >= 0, c_ball >= 0)
/// with std::invalid_argument naming the argument. Nothing mutates its inputs.

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "pcrl/min_norm.hpp"
#include "pcrl/simplex.hpp"

namespace pcrl {

/// The update methods of the PCRL scheme.
enum class Method { preco, ls, mgda, sdmgrad, epo, cagrad };

/// The scalar fields of DirectionParams that a method can read (the solver options aside).
enum class Param { lam, eps, c, eta };

/// One entry of the method registry: a method, its name and what it reads besides J.
struct MethodInfo {
  /// The method.
  Method method;
  /// Its lower-case name, the one method_from_name accepts.
  const char* name;
  /// Whether it reads the preference p (every method but mgda).
  bool uses_preference;
  /// Whether it reads the value estimate v (preco, epo and cagrad).
  bool uses_values;
  /// Bit k is set when it reads the Param with value k; see reads().
  unsigned params;

  /// Returns whether the method reads the scalar parameter `param`.
  bool reads(Param param) const { return ((params >> static_cast<unsigned>(param)) & 1u) != 0; }
};

/// Returns the method registry, the one place that names the methods, in the documented order
/// preco, ls, sdmgrad, epo, cagrad, mgda. Reads: preco lam, eta; ls nothing; sdmgrad lam;
/// epo eps, eta; cagrad c, eta; mgda nothing (eta only matters to the methods that read v).
const std::vector<MethodInfo>& method_registry();

/// Returns the names of the methods in the registry's order.
const std::vector<std::string>& method_names();

/// Returns the registry entry of `method`.
const MethodInfo& method_info(Method method);

/// Returns the Method named `name` (one of method_names()); throws std::invalid_argument listing them otherwise.
Method method_from_name(const std::string& name);

/// Returns the lower-case name of a Method (the inverse of method_from_name).
const char* method_name(Method method);

/// Whether a method reads the value estimate v (preco, epo, cagrad do; ls, mgda, sdmgrad do not).
bool method_uses_values(Method method);

/// Returns the name of a scalar parameter: "lam", "eps", "c" or "eta" (the DirectionParams field).
const char* param_name(Param param);

/// Returns the names of the scalar parameters `method` reads, in the order lam, eps, c, eta.
std::vector<std::string> method_params(Method method);

/// Throws std::invalid_argument saying "pass J.T" when a Jacobian of rows x cols looks transposed
/// against the m objectives of the preference: cols == m != rows. `source` says in the message where
/// m comes from ("the length of p", "the columns of P").
void check_jacobian_orientation(Eigen::Index rows, Eigen::Index cols, Eigen::Index m, const char* source);

/// The scalar parameters of the methods; each method reads only its own.
struct DirectionParams {
  /// Weight lam >= 0 of the similarity (preco) or LS (sdmgrad) gradient.
  double lam = 1.0;
  /// EPO's alignment threshold eps >= 0 on 1 - CS(p, v).
  double eps = 1e-4;
  /// CAGrad's ball radius factor c >= 0 (the paper uses 0 < c < 1).
  double c = 0.5;
  /// Similarity gradient of preco, epo and cagrad: 0 selects eq. 44 (psi_grad), a temperature
  /// eta > 0 selects App. F.2's eq. 38 (psi_prime_grad with that eta).
  double eta = 0.0;
  /// Options of the inner min-norm solver.
  MinNormOptions solver = MinNormOptions();
};

/// A direction d = J^T c together with its coefficients c.
struct Direction {
  /// The direction, one entry per column of J.
  Eigen::VectorXd d;
  /// The m coefficients with d = J^T c.
  Eigen::VectorXd c;
};

/// A float32 direction d = J^T c together with its float64 coefficients c.
struct DirectionF {
  /// The direction, one entry per column of J, in float32.
  Eigen::VectorXf d;
  /// The m coefficients with d = J^T c.
  Eigen::VectorXd c;
};

/// The directions of a batch mixing several preferences, with one coefficient row per group.
struct GroupDirections {
  /// The direction, one entry per column of J.
  Eigen::VectorXd d;
  /// G x m coefficients: row g holds c_g, and d[b] = J[:, b]^T c_{groups[b]}.
  RowMatrixXd C;
};

// ---- coefficients from the Gram matrix (the m x m step, allocation-free for m <= 16) ----

/// Writes the coefficients c (m entries) of `method` for the Gram matrix G = J J^T (m x m),
/// preference p and value estimate v (m entries each; a p or v the method does not read, see
/// method_info, may instead be empty, 0 entries). Returns the inner min-norm
/// statistics (zeros for ls, and for epo in similarity mode).
MinNormStats direction_coeffs(Method method, const Eigen::Ref<const RowMatrixXd>& G,
                              const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                              const DirectionParams& params, Eigen::Ref<Eigen::VectorXd> c);

// ---- full directions: gram pass, coefficients, combine pass ----

/// Writes the direction d (B entries) and coefficients c (m entries) of `method` for a float64
/// Jacobian J (m x B). See direction_coeffs for p, v and params.
MinNormStats direction(Method method, const Eigen::Ref<const RowMatrixXd>& J,
                       const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                       const DirectionParams& params, Eigen::Ref<Eigen::VectorXd> d, Eigen::Ref<Eigen::VectorXd> c);

/// Writes the float32 direction d and float64 coefficients c of `method` for a float32 Jacobian.
/// d is J^T c rounded to float32: an entry beyond float32's range (|J^T c| > 3.4e38, e.g. with
/// value estimates near 1e38) becomes +-inf, as a float32 cast would make it.
MinNormStats direction(Method method, const Eigen::Ref<const RowMatrixXf>& J,
                       const Eigen::Ref<const Eigen::VectorXd>& p, const Eigen::Ref<const Eigen::VectorXd>& v,
                       const DirectionParams& params, Eigen::Ref<Eigen::VectorXf> d, Eigen::Ref<Eigen::VectorXd> c);

/// Returns the direction and coefficients of `method` for a float64 Jacobian J (m x B).
Direction direction(Method method, const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                    const Eigen::Ref<const Eigen::VectorXd>& v, const DirectionParams& params = DirectionParams());

/// Returns the PreCo direction (eq. 6-7) for preference p, similarity weight lam >= 0 and value estimate v.
Direction preco_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                          double lam, const Eigen::Ref<const Eigen::VectorXd>& v);

/// Returns the linear-scalarisation direction J^T p (App. B.1).
Direction ls_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p);

/// Returns the MGDA direction: the min-norm point of the convex hull of the rows of J (eq. 17).
Direction mgda_direction(const Eigen::Ref<const RowMatrixXd>& J);

/// Returns the SDMGrad direction (eq. 14-15) for preference p and weight lam >= 0.
Direction sdmgrad_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                            double lam);

/// Returns the EPO-style direction (eq. 16-17): J^T psi_grad(p, v) while 1 - CS(p, v) > eps, else MGDA.
Direction epo_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                        const Eigen::Ref<const Eigen::VectorXd>& v, double eps);

/// Returns the CAGrad-style direction (eq. 19) with ball radius factor c >= 0 around g_s.
Direction cagrad_direction(const Eigen::Ref<const RowMatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& p,
                           const Eigen::Ref<const Eigen::VectorXd>& v, double c);

// ---- a batch mixing several preferences: two passes over J in total ----

/// Writes the directions of a batch whose column b belongs to group groups[b] in [0, G):
/// for each group g, c_g = coefficients of `method` from the columns of that group with
/// preference P.row(g) and value estimate V.row(g), stored in C.row(g); then
/// d[b] = J[:, b]^T c_{groups[b]}. P and V are G x m (V is read only by methods that use
/// values; V may be empty, 0 x 0, for methods that do not). A group with no column gets the
/// coefficients of a zero Jacobian. One pass over
/// J builds all G Gram matrices, one pass writes d; both use pcrl's thread pool for large batches
/// (m * B >= kGramParallelMinElements), each of max_threads() workers summing a contiguous share
/// of the columns, so there the last bits of C can depend on max_threads().
void group_directions(Method method, const Eigen::Ref<const RowMatrixXd>& J,
                      const Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>& groups,
                      const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const RowMatrixXd>& V,
                      const DirectionParams& params, Eigen::Ref<Eigen::VectorXd> d, Eigen::Ref<RowMatrixXd> C);

/// Writes the float32 directions of a batch mixing several preferences (see the double overload).
void group_directions(Method method, const Eigen::Ref<const RowMatrixXf>& J,
                      const Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>& groups,
                      const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const RowMatrixXd>& V,
                      const DirectionParams& params, Eigen::Ref<Eigen::VectorXf> d, Eigen::Ref<RowMatrixXd> C);

/// Returns the directions and per-group coefficients of a float64 batch mixing several preferences.
GroupDirections group_directions(Method method, const Eigen::Ref<const RowMatrixXd>& J,
                                 const Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>& groups,
                                 const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const RowMatrixXd>& V,
                                 const DirectionParams& params = DirectionParams());

namespace detail {
/// The m x m step on validated inputs (G contiguous row-major m x m Gram matrix, p and v of m
/// entries, c written): what direction_coeffs does after its checks.
MinNormStats coeffs_unchecked(Method method, const double* G, Eigen::Index m, const double* p, const double* v,
                              const DirectionParams& params, double* c);
}  // namespace detail

}  // namespace pcrl
