#pragma once
// One registration function per concept; each lives in its own bind_<concept>.cpp.
#include <pybind11/pybind11.h>

namespace pcrl {
/// Registers the simplex, similarity, Gram, min-norm and direction functions.
void bind_moo(pybind11::module_& m);
/// Registers hypervolume, non-dominated filtering, HV contributions and ONR.
void bind_hypervolume(pybind11::module_& m);
/// Registers the native environments and the batched vector env.
void bind_envs(pybind11::module_& m);
/// Registers the MuJoCo environments (a no-op when built without MuJoCo).
void bind_mujoco(pybind11::module_& m);
/// Registers the two-objective MOO toy problem of the paper's App. G.
void bind_toy(pybind11::module_& m);
}  // namespace pcrl
