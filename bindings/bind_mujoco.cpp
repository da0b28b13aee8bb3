// Python bindings of pcrl's mujoco concept.
#include "bind.hpp"

namespace py = pybind11;

namespace pcrl {

void bind_mujoco(py::module_& m) { (void)m; }

}  // namespace pcrl
