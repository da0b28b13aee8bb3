// Python bindings of pcrl's toy concept: the App. G two-objective problem (losses, Jacobian,
// Pareto set) and the C++ Adam loop that runs any pcrl direction on it. Arguments are
// converted and checked here with the GIL held; the optimization loop runs without it.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <string>
#include <utility>

#include "bind.hpp"
#include "pcrl/simplex.hpp"
#include "pcrl/toy_problem.hpp"

namespace py = pybind11;

namespace pcrl {
namespace {

// A C-contiguous float64 array; lists, other dtypes, strided views and objects with
// __array__ (CPU torch tensors) are converted once by numpy.
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Describes the shape of `a` as "(d0, d1, ...)" for error messages.
std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t k = 0; k < a.ndim(); ++k) s += (k ? ", " : "") + std::to_string(a.shape(k));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

// Converts `obj` to a float64 array, naming `name` when that is impossible.
DoubleArray as_doubles(const py::object& obj, const char* name) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) throw py::value_error(std::string(name) + ": expected an array of numbers");
  return a;
}

// Converts `obj` to a 2-vector (one point or one preference).
Eigen::Vector2d as_pair(const py::object& obj, const char* name) {
  const DoubleArray a = as_doubles(obj, name);
  if (a.ndim() != 1 || a.shape(0) != 2) {
    throw py::value_error(std::string(name) + ": expected shape (2,), got " + shape_of(a));
  }
  return Eigen::Vector2d(a.data()[0], a.data()[1]);
}

}  // namespace

void bind_toy(py::module_& m) {
  // toy_losses(x) -> (2,) or (n, 2)
  m.def(
      "toy_losses",
      [](const py::object& x) -> py::array_t<double> {
        const DoubleArray a = as_doubles(x, "x");
        if (a.ndim() == 1 && a.shape(0) == 2) {
          const Eigen::Vector2d point(a.data()[0], a.data()[1]);
          py::array_t<double> out(2);
          Eigen::Map<Eigen::Vector2d> om(out.mutable_data());
          toy::losses(point, om);
          return out;
        }
        if (a.ndim() != 2 || a.shape(1) != 2) {
          throw py::value_error("x: expected shape (2,) or (n, 2), got " + shape_of(a));
        }
        const Eigen::Map<const toy::Points> xm(a.data(), a.shape(0), 2);
        py::array_t<double> out({a.shape(0), py::ssize_t(2)});
        Eigen::Map<toy::Points> om(out.mutable_data(), a.shape(0), 2);
        {
          py::gil_scoped_release release;
          toy::losses_batch(xm, om);
        }
        return out;
      },
      py::arg("x"),
      "Losses (L1, L2) of the App. G toy problem (minimized) at x (2,), or at each row of\n"
      "x (n, 2). pcrl's maximized objective values are v = -L.");

  // toy_loss_jacobian(x) -> (2, 2)
  m.def(
      "toy_loss_jacobian",
      [](const py::object& x) {
        const Eigen::Vector2d point = as_pair(x, "x");
        toy::Jacobian jac;
        toy::loss_jacobian(point, jac);
        return jac;
      },
      py::arg("x"),
      "Jacobian (2, 2) of the toy losses at x (2,): row i is the gradient of L_i. The\n"
      "Jacobian of v = -L is its negative.");

  // toy_pareto_set(n=1001, tol=1e-10) -> (x (n, 2), losses (n, 2))
  m.def(
      "toy_pareto_set",
      [](int n, double tol) {
        toy::ParetoSet set;
        {
          py::gil_scoped_release release;
          set = toy::pareto_set(n, tol);
        }
        return std::make_pair(std::move(set.x), std::move(set.losses));
      },
      py::arg("n") = 1001, py::arg("tol") = 1e-10,
      "Traces n points of the toy's Pareto set, x1 from -7 to 7 (see pcrl/toy_problem.hpp).\n"
      "Returns (x (n, 2), losses (n, 2)); the Pareto front is the curve through losses.");

  // toy_initial_points() -> (3, 2)
  m.def(
      "toy_initial_points",
      []() {
        const auto starts = toy::initial_points();
        toy::Points out(static_cast<Eigen::Index>(starts.size()), 2);
        for (std::size_t i = 0; i < starts.size(); ++i) out.row(i) = starts[i].transpose();
        return out;
      },
      "The three initial points of App. G, one per row: (-8.5, 7.5), (-8.5, 5), (9, 9).");

  // toy_methods() -> list[str]
  m.def(
      "toy_methods", []() { return toy::methods(); }, "Names of the direction methods toy_optimize accepts.");

  // toy_optimize(method, start, p, iterations, lr, seed, lam, *, ...) -> dict
  m.def(
      "toy_optimize",
      [](const std::string& method, const py::object& start, const py::object& p, int iterations, double lr,
         std::uint64_t seed, double lam, double lam_start, double noise_std, double eps, double c, int record_every) {
        // Validate with the GIL held, then run the loop without it.
        toy::check_method(method);
        const Eigen::Vector2d x0 = as_pair(start, "start");
        const Eigen::Vector2d pref = as_pair(p, "p");
        check_preference(pref, "p");
        if (!(iterations > 0)) {
          throw py::value_error("iterations: expected a positive count, got " + std::to_string(iterations));
        }
        // The Python names of the scalar settings (the core's messages use its field names).
        const std::pair<const char*, double> scalars[] = {
            {"lam", lam}, {"lam_start", lam_start}, {"noise_std", noise_std}, {"eps", eps}, {"c", c}};
        for (const auto& [name, value] : scalars) {
          if (!(value >= 0.0 && std::isfinite(value))) {
            throw py::value_error(std::string(name) + ": expected a finite number >= 0, got " + std::to_string(value));
          }
        }
        toy::OptimizeOptions options;
        options.iterations = iterations;
        options.lr = lr;
        options.seed = seed;
        options.lam_end = lam;
        options.lam_start = lam_start;
        options.noise_std = noise_std;
        options.epo_eps = eps;
        options.cagrad_c = c;
        options.record_every = record_every;
        const int records = toy::num_records(iterations, record_every);
        py::array_t<std::int64_t> steps(records);
        py::array_t<double> xs({py::ssize_t(records), py::ssize_t(2)});
        py::array_t<double> ls({py::ssize_t(records), py::ssize_t(2)});
        Eigen::VectorXi step_buf(records);
        Eigen::Map<toy::Points> xm(xs.mutable_data(), records, 2);
        Eigen::Map<toy::Points> lm(ls.mutable_data(), records, 2);
        {
          py::gil_scoped_release release;
          toy::optimize(method, x0, pref, options, xm, step_buf);
          toy::losses_batch(xm, lm);
        }
        auto sm = steps.mutable_unchecked<1>();
        for (int i = 0; i < records; ++i) sm(i) = step_buf[i];
        py::dict out;
        out["steps"] = steps;
        out["x"] = xs;
        out["losses"] = ls;
        return out;
      },
      py::arg("method"), py::arg("start"), py::arg("p"), py::arg("iterations") = 70000, py::arg("lr") = 0.002,
      py::arg("seed") = 0, py::arg("lam") = 100.0, py::kw_only(), py::arg("lam_start") = 0.0,
      py::arg("noise_std") = 0.05, py::arg("eps") = 1e-4, py::arg("c") = 0.5, py::arg("record_every") = 100,
      "Runs Adam (lr, iterations) on the App. G toy problem from start (2,) along the ascent\n"
      "direction of v = -L that method (see toy_methods()) computes from the Jacobian of v plus\n"
      "N(0, noise_std^2) noise per entry (stream seeded by seed), the preference p (2,) on the\n"
      "simplex and the exact v(x). lam is the PreCo / SDMGrad weight at the last step; it rises\n"
      "linearly from lam_start. eps: EPO threshold; c: CAGrad ball factor. Returns a dict with\n"
      "steps (K,) int64, x (K, 2) and losses (K, 2): every record_every-th iterate plus the\n"
      "start and the last one.");
}

}  // namespace pcrl
