# Sources of the planning module: approach poses, footprint collision checking, base path
# planning (OMPL), grab-manoeuvre check (FCL), mission (tree order) planning.
file(GLOB SYLVA_PLANNING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
sylva_add_module(planning
  SOURCES ${SYLVA_PLANNING_SOURCES}
  PUBLIC_DEPS sylva::core sylva::mapping sylva::machine
  PRIVATE_DEPS sylva_ompl_deps fcl TBB::tbb)
