// Python bindings of pcrl's moo concept.
#include "bind.hpp"

namespace py = pybind11;

namespace pcrl {

void bind_moo(py::module_& m) { (void)m; }

}  // namespace pcrl
