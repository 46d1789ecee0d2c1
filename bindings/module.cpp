// The extension module sylva._sylva. Each C++ module has a bind_<module>.cpp defining
// bind_<module>(root, submodule), optionally parts bindings/<module>/bind_<module>_<part>.cpp
// defining bind_<module>_<part>(submodule); the generated bind_registry.inc lists those present.
#include <pybind11/pybind11.h>

#include "sylva/core/error.hpp"
#include "sylva/core/version.hpp"

namespace py = pybind11;

#define SYLVA_BIND_MODULE(name) void bind_##name(py::module_& root, py::module_& sub);
#define SYLVA_BIND_PART(module, part) void part(py::module_& sub);
#include "bind_registry.inc"
#undef SYLVA_BIND_PART
#undef SYLVA_BIND_MODULE

PYBIND11_MODULE(_sylva, m) {
  m.doc() = "sylva: autonomous precision harvesting SDK (C++ extension)";
  m.attr("__version__") = sylva::version();

  // Error mapping of DESIGN.md: InvalidArgument -> ValueError, IoError -> OSError.
  static py::exception<sylva::Error> base_error(m, "Error", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const sylva::InvalidArgument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const sylva::IoError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const sylva::Error& e) {
      base_error(e.what());
    }
  });

#define SYLVA_BIND_MODULE(name)                          \
  {                                                      \
    py::module_ sub = m.def_submodule(#name);            \
    bind_##name(m, sub);                                 \
  }
  // A part extends the submodule its module's binder created just before.
#define SYLVA_BIND_PART(module, part)                    \
  {                                                      \
    py::module_ sub = m.attr(#module).cast<py::module_>(); \
    part(sub);                                           \
  }
#include "bind_registry.inc"
#undef SYLVA_BIND_PART
#undef SYLVA_BIND_MODULE
}
