// Python bindings of pcrl's envs concept: EnvSpec, Env, FruitTreeEnv, the registry and the
// batched VectorEnv. Only conversion, shape checks and GIL handling live here.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <string>
#include <vector>

#include "bind.hpp"
#include "pcrl/env/fruit_tree.hpp"
#include "pcrl/env/spec.hpp"
#include "pcrl/env/vector_env.hpp"

namespace py = pybind11;

namespace pcrl {
namespace {

using env::Env;
using env::EnvOptions;
using env::EnvSpec;
using env::VectorEnv;

// A contiguous float64 array converted (once) from whatever the caller passed.
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Converts Python keyword options to EnvOptions: numbers and bools as numbers, str and
// os.PathLike as strings; anything else is a TypeError naming the option.
EnvOptions to_options(const py::dict& kwargs) {
  EnvOptions options;
  const py::object fspath = py::module_::import("os").attr("fspath");
  const py::object pathlike = py::module_::import("os").attr("PathLike");
  for (const auto& item : kwargs) {
    const std::string name = py::cast<std::string>(item.first);
    const py::handle value = item.second;
    if (py::isinstance<py::bool_>(value)) {
      options.numbers[name] = value.cast<bool>() ? 1.0 : 0.0;
    } else if (py::isinstance<py::int_>(value) || py::isinstance<py::float_>(value) ||
               py::hasattr(value, "__index__") || py::hasattr(value, "__float__")) {
      // Python and numpy scalars.
      options.numbers[name] = py::float_(py::reinterpret_borrow<py::object>(value)).cast<double>();
    } else if (py::isinstance<py::str>(value) || py::isinstance(value, pathlike)) {
      options.strings[name] = py::str(fspath(value)).cast<std::string>();
    } else {
      throw py::type_error("option " + name + ": expected a number, bool, str or path, got " +
                           py::cast<std::string>(py::str(py::type::of(value).attr("__name__"))));
    }
  }
  return options;
}

// Converts EnvOptions back to a Python dict (integral numbers as int).
py::dict from_options(const EnvOptions& options) {
  py::dict d;
  for (const auto& [name, value] : options.numbers) {
    if (value == static_cast<double>(static_cast<long long>(value))) {
      d[py::str(name)] = py::int_(static_cast<long long>(value));
    } else {
      d[py::str(name)] = py::float_(value);
    }
  }
  for (const auto& [name, value] : options.strings) d[py::str(name)] = py::str(value);
  return d;
}

// A contiguous float32 array (float32 input only: no conversion).
using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

// An action converted once: float32 input stays float32 (Gymnasium's reward arithmetic
// then rounds in float32, as numpy does for a float32 action); anything else becomes float64.
struct Action {
  FloatArray f32;
  DoubleArray f64;
  bool is_float32 = false;
};

// Returns `obj` as a numpy array of its own dtype (a tensor through __array__, a list as
// numpy would make it), or a null array when numpy cannot convert it.
py::array as_array(const py::handle& obj) {
  py::array a = py::array::ensure(obj);
  if (!a) PyErr_Clear();
  return a;
}

// Returns whether a converted array holds float32 values.
bool is_float32(const py::array& a) { return a && a.dtype().is(py::dtype::of<float>()); }

// Converts an action (number, sequence, array, tensor) to action_dim float32 or float64 values.
Action to_action(const EnvSpec& spec, const py::handle& action) {
  Action out;
  const py::array native = as_array(action);
  out.is_float32 = is_float32(native);
  py::ssize_t size = 0;
  py::object shape;
  if (out.is_float32) {
    out.f32 = FloatArray::ensure(native);
    if (out.f32) size = out.f32.size(), shape = out.f32.attr("shape");
  } else if (native) {
    out.f64 = DoubleArray::ensure(native);
    if (out.f64) size = out.f64.size(), shape = out.f64.attr("shape");
  }
  if (!shape) {
    PyErr_Clear();
    throw py::type_error("action: expected a number or an array of " + std::to_string(spec.action_dim) +
                         " numbers, got " + py::cast<std::string>(py::str(py::type::of(action).attr("__name__"))));
  }
  if (size != spec.action_dim) {
    throw py::value_error("action: expected " + std::to_string(spec.action_dim) + " value(s), got an array of shape " +
                          py::cast<std::string>(py::str(shape)));
  }
  return out;
}

// Wraps a vector of doubles as a new 1-D float64 array.
py::array_t<double> to_array(const std::vector<double>& v) {
  py::array_t<double> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

// A read-only numpy view of a VectorEnv buffer that keeps the VectorEnv alive.
template <typename T>
py::array view(const py::handle& owner, const T* data, std::vector<py::ssize_t> shape) {
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t stride = sizeof(T);
  for (std::size_t k = shape.size(); k-- > 0;) {
    strides[k] = stride;
    stride *= shape[k];
  }
  py::array_t<T> a(shape, strides, data, owner);
  a.attr("setflags")(py::arg("write") = false);
  return std::move(a);
}

// Seeds a VectorEnv from None, an int (env i gets seed + i) or a sequence of N ints.
void seed_vector(VectorEnv& v, const py::object& seed) {
  if (seed.is_none()) return;
  if (py::isinstance<py::int_>(seed) || py::hasattr(seed, "__index__")) {
    const py::int_ s(seed);
    if (py::cast<long long>(s) < 0) throw py::value_error("seed: expected an integer >= 0, got a negative one");
    v.seed(s.cast<std::uint64_t>());
    return;
  }
  std::vector<std::uint64_t> seeds;
  try {
    seeds = seed.cast<std::vector<std::uint64_t>>();
  } catch (const py::cast_error&) {
    throw py::type_error("seed: expected None, an int >= 0 or a sequence of num_envs ints >= 0");
  }
  v.seed(seeds);
}

// Picks a thread count from None (automatic) or an int >= 1.
int to_threads(const py::object& threads) {
  if (threads.is_none()) return 0;
  const int t = threads.cast<int>();
  if (t < 1) throw py::value_error("threads: expected None or an integer >= 1, got " + std::to_string(t));
  return t;
}

void bind_spec(py::module_& m) {
  // ActionKind and the read-only EnvSpec.
  py::enum_<env::ActionKind>(m, "ActionKind", "Whether an env takes a discrete index or a continuous vector.")
      .value("Discrete", env::ActionKind::Discrete)
      .value("Continuous", env::ActionKind::Continuous);

  py::class_<EnvSpec>(m, "EnvSpec", "The static description of a native env: dimensions, bounds, limits.")
      .def_property_readonly("id", [](const EnvSpec& s) { return s.id; })
      .def_property_readonly("obs_dim", [](const EnvSpec& s) { return s.obs_dim; })
      .def_property_readonly("obs_integer", [](const EnvSpec& s) { return s.obs_integer; })
      .def_property_readonly("obs_low", [](const EnvSpec& s) { return to_array(s.obs_low); })
      .def_property_readonly("obs_high", [](const EnvSpec& s) { return to_array(s.obs_high); })
      .def_property_readonly("action_kind", [](const EnvSpec& s) { return s.action_kind; })
      .def_property_readonly("is_discrete", [](const EnvSpec& s) { return s.action_kind == env::ActionKind::Discrete; })
      .def_property_readonly("num_actions", [](const EnvSpec& s) { return s.num_actions; })
      .def_property_readonly("action_dim", [](const EnvSpec& s) { return s.action_dim; })
      .def_property_readonly("action_low", [](const EnvSpec& s) { return to_array(s.action_low); })
      .def_property_readonly("action_high", [](const EnvSpec& s) { return to_array(s.action_high); })
      .def_property_readonly("reward_dim", [](const EnvSpec& s) { return s.reward_dim; })
      .def_property_readonly("reward_low", [](const EnvSpec& s) { return to_array(s.reward_low); })
      .def_property_readonly("reward_high", [](const EnvSpec& s) { return to_array(s.reward_high); })
      .def_property_readonly("max_episode_steps", [](const EnvSpec& s) { return s.max_episode_steps; })
      .def_property_readonly("min_envs_per_thread", [](const EnvSpec& s) { return s.min_envs_per_thread; })
      .def("__repr__", [](const EnvSpec& s) {
        return "EnvSpec(id='" + s.id + "', obs_dim=" + std::to_string(s.obs_dim) +
               ", action_kind=" + (s.action_kind == env::ActionKind::Discrete ? "Discrete" : "Continuous") +
               ", num_actions=" + std::to_string(s.num_actions) + ", action_dim=" + std::to_string(s.action_dim) +
               ", reward_dim=" + std::to_string(s.reward_dim) +
               ", max_episode_steps=" + std::to_string(s.max_episode_steps) + ")";
      });
}

void bind_env(py::module_& m) {
  // The single-env interface; make_env returns the most-derived bound class.
  py::class_<Env>(m, "Env", "One native pcrl environment (built with make_env).")
      .def_property_readonly("spec", &Env::spec, py::return_value_policy::reference_internal, "The env's static spec.")
      .def(
          "seed", [](Env& e, std::uint64_t seed) { e.seed(seed); }, py::arg("seed"),
          "Re-seeds the env's reset stream (used from the next reset on).")
      .def(
          "reset",
          [](Env& e) {
            py::array_t<double> obs(e.spec().obs_dim);
            double* o = obs.mutable_data();
            {
              py::gil_scoped_release release;
              e.reset(o);
            }
            return obs;
          },
          "Starts a new episode; returns the first observation (float64).")
      .def(
          "step",
          [](Env& e, const py::object& action) {
            const EnvSpec& s = e.spec();
            const Action a = to_action(s, action);
            py::array_t<double> obs(s.obs_dim);
            py::array_t<float> reward(s.reward_dim);
            double* o = obs.mutable_data();
            float* r = reward.mutable_data();
            env::StepResult res;
            {
              py::gil_scoped_release release;
              res = a.is_float32 ? e.step(a.f32.data(), o, r) : e.step(a.f64.data(), o, r);
            }
            return py::make_tuple(obs, reward, res.terminated, res.truncated);
          },
          py::arg("action"),
          "Applies one action; returns (obs float64, reward float32, terminated, truncated). A float32 "
          "array or tensor takes the float32 path (action-dependent rewards round in float32, as "
          "Gymnasium's numpy arithmetic does for a float32 action); anything else is converted to float64.")
      .def("clone", &Env::clone, "Returns a fresh env of the same kind and options, not yet reset.")
      .def_property_readonly("supports_snapshot", &Env::supports_snapshot,
                             "Whether snapshot() and restore() work for this env.")
      .def("snapshot", &Env::snapshot, "Returns the env's dynamic state as a list of floats.")
      .def("restore", &Env::restore, py::arg("state"), "Restores a state returned by snapshot().");

  // Fruit-Tree, with its leaves and Pareto front.
  py::class_<env::FruitTreeEnv, Env>(
      m, "FruitTreeEnv", "MO-Gymnasium's fruit-tree-v0 (depth 5/6/7), keeping the first reward_dim nutrients.")
      .def(py::init<int, int>(), py::arg("depth") = 6, py::arg("reward_dim") = 6)
      .def_property_readonly("depth", &env::FruitTreeEnv::depth)
      .def_property_readonly("reward_dim", &env::FruitTreeEnv::reward_dim)
      .def_property_readonly("row", &env::FruitTreeEnv::row)
      .def_property_readonly("col", &env::FruitTreeEnv::col)
      .def_property_readonly("terminated", &env::FruitTreeEnv::terminated)
      .def_static("leaves", &env::FruitTreeEnv::leaves, py::arg("depth"),
                  "The (2^depth, 6) float64 leaf table, in leaf order.")
      .def("leaf_returns", py::overload_cast<double>(&env::FruitTreeEnv::leaf_returns, py::const_), py::arg("gamma"),
           "Every leaf's first reward_dim nutrients times gamma^(depth-1).")
      .def("pareto_front", &env::FruitTreeEnv::pareto_front, py::arg("gamma"),
           "The non-dominated rows of leaf_returns(gamma), in leaf order.")
      .def(
          py::pickle([](const env::FruitTreeEnv& e) { return py::make_tuple(e.depth(), e.reward_dim(), e.snapshot()); },
                     [](const py::tuple& t) {
                       if (t.size() != 3) throw py::value_error("FruitTreeEnv state: expected a 3-tuple");
                       auto e = std::make_unique<env::FruitTreeEnv>(t[0].cast<int>(), t[1].cast<int>());
                       e->restore(t[2].cast<std::vector<double>>());
                       return e;
                     }));

  // The registry.
  m.def(
      "make_env",
      [](const std::string& id, const py::kwargs& options) { return env::make_env(id, to_options(options)); },
      py::arg("id"), "Builds the native env registered under id (without 'pcrl/') with keyword options.");
  m.def("registered_envs", &env::registered_envs, "The registered native env ids, sorted.");
}

void bind_vector_env(py::module_& m) {
  // The batched vector env; its buffers are exposed as read-only numpy views.
  py::class_<VectorEnv>(m, "VectorEnv",
                        "N copies of a native env stepped in one call, SAME_STEP autoreset, env i seeded seed + i.")
      .def(py::init([](const std::string& id, int num_envs, std::uint64_t seed, const py::object& threads,
                       const py::kwargs& options) {
             const EnvOptions opts = to_options(options);
             const int t = to_threads(threads);
             py::gil_scoped_release release;
             return std::make_unique<VectorEnv>(id, num_envs, seed, opts, t);
           }),
           py::arg("id"), py::arg("num_envs"), py::arg("seed"), py::kw_only(), py::arg("threads") = py::none())
      .def_property_readonly("spec", &VectorEnv::spec, py::return_value_policy::reference_internal)
      .def_property_readonly("id", &VectorEnv::id)
      .def_property_readonly("options", [](const VectorEnv& v) { return from_options(v.options()); })
      .def_property_readonly("num_envs", &VectorEnv::num_envs)
      .def_property_readonly("base_seed", &VectorEnv::base_seed)
      .def_property(
          "threads", &VectorEnv::threads,
          [](VectorEnv& v, const py::object& threads) { v.set_threads(to_threads(threads)); },
          "OpenMP threads per step (set None for automatic).")
      .def(
          "reset",
          [](VectorEnv& v, const py::object& seed) {
            seed_vector(v, seed);
            py::gil_scoped_release release;
            v.reset();
          },
          py::arg("seed") = py::none(), "Re-seeds (None keeps the streams) and resets every env.")
      .def(
          "step",
          [](VectorEnv& v, const py::handle& actions) {
            const EnvSpec& s = v.spec();
            // float32 stays float32 (see Env.step); anything else is converted to float64.
            const py::array native = as_array(actions);
            const bool f32 = is_float32(native);
            FloatArray af;
            DoubleArray ad;
            py::array a = native;
            if (f32) {
              af = FloatArray::ensure(native);
              a = af;
            } else if (native) {
              ad = DoubleArray::ensure(native);
              a = ad;
            }
            if (!a) {
              PyErr_Clear();
              throw py::type_error("actions: expected a numeric array of shape (" + std::to_string(v.num_envs()) +
                                   (s.action_dim == 1 ? ",)" : ", " + std::to_string(s.action_dim) + ")"));
            }
            const bool flat_ok = a.ndim() == 1 && s.action_dim == 1 && a.shape(0) == v.num_envs();
            const bool matrix_ok = a.ndim() == 2 && a.shape(0) == v.num_envs() && a.shape(1) == s.action_dim;
            if (!flat_ok && !matrix_ok) {
              std::string got = "(";
              for (py::ssize_t k = 0; k < a.ndim(); ++k) got += (k ? ", " : "") + std::to_string(a.shape(k));
              got += a.ndim() == 1 ? ",)" : ")";
              throw py::value_error("actions: expected shape (" + std::to_string(v.num_envs()) +
                                    (s.action_dim == 1 ? ",) or (" + std::to_string(v.num_envs()) + ", 1)"
                                                       : ", " + std::to_string(s.action_dim) + ")") +
                                    ", got " + got);
            }
            py::gil_scoped_release release;
            if (f32) {
              v.step(af.data());
            } else {
              v.step(ad.data());
            }
          },
          py::arg("actions"),
          "Steps every env with its row of actions: float32 arrays as float32 (action-dependent rewards "
          "round in float32, as in Gymnasium), any other numeric dtype converted once to float64.")
      .def_property_readonly("obs",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.obs().data(), {v.num_envs(), v.spec().obs_dim});
                             })
      .def_property_readonly("rewards",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.rewards().data(), {v.num_envs(), v.spec().reward_dim});
                             })
      .def_property_readonly("terminated",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.terminated().data(), {v.num_envs()});
                             })
      .def_property_readonly("truncated",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.truncated().data(), {v.num_envs()});
                             })
      .def_property_readonly("done",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.done().data(), {v.num_envs()});
                             })
      .def_property_readonly("final_obs",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.final_obs().data(), {v.num_envs(), v.spec().obs_dim});
                             })
      .def_property_readonly("episode_returns",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.episode_returns().data(), {v.num_envs(), v.spec().reward_dim});
                             })
      .def_property_readonly("episode_lengths",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.episode_lengths().data(), {v.num_envs()});
                             })
      .def_property_readonly("final_returns",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.final_returns().data(), {v.num_envs(), v.spec().reward_dim});
                             })
      .def_property_readonly("final_lengths",
                             [](py::object self) {
                               const auto& v = self.cast<const VectorEnv&>();
                               return view(self, v.final_lengths().data(), {v.num_envs()});
                             })
      .def("env", py::overload_cast<int>(&VectorEnv::env), py::arg("i"), py::return_value_policy::reference_internal,
           "Env i of the batch (shares its state).")
      .def(py::pickle(
          [](const VectorEnv& v) {
            // Per-env snapshots when the env supports them, else None (rebuilt fresh).
            py::object snaps = py::none();
            if (v.env(0).supports_snapshot()) {
              py::list l;
              for (int i = 0; i < v.num_envs(); ++i) l.append(py::cast(v.env(i).snapshot()));
              snaps = l;
            }
            py::array_t<double> obs({v.num_envs(), v.spec().obs_dim});
            std::copy(v.obs().data(), v.obs().data() + v.obs().size(), obs.mutable_data());
            py::array_t<double> ret({v.num_envs(), v.spec().reward_dim});
            std::copy(v.episode_returns().data(), v.episode_returns().data() + v.episode_returns().size(),
                      ret.mutable_data());
            py::array_t<std::int64_t> len(v.num_envs());
            std::copy(v.episode_lengths().data(), v.episode_lengths().data() + v.num_envs(), len.mutable_data());
            return py::make_tuple(v.id(), v.num_envs(), v.base_seed(), v.threads(), from_options(v.options()), snaps,
                                  obs, ret, len);
          },
          [](const py::tuple& t) {
            if (t.size() != 9) throw py::value_error("VectorEnv state: expected a 9-tuple");
            auto v = std::make_unique<VectorEnv>(t[0].cast<std::string>(), t[1].cast<int>(), t[2].cast<std::uint64_t>(),
                                                 to_options(t[4].cast<py::dict>()), t[3].cast<int>());
            if (!t[5].is_none()) {
              const auto snaps = t[5].cast<std::vector<std::vector<double>>>();
              const auto obs = t[6].cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
              const auto ret = t[7].cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
              const auto len = t[8].cast<py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>>();
              const int od = v->spec().obs_dim, rd = v->spec().reward_dim;
              for (int i = 0; i < v->num_envs(); ++i) {
                v->env(i).restore(snaps[static_cast<std::size_t>(i)]);
                v->restore_row(i, obs.data() + static_cast<std::ptrdiff_t>(i) * od,
                               ret.data() + static_cast<std::ptrdiff_t>(i) * rd, len.data()[i]);
              }
            }
            return v;
          }));
}

}  // namespace

void bind_envs(py::module_& m) {
  bind_spec(m);
  bind_env(m);
  bind_vector_env(m);
}

}  // namespace pcrl
