// Python bindings of pcrl's multi-objective core: simplex, similarity, Gram, min-norm, directions.
// Only conversion and shape checks live here (with the GIL held); the numerics and value checks
// are the core's, run with the GIL released for the batch-sized work.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <limits>
#include <optional>
#include <sstream>
#include <string>

#include "bind.hpp"
#include "pcrl/directions.hpp"
#include "pcrl/gram.hpp"
#include "pcrl/min_norm.hpp"
#include "pcrl/similarity.hpp"
#include "pcrl/simplex.hpp"

namespace py = pybind11;

namespace pcrl {
namespace {

// A numeric numpy view of obj: numpy arrays as they are, anything else through numpy.asarray
// (CPU torch tensors, lists, objects with __array__).
py::array as_numpy(py::handle obj, const char* name) {
  if (py::isinstance<py::array>(obj)) return py::reinterpret_borrow<py::array>(obj);
  try {
    return py::module_::import("numpy").attr("asarray")(obj);
  } catch (py::error_already_set& e) {
    throw py::value_error(std::string(name) + ": expected an array-like (numpy array, CPU tensor, list), got " +
                          std::string(py::str(py::type::of(obj).attr("__name__"))) + " (" + e.what() + ")");
  }
}

// Whether an array's dtype is a real number type (bool, complex and objects are refused).
void check_real(const py::array& a, const char* name) {
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::value_error(std::string(name) + ": expected a real-valued array, got dtype " +
                          std::string(py::str(a.dtype())));
}

// Describes a shape as "(a, b)" for messages.
std::string shape_of(const py::array& a) {
  std::ostringstream os;
  os << '(';
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i) << (a.ndim() == 1 ? "," : "");
  os << ')';
  return os.str();
}

// A 1-D float64 vector (a copy: these are m entries).
Eigen::VectorXd vector_arg(py::handle obj, const char* name) {
  py::array a = as_numpy(obj, name);
  check_real(a, name);
  if (a.ndim() != 1) throw py::value_error(std::string(name) + ": expected a 1-D array, got shape " + shape_of(a));
  auto d = py::array_t<double, py::array::forcecast>::ensure(a);
  Eigen::VectorXd out(d.shape(0));
  for (py::ssize_t i = 0; i < d.shape(0); ++i) out[i] = d.at(i);
  return out;
}

// A 2-D float64 C-contiguous array (zero-copy when it already is one).
py::array_t<double, py::array::c_style> matrix_arg(py::handle obj, const char* name) {
  py::array a = as_numpy(obj, name);
  check_real(a, name);
  if (a.ndim() != 2) throw py::value_error(std::string(name) + ": expected a 2-D array, got shape " + shape_of(a));
  return py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
}

// A Jacobian (m, B): float32 or float64 C-contiguous used in place; other real dtypes and
// layouts are converted once (to float64, or to contiguous float32 for a strided float32).
py::array jacobian_arg(py::handle obj, const char* name = "J") {
  py::array a = as_numpy(obj, name);
  check_real(a, name);
  if (a.ndim() != 2)
    throw py::value_error(std::string(name) +
                          ": expected a 2-D array of shape (m, B), one row per objective, got shape " + shape_of(a));
  if (a.shape(0) < 2)
    throw py::value_error(std::string(name) + ": expected m >= 2 rows (one per objective), got shape " + shape_of(a));
  if (a.shape(1) < 1) throw py::value_error(std::string(name) + ": expected B >= 1 columns, got shape " + shape_of(a));
  if (a.dtype().is(py::dtype::of<float>()))
    return py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
  return py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
}

bool is_float32(const py::array& a) { return a.dtype().is(py::dtype::of<float>()); }

// with_jacobian for a Jacobian of scalar type T.
template <typename T, typename Body>
py::array with_jacobian_as(const py::array& J, py::ssize_t n, const Body& body) {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  const Eigen::Map<const Matrix> Jm(static_cast<const T*>(J.data()), J.shape(0), J.shape(1));
  py::array_t<T> out(n);
  Eigen::Map<Vector> dm(out.mutable_data(), n);
  {
    py::gil_scoped_release release;
    body(Jm, dm);
  }
  return out;
}

// The one float32 / float64 dispatch of the bindings: runs body(Jm, dm) on a checked Jacobian J
// with the GIL released (every check is done by then), where Jm is a zero-copy Eigen view of J and
// dm a view of a new output vector of n entries with J's dtype (n = 0 when there is none). Returns
// that output vector.
template <typename Body>
py::array with_jacobian(const py::array& J, py::ssize_t n, const Body& body) {
  if (is_float32(J)) return with_jacobian_as<float>(J, n, body);
  return with_jacobian_as<double>(J, n, body);
}

// A required argument that Python let default to None.
void require(const py::object& obj, const char* func, const std::string& what) {
  if (obj.is_none()) throw py::type_error(std::string(func) + "() missing required argument " + what);
}

// Runs one method on J (zero-copy), returning d with J's dtype, or (d, c) when asked.
py::object run_direction(Method method, py::handle J_obj, const Eigen::VectorXd& p, const Eigen::VectorXd& v,
                         const DirectionParams& params, bool return_coeffs) {
  py::array J = jacobian_arg(J_obj);
  const Eigen::Index m = J.shape(0), B = J.shape(1);
  py::array_t<double> c(m);
  Eigen::Map<Eigen::VectorXd> cm(c.mutable_data(), m);
  py::array d = with_jacobian(J, B, [&](const auto& Jm, auto& dm) { direction(method, Jm, p, v, params, dm, cm); });
  if (return_coeffs) return py::make_tuple(d, c);
  return std::move(d);
}

// A method's registry entry as Python sees it: {"name", "uses_preference", "uses_values", "params"}.
py::dict info_dict(const MethodInfo& info) {
  py::dict out;
  out["name"] = info.name;
  out["uses_preference"] = info.uses_preference;
  out["uses_values"] = info.uses_values;
  out["params"] = py::tuple(py::cast(method_params(info.method)));
  return out;
}

}  // namespace

void bind_moo(py::module_& m) {
  // ---- simplex ----
  m.def(
      "project_simplex", [](py::handle x) { return project_simplex(vector_arg(x, "x")); }, py::arg("x"),
      "Euclidean projection of x (m >= 2 finite entries) onto the probability simplex; returns (m,) float64.");
  m.def(
      "sample_preferences",
      [](Eigen::Index n, Eigen::Index mm, py::int_ seed) {
        if (py::int_(0) > seed || seed >= py::int_(py::module_::import("builtins").attr("pow")(2, 64)))
          throw py::value_error("seed: expected an integer in [0, 2**64), got " + std::string(py::str(seed)));
        const auto s = seed.cast<std::uint64_t>();
        RowMatrixXd out;
        {
          py::gil_scoped_release release;
          out = sample_preferences(n, mm, s);
        }
        return out;
      },
      py::arg("n"), py::arg("m"), py::arg("seed"),
      "(n, m) float64 preferences drawn uniformly on the simplex (Dirichlet(1)), fully determined by seed.");
  m.def(
      "preference_grid", [](Eigen::Index mm, double resolution) { return preference_grid(mm, resolution); },
      py::arg("m"), py::arg("resolution") = 0.1,
      "(K, m) float64 grid of preferences whose entries are multiples of resolution = 1/k, zeros included, in\n"
      "ascending lexicographic order. K = 66, 286, 1001, 3003 for m = 3..6 at 0.1 (the paper's App. D test set).");

  // ---- similarity ----
  m.def(
      "psi", [](py::handle p, py::handle v) { return psi(vector_arg(p, "p"), vector_arg(v, "v")); }, py::arg("p"),
      py::arg("v"),
      "Psi(p, v) = -1/2 ||max_i(v_i/p_i) p - v||^2 (Definition 4.1, eq. 8); the max runs over the p_i > 0.");
  m.def(
      "psi_grad", [](py::handle p, py::handle v) { return psi_grad(vector_arg(p, "p"), vector_arg(v, "v")); },
      py::arg("p"), py::arg("v"),
      "The similarity gradient of eq. 44, max_i(v_i/p_i) p - v: non-negative on the open simplex, -v_i where\n"
      "p_i = 0. Not the exact derivative of eq. 8 (see psi_exact_grad).");
  m.def(
      "psi_exact_grad",
      [](py::handle p, py::handle v) { return psi_exact_grad(vector_arg(p, "p"), vector_arg(v, "v")); }, py::arg("p"),
      py::arg("v"), "The exact derivative of eq. 8 in v: psi_grad with -(r.p)/p_k added at the argmax component k.");
  m.def(
      "psi_prime_grad",
      [](py::handle p, py::handle v, double eta) {
        return psi_prime_grad(vector_arg(p, "p"), vector_arg(v, "v"), eta);
      },
      py::arg("p"), py::arg("v"), py::arg("eta"),
      "App. F.2's convex-coefficient gradient a p + (1 - a) r/||r||_1, a = exp(-(1 - CS(p, v))/eta): always on the\n"
      "simplex (eq. 38 with the sign of the exponent that makes a a convex weight). eta > 0.");
  m.def(
      "cosine_similarity",
      [](py::handle p, py::handle v) { return cosine_similarity(vector_arg(p, "p"), vector_arg(v, "v")); },
      py::arg("p"), py::arg("v"), "Cosine similarity p.v / (||p|| ||v||); 0 when v = 0.");
  m.def(
      "cosine_similarity_grad",
      [](py::handle p, py::handle v) { return cosine_similarity_grad(vector_arg(p, "p"), vector_arg(v, "v")); },
      py::arg("p"), py::arg("v"), "Derivative of cosine_similarity(p, v) with respect to v; zeros when v = 0.");

  // ---- gram ----
  m.def(
      "gram",
      [](py::handle J_obj) {
        py::array J = jacobian_arg(J_obj);
        const Eigen::Index mm = J.shape(0);
        py::array_t<double> G({mm, mm});
        Eigen::Map<RowMatrixXd> Gm(G.mutable_data(), mm, mm);
        with_jacobian(J, 0, [&](const auto& Jm, auto&) { gram(Jm, Gm); });
        return G;
      },
      py::arg("J"),
      "G = J J^T, (m, m) float64, of a Jacobian J (m, B) float32 or float64 (accumulated in float64, one pass).");

  // ---- min-norm ----
  py::class_<MinNormResult>(m, "MinNormResult", "Result of min_norm: weights w and solver statistics.")
      .def_readonly("w", &MinNormResult::w, "The minimiser on the simplex, (m,) float64.")
      .def_readonly("iterations", &MinNormResult::iterations, "Iterations used (0 for the m = 2 closed form).")
      .def_readonly("converged", &MinNormResult::converged, "Whether the Frank-Wolfe gap reached tol.")
      .def_readonly("objective", &MinNormResult::objective, "w^T G w + 2 lam w^T G u at w.")
      .def_readonly("gap", &MinNormResult::gap, "The final Frank-Wolfe gap.")
      .def("__repr__", [](const MinNormResult& r) {
        std::ostringstream os;
        os.precision(12);
        os << "MinNormResult(w=" << detail::format_vector(r.w) << ", iterations=" << r.iterations
           << ", converged=" << (r.converged ? "True" : "False") << ", objective=" << r.objective << ")";
        return os.str();
      });
  m.def(
      "min_norm",
      [](py::handle G_obj, py::object u_obj, double lam, double tol, int max_iter) {
        auto G = matrix_arg(G_obj, "G");
        const Eigen::Index mm = G.shape(0);
        if (G.shape(1) != mm || mm < 2)
          throw py::value_error("G: expected a square (m, m) array with m >= 2, got shape " + shape_of(G));
        Eigen::VectorXd u = Eigen::VectorXd::Zero(mm);
        if (u_obj.is_none()) {
          if (lam != 0.0) throw py::value_error("u: required when lam != 0 (the problem is w^T G w + 2 lam w^T G u)");
        } else {
          u = vector_arg(u_obj, "u");
        }
        MinNormOptions opt;
        opt.tol = tol;
        opt.max_iter = max_iter;
        Eigen::Map<const RowMatrixXd> Gm(G.data(), mm, mm);
        return min_norm(Gm, u, lam, opt);
      },
      py::arg("G"), py::arg("u") = py::none(), py::arg("lam") = 0.0, py::kw_only(), py::arg("tol") = 1e-12,
      py::arg("max_iter") = 1000,
      "argmin over the simplex of w^T G w + 2 lam w^T G u for a Gram matrix G (m, m): the closed form for m = 2,\n"
      "otherwise Frank-Wolfe with exact line search and fully corrective steps. u=None (with lam=0) is MGDA.");

  // ---- the method registry ----
  m.def(
      "methods",
      []() {
        py::list names;
        for (const std::string& name : method_names()) names.append(name);
        return py::tuple(names);
      },
      "The names of the core's direction methods, a tuple of str in the registry's documented order.");
  m.def(
      "method_info", [](const std::string& method) { return info_dict(method_info(method_from_name(method))); },
      py::arg("method"),
      "What a method reads besides J: {'name': str, 'uses_preference': bool (p), 'uses_values': bool (v),\n"
      "'params': tuple of the scalar keywords of direction() it reads, in the order lam, eps, c, eta}.\n"
      "An unknown name raises ValueError listing methods().");

  // ---- directions ----
  m.def(
      "direction",
      [](const std::string& method_name_, py::handle J, py::object p, py::object v, double lam, double eps, double c,
         double eta, bool return_coeffs) {
        const Method method = method_from_name(method_name_);
        const MethodInfo& info = method_info(method);
        // p and v are required where the method reads them; one it does not read may be None.
        if (info.uses_preference)
          require(p, "direction", "'p': method \"" + method_name_ + "\" needs the preference p (m entries)");
        if (info.uses_values)
          require(v, "direction", "'v': method \"" + method_name_ + "\" needs the value estimate v (m entries)");
        const Eigen::VectorXd pv = p.is_none() ? Eigen::VectorXd() : vector_arg(p, "p");
        const Eigen::VectorXd vv = v.is_none() ? Eigen::VectorXd() : vector_arg(v, "v");
        DirectionParams params;
        params.lam = lam;
        params.eps = eps;
        params.c = c;
        params.eta = eta;
        return run_direction(method, J, pv, vv, params, return_coeffs);
      },
      py::arg("method"), py::arg("J"), py::arg("p"), py::arg("v") = py::none(), py::kw_only(), py::arg("lam") = 1.0,
      py::arg("eps") = 1e-4, py::arg("c") = 0.5, py::arg("eta") = 0.0, py::arg("return_coeffs") = false,
      "The direction of `method` (one of methods()) for one batch: the same d (and c) as its own function\n"
      "(preco_direction, ls_direction, ...) with the same checks. p and v are required where the method reads\n"
      "them (method_info) and may be None elsewhere; a given p or v must still have m entries. Each method\n"
      "reads only its own scalar keywords, method_info(method)['params'].\n"
      "Returns d (B,) with J's dtype, or (d, c) with c (m,) float64 when return_coeffs.");
  m.def(
      "preco_direction",
      [](py::handle J, py::handle p, double lam, py::object v, double eta, bool return_coeffs) {
        require(v, "preco_direction",
                "'v': the value estimate v (m entries); PreCo's similarity gradient psi_grad(p, v) depends on it");
        DirectionParams params;
        params.lam = lam;
        params.eta = eta;
        return run_direction(Method::preco, J, vector_arg(p, "p"), vector_arg(v, "v"), params, return_coeffs);
      },
      py::arg("J"), py::arg("p"), py::arg("lam"), py::arg("v") = py::none(), py::kw_only(), py::arg("eta") = 0.0,
      py::arg("return_coeffs") = false,
      "PreCo (eq. 6-7): d = J^T (w* + lam u), u = psi_grad(p, v), w* = argmin_w ||J^T (w + lam u)||.\n"
      "eta > 0 uses u = psi_prime_grad(p, v, eta) (App. F.2, eq. 38) instead of eq. 44.\n"
      "v is required. Returns d (B,) with J's dtype, or (d, c) with c (m,) float64 when return_coeffs.");
  m.def(
      "ls_direction",
      [](py::handle J, py::handle p, bool return_coeffs) {
        const Eigen::VectorXd pv = vector_arg(p, "p");
        return run_direction(Method::ls, J, pv, Eigen::VectorXd::Zero(pv.size()), DirectionParams(), return_coeffs);
      },
      py::arg("J"), py::arg("p"), py::kw_only(), py::arg("return_coeffs") = false,
      "Linear scalarisation: d = J^T p (c = p).");
  m.def(
      "mgda_direction",
      [](py::handle J, bool return_coeffs) {
        const Eigen::VectorXd zero;
        return run_direction(Method::mgda, J, zero, zero, DirectionParams(), return_coeffs);
      },
      py::arg("J"), py::kw_only(), py::arg("return_coeffs") = false,
      "MGDA: the min-norm point of the convex hull of the rows of J (a common ascent direction).");
  m.def(
      "sdmgrad_direction",
      [](py::handle J, py::handle p, double lam, bool return_coeffs) {
        DirectionParams params;
        params.lam = lam;
        const Eigen::VectorXd pv = vector_arg(p, "p");
        return run_direction(Method::sdmgrad, J, pv, Eigen::VectorXd::Zero(pv.size()), params, return_coeffs);
      },
      py::arg("J"), py::arg("p"), py::arg("lam"), py::kw_only(), py::arg("return_coeffs") = false,
      "SDMGrad (eq. 14-15): d = J^T (w* + lam p), w* = argmin_w ||J^T (w + lam p)||.");
  m.def(
      "epo_direction",
      [](py::handle J, py::handle p, py::object v, py::object eps, double eta, bool return_coeffs) {
        require(v, "epo_direction", "'v': the value estimate v (m entries); EPO's mode switch depends on it");
        require(eps, "epo_direction", "'eps': the alignment threshold on 1 - CS(p, v)");
        DirectionParams params;
        params.eps = py::float_(eps).cast<double>();
        params.eta = eta;
        return run_direction(Method::epo, J, vector_arg(p, "p"), vector_arg(v, "v"), params, return_coeffs);
      },
      py::arg("J"), py::arg("p"), py::arg("v") = py::none(), py::arg("eps") = py::none(), py::kw_only(),
      py::arg("eta") = 0.0, py::arg("return_coeffs") = false,
      "EPO-style (eq. 16-17): J^T psi_grad(p, v) while 1 - CS(p, v) > eps, else the MGDA direction.\n"
      "eta > 0 uses psi_prime_grad(p, v, eta) (eq. 38) as the similarity gradient.");
  m.def(
      "cagrad_direction",
      [](py::handle J, py::handle p, py::object v, py::object c, double eta, bool return_coeffs) {
        require(v, "cagrad_direction", "'v': the value estimate v (m entries); the similarity gradient depends on it");
        require(c, "cagrad_direction", "'c': the ball radius factor (the paper uses 0 < c < 1)");
        DirectionParams params;
        params.c = py::float_(c).cast<double>();
        params.eta = eta;
        return run_direction(Method::cagrad, J, vector_arg(p, "p"), vector_arg(v, "v"), params, return_coeffs);
      },
      py::arg("J"), py::arg("p"), py::arg("v") = py::none(), py::arg("c") = py::none(), py::kw_only(),
      py::arg("eta") = 0.0, py::arg("return_coeffs") = false,
      "CAGrad-style (eq. 19): argmax_d min_i g_i.d subject to ||d - g_s|| <= c ||g_s||, g_s = J^T psi_grad(p, v),\n"
      "solved through its dual on the simplex. eta > 0 uses psi_prime_grad(p, v, eta) (eq. 38) in g_s.");
  m.def(
      "group_directions",
      [](const std::string& method_name_, py::handle J_obj, py::handle groups_obj, py::handle P_obj, py::object V_obj,
         double lam, double eps, double c, double eta) {
        const Method method = method_from_name(method_name_);
        py::array J = jacobian_arg(J_obj);
        const Eigen::Index mm = J.shape(0), B = J.shape(1);
        // A J of shape (B, m) is reported as such, before the shapes that follow from it.
        auto P = matrix_arg(P_obj, "P");
        check_jacobian_orientation(mm, B, P.shape(1), "the columns of P");
        // groups: integer ids, one per column.
        py::array g = as_numpy(groups_obj, "groups");
        const char kind = g.dtype().kind();
        if (kind != 'i' && kind != 'u')
          throw py::value_error("groups: expected an integer array of group ids, got dtype " +
                                std::string(py::str(g.dtype())));
        if (g.ndim() != 1 || g.shape(0) != B)
          throw py::value_error("groups: expected shape (" + std::to_string(B) + ",) (one id per column of J), got " +
                                shape_of(g));
        auto gi = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(g);
        if (P.shape(1) != mm || P.shape(0) < 1)
          throw py::value_error("P: expected shape (G, " + std::to_string(mm) + ") with G >= 1, got " + shape_of(P));
        const Eigen::Index ng = P.shape(0);
        py::array_t<double, py::array::c_style> V;
        if (V_obj.is_none()) {
          if (method_info(method).uses_values)
            throw py::type_error("group_directions() missing required argument 'V': method \"" + method_name_ +
                                 "\" needs the value estimates, one row per group");
          V = py::array_t<double, py::array::c_style>(std::vector<py::ssize_t>{0, 0});
        } else {
          V = matrix_arg(V_obj, "V");
          if (V.shape(0) != ng || V.shape(1) != mm)
            throw py::value_error("V: expected shape (" + std::to_string(ng) + ", " + std::to_string(mm) +
                                  ") like P, got " + shape_of(V));
        }
        DirectionParams params;
        params.lam = lam;
        params.eps = eps;
        params.c = c;
        params.eta = eta;
        Eigen::Map<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>> gm(gi.data(), B);
        Eigen::Map<const RowMatrixXd> Pm(P.data(), ng, mm);
        Eigen::Map<const RowMatrixXd> Vm(V.data(), V.shape(0), V.shape(1));
        py::array_t<double> C({ng, mm});
        Eigen::Map<RowMatrixXd> Cm(C.mutable_data(), ng, mm);
        py::array d = with_jacobian(
            J, B, [&](const auto& Jm, auto& dm) { group_directions(method, Jm, gm, Pm, Vm, params, dm, Cm); });
        return py::make_tuple(d, C);
      },
      py::arg("method"), py::arg("J"), py::arg("groups"), py::arg("P"), py::arg("V"), py::kw_only(),
      py::arg("lam") = 1.0, py::arg("eps") = 1e-4, py::arg("c") = 0.5, py::arg("eta") = 0.0,
      "Directions of a batch mixing G preferences in two passes over J: returns (d (B,), C (G, m)) where\n"
      "C[g] are the coefficients of `method` from the columns with groups == g (preference P[g], values V[g])\n"
      "and d[b] = J[:, b] . C[groups[b]]. method is one of methods(); V may be None for a method that does not\n"
      "read values, and each method reads only its own scalars (see method_info). eta > 0 gives the methods that\n"
      "read values the similarity gradient psi_prime_grad(p, v, eta) of App. F.2 (eq. 38) instead of psi_grad\n"
      "(eq. 44).");
}

}  // namespace pcrl
