find_package(GTest REQUIRED)
include(GoogleTest)

set(SYLVA_REAL_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data/real" CACHE PATH
    "Public forest scans (../shared/data/real); tests that need them skip when absent")
get_property(sylva_modules GLOBAL PROPERTY SYLVA_MODULES)

# One GoogleTest executable per module: tests/cpp/<module>/test_*.cpp -> test_<module>.
foreach(module IN LISTS sylva_modules)
  file(GLOB test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/${module}/test_*.cpp")
  if(NOT test_sources)
    continue()
  endif()
  add_executable(test_${module} ${test_sources})
  target_include_directories(test_${module} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/cpp")
  # Tests may use any module (e.g. mapping tests use sim worlds).
  foreach(dep IN LISTS sylva_modules)
    target_link_libraries(test_${module} PRIVATE sylva::${dep})
  endforeach()
  target_link_libraries(test_${module} PRIVATE GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_${module} PRIVATE
    SYLVA_REAL_DATA_DIR="${SYLVA_REAL_DATA_DIR}"
    SYLVA_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    SYLVA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  sylva_set_warnings(test_${module})
  gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 120 PROPERTIES LABELS "cpp;${module}")
endforeach()
# The planning tests also test the module's internal Reeds-Shepp sampling and path split
# (cpp/src/planning/rs_motion.hpp), which speak OMPL.
if(TARGET test_planning AND TARGET sylva_ompl_deps)
  target_link_libraries(test_planning PRIVATE sylva_ompl_deps)
endif()

if(SYLVA_BUILD_PYTHON)
  # pytest over tests/python and tests/scenarios, importing sylva from the build tree.
  set(pytest_env "PYTHONPATH=${CMAKE_BINARY_DIR}/python" "SYLVA_REAL_DATA_DIR=${SYLVA_REAL_DATA_DIR}"
                 "SYLVA_BUILD_DIR=${CMAKE_BINARY_DIR}" "SYLVA_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  add_test(NAME python.unit
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/python")
  set_tests_properties(python.unit PROPERTIES ENVIRONMENT "${pytest_env}" LABELS "python")
  # The operator's console in headless Chromium driven by Selenium (its own test: it runs
  # beside python.unit).
  add_test(NAME console.browser
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/console_browser")
  set_tests_properties(console.browser PROPERTIES ENVIRONMENT "${pytest_env}" LABELS "python;console" TIMEOUT 900)
  # The qemu guest runner of the SocketCAN tests (tests/can/run_in_vcan_vm.sh): quoting,
  # failures vs skips (two guest boots, about a minute of one core).
  add_test(NAME can.vcan_vm_script
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/can/test_run_in_vcan_vm.py")
  set_tests_properties(can.vcan_vm_script PROPERTIES LABELS "can" TIMEOUT 600)
  file(GLOB scenario_tests "${CMAKE_CURRENT_SOURCE_DIR}/scenarios/test_*.py")
  foreach(scenario IN LISTS scenario_tests)
    get_filename_component(scenario_name ${scenario} NAME_WE)
    add_test(NAME scenario.${scenario_name}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider "${scenario}")
    set_tests_properties(scenario.${scenario_name} PROPERTIES ENVIRONMENT "${pytest_env}" LABELS "scenario")
  endforeach()
endif()

# Documentation checks (tests/docs): the product text says what is true today (no history).
if(Python_EXECUTABLE)
  add_test(NAME docs.product_text
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/docs/test_product_text.py")
  set_tests_properties(docs.product_text PROPERTIES LABELS "docs")
  # docs/benchmarks.md regenerates byte-identical from docs/benchmarks/*.json.
  add_test(NAME docs.benchmarks_page
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/docs/test_benchmarks_page.py")
  set_tests_properties(docs.benchmarks_page PROPERTIES LABELS "docs")
endif()

# The API references build with no warning, and every public class, function and member is documented.
if(SYLVA_BUILD_PYTHON)
  add_test(NAME docs.api_reference
           COMMAND ${Python_EXECUTABLE} "${PROJECT_SOURCE_DIR}/scripts/build_docs.py" --build "${CMAKE_BINARY_DIR}"
                   --out "${CMAKE_BINARY_DIR}/docs-test")
  set_tests_properties(docs.api_reference PROPERTIES LABELS "docs" TIMEOUT 900)
  # The tutorials' code runs as the pages show it (docs/tutorials).
  add_test(NAME docs.tutorials
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/docs/test_tutorials.py")
  # The C++ page installs the SDK and builds examples/cpp where install.find_package_example
  # did (its fixture): up to date, so the page's commands only run the programs.
  set_tests_properties(docs.tutorials PROPERTIES LABELS "docs" TIMEOUT 900 ENVIRONMENT
                       "${pytest_env};SYLVA_INSTALL_PREFIX=${CMAKE_BINARY_DIR}/install-test/prefix;SYLVA_EXAMPLES_BUILD=${CMAKE_BINARY_DIR}/install-test/example")
  if(EXISTS "${PROJECT_SOURCE_DIR}/examples/cpp/CMakeLists.txt")
    set_tests_properties(docs.tutorials PROPERTIES FIXTURES_REQUIRED sylva_installed_examples)
  endif()
endif()

# The Python SDK installed with pip into a fresh venv, as the README says, and run from there
# (tests/install/test_pip_install.py; it clears PYTHONPATH).
if(SYLVA_BUILD_PYTHON)
  add_test(NAME install.pip_venv
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   "${CMAKE_CURRENT_SOURCE_DIR}/install/test_pip_install.py")
  set_tests_properties(install.pip_venv PROPERTIES LABELS "install" TIMEOUT 3600 ENVIRONMENT
                       "SYLVA_SOURCE_DIR=${PROJECT_SOURCE_DIR};SYLVA_REAL_DATA_DIR=${SYLVA_REAL_DATA_DIR}")
endif()

# The C++ examples are built against the *installed* SDK, as an outside project would.
if(EXISTS "${PROJECT_SOURCE_DIR}/examples/cpp/CMakeLists.txt")
  add_test(NAME install.find_package_example
           COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBUILD_DIR=${CMAKE_BINARY_DIR}
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/install/build_example_against_install.cmake")
  set_tests_properties(install.find_package_example PROPERTIES LABELS "install" TIMEOUT 900
                       FIXTURES_SETUP sylva_installed_examples)
endif()
