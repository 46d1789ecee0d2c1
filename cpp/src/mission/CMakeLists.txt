file(GLOB SYLVA_MISSION_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(mission
  SOURCES ${SYLVA_MISSION_SOURCES}
  PUBLIC_DEPS sylva::core sylva::machine sylva::mapping sylva::planning sylva::control sylva::perception
              sylva::localization
  PRIVATE_DEPS yaml-cpp nlohmann_json::nlohmann_json)
# The default grab sequence is compiled in from config/missions/grab_sequence.yaml (one
# source of truth; the file also documents the tree for users writing their own).
set(grab_sequence_yaml "${PROJECT_SOURCE_DIR}/config/missions/grab_sequence.yaml")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${grab_sequence_yaml}")
file(READ "${grab_sequence_yaml}" grab_sequence_text)
file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/grab_sequence_yaml.inc"
     CONTENT "R\"sylva_yaml(${grab_sequence_text})sylva_yaml\"\n")
target_include_directories(sylva_mission PRIVATE "${CMAKE_CURRENT_BINARY_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
