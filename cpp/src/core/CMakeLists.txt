configure_file(version.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/version.cpp" @ONLY)
sylva_add_module(core
  SOURCES error.cpp point_cloud.cpp polygon.cpp config.cpp logging.cpp
          "${CMAKE_CURRENT_BINARY_DIR}/version.cpp"
  PUBLIC_DEPS Eigen3::Eigen Threads::Threads
  PRIVATE_DEPS yaml-cpp)
