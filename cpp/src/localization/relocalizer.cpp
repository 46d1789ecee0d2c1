// Relocalizer: candidate grid scoring (coarse map), coarse ICP, fine ICP, ambiguity check.
#include "sylva/localization/relocalizer.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/localization/icp_localizer.hpp"

namespace sylva::localization {

const char* relocalizationStatusName(RelocalizationStatus status) {
  switch (status) {
    case RelocalizationStatus::Ok: return "ok";
    case RelocalizationStatus::Ambiguous: return "ambiguous";
    case RelocalizationStatus::Failed: return "failed";
    case RelocalizationStatus::InvalidInput: return "invalid_input";
  }
  return "unknown";
}

void RelocalizerConfig::visitFields(FieldVisitor& v) {
  v.field("search_radius_m", search_radius_m);
  v.field("grid_step_m", grid_step_m);
  v.field("yaw_steps", yaw_steps);
  v.field("coarse_voxel_size_m", coarse_voxel_size_m);
  v.field("max_scan_points", max_scan_points);
  v.field("score_distance_m", score_distance_m);
  v.field("coarse_candidates", coarse_candidates);
  v.field("fine_candidates", fine_candidates);
  v.field("fine_voxel_size_m", fine_voxel_size_m);
  v.field("fine_max_scan_points", fine_max_scan_points);
  v.field("min_range_m", min_range_m);
  v.field("max_range_m", max_range_m);
  v.field("min_inlier_ratio", min_inlier_ratio);
  v.field("min_structure_ratio", min_structure_ratio);
  v.field("min_ambiguity_margin", min_ambiguity_margin);
}

void RelocalizerConfig::validate() const {
  require(search_radius_m >= 0.0, "RelocalizerConfig.search_radius_m must be >= 0");
  require(grid_step_m > 0.0, "RelocalizerConfig.grid_step_m must be > 0");
  require(yaw_steps >= 1, "RelocalizerConfig.yaw_steps must be >= 1");
  require(coarse_voxel_size_m > 0.0, "RelocalizerConfig.coarse_voxel_size_m must be > 0");
  require(max_scan_points >= 10, "RelocalizerConfig.max_scan_points must be >= 10");
  require(score_distance_m > 0.0, "RelocalizerConfig.score_distance_m must be > 0");
  require(coarse_candidates >= 1, "RelocalizerConfig.coarse_candidates must be >= 1");
  require(fine_candidates >= 1 && fine_candidates <= coarse_candidates,
          "RelocalizerConfig.fine_candidates must be in [1, coarse_candidates]");
  require(fine_voxel_size_m > 0.0, "RelocalizerConfig.fine_voxel_size_m must be > 0");
  require(fine_max_scan_points >= 10, "RelocalizerConfig.fine_max_scan_points must be >= 10");
  require(min_range_m >= 0.0 && max_range_m > min_range_m,
          "RelocalizerConfig.min_range_m/max_range_m must satisfy 0 <= min < max");
  require(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0, "RelocalizerConfig.min_inlier_ratio must be in [0, 1]");
  require(min_structure_ratio >= 0.0 && min_structure_ratio <= 1.0,
          "RelocalizerConfig.min_structure_ratio must be in [0, 1]");
  require(min_ambiguity_margin >= 0.0, "RelocalizerConfig.min_ambiguity_margin must be >= 0");
}

Relocalizer::Relocalizer(std::shared_ptr<const VoxelMap> map, RelocalizerConfig config)
    : map_(std::move(map)), config_(std::move(config)) {
  config_.validate();
  require(map_ != nullptr && !map_->empty(), "Relocalizer: the map is empty");
  VoxelMapConfig coarse;
  coarse.voxel_size_m = config_.coarse_voxel_size_m;
  coarse.normal_radius_m = 3.0 * config_.coarse_voxel_size_m;  // same neighbourhood in voxels as the fine map
  coarse_map_ = VoxelMap::build(map_->points(), coarse);
  coarse_map_.setOrigin(map_->origin());
}

namespace {

struct Candidate {
  Pose3 pose;
  double score = 0.0;
  std::size_t order = 0;  // grid index: tie-break so the ranking is thread-count independent
};

bool samePlace(const Pose3& a, const Pose3& b, double dist_m, double angle_rad) {
  return (a.translation - b.translation).head<2>().norm() < dist_m && rotationAngle(a, b) < angle_rad;
}

// Fraction of the points that land within `inlier_d` of a map centroid whose normal is
// far from vertical (|n_z| < 0.6): matched stems and other upright structure.
double structureRatio(const VoxelMap& map, const Eigen::Matrix3Xd& pts, const Pose3& pose, double inlier_d) {
  if (pts.cols() == 0) return 0.0;
  const Eigen::Matrix3d rot = pose.rotation.toRotationMatrix();
  const double d2max = inlier_d * inlier_d;
  int hits = 0;
  std::size_t j = 0;
  double d2 = 0.0;
  for (Eigen::Index i = 0; i < pts.cols(); ++i) {
    const Eigen::Vector3d q = rot * pts.col(i) + pose.translation;
    if (!map.nearest(q, j, d2) || d2 > d2max || !map.normalValid()[j]) continue;
    if (std::abs(map.normals()(2, static_cast<Eigen::Index>(j))) < 0.6) ++hits;
  }
  return static_cast<double>(hits) / static_cast<double>(pts.cols());
}

}  // namespace

RelocalizationResult Relocalizer::relocalize(const PointCloud& scan, const Pose3& coarse_guess) const {
  const auto t0 = std::chrono::steady_clock::now();
  RelocalizationResult out;
  out.pose = coarse_guess;
  if (scan.empty()) return out;
  const Eigen::Matrix3Xd cropped = cropRange(toMatrix3X(scan), config_.min_range_m, config_.max_range_m);
  if (cropped.cols() < 20) return out;
  const Eigen::Matrix3Xd coarse_pts =
      strideSubsample(voxelDownsample(cropped, config_.coarse_voxel_size_m), config_.max_scan_points);
  const Eigen::Matrix3Xd fine_pts =
      strideSubsample(voxelDownsample(cropped, config_.fine_voxel_size_m), config_.fine_max_scan_points);

  // Candidate grid: positions on a square grid inside the disc, every heading.
  std::vector<Candidate> cands;
  const int half = static_cast<int>(std::floor(config_.search_radius_m / config_.grid_step_m));
  for (int iy = -half; iy <= half; ++iy)
    for (int ix = -half; ix <= half; ++ix) {
      const Eigen::Vector2d d(ix * config_.grid_step_m, iy * config_.grid_step_m);
      if (d.norm() > config_.search_radius_m + 1e-9) continue;
      for (int k = 0; k < config_.yaw_steps; ++k) {
        const double dyaw = 2.0 * M_PI * k / config_.yaw_steps;
        Candidate c;
        // Turning about the world z keeps the guess's tilt with respect to gravity.
        c.pose = Pose3(coarse_guess.translation + Eigen::Vector3d(d.x(), d.y(), 0.0),
                       Eigen::Quaterniond(Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ())) * coarse_guess.rotation);
        c.order = cands.size();
        cands.push_back(c);
      }
    }
  out.candidates_scored = static_cast<int>(cands.size());

  // Score: first a height correction (the guess's z is off on a slope by metres of
  // offset), the median vertical offset to the nearest map points; then the hit fraction.
  const double score_d2 = config_.score_distance_m * config_.score_distance_m;
  const double z_d2 = 4.0 * config_.coarse_voxel_size_m * config_.coarse_voxel_size_m * 4.0;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cands.size(), 16), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<double> dz;
    dz.reserve(static_cast<std::size_t>(coarse_pts.cols()));
    for (std::size_t ci = r.begin(); ci != r.end(); ++ci) {
      Candidate& c = cands[ci];
      const Eigen::Matrix3d rot = c.pose.rotation.toRotationMatrix();
      dz.clear();
      std::size_t j = 0;
      double d2 = 0.0;
      for (Eigen::Index i = 0; i < coarse_pts.cols(); ++i) {
        const Eigen::Vector3d q = rot * coarse_pts.col(i) + c.pose.translation;
        if (coarse_map_.nearest(q, j, d2) && d2 < z_d2) dz.push_back(coarse_map_.points()(2, static_cast<Eigen::Index>(j)) - q.z());
      }
      if (!dz.empty()) {
        std::nth_element(dz.begin(), dz.begin() + static_cast<std::ptrdiff_t>(dz.size() / 2), dz.end());
        c.pose.translation.z() += dz[dz.size() / 2];
      }
      int hits = 0;
      for (Eigen::Index i = 0; i < coarse_pts.cols(); ++i) {
        const Eigen::Vector3d q = rot * coarse_pts.col(i) + c.pose.translation;
        if (coarse_map_.nearest(q, j, d2) && d2 <= score_d2) ++hits;
      }
      c.score = static_cast<double>(hits) / static_cast<double>(coarse_pts.cols());
    }
  });
  std::sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) {
    return a.score != b.score ? a.score > b.score : a.order < b.order;
  });
  out.best_score = cands.empty() ? 0.0 : cands.front().score;

  // Non-maximum suppression: distinct candidates only (neighbours on the grid converge to
  // the same place under ICP).
  std::vector<Candidate> top;
  for (const Candidate& c : cands) {
    if (static_cast<int>(top.size()) >= config_.coarse_candidates) break;
    bool dup = false;
    for (const Candidate& t : top) dup = dup || samePlace(c.pose, t.pose, 1.5 * config_.grid_step_m, 0.6);
    if (!dup) top.push_back(c);
  }

  // Coarse ICP against the coarse map: wide correspondences, no jump limit that matters.
  IcpConfig coarse_cfg;
  coarse_cfg.max_iterations = 20;
  coarse_cfg.max_correspondence_distance_m = 2.0 * config_.coarse_voxel_size_m + 0.5;
  coarse_cfg.kernel_scale_m = 0.5 * config_.coarse_voxel_size_m;
  coarse_cfg.inlier_distance_m = config_.score_distance_m;
  coarse_cfg.max_rmse_m = config_.coarse_voxel_size_m;
  coarse_cfg.max_pose_jump_m = 3.0 * config_.grid_step_m;
  coarse_cfg.max_pose_jump_rad = M_PI;
  coarse_cfg.min_correspondences = 20;
  coarse_cfg.convergence_translation_m = 1e-3;
  coarse_cfg.convergence_rotation_rad = 1e-3;
  const PointToPlaneIcp coarse_icp(coarse_cfg);
  std::vector<IcpResult> coarse_res(top.size());
  tbb::parallel_for(std::size_t{0}, top.size(), [&](std::size_t i) {
    coarse_res[i] = coarse_icp.align(coarse_map_, coarse_pts, top[i].pose);
  });
  std::vector<std::size_t> order(top.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  const auto coarse_value = [&](std::size_t i) {
    return coarse_res[i].health.too_few_correspondences ? -1.0 : coarse_res[i].inlier_ratio;
  };
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return coarse_value(a) > coarse_value(b); });

  // Fine ICP against the full map for the best coarse results.
  IcpConfig fine_cfg;
  fine_cfg.max_iterations = 30;
  fine_cfg.max_correspondence_distance_m = 1.0;
  const PointToPlaneIcp fine_icp(fine_cfg);
  const std::size_t n_fine = std::min(order.size(), static_cast<std::size_t>(config_.fine_candidates));
  std::vector<IcpResult> fine_res(n_fine);
  tbb::parallel_for(std::size_t{0}, n_fine, [&](std::size_t i) {
    fine_res[i] = fine_icp.align(*map_, fine_pts, coarse_res[order[i]].pose);
  });
  std::vector<double> structure(n_fine, 0.0);
  for (std::size_t i = 0; i < n_fine; ++i)
    structure[i] = structureRatio(*map_, fine_pts, fine_res[i].pose, fine_cfg.inlier_distance_m);
  const auto healthy = [&](std::size_t i) {
    const IcpResult& r = fine_res[i];
    return (r.status == IcpStatus::Ok || r.status == IcpStatus::NotConverged) && r.inlier_ratio >= config_.min_inlier_ratio &&
           structure[i] >= config_.min_structure_ratio;
  };
  int best = -1;
  for (std::size_t i = 0; i < n_fine; ++i) {
    if (!healthy(i)) continue;
    if (best < 0 || fine_res[i].inlier_ratio > fine_res[static_cast<std::size_t>(best)].inlier_ratio) best = static_cast<int>(i);
  }
  if (best < 0) {
    out.status = RelocalizationStatus::Failed;
    if (n_fine > 0) {
      out.icp = fine_res[0];
      out.pose = fine_res[0].pose;
      out.structure_ratio = structure[0];
    }
  } else {
    const IcpResult& w = fine_res[static_cast<std::size_t>(best)];
    out.icp = w;
    out.pose = w.pose;
    out.structure_ratio = structure[static_cast<std::size_t>(best)];
    for (std::size_t i = 0; i < n_fine; ++i) {
      if (static_cast<int>(i) == best || samePlace(fine_res[i].pose, w.pose, 1.0, 10.0 * M_PI / 180.0)) continue;
      if (fine_res[i].status == IcpStatus::TooFewCorrespondences) continue;
      out.runner_up_inlier_ratio = std::max(out.runner_up_inlier_ratio, fine_res[i].inlier_ratio);
    }
    out.status = w.inlier_ratio - out.runner_up_inlier_ratio < config_.min_ambiguity_margin
                     ? RelocalizationStatus::Ambiguous
                     : RelocalizationStatus::Ok;
  }
  out.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace sylva::localization
