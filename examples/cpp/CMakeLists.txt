# Outside projects that use the installed sylva SDK through find_package.
cmake_minimum_required(VERSION 3.22)
project(sylva_examples CXX)
find_package(sylva 0.1 REQUIRED)

# A grid map from a handful of points (sylva::mapping only).
add_executable(map_from_cloud map_from_cloud.cpp)
target_link_libraries(map_from_cloud PRIVATE sylva::mapping)

# The harvesting mission on the simulated machine (sylva::mission and sylva::sim).
add_executable(harvest_mission harvest_mission.cpp)
target_link_libraries(harvest_mission PRIVATE sylva::mission sylva::sim)
