# Sources of the localization module (scan deskewing, point-to-plane ICP, map-based
# localization and re-localization; LiDAR odometry and map building). nanoflann gives the
# k-d trees, Ceres the pose graph of the map builder; neither appears in a public header.
file(GLOB SYLVA_LOCALIZATION_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
set(SYLVA_LOCALIZATION_PRIVATE_DEPS nanoflann::nanoflann TBB::tbb)
if(TARGET Ceres::ceres)
  list(APPEND SYLVA_LOCALIZATION_PRIVATE_DEPS Ceres::ceres)
endif()
sylva_add_module(localization
  SOURCES ${SYLVA_LOCALIZATION_SOURCES}
  PUBLIC_DEPS sylva::core sylva::io sylva::mapping
  PRIVATE_DEPS ${SYLVA_LOCALIZATION_PRIVATE_DEPS})
