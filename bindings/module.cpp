// The pcrl_core module: it only calls one bind_<concept> function per concept.
#include <pybind11/pybind11.h>

#include "bind.hpp"

PYBIND11_MODULE(pcrl_core, m) {
  m.doc() = "pcrl's C++ core: preference-controllable multi-objective RL numerics and environments.";
  m.attr("__version__") = PCRL_VERSION_STRING;
  pcrl::bind_moo(m);
  pcrl::bind_hypervolume(m);
  pcrl::bind_envs(m);
  pcrl::bind_mujoco(m);
  pcrl::bind_toy(m);
}
