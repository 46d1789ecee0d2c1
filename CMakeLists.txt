cmake_minimum_required(VERSION 3.22)
# C is enabled because PCL's VTK dependency chain needs it (DESIGN.md, build notes).
project(sylva VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "SDK for autonomous precision harvesting with a legged harvester")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BUILD_SHARED_LIBS "Build the sylva module libraries as shared libraries" ON)
option(SYLVA_BUILD_TESTS "Build the C++ and Python test suites" ON)
option(SYLVA_BUILD_PYTHON "Build the Python extension sylva._sylva" ON)
option(SYLVA_BUILD_BENCH "Build the benchmarks (make bench)" ON)
option(SYLVA_SANITIZE "Build with AddressSanitizer and UBSan (test builds)" OFF)
option(SYLVA_CCACHE "Compile through ccache when it is installed and no compiler launcher is set" ON)

# ccache makes the second full compile of the SDK (the static build of the Python wheel,
# setup.py) mostly cache hits of the first (the main build): both compile every module with
# the same flags, from trees at the same depth below the sources (cmake/SylvaModule.cmake).
if(SYLVA_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(SYLVA_CCACHE_PROGRAM ccache)
  if(SYLVA_CCACHE_PROGRAM)
    # base_dir = the sources: ccache then hashes paths relative to each object's directory,
    # the same in both trees, whatever the user's ccache configuration says.
    set(sylva_launcher "${CMAKE_COMMAND}" -E env "CCACHE_BASEDIR=${PROJECT_SOURCE_DIR}" "${SYLVA_CCACHE_PROGRAM}")
    set(CMAKE_C_COMPILER_LAUNCHER ${sylva_launcher})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${sylva_launcher})
  endif()
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(SylvaWarnings)
include(SylvaDependencies)
include(SylvaModule)

if(SYLVA_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# The Python extension links the module libraries statically, so they need PIC.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

set(SYLVA_PYTHON_PACKAGE_DIR "${CMAKE_BINARY_DIR}/python/sylva"
    CACHE PATH "Where the built Python package (extension + pure-Python files) is assembled")

add_subdirectory(cpp/src)

if(SYLVA_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(SYLVA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(SYLVA_BUILD_BENCH AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tests/bench/CMakeLists.txt")
  add_subdirectory(tests/bench)
endif()

# Package config so that outside projects do find_package(sylva) and link sylva::mapping.
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/sylvaConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/sylvaConfig.cmake"
  INSTALL_DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/sylva")
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/sylvaConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(EXPORT sylvaTargets NAMESPACE sylva:: DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/sylva")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/sylvaConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/sylvaConfigVersion.cmake"
        DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/sylva")
install(DIRECTORY cpp/include/sylva DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")

# A static build (the Python wheel) exports the private dependency glue targets too.
if(NOT BUILD_SHARED_LIBS)
  foreach(glue sylva_pcl_deps sylva_ompl_deps sylva_alglib_deps)
    if(TARGET ${glue})
      install(TARGETS ${glue} EXPORT sylvaTargets)
    endif()
  endforeach()
endif()
