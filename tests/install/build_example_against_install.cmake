# Installs the SDK from BUILD_DIR into a scratch prefix, then configures, builds and runs
# examples/cpp as an outside project with find_package(sylva).
set(prefix "${BUILD_DIR}/install-test/prefix")
set(example_build "${BUILD_DIR}/install-test/example")
file(REMOVE_RECURSE "${BUILD_DIR}/install-test")
execute_process(COMMAND ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}" RESULT_VARIABLE rc
                OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples/cpp" -B "${example_build}"
                        "-DCMAKE_PREFIX_PATH=${prefix}" -DCMAKE_BUILD_TYPE=Release RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "configuring examples/cpp against the installed SDK failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build "${example_build}" -j 2 RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "building examples/cpp against the installed SDK failed (${rc})")
endif()
execute_process(COMMAND "${example_build}/map_from_cloud" --self-test RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the installed example map_from_cloud --self-test failed (${rc})")
endif()
