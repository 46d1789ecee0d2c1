# Sources of the sim module: forest worlds with ground truth, LiDAR simulator, handheld walk.
file(GLOB SYLVA_SIM_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(sim
  SOURCES ${SYLVA_SIM_SOURCES}
  PUBLIC_DEPS sylva::core sylva::mapping sylva::machine
  PRIVATE_DEPS TBB::tbb yaml-cpp mujoco::mujoco)
