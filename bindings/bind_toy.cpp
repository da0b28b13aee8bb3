// Python bindings of pcrl's toy concept.
#include "bind.hpp"

namespace py = pybind11;

namespace pcrl {

void bind_toy(py::module_& m) { (void)m; }

}  // namespace pcrl
