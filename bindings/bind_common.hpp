#pragma once
// Shared helpers of the bind_<module>.cpp files.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>

#include "sylva/core/config.hpp"

namespace sylva::bindings {
namespace py = pybind11;

/// Adds to_yaml / from_yaml / __repr__ to a bound config struct.
template <class C, class... Extra>
void addConfigYaml(py::class_<C, Extra...>& cls) {
  cls.def("to_yaml", [](const C& c) { return configToYaml(c); }, "The configuration as YAML text.")
      .def_static("from_yaml", [](const std::string& text) { return configFromYaml<C>(text, "<python>"); },
                  py::arg("text"), "Parses YAML text (unknown keys are an error) and validates.")
      .def_static("load", [](const std::string& path) { return loadConfigFile<C>(path); }, py::arg("path"),
                  "The configuration from a YAML file (OSError if unreadable, ValueError if invalid).")
      .def("save", [](const C& c, const std::string& path) { saveConfigFile(c, path); }, py::arg("path"),
           "Writes the configuration to a YAML file (OSError if it cannot be written).")
      .def("validate", &C::validate)
      .def("__repr__", [](const C& c) { return configToYaml(c); });
}

}  // namespace sylva::bindings
