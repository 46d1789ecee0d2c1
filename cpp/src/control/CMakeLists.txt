# Control: path tracking, Ackermann steering, chassis balancing, arm planning and IK.
# ALGLIB (Debian libalglib-dev) solves the QPs; FCL checks the arm plan for collisions.
find_package(ALGLIB QUIET)
if(NOT ALGLIB_FOUND)
  message(FATAL_ERROR "sylva control needs ALGLIB (Debian: libalglib-dev)")
endif()
if(NOT TARGET sylva_alglib_deps)
  add_library(sylva_alglib_deps INTERFACE)
  target_include_directories(sylva_alglib_deps SYSTEM INTERFACE ${ALGLIB_INCLUDE_DIRS})
  target_link_libraries(sylva_alglib_deps INTERFACE ${ALGLIB_LIB})
endif()
file(GLOB SYLVA_CONTROL_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(control
  SOURCES ${SYLVA_CONTROL_SOURCES}
  PUBLIC_DEPS sylva::core sylva::machine sylva::planning
  PRIVATE_DEPS sylva_alglib_deps fcl)
