# The hardware module: CAN buses (SocketCAN, virtual), candump logs, the DBC codec, the
# HEAP CAN protocol and HeapCanMachine (sylva::machine::Machine over CAN).
file(GLOB SYLVA_HARDWARE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
find_package(Threads REQUIRED)
set(sylva_hardware_public_deps sylva::core)
if(TARGET sylva_machine)
  list(APPEND sylva_hardware_public_deps sylva::machine)
endif()
sylva_add_module(hardware
  SOURCES ${SYLVA_HARDWARE_SOURCES}
  PUBLIC_DEPS ${sylva_hardware_public_deps}
  PRIVATE_DEPS Threads::Threads)
target_compile_definitions(sylva_hardware PRIVATE
  SYLVA_HEAP_DBC_PATH="${PROJECT_SOURCE_DIR}/config/can/heap.dbc")
# heap.dbc is compiled in (loadHeapDbc), so an installed SDK needs no source tree; the file
# stays the one source of truth and the protocol's documentation.
set(heap_dbc "${PROJECT_SOURCE_DIR}/config/can/heap.dbc")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${heap_dbc}")
file(READ "${heap_dbc}" heap_dbc_text)
file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/heap_dbc_text.inc"
     CONTENT "R\"sylva_dbc(${heap_dbc_text})sylva_dbc\"\n")
target_include_directories(sylva_hardware PRIVATE "${CMAKE_CURRENT_BINARY_DIR}")

# The SocketCAN tests need a kernel with AF_CAN; this machine's has none, so they run in a
# Debian kernel booted under qemu with vcan0/vcan1 (tests/can/run_in_vcan_vm.sh). They are a
# separate small executable (only sylva_hardware + GoogleTest) so the guest loads few shared
# libraries over 9p. The test skips (exit 77) only when qemu, busybox-static or the kernel's
# CAN modules are missing.
if(SYLVA_BUILD_TESTS AND EXISTS "${PROJECT_SOURCE_DIR}/tests/cpp/hardware/vcan/vcan_tests.cpp")
  find_package(GTest REQUIRED)
  add_executable(test_hardware_vcan "${PROJECT_SOURCE_DIR}/tests/cpp/hardware/vcan/vcan_tests.cpp")
  target_link_libraries(test_hardware_vcan PRIVATE sylva_hardware GTest::gtest GTest::gtest_main)
  sylva_set_warnings(test_hardware_vcan)
  set_target_properties(test_hardware_vcan PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/tests")
  # The top level calls enable_testing() only after cpp/src, so an add_test() here would be
  # lost; the test goes into a CTest include file of the top-level directory instead
  # (CTestTestfile syntax; file(GENERATE) resolves the executable's path).
  file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/hardware_vcan_test.cmake" CONTENT
"add_test(hardware.vcan_qemu \"${PROJECT_SOURCE_DIR}/tests/can/run_in_vcan_vm.sh\" \"--timeout\" \"150\" \"--workdir\" \"${CMAKE_BINARY_DIR}\" \"--\" \"${PROJECT_SOURCE_DIR}/tests/can/guest_tests.sh\" \"$<TARGET_FILE:test_hardware_vcan>\" \"${PROJECT_SOURCE_DIR}\" \"${Python_EXECUTABLE}\")
set_tests_properties(hardware.vcan_qemu PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 200 LABELS \"hardware;vm\")
")
  set_property(DIRECTORY "${PROJECT_SOURCE_DIR}" APPEND PROPERTY TEST_INCLUDE_FILES
               "${CMAKE_CURRENT_BINARY_DIR}/hardware_vcan_test.cmake")
endif()
