# Sources of the perception module. PCL is confined to pcl_ops.cpp (Euclidean clusters,
# RANSAC circles, ICP): each PCL-heavy translation unit costs ~10 s and 0.7 GB to compile.
file(GLOB SYLVA_PERCEPTION_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(perception
  SOURCES ${SYLVA_PERCEPTION_SOURCES}
  PUBLIC_DEPS sylva::core sylva::mapping
  PRIVATE_DEPS sylva::io sylva_pcl_deps TBB::tbb)
