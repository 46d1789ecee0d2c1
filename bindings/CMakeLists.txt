# The Python extension sylva._sylva: module.cpp plus one bind_<module>.cpp per C++ module.
find_package(Python 3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)

# Only bind modules that exist, in dependency order; the list is generated so that
# adding bind_<module>.cpp is all a new module needs.
get_property(sylva_modules GLOBAL PROPERTY SYLVA_MODULES)
set(bind_sources "")
set(registry "")
foreach(module IN LISTS sylva_modules)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/bind_${module}.cpp")
    list(APPEND bind_sources "${CMAKE_CURRENT_SOURCE_DIR}/bind_${module}.cpp")
    string(APPEND registry "SYLVA_BIND_MODULE(${module})\n")
    # A large module splits its bindings into parts bindings/<module>/bind_<module>_<part>.cpp,
    # each defining bind_<module>_<part>(submodule); they run after bind_<module>, in file-name
    # order, so that parts written by different people never edit one shared file.
    file(GLOB part_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/bind_${module}_*.cpp")
    list(SORT part_sources)
    foreach(part_source IN LISTS part_sources)
      get_filename_component(part "${part_source}" NAME_WE)
      list(APPEND bind_sources "${part_source}")
      string(APPEND registry "SYLVA_BIND_PART(${module}, ${part})\n")
    endforeach()
  endif()
endforeach()
file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/bind_registry.inc" CONTENT "${registry}")

# NO_EXTRAS: no LTO, whose serial link step costs minutes on 2 cores for little gain here.
pybind11_add_module(_sylva NO_EXTRAS module.cpp ${bind_sources})
target_include_directories(_sylva PRIVATE "${CMAKE_CURRENT_BINARY_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
foreach(module IN LISTS sylva_modules)
  target_link_libraries(_sylva PRIVATE sylva::${module})
endforeach()
sylva_set_warnings(_sylva)
target_compile_options(_sylva PRIVATE -Wno-old-style-cast -Wno-conversion -Wno-sign-conversion -Wno-shadow)
target_compile_definitions(_sylva PRIVATE SYLVA_VERSION="${PROJECT_VERSION}")
set_target_properties(_sylva PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY "${SYLVA_PYTHON_PACKAGE_DIR}"
  BUILD_RPATH "${CMAKE_BINARY_DIR}/cpp/src/core")

# Assemble the importable package in the build tree: pure-Python files beside the extension.
add_custom_target(sylva_python_files ALL
  COMMAND ${CMAKE_COMMAND} -E copy_directory "${PROJECT_SOURCE_DIR}/python/sylva" "${SYLVA_PYTHON_PACKAGE_DIR}"
  COMMENT "Copying python/sylva into ${SYLVA_PYTHON_PACKAGE_DIR}")
add_dependencies(_sylva sylva_python_files)
