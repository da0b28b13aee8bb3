// Python bindings of pcrl's envs concept.
#include "bind.hpp"

namespace py = pybind11;

namespace pcrl {

void bind_envs(py::module_& m) { (void)m; }

}  // namespace pcrl
