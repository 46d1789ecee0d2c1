// The mission's swings tested at the approach poses (ApproachSwingCheck): the scan stations'
// swings and the grab's turn on the arm's swept volume at the base's 3-D pose from the map's
// ground, so that no pose is chosen from which the mission refuses to scan.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/planning/approach_pose_generator.hpp"
#include "sylva/planning/approach_swings.hpp"
#include "sylva/planning/drive_body_check.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"
#include "sylva/planning/harvest_planner.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::circleMap;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();
const machine::HeapKinematics kKin;
// The grab check's planar turn with a retracted arm 2.4 m long, short of the gripper's open
// jaws (2.90 m, the machine's arm_retracted_reach_m): the swing check is tested on what such
// an estimate passes.
const machine::MachineModel kShortArmModel = [] {
  machine::MachineModel m = machine::MachineModel::heapDefault();
  m.arm_retracted_reach_m = 2.4;
  return m;
}();

// The stand of the simulated alley at 0.3 trees/m^2, seed 3 (sylva::sim::ForestWorld, its
// ground truth): the trees within 7.5 m of the approach pose the mission drove to for its
// second tree (x, y, radius, ground height). The mission stopped there and refused to scan:
// the gripper met the trunk at (16.97, 23.25), 2.9 m from the slewing axis, on the swing to
// every station either way round.
struct TreeRow {
  double x, y, r, z;
};
const std::vector<TreeRow> kStand = {
    {17.238, 26.577, 0.244, -0.225}, {19.434, 23.580, 0.227, -0.036}, {15.887, 15.595, 0.152, -0.208},
    {22.156, 16.699, 0.220, 0.188},  {18.020, 23.088, 0.109, -0.001}, {14.406, 14.055, 0.143, -0.356},
    {11.771, 15.065, 0.227, -0.482}, {17.182, 14.119, 0.136, -0.119}, {22.145, 22.445, 0.143, 0.195},
    {12.459, 25.690, 0.234, -0.479}, {19.978, 24.860, 0.124, -0.040}, {18.637, 14.737, 0.104, 0.036},
    {13.847, 14.351, 0.143, -0.365}, {20.042, 24.161, 0.148, -0.009}, {20.702, 14.541, 0.225, 0.193},
    {18.623, 23.369, 0.110, -0.021}, {19.076, 24.784, 0.174, -0.098}, {15.119, 17.677, 0.190, -0.256},
    {20.736, 23.033, 0.105, 0.044},  {10.280, 16.624, 0.135, -0.641}, {14.083, 24.246, 0.154, -0.295},
    {11.972, 22.596, 0.188, -0.552}, {19.601, 17.478, 0.164, 0.039},  {10.626, 23.510, 0.230, -0.690},
    {10.953, 17.303, 0.196, -0.674}, {12.374, 23.662, 0.166, -0.665}, {20.551, 15.820, 0.127, 0.147},
    {12.878, 24.774, 0.168, -0.455}, {20.677, 17.137, 0.164, 0.116},  {12.608, 26.862, 0.115, -0.427},
    {13.095, 15.352, 0.174, -0.433}, {11.036, 16.222, 0.128, -0.581}, {16.071, 13.175, 0.103, -0.247},
    {16.967, 23.245, 0.231, -0.051}, {10.460, 15.837, 0.246, -0.598}, {17.764, 16.584, 0.146, -0.323},
    {19.316, 26.232, 0.119, -0.095}, {11.418, 23.593, 0.201, -0.600}, {14.656, 26.815, 0.153, -0.277}};
const Eigen::Vector2d kTarget(12.374, 23.662);
// The pose the mission planned and drove to (Algorithm 1's candidate 5.0 m from the tree at
// -40 deg, heading along the alley as the machine started).
const Pose2 kDriven(kTarget.x() + 5.0 * std::cos(-40.0 * M_PI / 180.0),
                    kTarget.y() + 5.0 * std::sin(-40.0 * M_PI / 180.0), -9.098402587337508e-05);

std::vector<Trunk> standTrunks() {
  std::vector<Trunk> t;
  for (const TreeRow& r : kStand) t.push_back({{r.x, r.y}, r.r, 15.0, r.z});
  return t;
}

/// A 30 x 30 m map of the stand: trunks in the occupancy, the ground rising 0.06 m per m
/// along x as the stand's terrain does there.
mapping::GridMap standMap() {
  std::vector<plantest::Circle> circles;
  for (const TreeRow& r : kStand) circles.push_back({r.x, r.y, r.r});
  mapping::GridMap map = circleMap(30, 30, 0.1, circles);
  mapping::Layer& z = map.add("elevation", 0.0f);
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      z(iy, ix) = static_cast<float>(-0.026 + 0.058 * (p.x() - 16.2) - 0.0045 * (p.y() - 20.45));
    }
  return map;
}

/// The mission's scan from `pose` (ScanTreeTask: the cabin forward, the arm retracted, the
/// stations about the tree's bearing, swing_clearance_m) at the base's pose on `map`.
ScanSwings missionScan(const GrabManoeuvreChecker& grab, const mapping::GridMap& map, const Pose2& pose,
                       const Eigen::Vector2d& tree, const machine::HeapKinematics& kin = kKin) {
  const ApproachSwingConfig c;
  const Eigen::Vector2d rel = pose.inverse().transform(tree);
  std::vector<double> stations;
  for (double o : c.station_offsets_rad) stations.push_back(std::atan2(rel.y(), rel.x()) + o);
  return scanStationSwings(&grab, kin, groundPose(kin, map, "elevation", pose), c.arm(), 0.0, stations, tree,
                           c.clearance_m);
}

// The swing check's arm without its open jaws (a jaw span inside the gripper's 0.25 m
// capsule): the stand's poses whose stops are at risk were found on that shape; the test of
// the stops keeps it (the jaws widen the arm, and on this stand leave no planned pose whose
// stops differ from it).
const machine::HeapKinematics kKinJawsInside = [] {
  machine::HeapKinematicsConfig k;
  k.gripper_jaw_span_m = 0.5;
  return machine::HeapKinematics(k);
}();

bool contains(const std::vector<Pose2>& poses, const Pose2& p) {
  for (const Pose2& q : poses)
    if (std::hypot(q.x - p.x, q.y - p.y) < 1e-6 && std::abs(wrapAngle(q.yaw_rad - p.yaw_rad)) < 1e-6) return true;
  return false;
}
}  // namespace

TEST(ApproachSwings, TheAlleyPoseTheMissionRefusedToScanFromIsRefused) {
  const mapping::GridMap map = standMap();
  const auto grab = std::make_shared<const GrabManoeuvreChecker>(kShortArmModel, standTrunks());
  // A planar estimate with a 2.4 m arm passes the pose: the cabin turn to the tree with the
  // retracted arm as a box clears the neighbour; with the machine's measured 2.9 m it does not.
  EXPECT_TRUE(grab->isFree(kDriven, kTarget));
  EXPECT_FALSE(GrabManoeuvreChecker(kModel, standTrunks()).isFree(kDriven, kTarget));
  // The mission's scan there reaches no station, either way round.
  EXPECT_TRUE(missionScan(*grab, map, kDriven, kTarget).yaws.empty());
  const ApproachSwingCheck check(grab, kKin, map);
  const ApproachSwingVerdict v = check.check(kDriven, kTarget);
  EXPECT_FALSE(v.free);
  EXPECT_EQ(v.swing, "scan");
  EXPECT_EQ(v.stations_reached, 0);
  EXPECT_NEAR(v.block.trunk.position.x(), 16.967, 1e-9);
  EXPECT_NE(v.describe().find("scan"), std::string::npos);
}

TEST(ApproachSwings, AnApproachPoseIsOneTheMissionScansFrom) {
  const mapping::GridMap map = standMap();
  const auto grab = std::make_shared<const GrabManoeuvreChecker>(kShortArmModel, standTrunks());
  const FootprintChecker drive(map);
  ApproachPoseGenerator gen(kModel, HarvestPlannerConfig::defaultPlanner().approach);
  gen.setGrabChecker(grab);
  const Pose2 start(4.0, 20.0, kDriven.yaw_rad);
  // With the (short) planar estimate alone the driven pose is a candidate the planner may choose.
  EXPECT_TRUE(contains(gen.generate(drive, kTarget, start).poses, kDriven));
  gen.setSwingCheck(std::make_shared<const ApproachSwingCheck>(grab, kKin, map));
  const ApproachPoseResult r = gen.generate(drive, kTarget, start);
  EXPECT_FALSE(contains(r.poses, kDriven));
  EXPECT_GT(r.removed_by_swing_check, 0u);
  EXPECT_EQ(r.num_candidates, r.poses.size() + r.removed_unreachable + r.removed_in_collision +
                                  r.removed_by_heuristics + r.removed_by_grab_check + r.removed_by_swing_check);
  // Every pose kept: the mission's scan reaches all its stations and the grab's turn is free.
  const ApproachSwingConfig c;
  for (const Pose2& p : r.poses) {
    const ScanSwings s = missionScan(*grab, map, p, kTarget);
    ASSERT_EQ(s.yaws.size(), c.station_offsets_rad.size()) << p.x << " " << p.y << " " << p.yaw_rad;
    const Eigen::Vector2d rel = p.inverse().transform(kTarget);
    const double turn = wrapAngle(std::atan2(rel.y(), rel.x()) - s.yaws.back());
    EXPECT_TRUE(grab->checkSwing(kKin, groundPose(kKin, map, "elevation", p), c.arm(), s.yaws.back(), turn, kTarget,
                                 c.clearance_m)
                    .free);
  }
  // Those set aside for a planner that reaches none of them: the mission scans from part of
  // its stations there.
  for (const Pose2& p : r.part_scan_poses) {
    const std::size_t n = missionScan(*grab, map, p, kTarget).yaws.size();
    EXPECT_GT(n, 0u);
    EXPECT_LT(n, c.station_offsets_rad.size());
  }
}

// Uniform stand 0.1, seed 1: the base stopped 0.10 m off a pose whose swings were free at
// the plan, and from there every scan station's swing met a trunk. The test holds where the
// base may stop: a pose some stop within the follower's goal tolerance of which the mission
// would not scan (the whole sweep) from is not a full-sweep candidate.
TEST(ApproachSwings, APoseIsTestedWhereTheBaseMayStop) {
  const mapping::GridMap map = standMap();
  const auto grab = std::make_shared<const GrabManoeuvreChecker>(kShortArmModel, standTrunks());
  const FootprintChecker drive(map);
  const Pose2 start(4.0, 20.0, kDriven.yaw_rad);
  ApproachSwingConfig at_plan;
  at_plan.stop_position_tolerance_m = 0.0;
  const ApproachSwingConfig with_stops;  // the follower's default goal tolerance
  ASSERT_GT(with_stops.stop_position_tolerance_m, 0.0);
  const auto checkAtPlan = std::make_shared<const ApproachSwingCheck>(grab, kKinJawsInside, map, at_plan);
  const auto checkStops = std::make_shared<const ApproachSwingCheck>(grab, kKinJawsInside, map, with_stops);
  ApproachPoseGenerator gen(kModel, HarvestPlannerConfig::defaultPlanner().approach);
  gen.setGrabChecker(grab);
  gen.setSwingCheck(checkAtPlan);
  const ApproachPoseResult planned = gen.generate(drive, kTarget, start);
  gen.setSwingCheck(checkStops);
  const ApproachPoseResult stops = gen.generate(drive, kTarget, start);
  ASSERT_FALSE(stops.poses.empty());
  EXPECT_EQ(stops.num_candidates, stops.poses.size() + stops.removed_unreachable + stops.removed_in_collision +
                                      stops.removed_by_heuristics + stops.removed_by_grab_check +
                                      stops.removed_by_swing_check);
  // The stops: the planned pose, then 8 on the tolerance's edge at its heading.
  const std::vector<Pose2> ring = checkStops->stopPoses(kDriven);
  ASSERT_EQ(ring.size(), 9u);
  EXPECT_EQ(checkAtPlan->stopPoses(kDriven).size(), 1u);
  for (std::size_t i = 1; i < ring.size(); ++i) {
    EXPECT_NEAR((ring[i].translation() - kDriven.translation()).norm(), 0.25, 1e-12);
    EXPECT_EQ(ring[i].yaw_rad, kDriven.yaw_rad);
  }
  // Every full-sweep pose kept: the mission scans all its stations, and turns to the tree,
  // from every stop tested.
  const ApproachSwingConfig c;
  auto wholeSweepAt = [&](const Pose2& q) {
    const ScanSwings sw = missionScan(*grab, map, q, kTarget, kKinJawsInside);
    if (sw.yaws.size() != c.station_offsets_rad.size()) return false;
    const Eigen::Vector2d rel = q.inverse().transform(kTarget);
    const double turn = wrapAngle(std::atan2(rel.y(), rel.x()) - sw.yaws.back());
    return grab->checkSwing(kKinJawsInside, groundPose(kKinJawsInside, map, "elevation", q), c.arm(), sw.yaws.back(), turn, kTarget,
                            c.clearance_m)
        .free;
  };
  for (const Pose2& p : stops.poses)
    for (const Pose2& q : checkStops->stopPoses(p)) EXPECT_TRUE(wholeSweepAt(q)) << p.x << " " << p.y << " " << p.yaw_rad;
  // The planned pose alone kept poses some stop of which the mission would not sweep from
  // whole: the stand has them, and with the stops tested none is a full-sweep pose.
  int at_risk = 0;
  for (const Pose2& p : planned.poses) {
    ASSERT_TRUE(wholeSweepAt(p));
    const std::vector<Pose2> edge = checkStops->stopPoses(p);
    if (std::all_of(edge.begin(), edge.end(), wholeSweepAt)) {
      EXPECT_TRUE(contains(stops.poses, p)) << p.x << " " << p.y << " " << p.yaw_rad;
      continue;
    }
    ++at_risk;
    EXPECT_FALSE(contains(stops.poses, p)) << p.x << " " << p.y << " " << p.yaw_rad;
    const ApproachSwingVerdict v = checkStops->check(p, kTarget);
    EXPECT_FALSE(v.free && v.full_scan);
    EXPECT_NEAR(v.stop_offset_m.norm(), 0.25, 1e-12);
    if (!v.free) {
      EXPECT_NE(v.describe().find("m off the planned pose"), std::string::npos) << v.describe();
    }
    EXPECT_TRUE(checkAtPlan->check(p, kTarget).free);
  }
  EXPECT_GT(at_risk, 0);
  EXPECT_LT(stops.poses.size(), planned.poses.size());
}

TEST(ApproachSwings, ExcludedPositionsAreNoCandidates) {
  const mapping::GridMap map = standMap();
  const auto grab = std::make_shared<const GrabManoeuvreChecker>(kModel, standTrunks());
  const FootprintChecker drive(map);
  const Pose2 start(4.0, 20.0, kDriven.yaw_rad);
  ApproachPoseGenerator gen(kModel, HarvestPlannerConfig::defaultPlanner().approach);
  gen.setGrabChecker(grab);
  gen.setSwingCheck(std::make_shared<const ApproachSwingCheck>(grab, kKin, map));
  const ApproachPoseResult all = gen.generate(drive, kTarget, start);
  ASSERT_FALSE(all.poses.empty());
  EXPECT_EQ(all.removed_excluded, 0u);
  // A stand beside the first pose kept: its candidates (every heading there) are left out.
  const Eigen::Vector2d stand = all.poses.front().translation() + Eigen::Vector2d(0.1, 0.0);
  gen.setExcludedPositions({stand}, 0.25);
  const ApproachPoseResult r = gen.generate(drive, kTarget, start);
  EXPECT_EQ(r.removed_excluded, static_cast<std::size_t>(8));  // the 8 headings at that position
  EXPECT_FALSE(contains(r.poses, all.poses.front()));
  for (const Pose2& p : r.poses) EXPECT_GT((p.translation() - stand).norm(), 0.25);
  for (const Pose2& p : all.poses)
    if ((p.translation() - stand).norm() > 0.25) EXPECT_TRUE(contains(r.poses, p));
  EXPECT_EQ(r.num_candidates, r.poses.size() + r.removed_unreachable + r.removed_in_collision + r.removed_excluded +
                                  r.removed_by_heuristics + r.removed_by_grab_check + r.removed_by_swing_check);
  EXPECT_THROW(gen.setExcludedPositions({stand}, -1.0), InvalidArgument);
  EXPECT_THROW(gen.setExcludedPositions({Eigen::Vector2d(std::nan(""), 0.0)}, 0.25), InvalidArgument);
  gen.setExcludedPositions({}, 0.25);
  EXPECT_EQ(gen.generate(drive, kTarget, start).poses.size(), all.poses.size());
}

TEST(ApproachSwings, GroundPoseLiesOnTheGroundPlane) {
  // Ground rising 0.1 per m along x and 0.3 per m along y, the base heading 30 deg.
  mapping::GridMap map(Eigen::Vector2d(0, 0), 0.1, 200, 200);
  mapping::Layer& z = map.add("elevation", 0.0f);
  auto ground = [](double x, double y) { return 1.0 + 0.1 * x + 0.3 * y; };
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      z(iy, ix) = static_cast<float>(ground(p.x(), p.y()));
    }
  const Pose2 pose(10.0, 10.0, 30.0 * M_PI / 180.0);
  const Pose3 base = groundPose(kKin, map, "elevation", pose);
  // The wheels' contacts (base frame, on the ground at z 0) land on the ground; the slewing
  // axis stands on it (cells quantize the ground by up to half a cell's rise).
  for (const Eigen::Vector2d& c : kKin.neutralContactsXy()) {
    const Eigen::Vector3d w = base.transform(Eigen::Vector3d(c.x(), c.y(), 0.0));
    EXPECT_NEAR(w.z(), ground(w.x(), w.y()), 0.03);
  }
  EXPECT_NEAR(base.translation.z(), ground(10.0, 10.0), 0.03);
  // Climbing nose up: a negative pitch (REP 103); the left side higher: a positive roll
  // (the cells' steps tilt the contacts' plane by up to 5 mrad).
  const Eigen::Vector3d rpy = base.rpy();
  const double ahead = 0.1 * std::cos(pose.yaw_rad) + 0.3 * std::sin(pose.yaw_rad);
  const double left = -0.1 * std::sin(pose.yaw_rad) + 0.3 * std::cos(pose.yaw_rad);
  EXPECT_NEAR(rpy.y(), -std::atan(ahead), 6e-3);
  EXPECT_NEAR(rpy.x(), std::atan(left * std::cos(rpy.y())), 6e-3);
  EXPECT_LT(rpy.y(), -0.2);
  EXPECT_GT(rpy.x(), 0.15);
  EXPECT_NEAR(rpy.z(), pose.yaw_rad, 1e-9);
  // Off the map (no ground under any wheel): level at 0.
  const Pose3 off = groundPose(kKin, map, "elevation", Pose2(-50.0, -50.0, 0.0));
  EXPECT_NEAR(off.rpy().head<2>().norm(), 0.0, 1e-12);
  EXPECT_EQ(off.translation.z(), 0.0);
  EXPECT_THROW(groundPose(kKin, map, "height", pose), InvalidArgument);
  EXPECT_THROW(groundPose(kKin, map, "elevation", Pose2(std::nan(""), 0.0, 0.0)), InvalidArgument);
}

TEST(ApproachSwings, RestingPosesRockOnThreeWheels) {
  // Level ground at 0 with a 0.45 m hollow under the left rear wheel only (the ground beside
  // the trunk the simulated machine's cabin struck, uniform 0.05 seed 3): the legs held, the
  // chassis rests on three wheels, the fourth's ground on or below their plane.
  const Pose2 pose(10.0, 10.0, 0.4);
  const auto contacts = kKin.neutralContactsXy();
  const Eigen::Vector2d hollow = pose.transform(contacts[static_cast<std::size_t>(machine::Leg::LeftRear)]);
  mapping::GridMap map(Eigen::Vector2d(0, 0), 0.1, 200, 200);
  mapping::Layer& z = map.add("elevation", 0.0f);
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix)
      if ((map.position(mapping::CellIndex(ix, iy)) - hollow).norm() < 0.4) z(iy, ix) = -0.45f;
  const std::vector<Pose3> rests = restingPoses(kKin, map, "elevation", pose);
  ASSERT_EQ(rests.size(), 2u);  // on the other three, or on the diagonal and the hollow wheel
  const double fitted_roll = std::abs(groundPose(kKin, map, "elevation", pose).rpy().x());
  double steepest = 0.0;
  for (const Pose3& r : rests) {
    // Three contacts on the ground, none below it (roll and pitch as groundPose makes them
    // move the contacts a few mm across the cells).
    int on = 0;
    for (const Eigen::Vector2d& c : contacts) {
      const Eigen::Vector3d w = r.transform(Eigen::Vector3d(c.x(), c.y(), 0.0));
      const double g = map.atPosition("elevation", w.head<2>());
      EXPECT_GE(w.z(), g - 0.02);
      on += std::abs(w.z() - g) < 0.02;
    }
    EXPECT_EQ(on, 3);
    steepest = std::max(steepest, std::abs(r.rpy().x()));
  }
  // Rocking on the hollow's diagonal tilts the chassis further than the least-squares plane.
  EXPECT_GT(steepest, fitted_roll + 0.03);
  // Level ground: every triangle the same plane.
  mapping::GridMap flat(Eigen::Vector2d(0, 0), 0.1, 200, 200);
  flat.add("elevation", 0.2f);
  for (const Pose3& r : restingPoses(kKin, flat, "elevation", pose)) {
    EXPECT_NEAR(r.rpy().head<2>().norm(), 0.0, 1e-9);
    EXPECT_NEAR(r.translation.z(), 0.2, 1e-6);
  }
  EXPECT_THROW(restingPoses(kKin, map, "height", pose), InvalidArgument);
}

TEST(ApproachSwings, StationsAndConfig) {
  const std::vector<double> o = scanStationOffsets(3, 0.5, 0.01);
  ASSERT_EQ(o.size(), 3u);
  EXPECT_DOUBLE_EQ(o[0], -0.5);
  EXPECT_DOUBLE_EQ(o[1], 0.01);
  EXPECT_DOUBLE_EQ(o[2], 0.52);
  EXPECT_EQ(scanStationOffsets(1, 0.5, 0.01), std::vector<double>{0.0});
  EXPECT_THROW(scanStationOffsets(0, 0.5, 0.0), InvalidArgument);
  EXPECT_THROW(scanStationOffsets(3, std::nan(""), 0.0), InvalidArgument);
  // Without a checker every station is reached from the first, the short way.
  const ScanSwings s = scanStationSwings(nullptr, kKin, Pose3(), ApproachSwingConfig{}.arm(), 0.0, {3.0, 3.5}, kTarget, 0.2);
  ASSERT_EQ(s.yaws.size(), 2u);
  EXPECT_DOUBLE_EQ(s.yaws[0], 3.0);
  EXPECT_DOUBLE_EQ(s.yaws[1], 3.5);
  ApproachSwingConfig bad;
  bad.station_offsets_rad.clear();
  EXPECT_THROW(bad.validate(), InvalidArgument);
  bad = ApproachSwingConfig{};
  bad.clearance_m = -0.1;
  EXPECT_THROW(bad.validate(), InvalidArgument);
  bad = ApproachSwingConfig{};
  bad.stop_position_tolerance_m = std::nan("");
  EXPECT_THROW(bad.validate(), InvalidArgument);
  bad.stop_position_tolerance_m = -0.01;
  EXPECT_THROW(bad.validate(), InvalidArgument);
  EXPECT_THROW(ApproachSwingCheck(nullptr, kKin, standMap()), InvalidArgument);
}
