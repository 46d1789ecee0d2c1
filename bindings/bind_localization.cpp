// Python bindings of sylva::localization (part A): voxel maps, point-to-plane ICP,
// deskewing, the map-based localizer and re-localization. Part B (odometry, map
// building) registers itself in bindings/localization/bind_localization_mapping.cpp.
#include <memory>

#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/localization/deskew.hpp"
#include "sylva/localization/icp_localizer.hpp"
#include "sylva/localization/point_to_plane_icp.hpp"
#include "sylva/localization/relocalizer.hpp"
#include "sylva/localization/voxel_map.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::localization;

namespace {

using Array3 = py::array_t<double, py::array::c_style | py::array::forcecast>;

// (N, 3) array -> 3 x N matrix; ValueError naming `what` for a wrong shape.
Eigen::Matrix3Xd pointsFromArray(const Array3& a, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw InvalidArgument(std::string(what) + ": expected an (N, 3) array, got ndim=" + std::to_string(a.ndim()));
  const auto n = static_cast<Eigen::Index>(a.shape(0));
  Eigen::Matrix3Xd m(3, n);
  const double* d = a.data();
  for (Eigen::Index i = 0; i < n; ++i) m.col(i) = Eigen::Vector3d(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
  return m;
}

Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> toRows(const Eigen::Matrix3Xd& m) { return m.transpose(); }

py::dict healthDict(const IcpHealth& h) {
  py::dict d;
  d["converged"] = h.converged;
  d["too_few_correspondences"] = h.too_few_correspondences;
  d["low_overlap"] = h.low_overlap;
  d["high_residual"] = h.high_residual;
  d["degenerate"] = h.degenerate;
  d["pose_jump"] = h.pose_jump;
  return d;
}

}  // namespace

void bind_localization(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Scan-to-map localization: voxel maps, point-to-plane ICP with health checks, deskewing, "
            "IcpLocalizer and re-localization (paper Sec. 5).";

  m.def("voxel_downsample", [](const Array3& pts, double voxel) { return toRows(voxelDownsample(pointsFromArray(pts, "points"), voxel)); },
        py::arg("points"), py::arg("voxel_size_m"), "Centroid per occupied voxel of an (N, 3) array.");

  py::class_<VoxelMapConfig> vmc(m, "VoxelMapConfig", "Voxel size and normal estimation of a VoxelMap.");
  vmc.def(py::init<>())
      .def_readwrite("voxel_size_m", &VoxelMapConfig::voxel_size_m)
      .def_readwrite("normal_neighbours", &VoxelMapConfig::normal_neighbours)
      .def_readwrite("normal_radius_m", &VoxelMapConfig::normal_radius_m);
  bindings::addConfigYaml(vmc);

  py::class_<VoxelMap, std::shared_ptr<VoxelMap>>(m, "VoxelMap",
                                                  "Voxel centroids with normals and a k-d tree (ICP target).")
      .def(py::init([] { return std::make_shared<VoxelMap>(); }), "An empty map.")
      .def_static("build", [](const PointCloud& c, const VoxelMapConfig& cfg) { return std::make_shared<VoxelMap>(VoxelMap::build(c, cfg)); },
                  py::arg("cloud"), py::arg("config") = VoxelMapConfig())
      .def_static("from_points", [](const Array3& p, const VoxelMapConfig& cfg) {
                    return std::make_shared<VoxelMap>(VoxelMap::build(pointsFromArray(p, "points"), cfg)); },
                  py::arg("points"), py::arg("config") = VoxelMapConfig())
      .def("__len__", &VoxelMap::size)
      .def_property_readonly("size", &VoxelMap::size)
      .def_property_readonly("points", [](const VoxelMap& v) { return toRows(v.points()); })
      .def_property_readonly("normals", [](const VoxelMap& v) { return toRows(v.normals()); })
      .def_property_readonly("normal_valid", &VoxelMap::normalValid)
      .def_property_readonly("planarity", &VoxelMap::planarity)
      .def_property_readonly("origin", &VoxelMap::origin)
      .def_property_readonly("config", &VoxelMap::config)
      .def("nearest", [](const VoxelMap& v, const Eigen::Vector3d& q) -> py::object {
             std::size_t i = 0;
             double d2 = 0;
             if (!v.nearest(q, i, d2)) return py::none();
             return py::make_tuple(i, std::sqrt(d2)); },
           py::arg("query"), "(index, distance_m) of the nearest centroid, None for an empty map.")
      .def("knn", [](const VoxelMap& v, const Eigen::Vector3d& q, std::size_t k) { return v.knn(q, k); },
           py::arg("query"), py::arg("k"));

  py::enum_<IcpStatus>(m, "IcpStatus")
      .value("OK", IcpStatus::Ok)
      .value("NOT_CONVERGED", IcpStatus::NotConverged)
      .value("TOO_FEW_CORRESPONDENCES", IcpStatus::TooFewCorrespondences)
      .value("LOW_OVERLAP", IcpStatus::LowOverlap)
      .value("HIGH_RESIDUAL", IcpStatus::HighResidual)
      .value("DEGENERATE", IcpStatus::Degenerate)
      .value("POSE_JUMP", IcpStatus::PoseJump)
      .value("INVALID_INPUT", IcpStatus::InvalidInput);

  py::class_<IcpConfig> ic(m, "IcpConfig", "Point-to-plane ICP: iterations, kernel, convergence and health thresholds.");
  ic.def(py::init<>())
      .def_readwrite("max_iterations", &IcpConfig::max_iterations)
      .def_readwrite("max_correspondence_distance_m", &IcpConfig::max_correspondence_distance_m)
      .def_readwrite("robust_kernel", &IcpConfig::robust_kernel)
      .def_readwrite("kernel_scale_m", &IcpConfig::kernel_scale_m)
      .def_readwrite("convergence_translation_m", &IcpConfig::convergence_translation_m)
      .def_readwrite("convergence_rotation_rad", &IcpConfig::convergence_rotation_rad)
      .def_readwrite("min_correspondences", &IcpConfig::min_correspondences)
      .def_readwrite("inlier_distance_m", &IcpConfig::inlier_distance_m)
      .def_readwrite("min_inlier_ratio", &IcpConfig::min_inlier_ratio)
      .def_readwrite("max_rmse_m", &IcpConfig::max_rmse_m)
      .def_readwrite("min_translation_information", &IcpConfig::min_translation_information)
      .def_readwrite("min_rotation_information_m2", &IcpConfig::min_rotation_information_m2)
      .def_readwrite("max_pose_jump_m", &IcpConfig::max_pose_jump_m)
      .def_readwrite("max_pose_jump_rad", &IcpConfig::max_pose_jump_rad)
      .def_readwrite("min_planarity", &IcpConfig::min_planarity);
  bindings::addConfigYaml(ic);

  py::class_<IcpResult>(m, "IcpResult", "Outcome of one ICP alignment with its health checks.")
      .def_readonly("status", &IcpResult::status)
      .def_property_readonly("status_name", [](const IcpResult& r) { return std::string(icpStatusName(r.status)); },
                             "The status as a lower-case name.")
      .def_readonly("pose", &IcpResult::pose)
      .def_readonly("covariance", &IcpResult::covariance)
      .def_readonly("hessian", &IcpResult::hessian)
      .def_readonly("iterations", &IcpResult::iterations)
      .def_readonly("correspondences", &IcpResult::correspondences)
      .def_readonly("inlier_ratio", &IcpResult::inlier_ratio)
      .def_readonly("rmse_m", &IcpResult::rmse_m)
      .def_readonly("fitness_m", &IcpResult::fitness_m)
      .def_readonly("translation_eigenvalues", &IcpResult::translation_eigenvalues)
      .def_readonly("rotation_eigenvalues", &IcpResult::rotation_eigenvalues)
      .def_readonly("weakest_direction", &IcpResult::weakest_direction)
      .def_readonly("jump_m", &IcpResult::jump_m)
      .def_readonly("jump_rad", &IcpResult::jump_rad)
      .def_readonly("last_step_m", &IcpResult::last_step_m)
      .def_readonly("last_step_rad", &IcpResult::last_step_rad)
      .def_property_readonly("health", [](const IcpResult& r) { return healthDict(r.health); })
      .def("ok", &IcpResult::ok)
      .def("__repr__", [](const IcpResult& r) {
        return "IcpResult(status=" + std::string(icpStatusName(r.status)) + ", iterations=" +
               std::to_string(r.iterations) + ", inlier_ratio=" + std::to_string(r.inlier_ratio) +
               ", rmse_m=" + std::to_string(r.rmse_m) + ")";
      });

  py::class_<PointToPlaneIcp>(m, "PointToPlaneIcp", "Point-to-plane ICP against a VoxelMap.")
      .def(py::init<IcpConfig>(), py::arg("config") = IcpConfig())
      .def_property_readonly("config", &PointToPlaneIcp::config)
      .def("align", [](const PointToPlaneIcp& icp, const VoxelMap& map, const Array3& src, const Pose3& guess) {
             const Eigen::Matrix3Xd p = pointsFromArray(src, "source");
             py::gil_scoped_release release;
             return icp.align(map, p, guess); },
           py::arg("target"), py::arg("source"), py::arg("initial_guess") = Pose3(),
           "Aligns an (N, 3) source array (source frame) to the map; returns an IcpResult.")
      .def("align_cloud", [](const PointToPlaneIcp& icp, const VoxelMap& map, const PointCloud& src, const Pose3& guess) {
             py::gil_scoped_release release;
             return icp.align(map, src, guess); },
           py::arg("target"), py::arg("source"), py::arg("initial_guess") = Pose3(),
           "Aligns a PointCloud (its origin relative to the map's origin is honoured).");

  // Deskewing.
  py::class_<SensorMotion>(m, "SensorMotion", "Constant-velocity sensor motion between two timed poses.")
      .def(py::init<>())
      .def(py::init<const Pose3&, double, const Pose3&, double>(), py::arg("pose_a"), py::arg("time_a_s"),
           py::arg("pose_b"), py::arg("time_b_s"))
      .def_static("from_velocity", &SensorMotion::fromVelocity, py::arg("linear_mps"), py::arg("angular_radps"))
      .def("pose_at", &SensorMotion::poseAt, py::arg("time_s"))
      .def("relative", &SensorMotion::relative, py::arg("from_s"), py::arg("to_s"))
      .def_property_readonly("is_static", &SensorMotion::isStatic);
  py::class_<GyroStream>(m, "GyroStream", "Angular-rate samples of a gyro mounted with the LiDAR (sensor frame, rad/s).")
      .def(py::init<>())
      .def(py::init<Eigen::VectorXd, Eigen::MatrixX3d, std::string, double>(), py::arg("time_s"), py::arg("rate_radps"),
           py::arg("name") = std::string("gyro stream"), py::arg("max_gap_s") = GyroStream::kDefaultMaxGapS)
      .def_property_readonly("empty", &GyroStream::empty)
      .def("__len__", &GyroStream::size)
      .def_property_readonly("name", &GyroStream::name)
      .def_property_readonly("times", &GyroStream::times)
      .def_property_readonly("rates", &GyroStream::rates)
      .def("start_time", &GyroStream::startTime)
      .def("end_time", &GyroStream::endTime)
      .def("covers", &GyroStream::covers, py::arg("from_s"), py::arg("to_s"))
      .def("attitude", [](const GyroStream& g, double t) { return Pose3(Eigen::Vector3d::Zero(), g.attitude(t)); },
           py::arg("time_s"), "The integrated attitude at time_s relative to the first sample's, as a rotation-only Pose3.")
      .def("rotation", [](const GyroStream& g, double a, double b) { return Pose3(Eigen::Vector3d::Zero(), g.rotation(a, b)); },
           py::arg("from_s"), py::arg("to_s"),
           "The sensor frame at to_s in the sensor frame at from_s (integrated), as a rotation-only Pose3.");
  m.def("deskew_scan", [](const PointCloud& scan, const SensorMotion& motion, double t) {
          py::gil_scoped_release release;
          return deskewScan(scan, motion, t); },
        py::arg("scan"), py::arg("motion"), py::arg("reference_time_s"),
        "Re-expresses every point (sensor frame at its own timestamp) in the sensor frame at reference_time_s.");
  m.def("deskew_scan_with_gyro", [](const PointCloud& scan, const SensorMotion& motion, const GyroStream& gyro, double t) {
          py::gil_scoped_release release;
          return deskewScan(scan, motion, gyro, t); },
        py::arg("scan"), py::arg("motion"), py::arg("gyro"), py::arg("reference_time_s"),
        "deskew_scan with the rotation integrated from the gyro stream and the translation from the motion.");

  // Localizer.
  py::class_<IcpLocalizerConfig> lc(m, "IcpLocalizerConfig", "Scan preprocessing, ICP and failure handling of the IcpLocalizer.");
  lc.def(py::init<>())
      .def_readwrite("scan_voxel_size_m", &IcpLocalizerConfig::scan_voxel_size_m)
      .def_readwrite("max_scan_points", &IcpLocalizerConfig::max_scan_points)
      .def_readwrite("min_range_m", &IcpLocalizerConfig::min_range_m)
      .def_readwrite("max_range_m", &IcpLocalizerConfig::max_range_m)
      .def_readwrite("deskew", &IcpLocalizerConfig::deskew)
      .def_readwrite("accept_not_converged", &IcpLocalizerConfig::accept_not_converged)
      .def_readwrite("not_converged_max_step_m", &IcpLocalizerConfig::not_converged_max_step_m)
      .def_readwrite("not_converged_max_step_rad", &IcpLocalizerConfig::not_converged_max_step_rad)
      .def_readwrite("estimate_sweep_motion", &IcpLocalizerConfig::estimate_sweep_motion)
      .def_readwrite("sweep_check_inlier_ratio", &IcpLocalizerConfig::sweep_check_inlier_ratio)
      .def_readwrite("sweep_check_rmse_m", &IcpLocalizerConfig::sweep_check_rmse_m)
      .def_readwrite("sweep_check_tilt_rad", &IcpLocalizerConfig::sweep_check_tilt_rad)
      .def_readwrite("sweep_min_inlier_ratio", &IcpLocalizerConfig::sweep_min_inlier_ratio)
      .def_readwrite("sweep_motion_sigma_m", &IcpLocalizerConfig::sweep_motion_sigma_m)
      .def_readwrite("sweep_motion_sigma_rad", &IcpLocalizerConfig::sweep_motion_sigma_rad)
      .def_readwrite("partial_when_degenerate", &IcpLocalizerConfig::partial_when_degenerate)
      .def_readwrite("max_consecutive_failures", &IcpLocalizerConfig::max_consecutive_failures)
      .def_readwrite("prediction_translation_variance_m2", &IcpLocalizerConfig::prediction_translation_variance_m2)
      .def_readwrite("prediction_rotation_variance_rad2", &IcpLocalizerConfig::prediction_rotation_variance_rad2)
      .def_readwrite("icp", &IcpLocalizerConfig::icp);
  bindings::addConfigYaml(lc);

  py::enum_<LocalizationStatus>(m, "LocalizationStatus")
      .value("OK", LocalizationStatus::Ok)
      .value("LOW_CONFIDENCE", LocalizationStatus::LowConfidence)
      .value("LOST", LocalizationStatus::Lost)
      .value("NOT_INITIALIZED", LocalizationStatus::NotInitialized)
      .value("PARTIAL", LocalizationStatus::Partial);

  py::class_<LocalizationResult>(m, "LocalizationResult", "Outcome of IcpLocalizer.update.")
      .def_readonly("status", &LocalizationResult::status)
      .def_property_readonly("status_name", [](const LocalizationResult& r) { return std::string(localizationStatusName(r.status)); },
                             "The status as a lower-case name.")
      .def_readonly("pose", &LocalizationResult::pose)
      .def_readonly("covariance", &LocalizationResult::covariance)
      .def_readonly("prediction", &LocalizationResult::prediction)
      .def_readonly("icp", &LocalizationResult::icp)
      .def_readonly("scan_points_used", &LocalizationResult::scan_points_used)
      .def_readonly("sweep_estimated", &LocalizationResult::sweep_estimated)
      .def_readonly("unconstrained_direction", &LocalizationResult::unconstrained_direction)
      .def_readonly("consecutive_failures", &LocalizationResult::consecutive_failures)
      .def_readonly("time_ms", &LocalizationResult::time_ms)
      .def("ok", &LocalizationResult::ok);

  py::class_<IcpLocalizer>(m, "IcpLocalizer", "Scan-to-map localization with health checks (paper Sec. 5).")
      .def(py::init([](std::shared_ptr<VoxelMap> map, const IcpLocalizerConfig& c) { return IcpLocalizer(std::move(map), c); }), py::arg("map"),
           py::arg("config") = IcpLocalizerConfig())
      .def_property_readonly("config", &IcpLocalizer::config)
      .def("initialize", &IcpLocalizer::initialize, py::arg("pose"), py::arg("time_s"),
           py::arg("odometry_pose") = std::optional<Pose3>())
      .def_property_readonly("initialized", &IcpLocalizer::initialized)
      .def_property_readonly("pose", &IcpLocalizer::pose)
      .def("update", [](IcpLocalizer& l, const PointCloud& scan, double t, const std::optional<Pose3>& odo) {
             py::gil_scoped_release release;
             return l.update(scan, t, odo); },
           py::arg("scan"), py::arg("time_s"), py::arg("odometry_pose") = std::optional<Pose3>());

  // Re-localization.
  py::class_<RelocalizerConfig> rc(m, "RelocalizerConfig", "Candidate grid, coarse and fine levels of the Relocalizer.");
  rc.def(py::init<>())
      .def_readwrite("search_radius_m", &RelocalizerConfig::search_radius_m)
      .def_readwrite("grid_step_m", &RelocalizerConfig::grid_step_m)
      .def_readwrite("yaw_steps", &RelocalizerConfig::yaw_steps)
      .def_readwrite("coarse_voxel_size_m", &RelocalizerConfig::coarse_voxel_size_m)
      .def_readwrite("max_scan_points", &RelocalizerConfig::max_scan_points)
      .def_readwrite("score_distance_m", &RelocalizerConfig::score_distance_m)
      .def_readwrite("coarse_candidates", &RelocalizerConfig::coarse_candidates)
      .def_readwrite("fine_candidates", &RelocalizerConfig::fine_candidates)
      .def_readwrite("fine_voxel_size_m", &RelocalizerConfig::fine_voxel_size_m)
      .def_readwrite("fine_max_scan_points", &RelocalizerConfig::fine_max_scan_points)
      .def_readwrite("min_range_m", &RelocalizerConfig::min_range_m)
      .def_readwrite("max_range_m", &RelocalizerConfig::max_range_m)
      .def_readwrite("min_inlier_ratio", &RelocalizerConfig::min_inlier_ratio)
      .def_readwrite("min_structure_ratio", &RelocalizerConfig::min_structure_ratio)
      .def_readwrite("min_ambiguity_margin", &RelocalizerConfig::min_ambiguity_margin);
  bindings::addConfigYaml(rc);

  py::enum_<RelocalizationStatus>(m, "RelocalizationStatus")
      .value("OK", RelocalizationStatus::Ok)
      .value("AMBIGUOUS", RelocalizationStatus::Ambiguous)
      .value("FAILED", RelocalizationStatus::Failed)
      .value("INVALID_INPUT", RelocalizationStatus::InvalidInput);

  py::class_<RelocalizationResult>(m, "RelocalizationResult", "Outcome of Relocalizer.relocalize.")
      .def_readonly("status", &RelocalizationResult::status)
      .def_property_readonly("status_name", [](const RelocalizationResult& r) { return std::string(relocalizationStatusName(r.status)); },
                             "The status as a lower-case name.")
      .def_readonly("pose", &RelocalizationResult::pose)
      .def_readonly("icp", &RelocalizationResult::icp)
      .def_readonly("candidates_scored", &RelocalizationResult::candidates_scored)
      .def_readonly("best_score", &RelocalizationResult::best_score)
      .def_readonly("runner_up_inlier_ratio", &RelocalizationResult::runner_up_inlier_ratio)
      .def_readonly("structure_ratio", &RelocalizationResult::structure_ratio)
      .def_readonly("time_ms", &RelocalizationResult::time_ms)
      .def("ok", &RelocalizationResult::ok);

  py::class_<Relocalizer>(m, "Relocalizer", "Re-localization from a coarse pose by a candidate search + coarse/fine ICP.")
      .def(py::init([](std::shared_ptr<VoxelMap> map, const RelocalizerConfig& c) { return Relocalizer(std::move(map), c); }), py::arg("map"),
           py::arg("config") = RelocalizerConfig())
      .def_property_readonly("config", &Relocalizer::config)
      .def("relocalize", [](const Relocalizer& r, const PointCloud& scan, const Pose3& guess) {
             py::gil_scoped_release release;
             return r.relocalize(scan, guess); },
           py::arg("scan"), py::arg("coarse_guess"));
}
