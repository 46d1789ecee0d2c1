file(GLOB SYLVA_MISSION_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(mission
  SOURCES ${SYLVA_MISSION_SOURCES}
  PUBLIC_DEPS sylva::core
  PRIVATE_DEPS yaml-cpp nlohmann_json::nlohmann_json)
