# Sources of the machine module (model geometry, kinematics, limits, the Machine interface).
file(GLOB SYLVA_MACHINE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(machine
  SOURCES ${SYLVA_MACHINE_SOURCES}
  PUBLIC_DEPS sylva::core
  PRIVATE_DEPS yaml-cpp)
