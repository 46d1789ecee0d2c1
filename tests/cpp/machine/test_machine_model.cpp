#include <gtest/gtest.h>

#include <string>

#include "sylva/core/error.hpp"
#include "sylva/machine/machine_model.hpp"

using sylva::InvalidArgument;
using sylva::machine::MachineModel;

namespace {
double widthOf(const sylva::Polygon2& p) {
  Eigen::Vector2d lo, hi;
  p.boundingBox(lo, hi);
  return hi.y() - lo.y();
}
}  // namespace

TEST(MachineModel, HeapDefaultsMatchThePaper) {
  const MachineModel m = MachineModel::heapDefault();
  EXPECT_NO_THROW(m.validate());
  EXPECT_NEAR(widthOf(m.pathFootprint()), 2.4, 1e-9);      // paper Sec. 9.2
  EXPECT_NEAR(widthOf(m.approachFootprint()), 4.8, 1e-9);  // widest point
  EXPECT_DOUBLE_EQ(m.turning_radius_m, 8.3);
  EXPECT_DOUBLE_EQ(m.arm_reach_m, 8.0);
  // The approach footprint contains the path footprint (room for the cabin to turn).
  // (Keep the polygon alive: iterating pathFootprint().vertices() of a temporary dangles.)
  const sylva::Polygon2 path = m.pathFootprint();
  const sylva::Polygon2 approach = m.approachFootprint();
  for (const auto& v : path.vertices()) EXPECT_TRUE(approach.contains(0.999 * v));
  EXPECT_GT(m.approachFootprint().area(), m.pathFootprint().area());
}

TEST(MachineModel, YamlFileEqualsCompiledDefaults) {
  const MachineModel file = MachineModel::fromYaml(std::string(SYLVA_SOURCE_DIR) + "/config/machines/heap.yaml");
  EXPECT_EQ(file.toYaml(), MachineModel::heapDefault().toYaml());
}

TEST(MachineModel, YamlRoundTripAndOverrides) {
  MachineModel m = MachineModel::fromYamlText("turning_radius_m: 6.0\npath_footprint_xy: [2, 1, -2, 1, -2, -1, 2, -1]\n");
  EXPECT_DOUBLE_EQ(m.turning_radius_m, 6.0);
  EXPECT_NEAR(widthOf(m.pathFootprint()), 2.0, 1e-12);
  const MachineModel back = MachineModel::fromYamlText(m.toYaml());
  EXPECT_EQ(back.toYaml(), m.toYaml());
}

TEST(MachineModel, BadInputNamesTheField) {
  auto expectError = [](const std::string& yaml, const std::string& needle) {
    try {
      MachineModel::fromYamlText(yaml);
      ADD_FAILURE() << "no error for: " << yaml;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expectError("path_footprint_xy: [1, 2, 3]\n", "path_footprint_xy");
  expectError("approach_footprint_xy: [1, 1, 2, 2]\n", "approach_footprint_xy");
  expectError("turning_radius_m: -1\n", "turning_radius_m");
  expectError("arm_min_reach_m: 9\n", "arm_min_reach_m");
  expectError("path_footprint_xy: [5, 1, 6, 1, 6, 2]\n", "base origin");
  expectError("no_such_key: 1\n", "no_such_key");
  EXPECT_THROW(MachineModel::fromYaml("/nonexistent/heap.yaml"), sylva::IoError);
}
