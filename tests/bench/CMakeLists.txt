# Benchmarks: every tests/bench/bench_<name>.cpp is an executable that prints JSON to
# stdout. They are run by `make bench` (tests/bench/run_benchmarks.py), never by ctest.
get_property(sylva_modules GLOBAL PROPERTY SYLVA_MODULES)
file(GLOB bench_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
foreach(source IN LISTS bench_sources)
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  foreach(dep IN LISTS sylva_modules)
    target_link_libraries(${name} PRIVATE sylva::${dep})
  endforeach()
  # Benchmarks may use TBB directly (parallel input generation).
  target_link_libraries(${name} PRIVATE TBB::tbb)
  target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_definitions(${name} PRIVATE SYLVA_REAL_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/real")
  sylva_set_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bench")
endforeach()
