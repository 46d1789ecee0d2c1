// Python bindings of the mapping module's traversability part (filled in with that part's API).
#include "bind_common.hpp"

namespace py = pybind11;

void bind_mapping_traversability(py::module_& /*m*/) {}
