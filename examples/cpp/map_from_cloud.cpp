// Builds a grid map from a handful of points using the installed SDK.
// `map_from_cloud --self-test` checks the result and exits non-zero on a mismatch.
#include <sylva/core/version.hpp>
#include <sylva/mapping/grid_map.hpp>

#include <cmath>
#include <iostream>
#include <string>

int main(int argc, char** argv) {
  const bool self_test = argc > 1 && std::string(argv[1]) == "--self-test";
  sylva::mapping::GridMap map = sylva::mapping::GridMap::fromBounds({0, 0}, {2, 2}, 0.5);
  map.add("elevation");
  map.at("elevation", sylva::mapping::CellIndex(1, 1)) = 0.25f;
  std::cout << "sylva " << sylva::version() << ": " << map.cellsX() << " x " << map.cellsY() << " cells\n";
  if (self_test) {
    const float z = map.atPosition("elevation", {0.75, 0.75});
    return (map.cellsX() == 5 && std::abs(z - 0.25f) < 1e-6f) ? 0 : 1;
  }
  return 0;
}
