# Sources of the io module. Only pcl_io.cpp includes PCL (slow to compile).
file(GLOB SYLVA_IO_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(io
  SOURCES ${SYLVA_IO_SOURCES}
  PUBLIC_DEPS sylva::core
  PRIVATE_DEPS sylva_pcl_deps TBB::tbb)

# The LAS, LAZ and XYZ/CSV readers again, with AddressSanitizer and UBSan, run on corrupt
# input (truncations, byte flips, corrupt chunks and chunk tables, lying VLRs): no crash, no
# undefined behaviour, every failure an IoError. PCL-based readers are left out (PCL itself is
# not built with sanitizers).
if(SYLVA_BUILD_TESTS AND NOT SYLVA_SANITIZE)
  find_package(GTest QUIET)
  if(GTest_FOUND)
    add_executable(test_io_asan
      common.cpp las_point_reader.cpp las_reader.cpp las_record_sink.cpp las_writer.cpp text_io.cpp
      laz_format.cpp laz_layered.cpp laz_pointwise.cpp laz_reader.cpp
      # core compiled in too: Eigen's allocator differs under ASan, so objects must not cross
      # between instrumented and plain code.
      "${PROJECT_SOURCE_DIR}/cpp/src/core/error.cpp" "${PROJECT_SOURCE_DIR}/cpp/src/core/point_cloud.cpp"
      "${PROJECT_SOURCE_DIR}/cpp/src/core/logging.cpp"
      "${PROJECT_SOURCE_DIR}/tests/cpp/io/test_corrupt_input.cpp"
      "${PROJECT_SOURCE_DIR}/tests/cpp/io/test_laz_corrupt.cpp")
    target_include_directories(test_io_asan PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}/cpp/include")
    target_link_libraries(test_io_asan PRIVATE TBB::tbb Eigen3::Eigen Threads::Threads GTest::gtest GTest::gtest_main)
    target_compile_options(test_io_asan PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all
                                                -fno-omit-frame-pointer -O1 -g)
    target_link_options(test_io_asan PRIVATE -fsanitize=address,undefined)
    target_compile_definitions(test_io_asan PRIVATE SYLVA_IO_ASAN_BUILD=1
                               SYLVA_REAL_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/real")
    sylva_set_warnings(test_io_asan)
    # cpp/src is added before enable_testing(), so register the test through the top-level
    # directory's TEST_INCLUDE_FILES (a CTest script with the add_test line).
    set(asan_test_file "${CMAKE_CURRENT_BINARY_DIR}/io_asan_test.cmake")
    file(GENERATE OUTPUT "${asan_test_file}" CONTENT
"add_test(io.asan_corrupt_input \"$<TARGET_FILE:test_io_asan>\")
set_tests_properties(io.asan_corrupt_input PROPERTIES LABELS \"cpp;io;asan\" ENVIRONMENT \"ASAN_OPTIONS=detect_leaks=1\")
")
    set_property(DIRECTORY "${PROJECT_SOURCE_DIR}" APPEND PROPERTY TEST_INCLUDE_FILES "${asan_test_file}")
  endif()
endif()
