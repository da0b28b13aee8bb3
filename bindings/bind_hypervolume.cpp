// Python bindings of pcrl's hypervolume concept.
#include "bind.hpp"

namespace py = pybind11;

namespace pcrl {

void bind_hypervolume(py::module_& m) { (void)m; }

}  // namespace pcrl
