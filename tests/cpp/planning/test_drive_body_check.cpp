// DriveBodyCheck: the driving machine's cabin and retracted arm, tilted as the ground tilts
// the chassis, against the trunks: its cheap tilt bound never changes the exact test's
// answer, the outline holds the kinematics' retracted arm with its open jaws.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/planning/drive_body_check.hpp"

using namespace sylva;
using namespace sylva::planning;

namespace {

// A 40 m x 40 m map (0.1 m cells) of rough ground: two long swells, a ditch and single-cell
// spikes (a stone, brush), with cells of unknown ground; and trunks on a jittered grid.
mapping::GridMap roughMap(std::mt19937& rng) {
  mapping::GridMap map(Eigen::Vector2d(0.0, 0.0), 0.1, 400, 400);
  mapping::Layer& z = map.add("elevation", 0.0f);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      double h = 0.4 * std::sin(p.x() / 3.0) * std::cos(p.y() / 4.0) + 0.05 * p.x() / 4.0;
      if (std::abs(p.y() - 20.0) < 1.0 && p.x() > 10.0 && p.x() < 30.0) h -= 0.5;  // a ditch
      if (u(rng) < 0.01) h += 0.6 * u(rng);                                          // spikes
      z(iy, ix) = u(rng) < 0.02 ? mapping::kUnknown : static_cast<float>(h);
    }
  return map;
}

std::vector<Trunk> gridTrunks(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.2, 1.2), r(0.1, 0.35);
  std::vector<Trunk> trunks;
  for (double x = 2.0; x < 40.0; x += 4.0)
    for (double y = 2.0; y < 40.0; y += 4.0) {
      Trunk t;
      t.position = Eigen::Vector2d(x + u(rng), y + u(rng));
      t.radius_m = r(rng);
      trunks.push_back(t);
    }
  return trunks;
}

}  // namespace

TEST(DriveBodyCheck, TheTiltBoundNeverChangesTheExactAnswer) {
  std::mt19937 rng(7);
  const mapping::GridMap map = roughMap(rng);
  const machine::HeapKinematics kin;
  const DriveBodyCheck check(gridTrunks(rng), kin, map, "elevation");
  std::uniform_real_distribution<double> xy(-2.0, 42.0), yaw(-M_PI, M_PI);
  int refused = 0, tilted = 0;
  for (int n = 0; n < 4000; ++n) {
    const Pose2 p(xy(rng), xy(rng), yaw(rng));
    const double exact = check.clearance(p);  // the exact test alone, every trunk in reach
    const bool free = check.isFree(p);
    EXPECT_EQ(free, exact >= check.config().clearance_m) << p.x << " " << p.y << " " << p.yaw_rad << " " << exact;
    const auto near = check.near(p);
    if (exact < check.config().clearance_m) {
      ++refused;
      double least = std::numeric_limits<double>::infinity();
      for (const auto& [i, d] : near) least = std::min(least, d);
      EXPECT_NEAR(least, exact, 1e-12);
    } else {
      EXPECT_TRUE(near.empty());
    }
    // The bound holds the tilt of every resting pose on the ground the check rests the chassis on.
    if (map.isInside(p.translation())) {
      for (const Pose3& rest : restingPoses(kin, check.ground(), check.groundLayer(), p)) {
        const double tilt = std::acos(std::clamp((rest.rotation * Eigen::Vector3d::UnitZ()).z(), -1.0, 1.0));
        EXPECT_LE(tilt, check.tiltBound(p.translation()) + 1e-12) << p.x << " " << p.y;
        if (tilt > 0.05) ++tilted;
      }
    }
  }
  // The poses cover refusals and tilted ground (else the comparison proves little).
  EXPECT_GT(refused, 200);
  EXPECT_GT(tilted, 200);
}

TEST(DriveBodyCheck, TheOutlineIsTheKinematicsRetractedArmWithItsOpenJaws) {
  const machine::HeapKinematics kin;
  mapping::GridMap level(Eigen::Vector2d(0.0, 0.0), 0.1, 200, 200);
  level.add("elevation", 0.0f);
  // A trunk on the base's x axis 0.2 m ahead of the farthest point of the retracted arm
  // (armOutline: the open jaws, 0.45 m ahead of the gripper): the body is 0.2 m from it,
  // nearer than the 0.3 m clearance.
  const machine::ArmOutline arm = kin.armOutline(kin.retractPose());
  ASSERT_EQ(arm.farthest_part, "open jaws");
  Trunk t;
  t.radius_m = 0.25;
  t.position = Eigen::Vector2d(10.0 + arm.ahead_m + 0.2 + t.radius_m, 10.0);
  const DriveBodyCheck check({t}, kin, level, "elevation");
  const Pose2 pose(10.0, 10.0, 0.0);
  EXPECT_NEAR(check.clearance(pose), 0.2, 1e-9);
  EXPECT_FALSE(check.isFree(pose));
  EXPECT_NEAR(check.tiltBound(pose.translation()), 0.0, 1e-12);
  // Beside the level cabin at the footprint's 0.3 m room: the cabin's side is the nearest part.
  const auto& k = kin.config();
  Trunk side;
  side.radius_m = 0.25;
  side.position = Eigen::Vector2d(10.0 + k.cabin_body_x_m, 10.0 + 0.5 * k.cabin_body_width_m + 0.3 + side.radius_m);
  const DriveBodyCheck beside({side}, kin, level, "elevation");
  EXPECT_NEAR(beside.clearance(pose), 0.3, 1e-9);
  EXPECT_TRUE(beside.isFree(Pose2(10.0, 10.0 - 1e-3, 0.0)));
}

TEST(DriveBodyCheck, ABadTrunkOrClearanceIsRefusedByName) {
  const machine::HeapKinematics kin;
  mapping::GridMap level(Eigen::Vector2d(0.0, 0.0), 0.1, 50, 50);
  level.add("elevation", 0.0f);
  Trunk bad;
  bad.position = Eigen::Vector2d(std::numeric_limits<double>::quiet_NaN(), 1.0);
  try {
    DriveBodyCheck check({Trunk{}, bad}, kin, level, "elevation");
    FAIL() << "a trunk without a position was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("trunk 1"), std::string::npos) << e.what();
  }
  DriveBodyConfig c;
  c.clearance_m = std::numeric_limits<double>::infinity();
  EXPECT_THROW(DriveBodyCheck({}, kin, level, "elevation", c), InvalidArgument);
}
