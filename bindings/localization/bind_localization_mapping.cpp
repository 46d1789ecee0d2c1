// Python bindings of sylva::localization part B: LiDAR odometry, the pose graph, the map
// builder and the scans directory. Registered after bind_localization (part A), whose
// VoxelMapConfig / IcpConfig / IcpStatus types these configs nest.
#include <optional>

#include "bind_common.hpp"
#include "sylva/localization/lidar_odometry.hpp"
#include "sylva/localization/map_builder.hpp"
#include "sylva/localization/pose_graph.hpp"
#include "sylva/localization/scan_directory.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::localization;

namespace {
py::list stampedList(const std::vector<StampedPose>& v) {
  py::list l;
  for (const StampedPose& p : v) l.append(p);
  return l;
}
}  // namespace

void bind_localization_mapping(py::module_& m) {
  // --- scans directory ---------------------------------------------------------------
  py::class_<StampedPose>(m, "StampedPose", "A scan's pose: scan index, start time (s) and sensor pose.")
      .def(py::init<>())
      .def(py::init([](std::size_t index, double time_s, const Pose3& pose) { return StampedPose{index, time_s, pose}; }),
           py::arg("index"), py::arg("time_s"), py::arg("pose"))
      .def_readwrite("index", &StampedPose::index)
      .def_readwrite("time_s", &StampedPose::time_s)
      .def_readwrite("pose", &StampedPose::pose);
  m.def("read_pose_csv", &readPoseCsv, py::arg("path"), "Reads index,time_s,x,y,z,qx,qy,qz,qw rows.");
  m.def("write_pose_csv", &writePoseCsv, py::arg("path"), py::arg("poses"));
  m.def("scan_file_name", &scanFileName, py::arg("index"));
  py::class_<ScanDirectory>(m, "ScanDirectory", "A scans directory: scan_NNNNNN.las + trajectory.csv / odometry.csv.")
      .def_static("open", &ScanDirectory::open, py::arg("directory"))
      .def_property_readonly("directory", &ScanDirectory::directory)
      .def("__len__", &ScanDirectory::size)
      .def("size", &ScanDirectory::size)
      .def_property_readonly("indices", &ScanDirectory::indices)
      .def("scan_path", &ScanDirectory::scanPath, py::arg("i"))
      .def("read_scan", &ScanDirectory::readScan, py::arg("i"), py::call_guard<py::gil_scoped_release>())
      .def("has_trajectory", &ScanDirectory::hasTrajectory)
      .def("has_odometry", &ScanDirectory::hasOdometry)
      .def("has_gyro", &ScanDirectory::hasGyro)
      .def("gyro", &ScanDirectory::gyro)
      .def("trajectory", [](const ScanDirectory& d) { return stampedList(d.trajectory()); })
      .def("odometry", [](const ScanDirectory& d) { return stampedList(d.odometry()); });
  m.def("write_scan_directory", &writeScanDirectory, py::arg("directory"), py::arg("scans"), py::arg("time_s"),
        py::arg("trajectory") = std::vector<Pose3>{}, py::arg("odometry") = std::vector<Pose3>{},
        py::arg("gyro") = GyroStream(), py::call_guard<py::gil_scoped_release>(),
        "Writes scans (LAS 1.4, gps_time), the pose CSVs and gyro.csv.");
  m.def("read_gyro_csv", &readGyroCsv, py::arg("path"), "Reads time_s,wx,wy,wz rows into a GyroStream.");
  m.def("write_gyro_csv", &writeGyroCsv, py::arg("path"), py::arg("gyro"));

  // --- pose graph ----------------------------------------------------------------------
  py::class_<PoseGraphConfig> pgc(m, "PoseGraphConfig", "Ceres settings and the robust loss of loop edges.");
  pgc.def(py::init<>())
      .def_readwrite("max_iterations", &PoseGraphConfig::max_iterations)
      .def_readwrite("loop_loss", &PoseGraphConfig::loop_loss)
      .def_readwrite("loop_loss_scale", &PoseGraphConfig::loop_loss_scale)
      .def_readwrite("function_tolerance", &PoseGraphConfig::function_tolerance);
  bindings::addConfigYaml(pgc);
  py::class_<PoseGraphResult>(m, "PoseGraphResult", "Outcome of PoseGraph.optimize.")
      .def_readonly("converged", &PoseGraphResult::converged)
      .def_readonly("iterations", &PoseGraphResult::iterations)
      .def_readonly("initial_cost", &PoseGraphResult::initial_cost)
      .def_readonly("final_cost", &PoseGraphResult::final_cost)
      .def_readonly("message", &PoseGraphResult::message);
  py::class_<PoseGraph>(m, "PoseGraph", "SE(3) pose graph (relative-pose edges, robust loops, gravity priors).")
      .def(py::init<>())
      .def("add_node", &PoseGraph::addNode, py::arg("initial"))
      .def("add_edge",
           [](PoseGraph& g, std::size_t from, std::size_t to, const Pose3& meas, const PoseGraphMatrix6d& info, bool loop) {
             PoseGraphEdge e;
             e.from = from;
             e.to = to;
             e.measurement = meas;
             e.information = info;
             e.loop_closure = loop;
             return g.addEdge(e);
           },
           py::arg("from_node"), py::arg("to_node"), py::arg("measurement"),
           py::arg("information") = PoseGraphMatrix6d::Identity(), py::arg("loop_closure") = false)
      .def("add_gravity_prior", &PoseGraph::addGravityPrior, py::arg("node"), py::arg("up_in_node"), py::arg("sigma_rad"))
      .def("set_fixed", &PoseGraph::setFixed, py::arg("node"), py::arg("fixed") = true)
      .def("node_count", &PoseGraph::nodeCount)
      .def("edge_count", &PoseGraph::edgeCount)
      .def("poses", &PoseGraph::poses)
      .def("edge_error", &PoseGraph::edgeError, py::arg("edge"))
      .def("optimize", &PoseGraph::optimize, py::arg("config") = PoseGraphConfig(), py::call_guard<py::gil_scoped_release>());

  // --- odometry ------------------------------------------------------------------------
  py::class_<LidarOdometryConfig> oc(m, "LidarOdometryConfig", "Scan-to-local-map LiDAR odometry settings.");
  oc.def(py::init<>())
      .def_readwrite("min_range_m", &LidarOdometryConfig::min_range_m)
      .def_readwrite("max_range_m", &LidarOdometryConfig::max_range_m)
      .def_readwrite("scan_voxel_size_m", &LidarOdometryConfig::scan_voxel_size_m)
      .def_readwrite("keyframe_distance_m", &LidarOdometryConfig::keyframe_distance_m)
      .def_readwrite("keyframe_angle_rad", &LidarOdometryConfig::keyframe_angle_rad)
      .def_readwrite("local_map_keyframes", &LidarOdometryConfig::local_map_keyframes)
      .def_readwrite("deskew", &LidarOdometryConfig::deskew)
      .def_readwrite("deskew_rotation_max_interval_s", &LidarOdometryConfig::deskew_rotation_max_interval_s)
      .def_readwrite("estimate_sweep_rotation", &LidarOdometryConfig::estimate_sweep_rotation)
      .def_readwrite("local_map", &LidarOdometryConfig::local_map)
      .def_readwrite("icp", &LidarOdometryConfig::icp);
  bindings::addConfigYaml(oc);
  py::class_<OdometryStep>(m, "OdometryStep", "Result of LidarOdometry.add_scan.")
      .def_readonly("status", &OdometryStep::status)
      .def_readonly("registered", &OdometryStep::registered)
      .def_readonly("keyframe", &OdometryStep::keyframe)
      .def_readonly("pose", &OdometryStep::pose)
      .def_readonly("initial_guess", &OdometryStep::initial_guess)
      .def_readonly("covariance", &OdometryStep::covariance)
      .def_readonly("iterations", &OdometryStep::iterations)
      .def_readonly("rmse_m", &OdometryStep::rmse_m)
      .def_readonly("inlier_ratio", &OdometryStep::inlier_ratio)
      .def_readonly("source_points", &OdometryStep::source_points);
  py::class_<LidarOdometry>(m, "LidarOdometry", "Scan-to-local-map LiDAR odometry (deskew + point-to-plane ICP).")
      .def(py::init<LidarOdometryConfig>(), py::arg("config") = LidarOdometryConfig())
      .def("add_scan", &LidarOdometry::addScan, py::arg("scan"), py::arg("time_s"), py::arg("prior") = std::nullopt,
           py::call_guard<py::gil_scoped_release>())
      .def("set_gyro", &LidarOdometry::setGyro, py::arg("gyro"))
      .def("has_gyro", &LidarOdometry::hasGyro)
      .def("poses", &LidarOdometry::poses)
      .def("times", &LidarOdometry::times)
      .def("failures", &LidarOdometry::failures);

  // --- map builder ---------------------------------------------------------------------
  py::class_<MapBuilderConfig> mc(m, "MapBuilderConfig", "Odometry, loop closure, pose graph and map settings.");
  mc.def(py::init<>())
      .def_readwrite("odometry", &MapBuilderConfig::odometry)
      .def_readwrite("odometry_sigma_translation_m", &MapBuilderConfig::odometry_sigma_translation_m)
      .def_readwrite("odometry_sigma_rotation_rad", &MapBuilderConfig::odometry_sigma_rotation_rad)
      .def_readwrite("loop_sigma_translation_m", &MapBuilderConfig::loop_sigma_translation_m)
      .def_readwrite("loop_sigma_rotation_rad", &MapBuilderConfig::loop_sigma_rotation_rad)
      .def_readwrite("gravity_sigma_rad", &MapBuilderConfig::gravity_sigma_rad)
      .def_readwrite("anchor_first_scan", &MapBuilderConfig::anchor_first_scan)
      .def_readwrite("anchor_submap_scans", &MapBuilderConfig::anchor_submap_scans)
      .def_readwrite("loop_closure", &MapBuilderConfig::loop_closure)
      .def_readwrite("loop_search_radius_m", &MapBuilderConfig::loop_search_radius_m)
      .def_readwrite("loop_min_travel_m", &MapBuilderConfig::loop_min_travel_m)
      .def_readwrite("loop_stride", &MapBuilderConfig::loop_stride)
      .def_readwrite("loop_candidates", &MapBuilderConfig::loop_candidates)
      .def_readwrite("loop_candidate_separation_m", &MapBuilderConfig::loop_candidate_separation_m)
      .def_readwrite("loop_submap_half_width", &MapBuilderConfig::loop_submap_half_width)
      .def_readwrite("loop_rounds", &MapBuilderConfig::loop_rounds)
      .def_readwrite("loop_icp", &MapBuilderConfig::loop_icp)
      .def_readwrite("loop_refine_icp", &MapBuilderConfig::loop_refine_icp)
      .def_readwrite("loop_max_rmse_m", &MapBuilderConfig::loop_max_rmse_m)
      .def_readwrite("loop_min_inlier_ratio", &MapBuilderConfig::loop_min_inlier_ratio)
      .def_readwrite("loop_outlier_chi", &MapBuilderConfig::loop_outlier_chi)
      .def_readwrite("graph", &MapBuilderConfig::graph)
      .def_readwrite("map_voxel_size_m", &MapBuilderConfig::map_voxel_size_m)
      .def_readwrite("map_max_range_m", &MapBuilderConfig::map_max_range_m);
  bindings::addConfigYaml(mc);
  py::class_<LoopClosure>(m, "LoopClosure", "An accepted loop closure (edge from an earlier to a later scan).")
      .def_readonly("from_scan", &LoopClosure::from, "The earlier scan (submap centre).")
      .def_readonly("to_scan", &LoopClosure::to, "The later scan.")
      .def_readonly("measurement", &LoopClosure::measurement)
      .def_readonly("rmse_m", &LoopClosure::rmse_m)
      .def_readonly("inlier_ratio", &LoopClosure::inlier_ratio)
      .def_readonly("round", &LoopClosure::round)
      .def_readonly("kept", &LoopClosure::kept);
  py::class_<MapBuildReport>(m, "MapBuildReport", "What the map builder did.")
      .def_readonly("scans", &MapBuildReport::scans)
      .def_readonly("odometry_failures", &MapBuildReport::odometry_failures)
      .def_readonly("loop_candidates", &MapBuildReport::loop_candidates)
      .def_readonly("loops_accepted", &MapBuildReport::loops_accepted)
      .def_readonly("loops_rejected_outlier", &MapBuildReport::loops_rejected_outlier)
      .def_readonly("loops", &MapBuildReport::loops)
      .def_readonly("graph", &MapBuildReport::graph)
      .def_readonly("odometry_time_s", &MapBuildReport::odometry_time_s)
      .def_readonly("loop_time_s", &MapBuildReport::loop_time_s)
      .def_readonly("optimization_time_s", &MapBuildReport::optimization_time_s)
      .def_readonly("trajectory_length_m", &MapBuildReport::trajectory_length_m)
      .def_readonly("first_scan_anchored", &MapBuildReport::first_scan_anchored)
      .def_readonly("first_scan_correction_m", &MapBuildReport::first_scan_correction_m)
      .def_readonly("first_scan_correction_rad", &MapBuildReport::first_scan_correction_rad);
  py::class_<MapBuilder>(m, "MapBuilder", "Offline map building: odometry, loop closures, pose graph, map cloud.")
      .def(py::init<MapBuilderConfig>(), py::arg("config") = MapBuilderConfig())
      .def("add_scan", &MapBuilder::addScan, py::arg("scan"), py::arg("time_s"), py::arg("prior") = std::nullopt,
           py::call_guard<py::gil_scoped_release>())
      .def("set_gyro", &MapBuilder::setGyro, py::arg("gyro"))
      .def("has_gyro", &MapBuilder::hasGyro)
      .def("__len__", &MapBuilder::size)
      .def("optimize", &MapBuilder::optimize, py::arg("progress") = ProgressCallback(),
           py::call_guard<py::gil_scoped_release>())
      .def("poses", &MapBuilder::poses)
      .def("odometry_poses", &MapBuilder::odometryPoses)
      .def("times", &MapBuilder::times)
      .def("report", &MapBuilder::report)
      .def("build_map", &MapBuilder::buildMap, py::call_guard<py::gil_scoped_release>());
  py::class_<MapBuildOutput>(m, "MapBuildOutput", "Map cloud, poses and report of build_map_from_directory.")
      .def_readonly("map", &MapBuildOutput::map)
      .def_readonly("poses", &MapBuildOutput::poses)
      .def_readonly("odometry_poses", &MapBuildOutput::odometry_poses)
      .def_readonly("times", &MapBuildOutput::times)
      .def_readonly("report", &MapBuildOutput::report);
  m.def("build_map_from_directory", &buildMapFromDirectory, py::arg("directory"), py::arg("config") = MapBuilderConfig(),
        py::arg("use_odometry_prior") = true, py::arg("progress") = ProgressCallback(), py::arg("use_gyro") = true,
        py::call_guard<py::gil_scoped_release>(), "The whole map-building pipeline over a ScanDirectory.");
  m.def("trajectory_alignment", &trajectoryAlignment, py::arg("estimate"), py::arg("truth"),
        "The rigid Horn/Umeyama transform (Pose3) that best maps the estimate's positions onto the truth's.");
  m.def("absolute_trajectory_error", &absoluteTrajectoryError, py::arg("estimate"), py::arg("truth"), py::arg("align") = true,
        "RMSE of positions (m) after a rigid Horn/Umeyama alignment (or none).");
}
