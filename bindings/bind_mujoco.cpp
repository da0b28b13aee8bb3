// Python bindings of pcrl's MuJoCo envs: MujocoEnv (state access, model facts, warnings),
// the three env classes, and the model directory. Only conversion, shape checks and GIL
// handling live here. Built without MuJoCo, only WITH_MUJOCO = False is defined.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bind.hpp"

#ifdef PCRL_WITH_MUJOCO
#include <cmath>
#include <string>
#include <vector>

#include "pcrl/env/mo_ant.hpp"
#include "pcrl/env/mo_hopper.hpp"
#include "pcrl/env/mo_reacher.hpp"
#include "pcrl/env/mujoco_env.hpp"
#endif

namespace py = pybind11;

namespace pcrl {

#ifdef PCRL_WITH_MUJOCO
namespace {

using env::MujocoEnv;

// A contiguous float64 array converted from whatever the caller passed.
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Converts `value` to a 1-D float64 array of exactly n entries, or raises ValueError.
DoubleArray to_vector(const py::handle& value, py::ssize_t n, const char* name) {
  DoubleArray a = DoubleArray::ensure(value);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": expected an array of " + std::to_string(n) + " numbers, got " +
                         py::cast<std::string>(py::str(py::type::of(value).attr("__name__"))));
  }
  if (a.ndim() != 1 || a.size() != n) {
    throw py::value_error(std::string(name) + ": expected shape (" + std::to_string(n) + ",), got " +
                          py::cast<std::string>(py::str(a.attr("shape"))));
  }
  return a;
}

// Copies n doubles into a new 1-D float64 array.
py::array_t<double> copy_array(const double* data, py::ssize_t n) {
  py::array_t<double> out(n);
  std::copy(data, data + n, out.mutable_data());
  return out;
}

// Copies a rows x cols block of doubles into a new 2-D float64 array.
py::array_t<double> copy_matrix(const double* data, py::ssize_t rows, py::ssize_t cols) {
  py::array_t<double> out({rows, cols});
  std::copy(data, data + rows * cols, out.mutable_data());
  return out;
}

// The name of object i of a kind ("" when unnamed).
std::string object_name(const mjModel& m, mjtObj kind, int i) {
  const char* name = mj_id2name(&m, kind, i);
  return name != nullptr ? std::string(name) : std::string();
}

// The compiled-model facts a user checks a variant against.
py::dict model_info(const mjModel& m) {
  py::dict d;
  d["nq"] = m.nq;
  d["nv"] = m.nv;
  d["nu"] = m.nu;
  d["nbody"] = m.nbody;
  d["njnt"] = m.njnt;
  d["ngeom"] = m.ngeom;
  d["timestep"] = m.opt.timestep;
  d["integrator"] = m.opt.integrator;
  d["solver"] = m.opt.solver;
  d["iterations"] = m.opt.iterations;
  d["tolerance"] = m.opt.tolerance;
  d["cone"] = m.opt.cone;
  d["gravity"] = copy_array(m.opt.gravity, 3);
  std::vector<std::string> bodies, joints, geoms;
  for (int i = 0; i < m.nbody; ++i) bodies.push_back(object_name(m, mjOBJ_BODY, i));
  for (int i = 0; i < m.njnt; ++i) joints.push_back(object_name(m, mjOBJ_JOINT, i));
  for (int i = 0; i < m.ngeom; ++i) geoms.push_back(object_name(m, mjOBJ_GEOM, i));
  d["body_names"] = bodies;
  d["joint_names"] = joints;
  d["geom_names"] = geoms;
  d["qpos0"] = copy_array(m.qpos0, m.nq);
  d["body_pos"] = copy_matrix(m.body_pos, m.nbody, 3);
  d["body_mass"] = copy_array(m.body_mass, m.nbody);
  d["body_inertia"] = copy_matrix(m.body_inertia, m.nbody, 3);
  d["jnt_range"] = copy_matrix(m.jnt_range, m.njnt, 2);
  d["dof_damping"] = copy_array(m.dof_damping, m.nv);
  d["dof_armature"] = copy_array(m.dof_armature, m.nv);
  d["geom_size"] = copy_matrix(m.geom_size, m.ngeom, 3);
  d["geom_friction"] = copy_matrix(m.geom_friction, m.ngeom, 3);
  d["geom_margin"] = copy_array(m.geom_margin, m.ngeom);
  d["actuator_gear"] = copy_matrix(m.actuator_gear, m.nu, 6);
  d["actuator_ctrlrange"] = copy_matrix(m.actuator_ctrlrange, m.nu, 2);
  return d;
}

// The names of MuJoCo's warning kinds, in mjtWarning order.
const char* const kWarningNames[mjNWARNING] = {"inertia", "contactfull", "cnstrfull", "vgeomfull",
                                               "badqpos", "badqvel",     "badqacc",   "badctrl"};

}  // namespace
#endif

void bind_mujoco(py::module_& m) {
#ifdef PCRL_WITH_MUJOCO
  m.attr("WITH_MUJOCO") = true;
  m.attr("MUJOCO_VERSION") = mj_version();

  // The MuJoCo env base: physics state, model facts and warning counters.
  py::class_<MujocoEnv, env::Env>(m, "MujocoEnv",
                                  "A native MuJoCo env (MO-Reacher, MO-Hopper, MO-Ant) on MuJoCo's C API.")
      .def(
          "set_state",
          [](MujocoEnv& e, const py::object& qpos, const py::object& qvel) {
            const DoubleArray p = to_vector(qpos, e.nq(), "qpos");
            const DoubleArray v = to_vector(qvel, e.nv(), "qvel");
            py::gil_scoped_release release;
            e.set_state(p.data(), v.data());
          },
          py::arg("qpos"), py::arg("qvel"),
          "Sets qpos (nq) and qvel (nv), then runs mj_forward, as Gymnasium's MujocoEnv.set_state does: "
          "the rest of mjData (solver warm start, time, ctrl, the last step's cfrc_ext) is kept.")
      .def(
          "state_vector",
          [](const MujocoEnv& e) {
            py::array_t<double> out(e.nq() + e.nv());
            e.state_vector(out.mutable_data());
            return out;
          },
          "Returns [qpos, qvel] (nq + nv float64).")
      .def(
          "observe",
          [](const MujocoEnv& e) {
            py::array_t<double> out(e.spec().obs_dim);
            e.observe(out.mutable_data());
            return out;
          },
          "Returns the observation of the current state.")
      .def_property_readonly(
          "qpos", [](const MujocoEnv& e) { return copy_array(e.data().qpos, e.nq()); }, "A copy of mjData.qpos.")
      .def_property_readonly(
          "qvel", [](const MujocoEnv& e) { return copy_array(e.data().qvel, e.nv()); }, "A copy of mjData.qvel.")
      .def_property_readonly(
          "qacc_warmstart", [](const MujocoEnv& e) { return copy_array(e.data().qacc_warmstart, e.nv()); },
          "A copy of mjData.qacc_warmstart, the solver's warm start that set_state and step read (mj_forward "
          "writes it).")
      .def_property_readonly("nq", &MujocoEnv::nq, "Number of generalized coordinates.")
      .def_property_readonly("nv", &MujocoEnv::nv, "Number of degrees of freedom.")
      .def_property_readonly("nu", &MujocoEnv::nu, "Number of actuators.")
      .def_property_readonly("frame_skip", &MujocoEnv::frame_skip, "Physics steps per env step.")
      .def_property_readonly("dt", &MujocoEnv::dt, "Env step duration: timestep * frame_skip.")
      .def_property_readonly("elapsed_steps", &MujocoEnv::elapsed_steps, "Steps taken in this episode.")
      .def_property_readonly(
          "model_info", [](const MujocoEnv& e) { return model_info(e.model()); },
          "Compiled-model facts (sizes, solver options, masses, inertias, ranges, gears).")
      .def(
          "warning_counts",
          [](const MujocoEnv& e) {
            py::dict d;
            const auto counts = e.warning_counts();
            for (int i = 0; i < mjNWARNING; ++i) d[kWarningNames[i]] = counts[i];
            return d;
          },
          "How often each MuJoCo warning fired since the last reset (e.g. badqacc: the "
          "simulation went unstable and MuJoCo reset it).");

  // The concrete envs, so make_env returns objects of these classes.
  py::class_<env::MoReacher, MujocoEnv>(m, "MoReacherEnv", "MO-Reacher (mo-reacher-v5).");
  py::class_<env::MoHopper, MujocoEnv>(m, "MoHopperEnv", "MO-Hopper (mo-hopper-v5, mo-hopper-2obj-v5).");
  py::class_<env::MoAnt, MujocoEnv>(m, "MoAntEnv", "MO-Ant (mo-ant-v5, mo-ant-2obj-v5).");

  // Where pcrl's own model files are found.
  m.def("set_mujoco_model_dir", &env::set_model_dir, py::arg("directory"),
        "Sets the directory of pcrl's MJCF files (the Python package sets it on import).");
  m.def("mujoco_model_file", &env::model_file, py::arg("name"),
        "Returns the full path pcrl uses for one of its MJCF files, e.g. 'mo_hopper.xml'.");
  m.def("last_mujoco_warning", &env::last_mujoco_warning,
        "The last MuJoCo warning message seen in the calling thread ('' if none).");
#else
  m.attr("WITH_MUJOCO") = false;
#endif
}

}  // namespace pcrl
