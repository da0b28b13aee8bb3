// Python bindings of pcrl's hypervolume concept: HV, HV contributions, non-dominated
// filtering and ONR. Arguments are converted and checked here with the GIL held; the heavy
// calls run with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>
#include <vector>

#include "bind.hpp"
#include "pcrl/hypervolume.hpp"
#include "pcrl/pareto.hpp"

namespace py = pybind11;

namespace pcrl {
namespace {

// A C-contiguous float64 array; anything else (lists, other dtypes, strided views, CPU
// torch tensors through __array__) is converted once by numpy.
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Converts `obj` to a 2-D C-contiguous float64 array without a copy when it already is one.
DoubleArray as_points(const py::object& obj, const char* name) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) throw py::value_error(std::string(name) + ": expected a 2-D array of numbers");
  if (a.ndim() != 2) {
    throw py::value_error(std::string(name) + ": expected a 2-D array (n, d), got " + std::to_string(a.ndim()) +
                          " dimension(s)");
  }
  if (a.shape(1) < 1) {
    throw py::value_error(std::string(name) + ": expected at least one objective (d >= 1), got d = 0");
  }
  return a;
}

// Converts `obj` to a 1-D C-contiguous float64 array of length d.
DoubleArray as_ref(const py::object& obj, py::ssize_t d) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) throw py::value_error("ref: expected a 1-D array of numbers");
  if (a.ndim() != 1 || a.shape(0) != d) {
    std::string got = "shape (";
    for (py::ssize_t k = 0; k < a.ndim(); ++k) {
      got += (k ? ", " : "") + std::to_string(a.shape(k));
    }
    got += a.ndim() == 1 ? ",)" : ")";
    throw py::value_error("ref: expected shape (" + std::to_string(d) + ",) to match the columns of points, got " +
                          got);
  }
  return a;
}

// Maps a checked 2-D array as a row-major Eigen matrix view (no copy).
Eigen::Map<const PointMatrix> map_points(const DoubleArray& a) {
  return Eigen::Map<const PointMatrix>(a.data(), a.shape(0), a.shape(1));
}

// Turns the optional Python thread count into the core's convention (0 = OpenMP default).
int as_threads(const std::optional<int>& threads) {
  if (!threads) return 0;
  if (*threads < 1) {
    throw py::value_error("threads: expected a positive integer or None, got " + std::to_string(*threads));
  }
  return *threads;
}

}  // namespace

void bind_hypervolume(py::module_& m) {
  // hypervolume(points, ref, *, threads=None) -> float
  m.def(
      "hypervolume",
      [](const py::object& points, const py::object& ref, std::optional<int> threads) {
        const DoubleArray p = as_points(points, "points");
        const DoubleArray r = as_ref(ref, p.shape(1));
        const int nthreads = as_threads(threads);
        const Eigen::Map<const PointMatrix> pm = map_points(p);
        const Eigen::Map<const Eigen::VectorXd> rm(r.data(), r.shape(0));
        py::gil_scoped_release release;
        return hypervolume(pm, rm, nthreads);
      },
      py::arg("points"), py::arg("ref"), py::kw_only(), py::arg("threads") = py::none(),
      "Exact hypervolume of the rows of points (n, d), objectives maximized, with respect to\n"
      "ref (d,). Only points that strictly dominate ref count; duplicates and dominated\n"
      "points change nothing. threads: OpenMP threads (None = default); the result is\n"
      "bitwise the same for every thread count.");

  // hv_contributions(points, ref, *, threads=None) -> (n,)
  m.def(
      "hv_contributions",
      [](const py::object& points, const py::object& ref, std::optional<int> threads) {
        const DoubleArray p = as_points(points, "points");
        const DoubleArray r = as_ref(ref, p.shape(1));
        const int nthreads = as_threads(threads);
        const Eigen::Map<const PointMatrix> pm = map_points(p);
        const Eigen::Map<const Eigen::VectorXd> rm(r.data(), r.shape(0));
        py::array_t<double> out(p.shape(0));
        Eigen::Map<Eigen::VectorXd> om(out.mutable_data(), p.shape(0));
        {
          py::gil_scoped_release release;
          hv_contributions(pm, rm, om, nthreads);
        }
        return out;
      },
      py::arg("points"), py::arg("ref"), py::kw_only(), py::arg("threads") = py::none(),
      "Exclusive hypervolume contribution HV(P) - HV(P without row i) of each row of points\n"
      "(n, d), objectives maximized, with respect to ref (d,). Zero for a row that does not\n"
      "strictly dominate ref, is weakly dominated by another row, or has a duplicate.");

  // non_dominated(points) -> (k,) int64
  m.def(
      "non_dominated",
      [](const py::object& points) {
        const DoubleArray p = as_points(points, "points");
        const Eigen::Map<const PointMatrix> pm = map_points(p);
        IndexVector buffer(p.shape(0));
        Eigen::Index k = 0;
        {
          py::gil_scoped_release release;
          k = non_dominated(pm, buffer);
        }
        py::array_t<std::int64_t> out(k);
        std::copy(buffer.data(), buffer.data() + k, out.mutable_data());
        return out;
      },
      py::arg("points"),
      "Ascending int64 indices of the non-dominated rows of points (n, d), objectives\n"
      "maximized. Of several identical non-dominated rows only the first is kept.");

  // onr(fronts) -> (k,)
  m.def(
      "onr",
      [](const py::sequence& fronts) {
        std::vector<DoubleArray> arrays;
        arrays.reserve(fronts.size());
        for (std::size_t j = 0; j < fronts.size(); ++j) {
          const std::string name = "fronts[" + std::to_string(j) + "]";
          arrays.push_back(as_points(fronts[j], name.c_str()));
          if (arrays.back().shape(1) != arrays.front().shape(1)) {
            throw py::value_error(name + ": expected " + std::to_string(arrays.front().shape(1)) +
                                  " columns like fronts[0], got " + std::to_string(arrays.back().shape(1)));
          }
        }
        std::vector<PointsRef> views;
        views.reserve(arrays.size());
        for (const DoubleArray& a : arrays) views.emplace_back(map_points(a));
        py::array_t<double> out(static_cast<py::ssize_t>(arrays.size()));
        Eigen::Map<Eigen::VectorXd> om(out.mutable_data(), out.shape(0));
        {
          py::gil_scoped_release release;
          onr(views, om);
        }
        return out;
      },
      py::arg("fronts"),
      "Overall non-dominated ratio (paper eq. 22) of each method: fronts is a list of (n_j, d)\n"
      "arrays, one per method; entry j is the share of method j's points that no point of any\n"
      "method dominates (objectives maximized). Identical points do not dominate each other,\n"
      "so a point shared by two methods counts for both. An empty front gives NaN.");
}

}  // namespace pcrl
