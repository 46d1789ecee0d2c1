// Offline map building: odometry, loop closures by submap registration, pose graph, map.
#include "sylva/localization/map_builder.hpp"

#include <tbb/parallel_for.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/localization/voxel_map.hpp"

namespace sylva::localization {

IcpConfig MapBuilderConfig::defaultLoopIcp() {
  IcpConfig c;
  c.max_iterations = 50;
  // Drift before a loop can reach a metre over ~100 m of walk: a wide basin, and a wide
  // jump limit (the guess is the drifted estimate, so a large correction is expected).
  c.max_correspondence_distance_m = 2.0;
  c.max_pose_jump_m = 4.0;
  c.max_pose_jump_rad = 0.6;
  c.min_inlier_ratio = 0.5;
  c.max_rmse_m = 0.1;
  return c;
}

IcpConfig MapBuilderConfig::defaultLoopRefineIcp() {
  IcpConfig c = defaultLoopIcp();
  c.robust_kernel = "geman_mcclure";
  c.kernel_scale_m = 0.05;
  c.max_correspondence_distance_m = 0.5;
  c.max_pose_jump_m = 0.5;
  c.max_pose_jump_rad = 0.1;
  return c;
}

void MapBuilderConfig::visitFields(FieldVisitor& v) {
  v.nested("odometry", odometry);
  v.field("odometry_sigma_translation_m", odometry_sigma_translation_m);
  v.field("odometry_sigma_rotation_rad", odometry_sigma_rotation_rad);
  v.field("loop_sigma_translation_m", loop_sigma_translation_m);
  v.field("loop_sigma_rotation_rad", loop_sigma_rotation_rad);
  v.field("gravity_sigma_rad", gravity_sigma_rad);
  v.field("anchor_first_scan", anchor_first_scan);
  v.field("anchor_submap_scans", anchor_submap_scans);
  v.field("loop_closure", loop_closure);
  v.field("loop_search_radius_m", loop_search_radius_m);
  v.field("loop_min_travel_m", loop_min_travel_m);
  v.field("loop_stride", loop_stride);
  v.field("loop_candidates", loop_candidates);
  v.field("loop_candidate_separation_m", loop_candidate_separation_m);
  v.field("loop_submap_half_width", loop_submap_half_width);
  v.field("loop_rounds", loop_rounds);
  v.nested("loop_icp", loop_icp);
  v.nested("loop_refine_icp", loop_refine_icp);
  v.field("loop_max_rmse_m", loop_max_rmse_m);
  v.field("loop_min_inlier_ratio", loop_min_inlier_ratio);
  v.field("loop_outlier_chi", loop_outlier_chi);
  v.nested("graph", graph);
  v.field("map_voxel_size_m", map_voxel_size_m);
  v.field("map_max_range_m", map_max_range_m);
}

void MapBuilderConfig::validate() const {
  odometry.validate();
  const auto pos = [](double x, const char* name) {
    require(std::isfinite(x) && x > 0.0, std::string("MapBuilderConfig.") + name + " must be > 0");
  };
  pos(odometry_sigma_translation_m, "odometry_sigma_translation_m");
  pos(odometry_sigma_rotation_rad, "odometry_sigma_rotation_rad");
  pos(loop_sigma_translation_m, "loop_sigma_translation_m");
  pos(loop_sigma_rotation_rad, "loop_sigma_rotation_rad");
  pos(loop_search_radius_m, "loop_search_radius_m");
  require(std::isfinite(gravity_sigma_rad) && gravity_sigma_rad >= 0.0, "MapBuilderConfig.gravity_sigma_rad must be >= 0 (0 = off)");
  require(std::isfinite(loop_min_travel_m) && loop_min_travel_m >= 0.0, "MapBuilderConfig.loop_min_travel_m must be >= 0");
  require(anchor_submap_scans >= 1 && anchor_submap_scans <= 100, "MapBuilderConfig.anchor_submap_scans must be in [1, 100]");
  require(loop_stride >= 1, "MapBuilderConfig.loop_stride must be >= 1");
  require(loop_candidates >= 1, "MapBuilderConfig.loop_candidates must be >= 1");
  require(std::isfinite(loop_candidate_separation_m) && loop_candidate_separation_m >= 0.0,
          "MapBuilderConfig.loop_candidate_separation_m must be >= 0");
  require(loop_submap_half_width >= 0 && loop_submap_half_width <= 100, "MapBuilderConfig.loop_submap_half_width must be in [0, 100]");
  require(loop_rounds >= 1 && loop_rounds <= 10, "MapBuilderConfig.loop_rounds must be in [1, 10]");
  loop_icp.validate();
  loop_refine_icp.validate();
  pos(loop_max_rmse_m, "loop_max_rmse_m");
  require(std::isfinite(loop_min_inlier_ratio) && loop_min_inlier_ratio >= 0.0 && loop_min_inlier_ratio <= 1.0,
          "MapBuilderConfig.loop_min_inlier_ratio must be in [0, 1]");
  pos(loop_outlier_chi, "loop_outlier_chi");
  graph.validate();
  pos(map_voxel_size_m, "map_voxel_size_m");
  require(std::isfinite(map_max_range_m) && map_max_range_m > odometry.min_range_m,
          "MapBuilderConfig.map_max_range_m must be > odometry.min_range_m");
}

MapBuilder::MapBuilder(MapBuilderConfig config) : config_((config.validate(), std::move(config))), odometry_(config_.odometry) {}

OdometryStep MapBuilder::addScan(const PointCloud& scan, double time_s, const std::optional<Pose3>& prior) {
  const OdometryStep step = odometry_.addScan(scan, time_s, prior);
  storeScan(odometry_.lastDeskewedScan(), odometry_poses_.size());
  // The odometry deskews the first scan only once the second one is in: take that version.
  if (odometry_poses_.size() == 1) {
    storeScan(odometry_.firstDeskewedScan(), 0);
    first_scan_ = odometry_.firstDeskewedScan();
  }
  odometry_poses_.push_back(step.pose);
  poses_.push_back(step.pose);
  times_.push_back(time_s);
  registered_.push_back(step.registered || odometry_poses_.size() == 1);
  if (prior) {
    prior_up_.emplace_back(prior->rotation.conjugate() * Eigen::Vector3d::UnitZ());
  } else {
    prior_up_.emplace_back(std::nullopt);
  }
  return step;
}

void MapBuilder::storeScan(const PointCloud& deskewed, std::size_t index) {
  const Eigen::Matrix3Xd pts = toMatrix3X(deskewed);
  // Map points: cropped to the map range, at the map voxel size, as float (memory).
  std::vector<Eigen::Index> keep;
  const double r2 = config_.map_max_range_m * config_.map_max_range_m;
  for (Eigen::Index i = 0; i < pts.cols(); ++i)
    if (pts.col(i).squaredNorm() <= r2) keep.push_back(i);
  Eigen::Matrix3Xd cropped(3, static_cast<Eigen::Index>(keep.size()));
  for (std::size_t i = 0; i < keep.size(); ++i) cropped.col(static_cast<Eigen::Index>(i)) = pts.col(keep[i]);
  Eigen::Matrix3Xd src = voxelDownsample(pts, config_.odometry.scan_voxel_size_m);
  Eigen::Matrix3Xd tgt = voxelDownsample(pts, config_.odometry.local_map.voxel_size_m);
  Eigen::Matrix3Xf map = cropped.cols() > 0 ? Eigen::Matrix3Xf(voxelDownsample(cropped, config_.map_voxel_size_m).cast<float>())
                                            : Eigen::Matrix3Xf(3, 0);
  if (index == source_points_.size()) {
    source_points_.push_back(std::move(src));
    target_points_.push_back(std::move(tgt));
    map_points_.push_back(std::move(map));
  } else {
    source_points_[index] = std::move(src);
    target_points_[index] = std::move(tgt);
    map_points_[index] = std::move(map);
  }
}

namespace {

PoseGraphMatrix6d diagonalInformation(double sigma_t, double sigma_r) {
  PoseGraphMatrix6d info = PoseGraphMatrix6d::Zero();
  info.diagonal() << Eigen::Vector3d::Constant(1.0 / (sigma_t * sigma_t)), Eigen::Vector3d::Constant(1.0 / (sigma_r * sigma_r));
  return info;
}

int rounds_or_zero(const MapBuilderConfig& c) { return c.loop_closure ? c.loop_rounds : 0; }

struct Candidate {
  std::size_t from, to;
};

}  // namespace

std::optional<Pose3> MapBuilder::anchorFirstScan() {
  const LidarOdometryConfig& oc = config_.odometry;
  const std::size_t n = odometry_poses_.size();
  const bool gyro = odometry_.hasGyro();
  // Only where the odometry could not deskew the first scan's rotation itself, or where a
  // gyro did (then the registration against the next scans is all that is left to do).
  if (!config_.anchor_first_scan || n < 2 || !oc.deskew || !first_scan_.hasTimestamp() ||
      (!gyro && (!oc.estimate_sweep_rotation || times_[1] - times_[0] <= oc.deskew_rotation_max_interval_s)))
    return std::nullopt;
  const std::size_t m = std::min(n - 1, static_cast<std::size_t>(config_.anchor_submap_scans));
  Eigen::Index total = 0;
  for (std::size_t i = 1; i <= m; ++i)
    if (registered_[i]) total += target_points_[i].cols();
  if (total == 0) return std::nullopt;
  Eigen::Matrix3Xd sub(3, total);
  Eigen::Index o = 0;
  for (std::size_t i = 1; i <= m; ++i) {
    if (!registered_[i]) continue;
    sub.middleCols(o, target_points_[i].cols()) = odometry_poses_[i].isometry() * target_points_[i];
    o += target_points_[i].cols();
  }
  const VoxelMap submap = VoxelMap::build(sub, oc.local_map);
  const PointToPlaneIcp icp(oc.icp);
  const IcpResult r0 = icp.align(submap, voxelDownsample(first_scan_, oc.scan_voxel_size_m), odometry_poses_[0]);
  if (!r0.ok()) return std::nullopt;
  if (gyro) return r0.pose;
  std::optional<PointCloud> desk = deskewSweepRotation(icp, submap, first_scan_, r0.pose, oc.scan_voxel_size_m, times_[0]);
  if (!desk) return std::nullopt;
  const IcpResult r = icp.align(submap, voxelDownsample(*desk, oc.scan_voxel_size_m), r0.pose);
  if (!r.ok()) return std::nullopt;
  storeScan(*desk, 0);
  first_scan_ = std::move(*desk);
  return r.pose;
}

MapBuildReport MapBuilder::optimize(const ProgressCallback& progress) {
  report_ = MapBuildReport();
  report_.scans = odometry_poses_.size();
  report_.odometry_failures = odometry_.failures();
  poses_ = odometry_poses_;
  const std::size_t n = poses_.size();
  if (n < 2) return report_;
  // Initial poses of the graph: the odometry's, moved rigidly so that the re-registered
  // first scan sits at its (fixed) pose; the first step's measurement follows from it.
  std::vector<Pose3> initial = odometry_poses_;
  Pose3 first_step = odometry_poses_[0].inverse() * odometry_poses_[1];
  if (const std::optional<Pose3> anchored = anchorFirstScan()) {
    const Pose3 g = odometry_poses_[0] * anchored->inverse();
    for (std::size_t i = 1; i < n; ++i) initial[i] = g * odometry_poses_[i];
    first_step = anchored->inverse() * odometry_poses_[1];
    report_.first_scan_anchored = true;
    report_.first_scan_correction_m = g.translation.norm();
    report_.first_scan_correction_rad = rotationAngle(Pose3(), g);
  }
  poses_ = initial;
  // Travelled distance along the odometry (stable: loops are searched on it in every round).
  std::vector<double> travel(n, 0.0);
  for (std::size_t i = 1; i < n; ++i)
    travel[i] = travel[i - 1] + (odometry_poses_[i].translation - odometry_poses_[i - 1].translation).norm();

  PoseGraph graph;
  for (const Pose3& p : poses_) graph.addNode(p);
  graph.setFixed(0);
  for (std::size_t i = 1; i < n; ++i) {
    PoseGraphEdge e;
    e.from = i - 1;
    e.to = i;
    e.measurement = i == 1 ? first_step : odometry_poses_[i - 1].inverse() * odometry_poses_[i];
    const double f = registered_[i] ? 1.0 : 10.0;
    e.information = diagonalInformation(f * config_.odometry_sigma_translation_m, f * config_.odometry_sigma_rotation_rad);
    graph.addEdge(e);
  }
  const std::size_t odometry_edges = graph.edgeCount();
  if (config_.gravity_sigma_rad > 0.0) {
    for (std::size_t i = 1; i < n; ++i)
      if (prior_up_[i]) graph.addGravityPrior(i, *prior_up_[i], config_.gravity_sigma_rad);
  }
  // Without loops the graph still fuses the gravity priors with the odometry.
  if (rounds_or_zero(config_) == 0 && graph.gravityPriorCount() > 0) {
    Stopwatch sw;
    report_.graph = graph.optimize(config_.graph);
    poses_ = graph.poses();
    report_.optimization_time_s += sw.elapsedSeconds();
  }
  const PointToPlaneIcp loop_icp(config_.loop_icp), loop_refine_icp(config_.loop_refine_icp);
  std::vector<std::pair<std::size_t, std::size_t>> tried;  // (from, to) already registered

  const int rounds = config_.loop_closure ? config_.loop_rounds : 0;
  for (int round = 0; round < rounds; ++round) {
    Stopwatch sw;
    // Candidates from the current estimate.
    std::vector<Candidate> cands;
    for (std::size_t k = 0; k < n; k += static_cast<std::size_t>(config_.loop_stride)) {
      std::vector<std::pair<double, std::size_t>> near;
      for (std::size_t j = 0; j < k; ++j) {
        if (travel[k] - travel[j] < config_.loop_min_travel_m) break;  // travel grows with j
        const double d = (poses_[k].translation - poses_[j].translation).norm();
        if (d <= config_.loop_search_radius_m) near.emplace_back(d, j);
      }
      std::sort(near.begin(), near.end());
      std::vector<std::size_t> chosen;
      for (const auto& [d, j] : near) {
        if (static_cast<int>(chosen.size()) >= config_.loop_candidates) break;
        bool separate = true;
        for (std::size_t c : chosen) separate = separate && std::abs(travel[c] - travel[j]) >= config_.loop_candidate_separation_m;
        // A pair registered in an earlier round (or a neighbour of one) adds nothing new.
        for (const auto& t : tried)
          separate = separate && !(t.second == k && std::abs(travel[t.first] - travel[j]) < 0.5 * config_.loop_candidate_separation_m);
        if (separate) chosen.push_back(j);
      }
      for (std::size_t j : chosen) cands.push_back({j, k});
    }
    report_.loop_candidates += cands.size();
    // Register every candidate (independent: parallel, results by index -> deterministic).
    std::vector<IcpResult> results(cands.size());
    std::vector<bool> accepted(cands.size(), false);
    const int w = config_.loop_submap_half_width;
    tbb::parallel_for(std::size_t{0}, cands.size(), [&](std::size_t c) {
      const std::size_t j = cands[c].from, k = cands[c].to;
      const std::size_t lo = j >= static_cast<std::size_t>(w) ? j - static_cast<std::size_t>(w) : 0;
      const std::size_t hi = std::min(n - 1, j + static_cast<std::size_t>(w));
      Eigen::Index total = 0;
      for (std::size_t i = lo; i <= hi; ++i) total += target_points_[i].cols();
      Eigen::Matrix3Xd sub(3, total);
      Eigen::Index o = 0;
      const Pose3 inv_j = poses_[j].inverse();
      for (std::size_t i = lo; i <= hi; ++i) {
        sub.middleCols(o, target_points_[i].cols()) = (inv_j * poses_[i]).isometry() * target_points_[i];
        o += target_points_[i].cols();
      }
      const VoxelMap submap = VoxelMap::build(sub, config_.odometry.local_map);
      results[c] = loop_icp.align(submap, source_points_[k], inv_j * poses_[k]);
      // Refined from the wide-basin result; the acceptance checks below judge the refinement.
      if (results[c].ok()) results[c] = loop_refine_icp.align(submap, source_points_[k], results[c].pose);
      accepted[c] = results[c].ok() && results[c].rmse_m <= config_.loop_max_rmse_m &&
                    results[c].inlier_ratio >= config_.loop_min_inlier_ratio;
    });
    for (std::size_t c = 0; c < cands.size(); ++c) {
      tried.emplace_back(cands[c].from, cands[c].to);
      if (!accepted[c]) continue;
      PoseGraphEdge e;
      e.from = cands[c].from;
      e.to = cands[c].to;
      e.measurement = results[c].pose;
      e.information = diagonalInformation(config_.loop_sigma_translation_m, config_.loop_sigma_rotation_rad);
      e.loop_closure = true;
      graph.addEdge(e);
      LoopClosure lc;
      lc.from = e.from;
      lc.to = e.to;
      lc.measurement = e.measurement;
      lc.rmse_m = results[c].rmse_m;
      lc.inlier_ratio = results[c].inlier_ratio;
      lc.round = round;
      report_.loops.push_back(lc);
      ++report_.loops_accepted;
    }
    report_.loop_time_s += sw.elapsedSeconds();
    if (progress) progress("map builder: loop closures round " + std::to_string(round + 1), 1.0);
    sw.reset();
    // Optimise, drop loop edges that disagree with the rest, optimise again.
    report_.graph = graph.optimize(config_.graph);
    std::vector<std::size_t> outliers;
    for (std::size_t e = odometry_edges; e < graph.edgeCount(); ++e)
      if (graph.edgeError(e) > config_.loop_outlier_chi) outliers.push_back(e);
    if (!outliers.empty()) {
      // Mark them in the report (edges after the odometry ones are the kept loops, in order).
      std::size_t kept_index = 0;
      std::size_t o = 0;
      for (LoopClosure& lc : report_.loops) {
        if (!lc.kept) continue;
        if (o < outliers.size() && odometry_edges + kept_index == outliers[o]) {
          lc.kept = false;
          ++o;
        }
        ++kept_index;
      }
      report_.loops_rejected_outlier += outliers.size();
      graph.removeEdges(outliers);
      for (std::size_t i = 0; i < n; ++i) graph.setPose(i, initial[i]);  // restart clean
      report_.graph = graph.optimize(config_.graph);
    }
    poses_ = graph.poses();
    report_.optimization_time_s += sw.elapsedSeconds();
    if (progress) progress("map builder: pose graph round " + std::to_string(round + 1), 1.0);
  }
  for (std::size_t i = 1; i < n; ++i) report_.trajectory_length_m += (poses_[i].translation - poses_[i - 1].translation).norm();
  return report_;
}

PointCloud MapBuilder::buildMap() const {
  Eigen::Index total = 0;
  for (const auto& m : map_points_) total += m.cols();
  require(total > 0, "MapBuilder.buildMap: no scans (add scans first)");
  Eigen::Matrix3Xd all(3, total);
  Eigen::Index o = 0;
  for (std::size_t i = 0; i < map_points_.size(); ++i) {
    all.middleCols(o, map_points_[i].cols()) = poses_[i].isometry() * map_points_[i].cast<double>();
    o += map_points_[i].cols();
  }
  const Eigen::Matrix3Xd vox = voxelDownsample(all, config_.map_voxel_size_m);
  PointMatrix xyz(vox.cols(), 3);
  xyz = vox.transpose();
  return PointCloud(std::move(xyz));
}

MapBuildOutput buildMapFromDirectory(const ScanDirectory& directory, const MapBuilderConfig& config, bool use_odometry_prior,
                                     const ProgressCallback& progress, bool use_gyro) {
  MapBuilder builder(config);
  if (use_gyro && directory.hasGyro()) builder.setGyro(directory.gyro());
  const bool prior = use_odometry_prior && directory.hasOdometry();
  Stopwatch sw;
  for (std::size_t i = 0; i < directory.size(); ++i) {
    const PointCloud scan = directory.readScan(i);
    std::optional<Pose3> p;
    StampedPose sp;
    double t = scan.timestamp.empty() ? 0.0 : *std::min_element(scan.timestamp.begin(), scan.timestamp.end());
    if (prior && directory.odometryPose(directory.indices()[i], sp)) {
      p = sp.pose;
      t = sp.time_s;
    } else if (directory.trajectoryPose(directory.indices()[i], sp)) {
      t = sp.time_s;  // the scan's start time, as recorded
    }
    builder.addScan(scan, t, p);
    if (progress) progress("build map: odometry", static_cast<double>(i + 1) / static_cast<double>(directory.size()));
  }
  const double odo_s = sw.elapsedSeconds();
  MapBuildOutput out;
  out.report = builder.optimize(progress);
  out.report.odometry_time_s = odo_s;
  if (progress) progress("build map: assembling the map", 0.0);
  out.map = builder.buildMap();
  out.poses = builder.poses();
  out.odometry_poses = builder.odometryPoses();
  out.times = builder.times();
  if (progress) progress("build map: done", 1.0);
  return out;
}

Pose3 trajectoryAlignment(const std::vector<Pose3>& estimate, const std::vector<Pose3>& truth) {
  require(estimate.size() == truth.size(), "trajectoryAlignment: estimate has " + std::to_string(estimate.size()) +
                                               " poses, truth " + std::to_string(truth.size()));
  require(estimate.size() >= 3, "trajectoryAlignment: alignment needs at least 3 poses");
  const std::size_t n = estimate.size();
  Eigen::Vector3d me = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    me += estimate[i].translation;
    mt += truth[i].translation;
  }
  me /= static_cast<double>(n);
  mt /= static_cast<double>(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) cov += (truth[i].translation - mt) * (estimate[i].translation - me).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0) s(2, 2) = -1.0;
  const Eigen::Matrix3d r = svd.matrixU() * s * svd.matrixV().transpose();
  return Pose3(mt - r * me, Eigen::Quaterniond(r));
}

double absoluteTrajectoryError(const std::vector<Pose3>& estimate, const std::vector<Pose3>& truth, bool align) {
  require(estimate.size() == truth.size(), "absoluteTrajectoryError: estimate has " + std::to_string(estimate.size()) +
                                               " poses, truth " + std::to_string(truth.size()));
  require(!estimate.empty(), "absoluteTrajectoryError: empty trajectories");
  const Eigen::Isometry3d a = align ? trajectoryAlignment(estimate, truth).isometry() : Eigen::Isometry3d::Identity();
  double sum = 0.0;
  for (std::size_t i = 0; i < estimate.size(); ++i) sum += (truth[i].translation - a * estimate[i].translation).squaredNorm();
  return std::sqrt(sum / static_cast<double>(estimate.size()));
}

}  // namespace sylva::localization
