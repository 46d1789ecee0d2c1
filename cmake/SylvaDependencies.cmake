# Every third-party package sylva uses, found once. All come from Debian 12 (DESIGN.md).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)  # JSON in .cpp files only (mission log, GeoJSON)
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
# PCL: only the components sylva uses, to keep link lines and VTK out.
find_package(PCL 1.13 REQUIRED COMPONENTS common io kdtree search filters segmentation
             sample_consensus features registration)
find_package(GDAL REQUIRED)
find_package(ompl QUIET)
find_package(fcl QUIET)
find_package(mujoco QUIET)
find_package(NLopt QUIET)
# Localization: nanoflann k-d trees (header only) and Ceres for the pose graph of the map builder.
find_package(nanoflann REQUIRED)
find_package(Ceres 2.1 REQUIRED)

# PCL's exported flags are never allowed to add -march=native (crashes in free(), DESIGN.md).
if(PCL_DEFINITIONS MATCHES "march=native|mavx")
  message(FATAL_ERROR "PCL_DEFINITIONS carries -march=native/-mavx: refusing to build PCL code with it")
endif()

# An interface target for PCL so that modules link it privately and keep it out of public headers.
if(NOT TARGET sylva_pcl_deps)
  add_library(sylva_pcl_deps INTERFACE)
  target_include_directories(sylva_pcl_deps SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
  target_link_libraries(sylva_pcl_deps INTERFACE ${PCL_LIBRARIES})
  target_compile_definitions(sylva_pcl_deps INTERFACE ${PCL_DEFINITIONS})
endif()
if(ompl_FOUND AND NOT TARGET sylva_ompl_deps)
  # OMPL 1.5.2 on Debian has no imported target (DESIGN.md).
  add_library(sylva_ompl_deps INTERFACE)
  target_include_directories(sylva_ompl_deps SYSTEM INTERFACE ${OMPL_INCLUDE_DIRS})
  target_link_libraries(sylva_ompl_deps INTERFACE ${OMPL_LIBRARIES})
endif()
