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

# The SocketCAN tests need a kernel with AF_CAN; this machine's has none, so they run in a
# Debian kernel booted under qemu with vcan0/vcan1 (tests/can/run_in_vcan_vm.sh). The test
# skips (exit 77) only when qemu, busybox-static or the kernel's CAN modules are missing.
if(SYLVA_BUILD_TESTS AND EXISTS "${PROJECT_SOURCE_DIR}/tests/cpp/hardware")
  add_test(NAME hardware.vcan_qemu
           COMMAND "${PROJECT_SOURCE_DIR}/tests/can/run_in_vcan_vm.sh" --timeout 150
                   --workdir "${CMAKE_BINARY_DIR}" --
                   "${PROJECT_SOURCE_DIR}/tests/can/guest_tests.sh" "$<TARGET_FILE:test_hardware>"
                   "${PROJECT_SOURCE_DIR}" "${Python_EXECUTABLE}")
  set_tests_properties(hardware.vcan_qemu PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 200 LABELS "hardware;vm")
endif()
