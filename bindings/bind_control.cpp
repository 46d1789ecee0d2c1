// Python bindings of sylva::control: path tracking (pure pursuit), Ackermann steering, the
// chassis path follower, and `simulate_drive`, which drives a path on the MuJoCo machine.
#include <cmath>

#include "bind_common.hpp"
#include "sylva/control/ackermann_steering.hpp"
#include "sylva/control/chassis_balancer.hpp"
#include "sylva/control/path_follower.hpp"
#include "sylva/control/pure_pursuit.hpp"
#include "sylva/control/tracking_path.hpp"
#include "sylva/core/error.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/sim/simulated_machine.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::control;

namespace {

TrackingSegment segmentFromArray(int direction, const Eigen::MatrixXd& poses) {
  require(direction == 1 || direction == -1, "TrackingSegment: direction must be +1 (forward) or -1 (backward)");
  require(poses.cols() == 3, "TrackingSegment: poses must be an (N, 3) array of x, y, yaw (got " +
                                 std::to_string(poses.cols()) + " columns)");
  TrackingSegment s;
  s.direction = direction > 0 ? DriveDirection::Forward : DriveDirection::Backward;
  for (Eigen::Index i = 0; i < poses.rows(); ++i) s.poses.emplace_back(poses(i, 0), poses(i, 1), poses(i, 2));
  return s;
}

Eigen::MatrixXd posesToArray(const std::vector<Pose2>& poses) {
  Eigen::MatrixXd a(static_cast<Eigen::Index>(poses.size()), 3);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    a(r, 0) = poses[i].x;
    a(r, 1) = poses[i].y;
    a(r, 2) = poses[i].yaw_rad;
  }
  return a;
}

template <class A>
std::vector<double> vec(const A& a) {
  return std::vector<double>(a.begin(), a.end());
}

py::dict balanceStatsDict(const BalanceStats& b) {
  py::dict d;
  d["samples"] = b.samples;
  d["duration_s"] = b.duration_s;
  d["roll_rms_deg"] = b.roll_rms_rad * 180.0 / M_PI;
  d["pitch_rms_deg"] = b.pitch_rms_rad * 180.0 / M_PI;
  d["roll_max_abs_deg"] = b.roll_max_abs_rad * 180.0 / M_PI;
  d["pitch_max_abs_deg"] = b.pitch_max_abs_rad * 180.0 / M_PI;
  d["height_min_m"] = b.height_min_m;
  d["height_max_m"] = b.height_max_m;
  d["min_contact_force_n"] = vec(b.min_contact_force_n);
  d["max_contact_force_n"] = vec(b.max_contact_force_n);
  d["longest_contact_loss_s"] = vec(b.longest_contact_loss_s);
  d["longest_contact_loss_max_s"] = b.longest_contact_loss_max_s;
  d["max_flexion_force_n"] = vec(b.max_flexion_force_n);
  d["max_flexion_force_ratio"] = b.max_flexion_force_ratio;
  d["flexion_min_rad"] = vec(b.flexion_min_rad);
  d["flexion_max_rad"] = vec(b.flexion_max_rad);
  d["force_saturated_cycles"] = b.force_saturated_cycles;
  d["flexion_stop_cycles"] = b.flexion_stop_cycles;
  d["vertical_leg_cycles"] = b.vertical_leg_cycles;
  d["solver_failures"] = b.solver_failures;
  d["wrench_shortfall_cycles"] = b.wrench_shortfall_cycles;
  return d;
}

py::dict followResultDict(const FollowResult& r) {
  py::dict d;
  d["status"] = trackingStatusName(r.status);
  d["timed_out"] = r.timed_out;
  d["machine_fault"] = r.machine_fault;
  d["duration_s"] = r.duration_s;
  d["mean_error_m"] = r.mean_error_m;
  d["std_error_m"] = r.std_error_m;
  d["max_error_m"] = r.max_error_m;
  d["final_position_error_m"] = r.final_position_error_m;
  d["distance_forward_m"] = r.distance_forward_m;
  d["distance_backward_m"] = r.distance_backward_m;
  d["cusps_done"] = r.cusps_done;
  d["balance"] = balanceStatsDict(r.balance);
  Eigen::MatrixXd traj(static_cast<Eigen::Index>(r.trajectory.size()), 7);
  for (std::size_t i = 0; i < r.trajectory.size(); ++i) {
    const auto& s = r.trajectory[i];
    traj.row(static_cast<Eigen::Index>(i)) << s.time_s, s.pose.x, s.pose.y, s.pose.yaw_rad, s.speed_mps, s.path_error_m,
        static_cast<double>(s.segment_index);
  }
  d["trajectory"] = traj;  // columns: time, x, y, yaw, speed, error, segment
  return d;
}

}  // namespace

void bind_control(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Chassis control: pure pursuit path tracking with cusps, Ackermann steering of four legs.";

  py::enum_<DriveDirection>(m, "DriveDirection")
      .value("FORWARD", DriveDirection::Forward)
      .value("BACKWARD", DriveDirection::Backward);

  py::class_<TrackingSegment>(m, "TrackingSegment", "Poses (x, y, yaw) driven in one direction.")
      .def(py::init([](int direction, const Eigen::MatrixXd& poses) { return segmentFromArray(direction, poses); }),
           py::arg("direction"), py::arg("poses"), "direction +1 forward / -1 backward; poses (N, 3).")
      .def_property_readonly("direction", [](const TrackingSegment& s) { return static_cast<int>(s.direction); })
      .def_property_readonly("poses", [](const TrackingSegment& s) { return posesToArray(s.poses); })
      .def("length", &TrackingSegment::length);

  py::class_<TrackingPath>(m, "TrackingPath", "Segments of poses; a direction change between segments is a cusp.")
      .def(py::init<>())
      .def(py::init([](const std::vector<TrackingSegment>& segs) {
             TrackingPath p;
             p.segments = segs;
             p.validate();
             return p;
           }),
           py::arg("segments"))
      .def_static("from_poses", [](const Eigen::MatrixXd& poses, const std::vector<int>& directions) {
            require(poses.cols() == 3, "TrackingPath.from_poses: poses must be (N, 3)");
            std::vector<Pose2> v;
            for (Eigen::Index i = 0; i < poses.rows(); ++i) v.emplace_back(poses(i, 0), poses(i, 1), poses(i, 2));
            return TrackingPath::fromPoses(v, directions);
          }, py::arg("poses"), py::arg("directions"), "Per-pose directions (+1/-1); segments split where it changes.")
      .def_static("from_poses_infer_direction", [](const Eigen::MatrixXd& poses) {
            require(poses.cols() == 3, "TrackingPath.from_poses_infer_direction: poses must be (N, 3)");
            std::vector<Pose2> v;
            for (Eigen::Index i = 0; i < poses.rows(); ++i) v.emplace_back(poses(i, 0), poses(i, 1), poses(i, 2));
            return TrackingPath::fromPosesInferDirection(v);
          }, py::arg("poses"), "Directions from the geometry: a step against the heading is backward.")
      .def_readwrite("segments", &TrackingPath::segments)
      .def("length", &TrackingPath::length)
      .def("forward_length", &TrackingPath::forwardLength)
      .def("backward_length", &TrackingPath::backwardLength)
      .def("cusp_count", &TrackingPath::cuspCount)
      .def("pose_count", &TrackingPath::poseCount)
      .def("resampled", &TrackingPath::resampled, py::arg("spacing_m"))
      .def("validate", &TrackingPath::validate)
      .def("distance_to", [](const TrackingPath& p, const Eigen::Vector2d& q) { return distanceToPath(p, q); },
           py::arg("point"), "x-y distance of a point to the path (the tracking error).");

  py::class_<PurePursuitConfig> ppc(m, "PurePursuitConfig", "Pure pursuit tuning (defaults: paper Sec. 7.1 / 9.1).");
  ppc.def(py::init<>())
      .def_readwrite("lookahead_base_m", &PurePursuitConfig::lookahead_base_m)
      .def_readwrite("lookahead_gain_s", &PurePursuitConfig::lookahead_gain_s)
      .def_readwrite("lookahead_min_m", &PurePursuitConfig::lookahead_min_m)
      .def_readwrite("lookahead_max_m", &PurePursuitConfig::lookahead_max_m)
      .def_readwrite("max_speed_forward_mps", &PurePursuitConfig::max_speed_forward_mps)
      .def_readwrite("max_speed_backward_mps", &PurePursuitConfig::max_speed_backward_mps)
      .def_readwrite("min_speed_mps", &PurePursuitConfig::min_speed_mps)
      .def_readwrite("max_accel_mps2", &PurePursuitConfig::max_accel_mps2)
      .def_readwrite("max_lateral_accel_mps2", &PurePursuitConfig::max_lateral_accel_mps2)
      .def_readwrite("max_curvature_radpm", &PurePursuitConfig::max_curvature_radpm)
      .def_readwrite("goal_tolerance_m", &PurePursuitConfig::goal_tolerance_m)
      .def_readwrite("segment_end_tolerance_m", &PurePursuitConfig::segment_end_tolerance_m)
      .def_readwrite("stopped_speed_mps", &PurePursuitConfig::stopped_speed_mps)
      .def_readwrite("cusp_wait_s", &PurePursuitConfig::cusp_wait_s)
      .def_readwrite("max_path_error_m", &PurePursuitConfig::max_path_error_m)
      .def_readwrite("no_progress_timeout_s", &PurePursuitConfig::no_progress_timeout_s)
      .def_readwrite("min_progress_m", &PurePursuitConfig::min_progress_m)
      .def_readwrite("heading_error_gain", &PurePursuitConfig::heading_error_gain)
      .def_readwrite("slip_lookahead_gain_m_per_rad", &PurePursuitConfig::slip_lookahead_gain_m_per_rad)
      .def_readwrite("slip_filter_time_s", &PurePursuitConfig::slip_filter_time_s)
      .def_readwrite("slip_min_speed_mps", &PurePursuitConfig::slip_min_speed_mps);
  sylva::bindings::addConfigYaml(ppc);

  py::class_<AckermannSteeringConfig> asc(m, "AckermannSteeringConfig");
  asc.def(py::init<>())
      .def_readwrite("center_x_m", &AckermannSteeringConfig::center_x_m)
      .def_readwrite("curvature_weight", &AckermannSteeringConfig::curvature_weight)
      .def_readwrite("center_weight", &AckermannSteeringConfig::center_weight)
      .def_readwrite("limit_margin_rad", &AckermannSteeringConfig::limit_margin_rad);
  sylva::bindings::addConfigYaml(asc);

  py::class_<ChassisBalancerConfig> cbc(m, "ChassisBalancerConfig",
                                        "Chassis balancing (virtual model control + contact force QP, paper Sec. 7.1).");
  cbc.def(py::init<>())
      .def_readwrite("roll_ref_rad", &ChassisBalancerConfig::roll_ref_rad)
      .def_readwrite("pitch_ref_rad", &ChassisBalancerConfig::pitch_ref_rad)
      .def_readwrite("height_ref_m", &ChassisBalancerConfig::height_ref_m)
      .def_readwrite("roll_stiffness_nm_per_rad", &ChassisBalancerConfig::roll_stiffness_nm_per_rad)
      .def_readwrite("roll_damping_nms_per_rad", &ChassisBalancerConfig::roll_damping_nms_per_rad)
      .def_readwrite("pitch_stiffness_nm_per_rad", &ChassisBalancerConfig::pitch_stiffness_nm_per_rad)
      .def_readwrite("pitch_damping_nms_per_rad", &ChassisBalancerConfig::pitch_damping_nms_per_rad)
      .def_readwrite("attitude_integral_gain", &ChassisBalancerConfig::attitude_integral_gain)
      .def_readwrite("height_stiffness_n_per_m", &ChassisBalancerConfig::height_stiffness_n_per_m)
      .def_readwrite("height_damping_ns_per_m", &ChassisBalancerConfig::height_damping_ns_per_m)
      .def_readwrite("friction_coefficient", &ChassisBalancerConfig::friction_coefficient)
      .def_readwrite("min_contact_force_n", &ChassisBalancerConfig::min_contact_force_n)
      .def_readwrite("regularization", &ChassisBalancerConfig::regularization)
      .def_readwrite("com_x_m", &ChassisBalancerConfig::com_x_m)
      .def_readwrite("com_z_m", &ChassisBalancerConfig::com_z_m)
      .def_readwrite("load_feedback_gain", &ChassisBalancerConfig::load_feedback_gain)
      .def_readwrite("load_filter_time_s", &ChassisBalancerConfig::load_filter_time_s)
      .def_readwrite("contact_threshold_n", &ChassisBalancerConfig::contact_threshold_n)
      .def_readwrite("swing_stiffness_nm_per_rad", &ChassisBalancerConfig::swing_stiffness_nm_per_rad)
      .def_readwrite("swing_damping_nms_per_rad", &ChassisBalancerConfig::swing_damping_nms_per_rad)
      .def_readwrite("branch_margin_rad", &ChassisBalancerConfig::branch_margin_rad)
      .def_readwrite("branch_stiffness_nm_per_rad", &ChassisBalancerConfig::branch_stiffness_nm_per_rad);
  sylva::bindings::addConfigYaml(cbc);

  py::class_<BalanceOutput>(m, "BalanceOutput")
      .def_property_readonly("contact_forces_n",
                             [](const BalanceOutput& o) {
                               Eigen::MatrixXd f(machine::kLegCount, 3);
                               for (int i = 0; i < machine::kLegCount; ++i)
                                 f.row(i) = o.contact_forces_n[static_cast<std::size_t>(i)].transpose();
                               return f;
                             })
      .def_property_readonly("flexion_force_n", [](const BalanceOutput& o) { return vec(o.flexion_force_n); })
      .def_readonly("wrench_desired", &BalanceOutput::wrench_desired)
      .def_readonly("wrench_achieved", &BalanceOutput::wrench_achieved)
      .def_readonly("height_m", &BalanceOutput::height_m)
      .def_readonly("solver_ok", &BalanceOutput::solver_ok);

  py::class_<ChassisBalancer>(m, "ChassisBalancer", "Hip balancing controller: chassis wrench -> contact forces -> leg forces.")
      .def(py::init<const machine::HeapKinematics&, const ChassisBalancerConfig&>(),
           py::arg("kinematics") = machine::HeapKinematics{}, py::arg("config") = ChassisBalancerConfig{})
      .def_property_readonly("config", &ChassisBalancer::config)
      .def(
          "distribute",
          [](const ChassisBalancer& b, const Eigen::Matrix<double, 6, 1>& wrench, const Eigen::MatrixXd& contacts) {
            require(contacts.rows() == machine::kLegCount && contacts.cols() == 3,
                    "ChassisBalancer.distribute: contacts must be a (4, 3) array (LF, RF, LR, RR)");
            std::array<Eigen::Vector3d, machine::kLegCount> c;
            for (int i = 0; i < machine::kLegCount; ++i) c[static_cast<std::size_t>(i)] = contacts.row(i).transpose();
            return b.distribute(wrench, c);
          },
          py::arg("wrench"), py::arg("contacts"),
          "Distributes a wrench [fx, fy, fz, tx, ty, tz] (base frame, about the CoM) to the four contacts.")
      .def("reset", &ChassisBalancer::reset);

  py::class_<PathFollowerConfig> pfc(m, "PathFollowerConfig");
  pfc.def(py::init<>())
      .def_readwrite("pursuit", &PathFollowerConfig::pursuit)
      .def_readwrite("steering", &PathFollowerConfig::steering)
      .def_readwrite("timeout_s", &PathFollowerConfig::timeout_s)
      .def_readwrite("record", &PathFollowerConfig::record)
      .def_readwrite("record_every", &PathFollowerConfig::record_every)
      .def_readwrite("balance_chassis", &PathFollowerConfig::balance_chassis)
      .def_readwrite("balancer", &PathFollowerConfig::balancer)
      .def_readwrite("balance_stats_after_s", &PathFollowerConfig::balance_stats_after_s);
  sylva::bindings::addConfigYaml(pfc);

  py::class_<PurePursuitOutput>(m, "PurePursuitOutput")
      .def_property_readonly("status", [](const PurePursuitOutput& o) { return trackingStatusName(o.status); })
      .def_readonly("speed_mps", &PurePursuitOutput::speed_mps)
      .def_readonly("curvature_radpm", &PurePursuitOutput::curvature_radpm)
      .def_readonly("segment_index", &PurePursuitOutput::segment_index)
      .def_readonly("path_error_m", &PurePursuitOutput::path_error_m)
      .def_readonly("progress_m", &PurePursuitOutput::progress_m)
      .def_readonly("remaining_m", &PurePursuitOutput::remaining_m)
      .def_readonly("slip_angle_rad", &PurePursuitOutput::slip_angle_rad)
      .def_readonly("goal_along_m", &PurePursuitOutput::goal_along_m)
      .def_readonly("goal_across_m", &PurePursuitOutput::goal_across_m)
      .def_readonly("goal_distance_m", &PurePursuitOutput::goal_distance_m)
      .def_readonly("lookahead_point", &PurePursuitOutput::lookahead_point);

  py::class_<PurePursuit>(m, "PurePursuit", "Pure pursuit tracking of forward/backward segments with cusps.")
      .def(py::init<const PurePursuitConfig&>(), py::arg("config") = PurePursuitConfig{})
      .def("set_path", &PurePursuit::setPath, py::arg("path"))
      .def("reset", &PurePursuit::reset)
      .def("update", &PurePursuit::update, py::arg("pose"), py::arg("speed_mps"), py::arg("time_s"),
           "One control step with the machine pose, signed speed and machine time.")
      .def_property_readonly("status", [](const PurePursuit& p) { return trackingStatusName(p.status()); })
      .def_property_readonly("last_output", &PurePursuit::lastOutput, "The output of the last update.");

  py::class_<SteeringSolution>(m, "SteeringSolution")
      .def_readonly("steering_rad", &SteeringSolution::steering_rad)
      .def_readonly("curvature_radpm", &SteeringSolution::curvature_radpm)
      .def_readonly("center_x_m", &SteeringSolution::center_x_m)
      .def_readonly("clamped", &SteeringSolution::clamped)
      .def_readonly("solver_ok", &SteeringSolution::solver_ok)
      .def_readonly("wheel_speed_factor", &SteeringSolution::wheel_speed_factor);

  py::class_<AckermannSteering>(m, "AckermannSteering",
                                "Four steering angles sharing one centre of rotation (QP, ALGLIB minqp).")
      .def(py::init([](const AckermannSteeringConfig& c) {
             // The kinematics object must outlive the solver: the solver copies what it needs.
             return AckermannSteering(machine::HeapKinematics{}, c);
           }),
           py::arg("config") = AckermannSteeringConfig{}, "For the default HEAP kinematics.")
      .def("solve", &AckermannSteering::solve, py::arg("curvature_radpm"))
      .def_property_readonly("max_curvature", &AckermannSteering::maxCurvature);

  m.def(
      "simulate_drive",
      [](const TrackingPath& path, const std::string& friction, double slope_deg, double slope_azimuth_rad,
         const PathFollowerConfig& follower, py::object start, const std::vector<double>& obstacles) {
        path.validate();
        require(obstacles.size() % 4 == 0, "simulate_drive: obstacles must be a flat list of [x, y, radius, height] "
                                           "per cylinder (got " + std::to_string(obstacles.size()) + " values)");
        sim::SimulatedMachineConfig sc;
        sc.extra_cylinders = obstacles;
        sc.friction = friction;
        sc.slope_deg = slope_deg;
        sc.slope_azimuth_rad = slope_azimuth_rad;
        const Pose2 s0 = start.is_none() ? path.segments.front().poses.front() : start.cast<Pose2>();
        sc.start_x_m = s0.x;
        sc.start_y_m = s0.y;
        sc.start_yaw_rad = s0.yaw_rad;
        // The height field covers the path with a margin.
        double extent = 20.0;
        for (const auto& seg : path.segments)
          for (const auto& p : seg.poses)
            extent = std::max(extent, 2.0 * std::max(std::abs(p.x - s0.x), std::abs(p.y - s0.y)) + 20.0);
        sc.terrain_size_m = std::min(extent, 1000.0);
        sc.terrain_resolution_m = std::max(0.4, sc.terrain_size_m / 400.0);
        FollowResult r;
        {
          py::gil_scoped_release release;
          sim::SimulatedMachine machine(sc);
          PathFollower pf(machine.kinematics(), follower);
          r = pf.follow(machine, path);
        }
        return followResultDict(r);
      },
      py::arg("path"), py::arg("friction") = "dry", py::arg("slope_deg") = 0.0, py::arg("slope_azimuth_rad") = 0.0,
      py::arg("follower") = PathFollowerConfig{}, py::arg("start") = py::none(),
      py::arg("obstacles") = std::vector<double>{},
      "Drives `path` with the chassis controller on the MuJoCo machine (plane terrain with the given slope\n"
      "falling towards slope_azimuth_rad, 'dry' or 'wet' ground). Returns a dict: status, mean/std/max x-y\n"
      "error, distances, cusps, 'balance' (roll/pitch RMS, wheel loads, contact losses, leg forces) and the\n"
      "trajectory (N, 7: time, x, y, yaw, speed, error, segment). `obstacles`: flat [x, y, radius, height] per\n"
      "cylinder (stumps, map frame); follower.balance_chassis runs the chassis balancer while driving.");
}
