# Sources of the sim module: forest worlds with ground truth, LiDAR simulator, handheld
# walk (no third-party deps beyond TBB), and the MuJoCo simulated machine (needs
# sylva::machine and MuJoCo; left out with a message when MuJoCo is missing).
file(GLOB SYLVA_SIM_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
set(sylva_sim_public_deps sylva::core sylva::mapping)
set(sylva_sim_private_deps TBB::tbb yaml-cpp)
if(TARGET sylva::machine)
  list(APPEND sylva_sim_public_deps sylva::machine)
endif()
if(TARGET mujoco::mujoco)
  list(APPEND sylva_sim_private_deps mujoco::mujoco)
else()
  list(FILTER SYLVA_SIM_SOURCES EXCLUDE REGEX "simulated_machine[^/]*\\.cpp$")
  message(STATUS "sylva sim: MuJoCo not found, building without the simulated machine")
endif()
sylva_add_module(sim
  SOURCES ${SYLVA_SIM_SOURCES}
  PUBLIC_DEPS ${sylva_sim_public_deps}
  PRIVATE_DEPS ${sylva_sim_private_deps})
