# An outside project that uses the installed sylva SDK through find_package.
cmake_minimum_required(VERSION 3.22)
project(sylva_example_map CXX)
find_package(sylva 0.1 REQUIRED)
add_executable(map_from_cloud map_from_cloud.cpp)
target_link_libraries(map_from_cloud PRIVATE sylva::mapping)
