# Sources of the perception module. PCL is confined to pcl_ops.cpp (Euclidean clusters,
# RANSAC circles, ICP): each PCL-heavy translation unit costs ~10 s and 0.7 GB to compile.
# sylva::machine gives the machine-side sweep (machine_sweep.cpp): the Machine interface,
# its LidarScan and the kinematic model the self-filter shapes come from.
file(GLOB SYLVA_PERCEPTION_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(perception
  SOURCES ${SYLVA_PERCEPTION_SOURCES}
  PUBLIC_DEPS sylva::core sylva::mapping sylva::machine
  PRIVATE_DEPS sylva::io sylva_pcl_deps TBB::tbb)
