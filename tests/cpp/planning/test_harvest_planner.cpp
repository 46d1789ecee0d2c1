// The harvesting mission's planning problem on a map: the planning layers, the target's own
// trunk in the arm slab test, the start pose checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/harvest_planner.hpp"
#include "sylva/planning/planning_layers.hpp"
#include "sylva/planning/start_pose.hpp"

using namespace sylva;
using namespace sylva::planning;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();

/// A 40 x 30 m map at 0.1 m, open along y = 15, with trunks: each an obstacle of the
/// occupancy out to its radius plus `occupancy_margin_m` (the traversability's step window
/// around a trunk) and a stem-layer disc of its radius.
mapping::GridMap trunkMap(const std::vector<plantest::Circle>& trunks, double occupancy_margin_m = 0.3) {
  std::vector<plantest::Circle> grown;
  for (const auto& t : trunks) grown.push_back({t.x, t.y, t.r + occupancy_margin_m});
  mapping::GridMap map = plantest::circleMap(40, 30, 0.1, grown);
  mapping::Layer& stem = map.add("stem", 0.0f);
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      for (const auto& t : trunks)
        if (std::hypot(p.x() - t.x, p.y() - t.y) <= t.r) stem(iy, ix) = 1.0f;
    }
  map.add("elevation", 0.0f);
  return map;
}

HarvestPlannerConfig quickConfig() { return plantest::quickHarvestConfig(); }
// With the drive's body check (DriveBodyConfig::check, on by default: set here so that these
// tests hold whatever the default).
HarvestPlannerConfig bodyConfig() {
  HarvestPlannerConfig c = quickConfig();
  c.drive_body.check = true;
  return c;
}
}  // namespace

TEST(PlanningLayers, MarkKnownStemsAndBuildTheDriveAndArmLayers) {
  mapping::GridMap map = trunkMap({{20, 20, 0.2}}, 0.0);
  const PlanningLayersReport r = addPlanningLayers(map, {{Eigen::Vector2d(10, 10), 0.4}});
  EXPECT_EQ(r.stems_given, 1u);
  EXPECT_GE(r.stem_cells_marked, 9u);  // a 0.4 m disc at 0.1 m cells: about 13 cell centres inside
  auto at = [&](const char* layer, double x, double y) { return map.atPosition(layer, Eigen::Vector2d(x, y)); };
  // Drive: the stems grown by 0.3 m; arm: by 0.1 m; the occupancy itself is kept.
  EXPECT_EQ(at("drive_occupancy", 10.45, 10.0), 1.0f);
  EXPECT_EQ(at("drive_occupancy", 10.65, 10.0), 0.0f);
  EXPECT_EQ(at("arm_occupancy", 10.25, 10.0), 1.0f);
  EXPECT_EQ(at("arm_occupancy", 10.45, 10.0), 0.0f);
  EXPECT_EQ(at("occupancy", 10.0, 10.0), 0.0f);
  EXPECT_EQ(at("arm_occupancy", 20.0, 20.0), 1.0f);  // the mapper's stem too
  // Again with the same stems: the same layers.
  const mapping::Layer drive = map.get("drive_occupancy");
  const PlanningLayersReport again = addPlanningLayers(map, {{Eigen::Vector2d(10, 10), 0.4}});
  EXPECT_EQ(again.stem_cells_marked, 0u);
  EXPECT_TRUE(map.get("drive_occupancy").isApprox(drive));
  // Bad input names what is wrong.
  mapping::GridMap bare(Eigen::Vector2d(0, 0), 0.1, 10, 10);
  EXPECT_THROW(addPlanningLayers(bare), InvalidArgument);
  EXPECT_THROW(addPlanningLayers(map, {{Eigen::Vector2d(1, 1), -0.3}}), InvalidArgument);
  PlanningLayersConfig same;
  same.arm_layer = same.drive_layer;
  EXPECT_THROW(addPlanningLayers(map, {}, same), InvalidArgument);
}

TEST(HarvestPlanner, ReachesTrunksOfEveryHarvestSizeWhereTheSlabStoppedInsideTheTrunk) {
  // The trunk stands beside the open lane; the slab of every approach pose ends inside the
  // trunk's own obstacle when it stops a fixed 0.5 m before the centre.
  for (double dbh : {0.2, 0.4, 0.6, 0.8}) {
    SCOPED_TRACE("DBH " + std::to_string(dbh));
    const Eigen::Vector2d tree(22.0, 18.5);
    const mapping::GridMap map = trunkMap({{tree.x(), tree.y(), 0.5 * dbh}, {30, 21, 0.2}, {12, 9, 0.25}});
    const Pose2 start(8.0, 15.0, 0.0);
    const HarvestPlanner planner(kModel, map, quickConfig());
    const PlanResult r = planner.plan(start, tree);
    ASSERT_TRUE(r.success()) << r.message;
    const double reach = (tree - r.approach_pose.translation()).norm();
    EXPECT_LE(reach, kModel.arm_reach_m);
    EXPECT_GE(reach, kModel.arm_min_reach_m);
    const ApproachPoseGenerator& gen = planner.basePlanner().approachPoseGenerator();
    const double clearance = gen.targetClearance(planner.driveChecker(), tree);
    // The slab ends at the edge of the trunk's own obstacle in the arm layer (radius + 0.1 m).
    EXPECT_GE(clearance, std::max(0.5, 0.5 * dbh + 0.1) - 0.1);
    EXPECT_LE(clearance, std::max(0.5, 0.5 * dbh + 0.1) + 0.1);
    for (const Pose2& p : r.densePath()) ASSERT_TRUE(planner.basePlanner().isPoseFree(planner.driveChecker(), p));
  }
}

TEST(HarvestPlanner, WithoutTheOwnTrunkTheThickTrunksHadNoApproachPose) {
  // The slab tested on the occupancy with a fixed 0.5 m before the centre: every slab ends
  // inside a 0.6 m trunk grown by 0.3 m (0.6 m from its centre).
  const Eigen::Vector2d tree(22.0, 18.5);
  const mapping::GridMap map = trunkMap({{tree.x(), tree.y(), 0.3}});
  BasePlannerConfig fixed = quickConfig().planner;
  fixed.occupancy.layer = "occupancy";
  fixed.approach.target_obstacle_radius_m = 0.0;
  const PlanResult paper = BasePlanner(kModel, fixed).plan(map, Pose2(8.0, 15.0, 0.0), tree);
  EXPECT_EQ(paper.status, PlanStatus::NoApproachPose) << paper.message;
  EXPECT_EQ(paper.approach.removed_unreachable, paper.approach.num_candidates);
  // The same slab test with the own trunk's edge: reachable.
  fixed.approach.target_obstacle_radius_m = ApproachPoseConfig{}.target_obstacle_radius_m;
  const PlanResult own = BasePlanner(kModel, fixed).plan(map, Pose2(8.0, 15.0, 0.0), tree);
  EXPECT_TRUE(own.success()) << own.message;
}

// The mission's re-approach after a scan blocked where the base stood: the plan from there
// goes to a pose farther than the exclusion radius from that stand.
TEST(HarvestPlanner, AReapproachLeavesOutTheCandidatesByTheBlockedStand) {
  const mapping::GridMap map = trunkMap({{25, 15, 0.25}, {30, 21, 0.25}, {28, 9, 0.3}});
  const HarvestPlanner planner(kModel, map, quickConfig());
  const Pose2 start(6.0, 15.0, 0.0);
  const Eigen::Vector2d tree(25.0, 15.0);
  const PlanResult first = planner.plan(start, tree);
  ASSERT_TRUE(first.success()) << first.message;
  EXPECT_EQ(first.approach.removed_excluded, 0u);
  // Stopped 0.1 m beside the first pose and refused to scan there.
  const Eigen::Vector2d stand = first.approach_pose.translation() + Eigen::Vector2d(0.0, 0.1);
  const Pose2 stopped(stand.x(), stand.y(), first.approach_pose.yaw_rad);
  const PlanResult again = planner.plan(stopped, tree, first.candidates_yaw_rad, {stand}, 0.25);
  ASSERT_TRUE(again.success()) << again.message;
  EXPECT_GT((again.approach_pose.translation() - stand).norm(), 0.25);
  EXPECT_GT(again.approach.removed_excluded, 0u);
  // No exclusions: the plan of the planner itself.
  const PlanResult same = planner.plan(start, tree, std::nullopt, {}, 0.25);
  ASSERT_TRUE(same.success());
  EXPECT_NEAR((same.approach_pose.translation() - first.approach_pose.translation()).norm(), 0.0, 1e-9);
  // Every candidate excluded: no approach pose, and the message says why.
  const PlanResult none = planner.plan(stopped, tree, first.candidates_yaw_rad, {tree}, 10.0);
  EXPECT_EQ(none.status, PlanStatus::NoApproachPose);
  EXPECT_NE(none.message.find("at excluded positions"), std::string::npos) << none.message;
  try {
    planner.plan(stopped, tree, std::nullopt, {stand}, -1.0);
    FAIL() << "a negative radius must be refused";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("radius"), std::string::npos) << e.what();
  }
  try {
    planner.plan(stopped, tree, std::nullopt, {Eigen::Vector2d(std::nan(""), 1.0)}, 0.25);
    FAIL() << "a non-finite position must be refused";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("positions"), std::string::npos) << e.what();
  }
}

TEST(ApproachPoses, AnotherTrunkInTheSlabStillBlocksIt) {
  // A neighbour 1.6 m from the target on the side of the lane: the slabs through it stay
  // blocked, the own trunk's edge stops at the cap.
  const Eigen::Vector2d tree(22.0, 18.5);
  const mapping::GridMap map = trunkMap({{tree.x(), tree.y(), 0.4}, {tree.x(), tree.y() - 1.6, 0.3}});
  const HarvestPlanner planner(kModel, map, quickConfig());
  const ApproachPoseGenerator& gen = planner.basePlanner().approachPoseGenerator();
  const double clearance = gen.targetClearance(planner.driveChecker(), tree);
  EXPECT_LE(clearance, gen.config().target_obstacle_radius_m + 1e-6);
  mapping::GridMap layers = map;
  addPlanningLayers(layers);
  const FootprintChecker arm(layers, HarvestPlannerConfig::defaultReachOccupancy());
  // A pose straight below the neighbour, facing the target through it: blocked.
  const Pose2 through(tree.x(), tree.y() - 5.0, M_PI_2);
  EXPECT_FALSE(gen.isReachable(planner.driveChecker(), through, tree));
  EXPECT_FALSE(arm.isFree(gen.armSlab(through, tree, clearance)));
  // From the lane's side away from the neighbour: free.
  const Pose2 beside(tree.x() - 4.8, tree.y(), 0.0);
  EXPECT_TRUE(gen.isReachable(planner.driveChecker(), beside, tree));
}

TEST(StartPose, FreeBlockedBoxedInAndOffTheMap) {
  std::vector<plantest::Circle> ring;
  for (int k = 0; k < 48; ++k) {  // a closed ring of trunks around (30, 8), 4.3 m out
    const double a = 2.0 * M_PI * k / 48.0;
    ring.push_back({30.0 + 4.3 * std::cos(a), 8.0 + 4.3 * std::sin(a), 0.3});
  }
  ring.push_back({10.0, 15.0, 0.3});
  const mapping::GridMap map = trunkMap(ring);
  const HarvestPlanner planner(kModel, map, quickConfig());
  const StartPoseCheck open = checkStartPose(planner, Pose2(18.0, 15.0, 0.0));
  EXPECT_TRUE(open.ok) << open.detail;
  const StartPoseCheck on_trunk = checkStartPose(planner, Pose2(10.0, 15.0, 0.0));
  EXPECT_FALSE(on_trunk.ok);
  EXPECT_EQ(on_trunk.reason, "in_collision");
  EXPECT_GT(on_trunk.obstacle_cells, 0);
  EXPECT_NE(on_trunk.detail.find("drive_occupancy"), std::string::npos) << on_trunk.detail;
  const StartPoseCheck boxed = checkStartPose(planner, Pose2(30.0, 8.0, 0.0));
  EXPECT_FALSE(boxed.ok);
  EXPECT_EQ(boxed.reason, "boxed_in") << boxed.detail;
  const StartPoseCheck off = checkStartPose(planner, Pose2(1.0, 15.0, 0.0));
  EXPECT_EQ(off.reason, "off_map");
  EXPECT_NE(off.detail.find("(x 0 .. 40, y 0 .. 30)"), std::string::npos) << off.detail;
  EXPECT_EQ(checkStartPose(planner, Pose2(std::nan(""), 15.0, 0.0)).reason, "not_finite");
  // The search moves a start off the trunk to the nearest valid pose.
  const StartPoseSearch moved = findStartPose(planner, Pose2(10.0, 15.0, 0.0));
  ASSERT_TRUE(moved.found) << moved.check.detail;
  EXPECT_TRUE(moved.check.ok);
  EXPECT_GT(moved.distance_m, 0.0);
  EXPECT_LT(moved.distance_m, 4.0);
  EXPECT_TRUE(checkStartPose(planner, moved.pose).ok);
  // Nothing valid within a small radius of the boxed-in spot: not found, with the reason.
  StartPoseConfig near;
  near.search_radius_m = 1.0;
  const StartPoseSearch none = findStartPose(planner, Pose2(30.0, 8.0, 0.0), near);
  EXPECT_FALSE(none.found);
  EXPECT_EQ(none.check.reason, "boxed_in");
  EXPECT_NE(none.check.detail.find("no valid start within 1 m of"), std::string::npos) << none.check.detail;
  StartPoseConfig bad;
  bad.path_out_distance_m = -1.0;
  EXPECT_THROW(checkStartPose(planner, Pose2(18.0, 15.0, 0.0), bad), InvalidArgument);
  bad = StartPoseConfig{};
  bad.min_path_out_distance_m = 6.0;  // beyond path_out_distance_m
  EXPECT_THROW(checkStartPose(planner, Pose2(18.0, 15.0, 0.0), bad), InvalidArgument);
}

TEST(StartPose, AClearingInADenseStandIsAStartThoughNoPose5mOutIsFree) {
  // Trunks every 1.8 m (0.3 trees/m^2) around a 10 x 10 m clearing centred at (20, 15),
  // as the paper's unstructured stand leaves one, and a 4 x 4 m one at (8, 8).
  std::vector<plantest::Circle> trunks;
  for (double x = 0.9; x < 40.0; x += 1.8)
    for (double y = 0.9; y < 30.0; y += 1.8) {
      const bool clearing = std::abs(x - 20.0) < 5.0 && std::abs(y - 15.0) < 5.0;
      const bool small = std::abs(x - 8.0) < 2.0 && std::abs(y - 8.0) < 2.0;
      if (!clearing && !small) trunks.push_back({x, y, 0.2});
    }
  const mapping::GridMap map = trunkMap(trunks);
  const HarvestPlanner planner(kModel, map, quickConfig());
  const StartPoseCheck centre = checkStartPose(planner, Pose2(20.0, 15.0, 0.0));
  EXPECT_TRUE(centre.ok) << centre.detail;
  // With the 5 m ring only, the same clearing is no start.
  StartPoseConfig ring5;
  ring5.min_path_out_distance_m = ring5.path_out_distance_m;
  const StartPoseCheck strict = checkStartPose(planner, Pose2(20.0, 15.0, 0.0), ring5);
  EXPECT_FALSE(strict.ok);
  EXPECT_EQ(strict.reason, "boxed_in") << strict.detail;
  // A clearing the machine only fits into is still boxed in.
  const StartPoseCheck small = checkStartPose(planner, Pose2(8.1, 8.1, 0.0));
  EXPECT_FALSE(small.ok);
  EXPECT_EQ(small.reason, "boxed_in") << small.detail;
}

TEST(StartPose, AStartTheMachineLeavesOnlyFromTheExactPoseIsNoStart) {
  // Two rows of trunks along y = 15 with a corridor between them; the start is moved
  // sideways until its footprint has 2 cm to the trunks of one row: free, and a path out
  // along the corridor, from the exact pose only. Placed 5 cm off (or turned 1 deg), the
  // machine stands on the trunks' margin.
  std::vector<plantest::Circle> trunks;
  for (double x = 10.0; x <= 26.0; x += 0.8) {
    trunks.push_back({x, 15.0 + 2.4, 0.2});
    trunks.push_back({x, 15.0 - 2.4, 0.2});
  }
  const mapping::GridMap map = trunkMap(trunks);
  const HarvestPlanner planner(kModel, map, quickConfig());
  double y = 15.0;
  while (planner.basePlanner().isPoseFree(planner.driveChecker(), Pose2(18.0, y + 0.01, 0.0))) y += 0.01;
  ASSERT_GT(y, 15.05) << "the corridor must be wider than the machine";
  const Pose2 tight(18.0, y - 0.02, 0.0);
  StartPoseConfig exact;
  exact.placement_tolerance_m = 0.0;
  exact.placement_tolerance_rad = 0.0;
  const StartPoseCheck only_exact = checkStartPose(planner, tight, exact);
  EXPECT_TRUE(only_exact.ok) << only_exact.detail;
  EXPECT_TRUE(placementPoses(tight, exact).empty());
  const StartPoseCheck placed = checkStartPose(planner, tight);
  EXPECT_FALSE(placed.ok);
  EXPECT_EQ(placed.reason, "in_collision") << placed.detail;
  EXPECT_NE(placed.detail.find("placement_tolerance_m"), std::string::npos) << placed.detail;
  // The corridor's middle keeps the tolerance: a start.
  const StartPoseCheck middle = checkStartPose(planner, Pose2(18.0, 15.0, 0.0));
  EXPECT_TRUE(middle.ok) << middle.detail;
  // The placement poses: 8 directions at the distance, then the two yaws.
  const StartPoseConfig c;
  const std::vector<Pose2> around = placementPoses(Pose2(1.0, 2.0, 0.5), c);
  ASSERT_EQ(around.size(), 10u);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_NEAR(std::hypot(around[i].x - 1.0, around[i].y - 2.0), c.placement_tolerance_m, 1e-12);
    EXPECT_DOUBLE_EQ(around[i].yaw_rad, 0.5);
  }
  EXPECT_NEAR(around[8].yaw_rad, 0.5 + c.placement_tolerance_rad, 1e-12);
  EXPECT_NEAR(around[9].yaw_rad, 0.5 - c.placement_tolerance_rad, 1e-12);
  StartPoseConfig bad;
  bad.placement_tolerance_m = -0.1;
  EXPECT_THROW(checkStartPose(planner, tight, bad), InvalidArgument);
}

// A model and kinematics built in code are held to the machine file's rule: the planner's
// footprint holds the kinematics' retracted arm (as the loaders check it), and the swing check
// swings that arm, not another; each refusal names the input and both values.
TEST(HarvestPlanner, AModelOrSwingArmThatDoesNotHoldTheKinematicsRetractedArmIsRefused) {
  const mapping::GridMap map = trunkMap({{20.0, 15.0, 0.2}});
  const auto has = [](const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; };
  EXPECT_NO_THROW(HarvestPlanner(kModel, map, quickConfig()));
  // A transport pose (boom 0.6, dipper -2.0) puts the open jaws 4.4 m ahead, past the 3.1 m footprint.
  machine::HeapKinematicsConfig transport;
  transport.retract_boom_rad = 0.6;
  transport.retract_dipper_rad = -2.0;
  HarvestPlannerConfig swings_of_it = quickConfig();
  swings_of_it.approach_swings.arm_boom_rad = 0.6;
  swings_of_it.approach_swings.arm_dipper_rad = -2.0;
  try {
    HarvestPlanner planner(kModel, map, swings_of_it, machine::HeapKinematics(transport));
    FAIL() << "a retracted arm past the path footprint accepted";
  } catch (const InvalidArgument& e) {
    const std::string why = e.what();
    EXPECT_TRUE(has(why, "HarvestPlanner: MachineModel.path_footprint_xy")) << why;
    EXPECT_TRUE(has(why, "retract_boom_rad 0.600, retract_dipper_rad -2.000")) << why;
  }
  // A shorter footprint refuses HEAP's own retracted arm (2.90 m ahead with the open jaws).
  machine::MachineModel short_model = kModel;
  short_model.path_footprint_xy = {2.8, 1.2, -3.1, 1.2, -3.1, -1.2, 2.8, -1.2};
  EXPECT_THROW(HarvestPlanner(short_model, map, quickConfig()), InvalidArgument);
  // The swing check's arm differing from the kinematics' retracted arm.
  HarvestPlannerConfig other_arm = quickConfig();
  other_arm.approach_swings.arm_boom_rad = 1.1;
  try {
    HarvestPlanner planner(kModel, map, other_arm);
    FAIL() << "a swing check arm other than the retracted arm accepted";
  } catch (const InvalidArgument& e) {
    const std::string why = e.what();
    EXPECT_TRUE(has(why, "HarvestPlannerConfig.approach_swings")) << why;
    EXPECT_TRUE(has(why, "arm_boom_rad 1.1000")) << why;
    EXPECT_TRUE(has(why, "kinematics.retract_boom_rad 1.1500")) << why;
  }
}

namespace {
// A trunk 1.83 m left of a straight drive along y = 15 (0.40 m outside the 1.2 m half-width
// path footprint: the path of the uniform stand, 0.05 trees/m^2, seed 3, that the simulated
// machine's cabin struck), and the ground `ditch_m` lower under the left wheels' track for
// x 16-24 (ramped over 2 m): the chassis, legs held, rolls towards the trunk there.
constexpr double kTrunkX = 20.0, kTrunkY = 16.83, kTrunkR = 0.234;
double ditchHeight(double x, double y, double ditch_m) {
  const double across = std::clamp((y - 15.5) / 0.4, 0.0, 1.0);
  const double along = std::clamp(std::min(x - 14.0, 26.0 - x) / 2.0, 0.0, 1.0);
  return -ditch_m * across * along;
}
mapping::GridMap ditchMap(double ditch_m) {
  mapping::GridMap map = trunkMap({{kTrunkX, kTrunkY, kTrunkR}});
  mapping::Layer& z = map.get("elevation");
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      z(iy, ix) = static_cast<float>(ditchHeight(p.x(), p.y(), ditch_m));
    }
  return map;
}
// The least horizontal distance (m) of the cabin box's top edges, the chassis rolled as the
// ground under its left and right wheels gives (both left wheels in the ditch's flat bottom,
// the four contacts in one plane), to the trunk's surface: computed here from the machine's
// geometry alone.
double cabinTopToTrunk(const Pose2& pose, double ditch_m) {
  const machine::HeapKinematics kin;
  const auto& k = kin.config();
  const auto contacts = kin.neutralContactsXy();
  double left = 0.0, right = 0.0, track = 0.0;
  for (const Eigen::Vector2d& c : contacts) {
    const Eigen::Vector2d w = pose.transform(c);
    (c.y() > 0.0 ? left : right) += 0.5 * ditchHeight(w.x(), w.y(), ditch_m);
    track = std::max(track, 2.0 * std::abs(c.y()));
  }
  const double roll = std::atan2(left - right, track);  // + : the left side up
  const double top = k.cabin_body_bottom_z_m + k.cabin_body_height_m;
  double least = std::numeric_limits<double>::infinity();
  for (double side : {-1.0, 1.0}) {
    // The top edge's lateral offset in the heading frame (x along it is not moved by a roll).
    const double y = side * 0.5 * k.cabin_body_width_m * std::cos(roll) - top * std::sin(roll);
    const Eigen::Vector2d a = pose.transform(Eigen::Vector2d(k.cabin_body_x_m - 0.5 * k.cabin_body_length_m, y));
    const Eigen::Vector2d b = pose.transform(Eigen::Vector2d(k.cabin_body_x_m + 0.5 * k.cabin_body_length_m, y));
    const Eigen::Vector2d q(kTrunkX, kTrunkY);
    const double t = std::clamp((q - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    least = std::min(least, (a + t * (b - a) - q).norm() - kTrunkR);
  }
  return least;
}
}  // namespace

TEST(HarvestPlanner, ThePathKeepsTheTiltedCabinClearOfATrunkBesideIt) {
  const Pose2 start(6.0, 15.0, 0.0), goal(34.0, 15.0, 0.0);
  // Level ground: the straight drive, the trunk 0.40 m outside the footprint.
  {
    HarvestPlanner level(kModel, ditchMap(0.0), bodyConfig());
    ASSERT_NE(level.bodyCheck(), nullptr);
    const PlanResult r = level.basePlanner().planToPoses(level.driveChecker(), start, {goal});
    ASSERT_TRUE(r.success()) << r.message;
    for (const Pose2& p : r.densePath()) EXPECT_NEAR(p.y, 15.0, 1e-6);
    EXPECT_TRUE(level.bodyCheck()->isFree(Pose2(kTrunkX, 15.0, 0.0)));
  }
  // The ditch rolls the chassis 14.7 deg towards the trunk: on the straight drive the cabin's
  // top edge would overlap it (the footprint alone passes it).
  constexpr double kDitch = 0.5;
  EXPECT_LT(cabinTopToTrunk(Pose2(kTrunkX + 0.5, 15.0, 0.0), kDitch), 0.0);
  HarvestPlanner planner(kModel, ditchMap(kDitch), bodyConfig());
  ASSERT_NE(planner.bodyCheck(), nullptr);
  EXPECT_FALSE(planner.bodyCheck()->isFree(Pose2(kTrunkX + 0.5, 15.0, 0.0)));
  const PlanResult r = planner.basePlanner().planToPoses(planner.driveChecker(), start, {goal});
  ASSERT_TRUE(r.success()) << r.message;
  for (const Pose2& p : r.densePath()) EXPECT_TRUE(planner.bodyCheck()->isFree(p)) << p.x << " " << p.y;
  // The search found the straight drive on the footprint; the body refused it and the
  // stretch past the trunk was mended, not the whole search run again.
  EXPECT_EQ(r.body_repairs, 1);
  EXPECT_EQ(r.body_searches, 0);
  double least = std::numeric_limits<double>::infinity();
  for (const Pose2& p : r.densePath())
    if (p.x > 18.5 && p.x < 21.5) least = std::min(least, cabinTopToTrunk(p, kDitch));
  // The path keeps the body's clearance (0.3 m) from the trunk, less what the interpolation
  // between the checked poses and the three-wheel rest the test does not model may differ.
  EXPECT_GT(least, 0.2);
  // Without the body check the planner drives straight past it.
  HarvestPlannerConfig off = bodyConfig();
  off.drive_body.check = false;
  HarvestPlanner blind(kModel, ditchMap(kDitch), off);
  EXPECT_EQ(blind.bodyCheck(), nullptr);
  const PlanResult b = blind.basePlanner().planToPoses(blind.driveChecker(), start, {goal});
  ASSERT_TRUE(b.success()) << b.message;
  for (const Pose2& p : b.densePath()) EXPECT_NEAR(p.y, 15.0, 1e-6);
}

TEST(HarvestPlanner, APathThatCannotBeMendedIsSearchedAgainWithTheBody) {
  // No expansion left for the mending: the whole search runs again with the body in every
  // test, and its path keeps the tilted cabin as clear of the trunk as the mended one.
  constexpr double kDitch = 0.5;
  HarvestPlannerConfig c = bodyConfig();
  c.planner.body_repair_expansions = 1;
  HarvestPlanner planner(kModel, ditchMap(kDitch), c);
  const PlanResult r = planner.basePlanner().planToPoses(planner.driveChecker(), Pose2(6.0, 15.0, 0.0), {Pose2(34.0, 15.0, 0.0)});
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_GE(r.body_searches, 1);
  EXPECT_EQ(r.body_repairs, 0);
  double least = std::numeric_limits<double>::infinity();
  for (const Pose2& p : r.densePath()) {
    EXPECT_TRUE(planner.bodyCheck()->isFree(p)) << p.x << " " << p.y;
    if (p.x > 18.5 && p.x < 21.5) least = std::min(least, cabinTopToTrunk(p, kDitch));
  }
  EXPECT_GT(least, 0.2);
  c.planner.body_repair_expansions = 0;
  EXPECT_THROW(c.validate(), InvalidArgument);
}

TEST(HarvestPlanner, ADriveStartingNearerToATrunkThanTheBodyClearanceMayLeaveIt) {
  // The machine stands in the ditch beside the trunk (the body 0.3 m clearance broken there,
  // as after a drive whose follower strayed): the plan starts and moves away, never nearer.
  HarvestPlanner planner(kModel, ditchMap(0.5), bodyConfig());
  const Pose2 start(kTrunkX + 0.5, 15.0, 0.0), goal(34.0, 15.0, 0.0);
  const auto near = planner.bodyCheck()->near(start);
  ASSERT_EQ(near.size(), 1u);
  const double at_start = near.front().second;
  const PlanResult r = planner.basePlanner().planToPoses(planner.driveChecker(), start, {goal});
  ASSERT_TRUE(r.success()) << r.message;
  for (const Pose2& p : r.densePath()) {
    const auto n = planner.bodyCheck()->near(p);
    for (const auto& [i, d] : n) EXPECT_GE(d, at_start - 1e-3) << p.x << " " << p.y;
  }
}

TEST(HarvestPlanner, DriveBodyConfigIsValidated) {
  HarvestPlannerConfig c = quickConfig();
  c.drive_body.clearance_m = -0.1;
  try {
    c.validate();
    FAIL() << "a negative clearance was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("DriveBodyConfig.clearance_m"), std::string::npos) << e.what();
  }
}
