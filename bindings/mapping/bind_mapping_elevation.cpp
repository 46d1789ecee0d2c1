// Python bindings of the mapping module's elevation part (filled in with that part's API).
#include "bind_common.hpp"

namespace py = pybind11;

void bind_mapping_elevation(py::module_& /*m*/) {}
