// HarvestMission on the MuJoCo machine in a tiny world: a flat 30 x 30 m stand with a
// clearing and a handful of trees (no clutter), the prior map from the world's ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <regex>
#include <sstream>

#include "sylva/control/planned_path.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/obstacle_layers.hpp"
#include "sylva/mission/harvest_mission.hpp"
#include "sylva/mission/scan_localization.hpp"
#include "sylva/mission/state_estimator.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::mission;

namespace {

std::string tempPath(const std::string& name) { return ::testing::TempDir() + "/sylva_harvest_" + name; }

struct TinyWorld {
  std::shared_ptr<const sim::ForestWorld> world;
  mapping::GridMap map;
  const sim::TreeTruth* target = nullptr;  // the tree the tests grab
};

const TinyWorld& tinyWorld() {
  static const TinyWorld w = [] {
    sim::ForestConfig c;
    c.size_x_m = c.size_y_m = 30.0;
    c.layout = "unstructured";
    c.clearing_size_m = 12.0;
    c.density_trees_per_m2 = 0.01;
    c.applyClutterLevel("none");
    c.terrain.slope_deg = 0.0;
    c.terrain.bump_amplitude_m = 0.0;
    c.terrain.roughness_amplitude_m = 0.0;
    c.terrain.ditch_count = 0;
    c.max_lean_deg = 0.0;
    c.seed = 1;
    TinyWorld t;
    t.world = std::make_shared<const sim::ForestWorld>(sim::ForestWorld::generate(c));
    t.map = t.world->groundTruthMap(0.2);
    t.map.add("occupancy", t.map.get("obstacle"));
    // Seed 1: a tree at about (15.9, 7.8), 7 m south of the clearing centre.
    for (const auto& tree : t.world->trees())
      if ((tree.position - Eigen::Vector2d(15.9, 7.8)).norm() < 0.5) t.target = &tree;
    return t;
  }();
  return w;
}

/// The simulated machine in the clearing; `kinematics`: its own (the arm starts in its
/// retract pose, HeapKinematics::retractPose).
std::unique_ptr<sim::SimulatedMachine> makeMachine(const machine::HeapKinematicsConfig& kinematics = {}) {
  sim::SimulatedMachineConfig mc;
  mc.start_x_m = 15.0;
  mc.start_y_m = 16.0;
  mc.start_yaw_rad = 0.0;
  mc.terrain_size_m = 40.0;
  // No trunk collisions: the tests are of the mission, not of the arm's clearance. The
  // LiDARs still see the trunks (ray cast against the world), the planner avoids them on the
  // map, and the jaws close on the world's stems.
  mc.trunk_obstacles = false;
  return std::make_unique<sim::SimulatedMachine>(mc, kinematics, tinyWorld().world);
}

HarvestMissionConfig fastConfig() {
  HarvestMissionConfig c;
  c.planner.time_budget_s = 1.0;  // the clearing is open: first solutions come in milliseconds
  c.planner.seed = 7;
  return c;
}

TargetTree targetTree(const std::string& id, const Eigen::Vector2d& p) {
  TargetTree t;
  t.id = id;
  t.position_m = p;
  return t;
}

int countEvents(const std::vector<MissionEvent>& events, const std::string& task, const std::string& what) {
  int n = 0;
  for (const auto& e : events) n += (e.task == task && e.event == what) ? 1 : 0;
  return n;
}

/// fastConfig() running the behaviour tree `yaml`, written to the test's temporary file `name`.
HarvestMissionConfig configWithTree(const std::string& yaml, const std::string& name) {
  const std::string tree_file = tempPath(name);
  {
    std::ofstream out(tree_file);
    out << yaml;
  }
  HarvestMissionConfig cfg = fastConfig();
  cfg.tree_file = tree_file;
  return cfg;
}

/// The tiny world's target as the mission's one tree, with its true diameter.
std::vector<TargetTree> theTarget(const TinyWorld& w) {
  std::vector<TargetTree> trees = {targetTree("real", w.target->position)};
  trees[0].dbh_m = w.target->dbh_m;
  return trees;
}

/// Steps `mission` with its pose source `jump_m` off in y from 2 s after its first drive
/// starts (a localization jump) until a second plan succeeds (at most 12 ticks of 120 s);
/// the events seen.
std::vector<MissionEvent> runWithAJumpInTheFirstDrive(HarvestMission& mission, double jump_m) {
  auto jump_after_s = std::make_shared<double>(1e9);
  mission.setPoseSource([jump_after_s, jump_m](const machine::MachineState& s) {
    Pose3 p = s.base_pose;
    if (s.time_s > *jump_after_s) p.translation.y() += jump_m;
    return p;
  });
  // Shared with the subscription, which outlives this call.
  auto seen = std::make_shared<std::vector<MissionEvent>>();
  mission.subscribe([seen, jump_after_s](const MissionEvent& e) {
    seen->push_back(e);
    if (e.task == "follow_path" && e.event == "started" && *jump_after_s > 1e8) *jump_after_s = e.time_s + 2.0;
  });
  for (int i = 0; i < 12 && countEvents(*seen, "plan_approach", "succeeded") < 2; ++i) mission.stepTask(120.0);
  return *seen;
}

}  // namespace

TEST(PlannedPath, ConvertsSegmentsAndRejectsBadDirections) {
  planning::PlanResult plan;
  plan.status = planning::PlanStatus::Success;
  plan.path = {{1, {Pose2(0, 0, 0), Pose2(1, 0, 0)}}, {-1, {Pose2(1, 0, 0), Pose2(0.5, 0.2, 0)}}};
  const control::TrackingPath p = control::trackingPathFromPlan(plan);
  ASSERT_EQ(p.segments.size(), 2u);
  EXPECT_EQ(p.segments[1].direction, control::DriveDirection::Backward);
  EXPECT_EQ(p.cuspCount(), 1);
  plan.path[0].direction = 0;
  EXPECT_THROW(control::trackingPathFromPlan(plan), InvalidArgument);
  plan.status = planning::PlanStatus::NoPath;
  EXPECT_THROW(control::trackingPathFromPlan(plan), InvalidArgument);
}

TEST(HarvestMission, RejectsBadInput) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  const machine::HeapKinematics kin;
  const machine::MachineModel model;
  EXPECT_THROW(HarvestMission(*m, kin, model, w.map, {}, fastConfig()), InvalidArgument);
  EXPECT_THROW(HarvestMission(*m, kin, model, w.map, {targetTree("a", {1, 1}), targetTree("a", {2, 2})}, fastConfig()),
               InvalidArgument);
  HarvestMissionConfig bad = fastConfig();
  bad.order = "random";
  EXPECT_THROW(HarvestMission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, bad), InvalidArgument);
  mapping::GridMap no_layer = w.map;
  no_layer.erase("occupancy");
  EXPECT_THROW(HarvestMission(*m, kin, model, no_layer, {targetTree("a", {1, 1})}, fastConfig()), InvalidArgument);
  // A tree file with an unknown task names it.
  const std::string file = tempPath("bad_tree.yaml");
  std::ofstream(file) << "tree: {type: Sequence, children: [{type: next_tree}, {type: fly_to_tree}]}\n";
  HarvestMissionConfig c = fastConfig();
  c.tree_file = file;
  try {
    HarvestMission mission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, c);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("fly_to_tree"), std::string::npos) << e.what();
  }
  c.scan.sensors = " , ";
  EXPECT_THROW(c.validate(), InvalidArgument);
  // A retract tolerance wider than the drive's allowance for the cabin would leave every
  // drive refused after a retract: named with both figures.
  HarvestMissionConfig wide = fastConfig();
  wide.arm_planner.retract_tolerance = 0.2;
  try {
    wide.validate();
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("retract_tolerance"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("yaw_tolerance_rad"), std::string::npos) << e.what();
  }
  // A retract tolerance within the cabin's allowance but wide enough that a retract can
  // leave the gripper (every arm joint within 0.03 of the retract pose: up to 0.13 m) further
  // than follow_path's 2 x 0.05 m: validate() cannot see it (it needs the arm's kinematics),
  // the mission refuses it, naming both fields. The default (0.02: up to 0.085 m) is accepted.
  HarvestMissionConfig loose = fastConfig();
  loose.arm_planner.retract_tolerance = 0.03;
  EXPECT_NO_THROW(loose.validate());
  try {
    HarvestMission mission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, loose);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("retract_tolerance"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("position_tolerance_m"), std::string::npos) << e.what();
  }
  HarvestMissionConfig tolerant = fastConfig();
  tolerant.arm_controller.position_tolerance_m = 0.07;  // 2 x 0.07 = 0.14 m: 0.03 fits
  tolerant.arm_planner.retract_tolerance = 0.03;
  EXPECT_NO_THROW(HarvestMission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, tolerant));
  EXPECT_NO_THROW(HarvestMission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, fastConfig()));
}

// The approach poses' swings are tested at the stops the mission's own follower may make:
// its goal tolerance, not the planning default.
TEST(HarvestMission, ItsPlannerTestsTheSwingsAtItsFollowersStops) {
  HarvestMissionConfig c = fastConfig();
  c.follower.pursuit.goal_tolerance_m = 0.4;
  EXPECT_DOUBLE_EQ(c.harvestPlanner().approach_swings.stop_position_tolerance_m, 0.4);
}

// The plans' arcs are at the model's turning radius; a machine whose follower cannot steer
// tighter than that (turning radius at or below the steering's smallest radius, or a lower
// pursuit cap) is refused with both radii named.
TEST(HarvestMission, RefusesATurningRadiusTheFollowerCannotSteerInside) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  const machine::HeapKinematics kin;
  machine::MachineModel model;
  HarvestMissionConfig cfg = fastConfig();
  EXPECT_NO_THROW(HarvestMission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, cfg));
  model.turning_radius_m = 4.7;  // just above HEAP's steering limit of 4.65 m: no headroom for an S
  try {
    HarvestMission mission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, cfg);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("turning_radius_m"), std::string::npos) << e.what();
  }
  model.turning_radius_m = 8.3;
  cfg.follower.pursuit.max_curvature_radpm = 1.0 / 8.3;  // the cap at the plan's own arcs
  EXPECT_THROW(HarvestMission(*m, kin, model, w.map, {targetTree("a", {1, 1})}, cfg), InvalidArgument);
}

TEST(HarvestMission, DefaultTreeIsTheConfigFile) {
  std::ifstream in(std::string(SYLVA_SOURCE_DIR) + "/config/missions/grab_sequence.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), defaultGrabSequenceYaml());
  for (const char* t : {"next_tree", "plan_approach", "follow_path", "retract_arm", "scan_tree", "detect_tree",
                        "blind_target", "grab_tree", "skip_tree"}) {
    EXPECT_NE(defaultGrabSequenceYaml().find(t), std::string::npos) << t;
  }
}

// The whole sequence on one real tree and one tree that is in the list but not in the
// forest: the first is detected and grabbed, the second takes the blind-grab branch. A
// restart from the log redoes neither.
TEST(HarvestMission, GrabsTreeThenTriesMissingTreeBlindAndResumesFromLog) {
  const TinyWorld& w = tinyWorld();
  ASSERT_NE(w.target, nullptr);
  auto m = makeMachine();
  const machine::HeapKinematics kin;
  const machine::MachineModel model;
  const std::string log_path = tempPath("grab_log.jsonl");
  std::remove(log_path.c_str());
  HarvestMissionConfig cfg = fastConfig();
  cfg.log_path = log_path;
  // The phantom tree stands in the open clearing, where the prior map is free.
  // With their DBH (as a stand detection gives it): the grasp target is the known-diameter
  // stem fit; the phantom has no stem of that diameter, so it falls back to the detector
  // (nothing) and then to the blind grab.
  std::vector<TargetTree> trees = {targetTree("real", w.target->position), targetTree("phantom", {19.0, 20.0})};
  trees[0].dbh_m = w.target->dbh_m;
  trees[1].dbh_m = 0.3;
  HarvestMission mission(*m, kin, model, w.map, trees, cfg);
  std::vector<MissionEvent> seen;
  std::size_t local_map_at_detect = 0;
  mission.subscribe([&](const MissionEvent& e) {
    seen.push_back(e);
    if (e.task == "detect_tree" && e.event == "succeeded") local_map_at_detect = mission.localMap().size();
  });
  EXPECT_EQ(mission.run(900.0), MissionStatus::Finished) << mission.behaviorTree().describe();

  const TreeOutcome& real = mission.outcomes()[0];
  EXPECT_EQ(real.status, TreeStatus::Grabbed) << real.reason << ": " << real.detail;
  EXPECT_TRUE(real.detected);
  // The gripper closed within 0.1 m of the true (vertical) trunk axis.
  const double axis_error = (real.gripper_at_grasp.translation() - w.target->position).norm();
  EXPECT_LT(axis_error, 0.1) << "gripper at " << real.gripper_at_grasp.x << ", " << real.gripper_at_grasp.y;
  EXPECT_GT(real.machine_time_s, 10.0);
  EXPECT_GT(real.compute_time_s, 0.0);
  EXPECT_GE(real.plan_attempts, 1);

  // The blind grab of the phantom closes the jaws on nothing: the jaw sensor fails it, the
  // behavior tree retracts and retries, then skips the tree with that reason.
  const TreeOutcome& phantom = mission.outcomes()[1];
  EXPECT_EQ(phantom.status, TreeStatus::Skipped) << phantom.reason << ": " << phantom.detail;
  EXPECT_EQ(phantom.reason, "grab_failed");
  EXPECT_NE(phantom.detail.find("nothing between the jaws"), std::string::npos) << phantom.detail;
  EXPECT_FALSE(phantom.detected);
  // The second tree's plan starts where the first drive ended, yet goes to the candidates
  // around the mission's start heading (the ones a target selection from the start checks).
  const auto& paths = mission.plannedPaths();
  ASSERT_GE(paths.size(), 2u);
  const PlannedPath& second = paths.back();
  EXPECT_EQ(second.tree_id, "phantom");
  const double spacing = 2.0 * M_PI / cfg.planner.approach.num_headings;
  const double off = wrapAngle(second.approach_pose.yaw_rad - paths.front().start.yaw_rad) / spacing;
  EXPECT_NEAR(off, std::round(off), 1e-6) << second.approach_pose.yaw_rad << " from " << second.start.yaw_rad;

  // Events: every task of the sequence ran, the detection failure is logged, both trees finished.
  EXPECT_EQ(countEvents(seen, "detect_tree", "failed"), 1);
  EXPECT_GT(local_map_at_detect, 1000u);
  for (const auto& e : seen) {
    if (e.task != "detect_tree") continue;
    if (e.event == "succeeded") {
      EXPECT_GT(e.values.at("known_diameter_inliers"), 30.0);
      EXPECT_EQ(e.values.count("known_diameter_failed"), 0u);
    }
    if (e.event == "failed") {
      EXPECT_NE(e.detail.find("known-diameter stem fit"), std::string::npos) << e.detail;
    }
  }
  EXPECT_EQ(countEvents(seen, "blind_target", "succeeded"), 1);
  EXPECT_EQ(countEvents(seen, "grab_tree", "succeeded"), 1);
  EXPECT_EQ(countEvents(seen, "grab_tree", "failed"), 2);  // the grab and its retry
  EXPECT_EQ(countEvents(seen, "tree", kEventTreeGrabbed), 1);
  EXPECT_EQ(countEvents(seen, "tree", kEventTreeSkipped), 1);
  // The real tree's grab: the jaws stopped on its stem at its diameter.
  for (const auto& e : seen)
    if (e.task == "grab_tree" && e.event == "succeeded") {
      EXPECT_NEAR(e.values.at("jaw_width_m"), w.target->dbh_m, 0.02);
      EXPECT_NEAR(e.values.at("expected_diameter_m"), w.target->dbh_m, 1e-9);
    }
  EXPECT_EQ(countEvents(seen, "mission", "finished"), 1);
  EXPECT_EQ(seen.size(), mission.log().events().size());
  const std::vector<MissionEvent> from_file = MissionLog::read(log_path);
  EXPECT_EQ(from_file.size(), seen.size());

  // Restart: both trees are finished in the log, nothing is redone and the machine stays put.
  auto m2 = makeMachine();
  HarvestMissionConfig again = fastConfig();
  again.resume_log = log_path;
  again.log_path = log_path;
  HarvestMission resumed(*m2, kin, model, w.map, trees, again);
  EXPECT_EQ(resumed.outcomes()[0].status, TreeStatus::Grabbed);
  EXPECT_EQ(resumed.outcomes()[1].status, TreeStatus::Skipped);
  EXPECT_EQ(resumed.run(60.0), MissionStatus::Finished);
  EXPECT_LT(resumed.machineTimeS(), 1.0);
  EXPECT_EQ(countEvents(resumed.log().events(), "tree", "tree_started"), 0);
}

// The jaws judge the grab: the target hidden from the LiDARs is grabbed blind at its map
// position, where the jaws close on its real stem; a map diameter twice the stem's does not
// match the opening, so the grab fails (retried once) and the tree is skipped saying so.
TEST(HarvestMission, AGrabOnAStemOfAnotherDiameterFails) {
  const TinyWorld& w = tinyWorld();
  ASSERT_NE(w.target, nullptr);
  auto m = makeMachine();
  sim::SimFault hidden;
  hidden.kind = sim::SimFaultKind::HiddenTree;
  hidden.tree_id = w.target->id;
  m->injectFault(hidden);
  std::vector<TargetTree> trees = {targetTree("hidden", w.target->position)};
  trees[0].dbh_m = 2.0 * w.target->dbh_m;
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, w.map, trees, fastConfig());
  std::vector<MissionEvent> seen;
  mission.subscribe([&](const MissionEvent& e) { seen.push_back(e); });
  EXPECT_EQ(mission.run(600.0), MissionStatus::Finished);
  const TreeOutcome& o = mission.outcomes()[0];
  EXPECT_EQ(o.status, TreeStatus::Skipped) << o.reason << ": " << o.detail;
  EXPECT_EQ(o.reason, "grab_failed");
  EXPECT_NE(o.detail.find("the jaws hold something of"), std::string::npos) << o.detail;
  EXPECT_EQ(countEvents(seen, "blind_target", "succeeded"), 1);
  int judged = 0;
  for (const auto& e : seen)
    if (e.task == "grab_tree" && e.event == "failed" && e.values.count("jaw_width_m")) {
      ++judged;
      EXPECT_NEAR(e.values.at("jaw_width_m"), w.target->dbh_m, 0.02);  // the stem the jaws hold
      EXPECT_NEAR(e.values.at("expected_diameter_m"), 2.0 * w.target->dbh_m, 1e-9);
    }
  EXPECT_EQ(judged, 2);  // the grab and its retry
  EXPECT_TRUE(m->heldTreeIds().empty());  // the jaws opened again
}

TEST(HarvestMission, ResumeSkipsOnlyTreesFinishedInTheLog) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  const std::string log_path = tempPath("resume_log.jsonl");
  std::remove(log_path.c_str());
  {
    MissionLog log(log_path);
    MissionEvent e;
    e.tree = "a";
    e.task = "tree";
    e.event = kEventTreeGrabbed;
    e.detail = "grabbed";
    log.record(e);
    e.tree = "b";
    e.event = "tree_started";  // started but never finished (a crash)
    log.record(e);
  }
  // The first run's plan of "a", as plan_approach logs it: its candidates were spaced from
  // 1.2 rad (the heading "a" was found reachable from), not the machine's heading now (0).
  const double first_heading = 1.2;
  // A plan of `tree` as plan_approach logs it, its candidates spaced from `yaw`.
  auto logPlan = [&log_path](const std::string& tree, double yaw) {
    MissionLog log(log_path);
    MissionEvent e;
    e.tree = tree;
    e.task = "plan_approach";
    e.event = "path_planned";
    e.values["candidates_yaw_rad"] = yaw;
    log.record(e);
  };
  logPlan("a", first_heading);
  HarvestMissionConfig cfg = fastConfig();
  cfg.resume_log = log_path;
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, w.map,
                         {targetTree("a", w.target->position), targetTree("b", {19.0, 20.0})}, cfg);
  EXPECT_EQ(mission.outcomes()[0].status, TreeStatus::Grabbed);
  EXPECT_EQ(mission.outcomes()[1].status, TreeStatus::Pending);
  mission.stepTask();  // next_tree
  ASSERT_NE(mission.currentTree(), nullptr);
  EXPECT_EQ(mission.currentTree()->tree_id, "b");
  // "b" is planned with the reference heading of the mission's first plan, read from the
  // log (a later tree's plan takes it; a resumed mission has no plan of its own yet).
  for (int k = 0; k < 10 && mission.plannedPaths().empty(); ++k) mission.stepTask();
  ASSERT_FALSE(mission.plannedPaths().empty());
  EXPECT_NEAR(mission.plannedPaths().front().candidates_yaw_rad, first_heading, 1e-9);
  bool logged = false;
  for (const MissionEvent& e : mission.log().events())
    if (e.event == "path_planned") logged = std::abs(e.values.at("candidates_yaw_rad") - first_heading) < 1e-9;
  EXPECT_TRUE(logged);

  // A tree with a plan of its own in the log (planned, then the crash) is planned again with
  // that plan's heading, not the mission's first.
  const double own_heading = -0.6;
  logPlan("b", own_heading);
  auto m2 = makeMachine();
  HarvestMission again(*m2, machine::HeapKinematics{}, machine::MachineModel{}, w.map,
                       {targetTree("a", w.target->position), targetTree("b", {19.0, 20.0})}, cfg);
  for (int k = 0; k < 10 && again.plannedPaths().empty(); ++k) again.stepTask();
  ASSERT_FALSE(again.plannedPaths().empty());
  EXPECT_EQ(again.plannedPaths().front().tree_id, "b");
  EXPECT_NEAR(again.plannedPaths().front().candidates_yaw_rad, own_heading, 1e-9);
}

// A tree whose surroundings are all obstacles in the prior map: no approach pose, the
// approach Retry is used up and the tree is skipped with reason no_plan; the mission ends.
TEST(HarvestMission, SkipsUnreachableTreeWithReason) {
  const TinyWorld& w = tinyWorld();
  mapping::GridMap map = w.map;
  auto& occ = map.get("occupancy");
  // Everything within the arm's reach (8 m) plus a margin is blocked; the start (16 m away) is free.
  const Eigen::Vector2d walled(4.0, 4.0);
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix)
      if ((map.position(mapping::CellIndex(ix, iy)) - walled).norm() < 8.5) occ(iy, ix) = 1.0f;
  auto m = makeMachine();
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, map, {targetTree("walled", walled)},
                         fastConfig());
  EXPECT_EQ(mission.run(60.0), MissionStatus::Finished);
  const TreeOutcome& o = mission.outcomes()[0];
  EXPECT_EQ(o.status, TreeStatus::Skipped);
  EXPECT_EQ(o.reason, "no_plan") << o.detail;
  EXPECT_EQ(o.plan_attempts, 3);  // the tree file's Retry attempts
  EXPECT_EQ(countEvents(mission.log().events(), "tree", kEventTreeSkipped), 1);
  EXPECT_EQ(countEvents(mission.log().events(), "follow_path", "started"), 0);
}

// A tree skipped with the arm out (a stalled arm: the grab fails, and so does the retract
// after it) leaves the cabin turned and the arm reaching out. The machine never drives like
// that: the next drive retracts first (or, if it cannot, does not drive).
TEST(HarvestMission, NeverDrivesWithTheArmOutAfterASkippedTree) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  const machine::HeapKinematics kin;
  std::vector<TargetTree> trees = {targetTree("real", w.target->position), targetTree("phantom", {19.0, 20.0})};
  trees[0].dbh_m = w.target->dbh_m;
  HarvestMission mission(*m, kin, machine::MachineModel{}, w.map, trees, fastConfig());
  const planning::ArmPlannerConfig ap;
  machine::ArmJoints retracted;
  retracted.boom_rad = ap.retract_boom_rad;
  retracted.dipper_rad = ap.retract_dipper_rad;
  retracted.telescope_m = ap.retract_telescope_m;
  const auto armOut = [&] {
    const machine::MachineState s = m->state();
    const machine::ArmJoints q{s.arm.boom_rad, s.arm.dipper_rad, s.arm.telescope_m, 0.0};
    return (kin.gripperInCabin(q) - kin.gripperInCabin(retracted)).norm();
  };
  bool grabbing = false;
  int drives = 0;
  int drives_with_the_arm_out = 0;
  std::string skipped_with;
  mission.subscribe([&](const MissionEvent& e) {
    if (e.task == "grab_tree" && e.event == "started" && e.tree == "real") grabbing = true;
    if (e.task == "follow_path" && e.event == "started") {
      ++drives;
      const machine::MachineState s = m->state();
      if (armOut() > 0.1 || std::abs(wrapAngle(s.cabin_yaw_rad)) > 0.1) ++drives_with_the_arm_out;
    }
    if (e.event == kEventTreeSkipped && e.tree == "real") {
      skipped_with = armOut() > 0.5 ? "arm out" : "arm in";
      m->clearFaults();  // the valve frees again: the next tree's retract can move the arm
    }
  });
  int stall = -1;
  for (int i = 0; i < 200000; ++i) {
    const MissionStatus st = mission.status();
    if (st != MissionStatus::Idle && st != MissionStatus::Running) break;
    mission.tick();
    if (grabbing && stall < 0 && armOut() > 1.0) {  // the arm on its way out to the stem
      sim::SimFault f;
      f.kind = sim::SimFaultKind::ArmStall;
      f.arm_joint = -1;
      f.start_s = m->state().time_s;
      stall = m->injectFault(f);
    }
  }
  ASSERT_EQ(mission.status(), MissionStatus::Finished);
  ASSERT_GE(stall, 0) << "the arm never reached out";
  EXPECT_EQ(skipped_with, "arm out");
  EXPECT_EQ(mission.outcomes()[0].status, TreeStatus::Skipped);
  EXPECT_GE(drives, 2);  // to the first tree and on to the second
  EXPECT_EQ(drives_with_the_arm_out, 0);
}

// The path follower's budget per path (follower.timeout_s) bounds the mission's drive as it
// bounds PathFollower::follow: a drive that outlasts it fails and the tree replans.
TEST(HarvestMission, ADriveThatOutlastsTheFollowersBudgetFailsAndReplans) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  HarvestMissionConfig cfg = fastConfig();
  cfg.follower.timeout_s = 1.0;  // the drive to the tree 8 m away takes longer
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, w.map,
                         {targetTree("real", w.target->position)}, cfg);
  EXPECT_EQ(mission.run(120.0), MissionStatus::Finished);
  const TreeOutcome& o = mission.outcomes()[0];
  EXPECT_EQ(o.status, TreeStatus::Skipped);
  EXPECT_EQ(o.reason, "tracking_failed") << o.detail;
  EXPECT_NE(o.detail.find("follower.timeout_s"), std::string::npos) << o.detail;
  EXPECT_EQ(o.drive_attempts, 3);  // the tree file's Retry attempts, each replanned
  EXPECT_EQ(countEvents(mission.log().events(), "follow_path", "failed"), 3);
}

// A localization jump while driving (the pose source suddenly 2.5 m off): tracking fails
// and the tree replans from the pose it now believes, as step (3) -> (2) of the paper.
TEST(HarvestMission, ReplansWhenTrackingFails) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, w.map,
                         {targetTree("real", w.target->position)}, fastConfig());
  const std::vector<MissionEvent> seen = runWithAJumpInTheFirstDrive(mission, 2.5);
  EXPECT_EQ(countEvents(seen, "follow_path", "failed"), 1);
  EXPECT_EQ(countEvents(seen, "plan_approach", "succeeded"), 2);
  ASSERT_NE(mission.currentTree(), nullptr);
  // The sequence starts the second drive in the tick the second plan succeeds.
  EXPECT_EQ(mission.currentTree()->drive_attempts, 2);
  // The replan goes to the first plan's candidates: their headings are spaced from the
  // first start's heading, not from the heading the machine had turned to when it stopped.
  const auto& paths = mission.plannedPaths();
  ASSERT_EQ(paths.size(), 2u);
  EXPECT_GT(std::abs(wrapAngle(paths[1].start.yaw_rad - paths[0].start.yaw_rad)), 1e-3);  // it turned
  const double spacing = 2.0 * M_PI / fastConfig().planner.approach.num_headings;
  const double off = wrapAngle(paths[1].approach_pose.yaw_rad - paths[0].start.yaw_rad) / spacing;
  EXPECT_NEAR(off, std::round(off), 1e-6) << paths[1].approach_pose.yaw_rad;
  // It is the library's plan with the first plan's candidates' heading as the reference
  // heading (one planning call for the mission, the CLI and the console).
  EXPECT_DOUBLE_EQ(paths[1].candidates_yaw_rad, paths[0].candidates_yaw_rad);
  ASSERT_EQ(countEvents(seen, "plan_approach", "start_cleared"), 0);  // the same map as the library's
  const planning::HarvestPlanner library(machine::MachineModel{}, w.map, fastConfig().harvestPlanner());
  const planning::PlanResult again = library.plan(paths[1].start, w.target->position,
                                                  paths[0].candidates_yaw_rad);
  ASSERT_TRUE(again.success()) << again.message;
  EXPECT_NEAR(again.approach_pose.x, paths[1].approach_pose.x, 1e-9);
  EXPECT_NEAR(again.approach_pose.y, paths[1].approach_pose.y, 1e-9);
  EXPECT_NEAR(again.approach_pose.yaw_rad, paths[1].approach_pose.yaw_rad, 1e-9);
  for (const auto& e : seen) {
    if (e.task == "follow_path" && e.event == "failed") {
      EXPECT_NE(e.detail.find("tracking_failed"), std::string::npos) << e.detail;
    }
  }
}

TEST(HarvestMission, OperatorStopHaltsAtOnceAndReleaseContinues) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, w.map,
                         {targetTree("real", w.target->position)}, fastConfig());
  bool driving = false;
  mission.subscribe([&](const MissionEvent& e) {
    if (e.task == "follow_path" && e.event == "started") driving = true;
  });
  while (!driving && mission.status() != MissionStatus::Finished) mission.tick();
  mission.run(4.0);  // under way
  ASSERT_GT(std::abs(m->state().forward_speed_mps), 0.2);
  const Pose2 before = m->truePose().toPose2();
  mission.operatorStop(true);
  EXPECT_EQ(mission.status(), MissionStatus::Stopped);
  EXPECT_TRUE(mission.operatorStopEngaged());
  EXPECT_EQ(m->state().mode, machine::MachineMode::SafeStop);
  for (int i = 0; i < 500; ++i) mission.tick();  // 5 s stopped
  EXPECT_LT(std::abs(m->state().forward_speed_mps), 0.05);
  // Braking from ~1 m/s: it stops within a metre and stays there.
  EXPECT_LT((m->truePose().toPose2().translation() - before.translation()).norm(), 1.5);
  EXPECT_EQ(countEvents(mission.log().events(), "mission", "operator_stop"), 1);
  EXPECT_EQ(countEvents(mission.log().events(), "follow_path", "halted"), 1);
  EXPECT_EQ(mission.currentTree(), nullptr);
  // Released: the interrupted tree is taken again from step (1) and driving resumes.
  mission.operatorStop(false);
  EXPECT_EQ(mission.status(), MissionStatus::Running);
  mission.run(6.0);
  EXPECT_EQ(countEvents(mission.log().events(), "tree", "tree_started"), 2);
  EXPECT_EQ(countEvents(mission.log().events(), "follow_path", "started"), 2);
  EXPECT_EQ(m->state().mode, machine::MachineMode::Autonomous);
}

// The optimised order must use the drive planner's approach-pose tests: a ring of low logs
// 1.0-1.3 m around the tree blocks every arm slab in the drive layer, while the arm layer
// (the arm sweeps above logs) is free, so the tree is reachable and must be ordered as such.
TEST(HarvestMission, OptimisedOrderUsesTheArmLayerForTheSlabTest) {
  const TinyWorld& w = tinyWorld();
  ASSERT_NE(w.target, nullptr);
  mapping::GridMap map = w.map;
  map.add("arm_occupancy", map.get("occupancy"));
  auto& occ = map.get("occupancy");
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const double r = (map.position(mapping::CellIndex(ix, iy)) - w.target->position).norm();
      if (r >= 1.0 && r <= 1.3) occ(iy, ix) = 1.0f;
    }
  auto m = makeMachine();
  HarvestMissionConfig cfg = fastConfig();
  cfg.order = "optimized";
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, map,
                         {targetTree("ringed", w.target->position), targetTree("open", Eigen::Vector2d(8.0, 16.0))}, cfg);
  const MissionEvent* order = nullptr;
  for (int i = 0; i < 20 && order == nullptr; ++i) {
    mission.tick();
    for (const auto& e : mission.log().events())
      if (e.task == "mission_planner" && e.event == "order") order = &e;
  }
  ASSERT_NE(order, nullptr);
  EXPECT_EQ(order->values.at("unreachable"), 0.0) << "the ringed tree was judged with the drive layer's slab";
}

// A machine that cannot localize at the start (its prior map is a flat field with posts,
// not this stand): the mission waits for the first fix, then fails without moving and skips
// every tree with the reason.
TEST(HarvestMission, DoesNotMoveWithoutALocalizationFixAtTheStart) {
  const TinyWorld& w = tinyWorld();
  ASSERT_NE(w.target, nullptr);
  std::shared_ptr<sim::SimulatedMachine> sim = makeMachine();
  std::vector<Eigen::Vector3d> pts;
  for (double x = 0.0; x <= 30.0; x += 0.25)
    for (double y = 0.0; y <= 30.0; y += 0.25) pts.emplace_back(x, y, 0.0);
  for (int k = 0; k < 12; ++k)
    for (double z = 0.0; z < 4.0; z += 0.1) pts.emplace_back(3.0 + 2.1 * k, 4.0 + 1.7 * k, z);
  Eigen::Matrix3Xd cloud(3, static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) cloud.col(static_cast<Eigen::Index>(i)) = pts[i];
  StateEstimatorConfig ec;
  ec.use_machine_pose_as_fix = false;
  EstimatingMachine machine(sim, ec);
  ScanLocalizationConfig sc;
  sc.start_attempts = 2;
  machine.setScanLocalization(
      std::make_shared<ScanLocalization>(
          std::make_shared<const localization::VoxelMap>(localization::VoxelMap::build(cloud)), sc),
      sim->truePose());
  const Eigen::Vector3d start = sim->truePose().translation;
  HarvestMissionConfig cfg = fastConfig();
  cfg.start_localization_timeout_s = 3.0;
  HarvestMission mission(machine, machine::HeapKinematics{}, machine::MachineModel{}, w.map,
                         {targetTree("a", w.target->position), targetTree("b", {19.0, 20.0})}, cfg);
  EXPECT_EQ(mission.run(60.0), MissionStatus::Failed);
  EXPECT_NEAR(mission.machineTimeS(), 3.0, 0.05);
  for (const TreeOutcome& t : mission.outcomes()) {
    EXPECT_EQ(t.status, TreeStatus::Skipped);
    EXPECT_EQ(t.reason, "not_localized");
    EXPECT_NE(t.detail.find("no localization fix"), std::string::npos) << t.detail;
    EXPECT_EQ(t.plan_attempts, 0);
  }
  EXPECT_LT((sim->truePose().translation - start).head<2>().norm(), 0.05);
  EXPECT_EQ(countEvents(mission.log().events(), "mission", "waiting_for_localization"), 1);
  EXPECT_TRUE(machine.scanLocalization()->start().failed) << machine.scanLocalization()->start().message;
}

TEST(HarvestMission, TheDetectorsGraspTargetIsTheLeaningAxisAtTheGraspHeight) {
  // One stem leaning 15 deg on flat ground, and the detector's path (no known diameter):
  // the gripper closes at the planner's grasp height, so the target is the axis there, not
  // the breast-height centre 0.3 m higher (0.08 m further along the lean).
  sim::StandDescription stand;
  stand.terrain.origin_m = {0.0, 0.0};
  stand.terrain.resolution_m = 0.5;
  stand.terrain.nodes_x = stand.terrain.nodes_y = 61;
  stand.terrain.heights_m.assign(61 * 61, 0.0);
  sim::StandTree tree;
  tree.base = {15.9, 7.8, 0.0};
  tree.dbh_m = 0.35;
  tree.height_m = 18.0;
  tree.lean_rad = 15.0 * M_PI / 180.0;
  tree.lean_azimuth_rad = 0.0;  // across the machine's view from the north
  stand.trees.push_back(tree);
  const auto world = std::make_shared<const sim::ForestWorld>(sim::ForestWorld::fromStand(stand));
  mapping::GridMap map = world->groundTruthMap(0.2);
  map.add("occupancy", map.get("obstacle"));
  sim::SimulatedMachineConfig mc;
  mc.start_x_m = 15.0;
  mc.start_y_m = 16.0;
  mc.terrain_size_m = 40.0;
  mc.trunk_obstacles = false;
  sim::SimulatedMachine m(mc, machine::HeapKinematicsConfig{}, world);
  HarvestMissionConfig cfg = fastConfig();
  cfg.use_known_diameter = false;
  HarvestMission mission(m, machine::HeapKinematics{}, machine::MachineModel{}, map,
                         {targetTree("leaning", tree.base.head<2>())}, cfg);
  mission.run(600.0);
  const TreeOutcome& o = mission.outcomes()[0];
  ASSERT_TRUE(o.detected) << o.reason << ": " << o.detail;
  const double h = cfg.arm_planner.grasp_height_m;
  const Eigen::Vector2d axis_at_grasp = tree.base.head<2>() + Eigen::Vector2d(std::tan(tree.lean_rad) * h, 0.0);
  EXPECT_LT((o.grasp_target_m - axis_at_grasp).norm(), 0.04)
      << "target " << o.grasp_target_m.transpose() << ", axis at the grasp height " << axis_at_grasp.transpose();
}

TEST(HarvestMission, ItsPlannerTestsTheApproachPosesOnItsOwnSwings) {
  // The target selection, `sylva plan`, the console and the mission plan with
  // harvestPlanner(): its swing test must be of the scan, arm and clearance the mission uses.
  HarvestMissionConfig c;
  c.scan.stations = 3;
  c.scan.sweep_half_angle_rad = 0.4;
  c.scan.interleave_rad = 0.01;
  c.swing_clearance_m = 0.35;
  c.arm_planner.retract_boom_rad = 1.1;
  const planning::ApproachSwingConfig s = c.harvestPlanner().approach_swings;
  EXPECT_EQ(s.station_offsets_rad, planning::scanStationOffsets(3, 0.4, 0.01));
  EXPECT_DOUBLE_EQ(s.clearance_m, 0.35);
  EXPECT_DOUBLE_EQ(s.arm_boom_rad, 1.1);
  EXPECT_DOUBLE_EQ(s.arm_dipper_rad, c.arm_planner.retract_dipper_rad);
  EXPECT_DOUBLE_EQ(s.arm_telescope_m, c.arm_planner.retract_telescope_m);
  // A bad scan is named as the mission's, not as the planner's copy of it.
  c.scan.stations = 0;
  try {
    c.validate();
    FAIL() << "stations = 0 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("ScanConfig.stations"), std::string::npos) << e.what();
  }
}

// The drive's own guard, behind the sequence's retract: a user's sequence that drives without
// retracting first is refused at follow_path while the arm is out (the simulator starts in its
// transport pose, the gripper well ahead of the path footprint), and the machine does not move.
TEST(HarvestMission, ASequenceThatDrivesWithTheArmOutIsRefusedAtTheDrive) {
  const TinyWorld& w = tinyWorld();
  // The machine's arm out at the start: a simulator whose kinematics put its arm (the retract
  // pose it starts in) at boom 0.6, dipper -2.0, the gripper 1.5 m past the mission's retract pose.
  machine::HeapKinematicsConfig arm_out;
  arm_out.retract_boom_rad = 0.6;
  arm_out.retract_dipper_rad = -2.0;
  auto m = makeMachine(arm_out);
  const machine::HeapKinematics kin;
  std::string yaml = defaultGrabSequenceYaml();
  // The retract before the plan, at whatever indentation the sequence's file gives it.
  const std::regex retract_first(R"(- \{type: retract_arm, timeout_s: 120\}\n *- \{type: plan_approach\})");
  ASSERT_TRUE(std::regex_search(yaml, retract_first)) << "the default sequence no longer retracts before plan_approach";
  yaml = std::regex_replace(yaml, retract_first, "- {type: plan_approach}");
  const HarvestMissionConfig cfg = configWithTree(yaml, "drive_with_the_arm_out.yaml");
  HarvestMission mission(*m, kin, machine::MachineModel{}, w.map, theTarget(w), cfg);
  const Eigen::Vector2d start = m->truePose().translation.head<2>();
  int refusals = 0;
  int drives_started = 0;
  mission.subscribe([&](const MissionEvent& e) {
    if (e.task != "follow_path") return;
    if (e.event == "started") ++drives_started;
    if (e.event == "failed" && e.detail.find("arm_not_stowed") != std::string::npos) ++refusals;
  });
  for (int i = 0; i < 200000; ++i) {
    const MissionStatus st = mission.status();
    if (st != MissionStatus::Idle && st != MissionStatus::Running) break;
    mission.tick();
  }
  ASSERT_EQ(mission.status(), MissionStatus::Finished);
  EXPECT_GE(drives_started, 1);
  EXPECT_EQ(refusals, drives_started);  // every drive refused, none driven
  EXPECT_EQ(mission.outcomes()[0].status, TreeStatus::Skipped);
  EXPECT_LT((m->truePose().translation.head<2>() - start).norm(), 0.05);
  std::remove(cfg.tree_file.c_str());
}

// The grab sequence's re-approach: a scan blocked where the base stands (every station's
// swing, either way round) does not skip the tree. The block is made by the pose the mission
// reads: from the end of the first drive to the re-approach the pose source puts the base,
// facing away from the tree, between two stems the map holds in open ground 8 m or more from
// the tree (phantoms the world does not have), 1.6 m from its axis and 40 deg to either side
// of ahead, so every swing to the stations behind meets one. (The sequence waits one tick
// before the scan, so that the scan reads the moved pose.) The mission plans again from where
// it stands, scans and grabs the tree; before the re-approach it skipped it. That the re-plan
// leaves out the candidates by the blocked stand is
// HarvestPlanner.AReapproachLeavesOutTheCandidatesByTheBlockedStand (this stand has none).
TEST(HarvestMission, AScanBlockedWhereTheBaseStandsReapproachesTheTree) {
  const TinyWorld& w = tinyWorld();
  ASSERT_NE(w.target, nullptr);
  auto m = makeMachine();
  const Eigen::Vector2d start = m->truePose().translation.head<2>();
  Eigen::Vector2d stand = Eigen::Vector2d::Zero();
  double best = -1.0;
  for (double x = 5.0; x <= 25.0; x += 0.5)
    for (double y = 5.0; y <= 25.0; y += 0.5) {
      const Eigen::Vector2d p(x, y);
      if ((p - start).norm() < 8.0 || (p - w.target->position).norm() < 8.0) continue;
      double nearest = 1e9;
      for (const auto& tree : w.world->trees()) nearest = std::min(nearest, (p - tree.position).norm());
      if (nearest > best) {
        best = nearest;
        stand = p;
      }
    }
  ASSERT_GT(best, 4.0);
  const Eigen::Vector2d away = (stand - w.target->position).normalized();
  const double yaw = std::atan2(away.y(), away.x());
  mapping::GridMap map = w.map;
  std::vector<mapping::KnownStem> phantoms;
  for (double side : {-1.0, 1.0}) {
    const double a = yaw + side * 40.0 * M_PI / 180.0;
    phantoms.push_back({stand + 1.6 * Eigen::Vector2d(std::cos(a), std::sin(a)), 0.3});
  }
  ASSERT_GT(mapping::markStems(map, phantoms), 0u);
  std::string yaml = defaultGrabSequenceYaml();
  const std::string scan = "      - type: Fallback\n        name: scan_or_reapproach\n";
  const std::size_t at = yaml.find(scan);
  ASSERT_NE(at, std::string::npos) << "the default sequence has no scan_or_reapproach";
  yaml.insert(at, "      - {type: Fallback, name: one_tick, children: [{type: Retry, attempts: 2, child: {type: "
                  "ForceFailure, child: {type: retract_arm}}}, {type: retract_arm}]}\n");
  const HarvestMissionConfig cfg = configWithTree(yaml, "reapproach.yaml");
  const machine::HeapKinematics kin;
  HarvestMission mission(*m, kin, machine::MachineModel{}, map, theTarget(w), cfg);
  bool displaced = false, displaced_once = false;
  mission.subscribe([&](const MissionEvent& e) {
    if (e.task == "follow_path" && e.event == "succeeded" && !displaced_once) displaced = displaced_once = true;
    if (e.task == "reapproach" && e.event == "reapproach") displaced = false;
  });
  mission.setPoseSource([&](const machine::MachineState& s) {
    if (!displaced) return s.base_pose;
    return Pose3::fromPose2(Pose2(stand.x(), stand.y(), yaw), s.base_pose.translation.z());
  });
  mission.run(1200.0);
  ASSERT_EQ(mission.status(), MissionStatus::Finished);
  const TreeOutcome& t = mission.outcomes()[0];
  EXPECT_EQ(t.status, TreeStatus::Grabbed) << t.reason << ": " << t.detail;
  int blocked = 0, reapproaches = 0;
  bool stand_passed = false;
  for (const MissionEvent& e : mission.log().events()) {
    if (e.task == "scan_tree" && e.event == "failed") {
      EXPECT_EQ(e.detail.rfind("scan_blocked", 0), 0u) << e.detail;
      ++blocked;
      ASSERT_TRUE(e.values.count("base_x_m"));
      EXPECT_NEAR(e.values.at("base_x_m"), stand.x(), 1e-9);
      EXPECT_NEAR(e.values.at("base_y_m"), stand.y(), 1e-9);
    }
    if (e.task == "reapproach" && e.event == "reapproach") ++reapproaches;
    if (e.task == "plan_approach" && e.event == "succeeded" && e.values.count("stands_excluded"))
      stand_passed = e.values.at("stands_excluded") == 1.0;
  }
  EXPECT_EQ(blocked, 1);
  EXPECT_EQ(reapproaches, 1);
  EXPECT_TRUE(stand_passed);
  EXPECT_EQ(countEvents(mission.log().events(), "scan_tree", "succeeded"), 1);
  EXPECT_GE(t.plan_attempts, 2);
}

TEST(HarvestMission, AGrabRefusedForACollisionAtTheStandFailsArmBlockedWithTheStand) {
  // The base reported where a trunk the map holds (1.2 m from the tree, not the tree's own)
  // stands in the arm's slab to the tree: the arm plan is refused as a collision, and the
  // grab fails with its own code, arm_blocked (not arm_failed), the obstacle named and the
  // stand in its values, so the log and the eval count it apart (another stand may be free).
  // The sequence grabs blind after the drive (no scan, the cabin stays forward).
  const TinyWorld& w = tinyWorld();
  ASSERT_NE(w.target, nullptr);
  auto m = makeMachine();
  const Eigen::Vector2d start = m->truePose().translation.head<2>();
  const Eigen::Vector2d u = Eigen::Vector2d(start - w.target->position).normalized().unitOrthogonal();
  const Eigen::Vector2d stand = w.target->position + 4.5 * u;
  const Eigen::Vector2d phantom = w.target->position + 1.2 * u;
  mapping::GridMap map = w.map;
  ASSERT_GT(mapping::markStems(map, {{phantom, 0.15}}), 0u);
  const std::string yaml =
      "tree:\n"
      "  type: Repeat\n  name: mission\n  count: -1\n"
      "  child:\n    type: Sequence\n    name: tree_cycle\n    children:\n"
      "      - {type: next_tree}\n"
      "      - type: Fallback\n        name: grab_or_skip\n        children:\n"
      "          - type: Sequence\n            name: grab_sequence\n            children:\n"
      "              - {type: retract_arm}\n              - {type: plan_approach}\n              - {type: follow_path}\n"
      // A tick for the displaced pose to reach the state (as in the scan_blocked test).
      "              - {type: Fallback, name: one_tick, children: [{type: Retry, attempts: 2, child: {type: "
      "ForceFailure, child: {type: retract_arm}}}, {type: retract_arm}]}\n"
      "              - {type: blind_target}\n"
      "              - {type: Retry, name: grab, attempts: 2, child: {type: Fallback, name: grab_or_retract, children: "
      "[{type: grab_tree}, {type: ForceFailure, child: {type: retract_arm}}]}}\n"
      "              - {type: tree_done}\n"
      "          - {type: skip_tree}\n";
  const HarvestMissionConfig cfg = configWithTree(yaml, "arm_blocked.yaml");
  const machine::HeapKinematics kin;
  HarvestMission mission(*m, kin, machine::MachineModel{}, map, theTarget(w), cfg);
  bool displaced = false;
  mission.subscribe([&](const MissionEvent& e) {
    if (e.task == "follow_path" && e.event == "succeeded") displaced = true;
  });
  const double facing = std::atan2(-u.y(), -u.x());
  mission.setPoseSource([&](const machine::MachineState& s) {
    if (!displaced) return s.base_pose;
    return Pose3::fromPose2(Pose2(stand.x(), stand.y(), facing), s.base_pose.translation.z());
  });
  mission.run(600.0);
  ASSERT_EQ(mission.status(), MissionStatus::Finished);
  const TreeOutcome& t = mission.outcomes()[0];
  EXPECT_EQ(t.status, TreeStatus::Skipped);
  EXPECT_EQ(t.reason, "arm_blocked") << t.detail;
  int blocked = 0;
  for (const MissionEvent& e : mission.log().events()) {
    if (e.task != "grab_tree" || e.event != "failed") continue;
    ++blocked;
    EXPECT_EQ(e.detail.rfind("arm_blocked: arm plan collision: ", 0), 0u) << e.detail;
    EXPECT_NE(e.detail.find("extension"), std::string::npos) << e.detail;
    EXPECT_NE(e.detail.find("touches the trunk at ("), std::string::npos) << e.detail;
    ASSERT_TRUE(e.values.count("base_x_m"));
    EXPECT_NEAR(e.values.at("base_x_m"), stand.x(), 1e-6);
    EXPECT_NEAR(e.values.at("base_y_m"), stand.y(), 1e-6);
  }
  EXPECT_EQ(blocked, 2);  // both attempts of the grab's retry
}

// The plan keeps the machine's body drive_body.clearance_m (0.3 m) and its footprint the drive
// layer's stem margin (0.3 m) from the trunks; the follower alone fails only 2 m off the path.
// A machine 0.8 m off it (the pose source jumps sideways while driving) is stopped and the
// approach replanned from where it is.
TEST(HarvestMission, ADriveThatLeavesThePlansCorridorIsStoppedAndReplanned) {
  const TinyWorld& w = tinyWorld();
  auto m = makeMachine();
  HarvestMission mission(*m, machine::HeapKinematics{}, machine::MachineModel{}, w.map,
                         {targetTree("real", w.target->position)}, fastConfig());
  const planning::HarvestPlannerConfig pc = fastConfig().harvestPlanner();
  ASSERT_LT(pc.drive_body.clearance_m + pc.layers.drive_stem_margin_m, 0.8);
  ASSERT_GT(fastConfig().follower.pursuit.max_path_error_m, 0.8);
  const std::vector<MissionEvent> seen = runWithAJumpInTheFirstDrive(mission, 0.8);
  ASSERT_EQ(countEvents(seen, "follow_path", "failed"), 1);
  EXPECT_EQ(countEvents(seen, "plan_approach", "succeeded"), 2);
  for (const auto& e : seen)
    if (e.task == "follow_path" && e.event == "failed") {
      EXPECT_NE(e.detail.find("off_corridor"), std::string::npos) << e.detail;
      EXPECT_NE(e.detail.find("drive_body.clearance_m + layers.drive_stem_margin_m"), std::string::npos) << e.detail;
    }
}
