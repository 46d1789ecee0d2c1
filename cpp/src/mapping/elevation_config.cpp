// ElevationMapperConfig: YAML fields and validation (defaults and reasons: elevation_mapper.hpp).
#include <cmath>
#include <initializer_list>
#include <sstream>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/mapping/elevation_mapper.hpp"

namespace sylva::mapping {

void ElevationMapperConfig::visitFields(FieldVisitor& v) {
  v.field("resolution_m", resolution_m);
  v.field("bounds_m", bounds_m);
  v.field("frame_origin_m", frame_origin_m);
  v.field("needed_box_m", needed_box_m);
  v.field("min_points_per_cell", min_points_per_cell);
  v.field("downsample_voxel_m", downsample_voxel_m);
  v.field("outlier_removal", outlier_removal);
  v.field("outlier_radius_m", outlier_radius_m);
  v.field("outlier_min_neighbors", outlier_min_neighbors);
  v.field("outlier_mean_k", outlier_mean_k);
  v.field("outlier_stddev_mul", outlier_stddev_mul);
  v.field("cluster_tolerance_m", cluster_tolerance_m);
  v.field("min_cluster_size", min_cluster_size);
  v.field("max_cluster_size", max_cluster_size);
  v.field("ground_cluster", ground_cluster);
  v.field("ground_estimate", ground_estimate);
  v.field("low_band_m", low_band_m);
  v.field("column_min_height_m", column_min_height_m);
  v.field("column_max_gap_m", column_max_gap_m);
  v.field("fill_column_holes", fill_column_holes);
  v.field("stem_fit", stem_fit);
  v.field("stem_fit_min_height_m", stem_fit_min_height_m);
  v.field("stem_fit_max_height_m", stem_fit_max_height_m);
  v.field("stem_fit_tolerance_m", stem_fit_tolerance_m);
  v.field("stem_min_radius_m", stem_min_radius_m);
  v.field("stem_max_radius_m", stem_max_radius_m);
  v.field("stem_fit_min_inliers", stem_fit_min_inliers);
  v.field("stem_fit_min_arc_deg", stem_fit_min_arc_deg);
  v.field("stem_fit_max_interior_fraction", stem_fit_max_interior_fraction);
  v.field("walls", walls);
  v.field("wall_min_own_height_m", wall_min_own_height_m);
  v.field("wall_max_lean_deg", wall_max_lean_deg);
  v.field("ground_filter", ground_filter);
  v.field("smrf_window_m", smrf_window_m);
  v.field("smrf_slope", smrf_slope);
  v.field("smrf_threshold_m", smrf_threshold_m);
  v.field("smrf_scalar", smrf_scalar);
  v.field("repair", repair);
  v.field("repair_max_slope", repair_max_slope);
  v.field("repair_gap_m", repair_gap_m);
  v.field("repair_support_tolerance_m", repair_support_tolerance_m);
  v.field("repair_envelope_radius_m", repair_envelope_radius_m);
  v.field("repair_support_max_m", repair_support_max_m);
  v.field("repair_fill_max_m", repair_fill_max_m);
  v.field("sparse_ground", sparse_ground);
  v.field("num_threads", num_threads);
  v.field("file_chunk_points", file_chunk_points);
}

namespace {

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void requirePositive(double v, const char* field) {
  require(std::isfinite(v) && v > 0.0,
          std::string("ElevationMapperConfig.") + field + " must be finite and > 0 (got " + num(v) + ")");
}

void requireNonNegative(double v, const char* field) {
  require(std::isfinite(v) && v >= 0.0,
          std::string("ElevationMapperConfig.") + field + " must be finite and >= 0 (got " + num(v) + ")");
}

void requireOneOf(const std::string& v, std::initializer_list<const char*> options, const char* field) {
  std::string list;
  for (const char* o : options) {
    if (v == o) return;
    list += std::string(list.empty() ? "" : ", ") + "\"" + o + "\"";
  }
  throw InvalidArgument(std::string("ElevationMapperConfig.") + field + " must be one of " + list + " (got \"" + v +
                        "\")");
}

}  // namespace

void ElevationMapperConfig::validate() const {
  requirePositive(resolution_m, "resolution_m");
  require(bounds_m.empty() || bounds_m.size() == 4,
          "ElevationMapperConfig.bounds_m must be empty or [min_x, min_y, max_x, max_y] (got " +
              std::to_string(bounds_m.size()) + " values)");
  if (bounds_m.size() == 4) {
    for (double b : bounds_m) require(std::isfinite(b), "ElevationMapperConfig.bounds_m must be finite");
    require(bounds_m[2] > bounds_m[0] && bounds_m[3] > bounds_m[1],
            "ElevationMapperConfig.bounds_m must have max_x > min_x and max_y > min_y");
  }
  require(needed_box_m.empty() || needed_box_m.size() == 4,
          "ElevationMapperConfig.needed_box_m must be empty or [min_x, min_y, max_x, max_y] (got " +
              std::to_string(needed_box_m.size()) + " values)");
  if (needed_box_m.size() == 4) {
    for (double b : needed_box_m) require(std::isfinite(b), "ElevationMapperConfig.needed_box_m must be finite");
    require(needed_box_m[2] >= needed_box_m[0] && needed_box_m[3] >= needed_box_m[1],
            "ElevationMapperConfig.needed_box_m must have max_x >= min_x and max_y >= min_y");
  }
  require(frame_origin_m.empty() || frame_origin_m.size() == 3,
          "ElevationMapperConfig.frame_origin_m must be empty or [x, y, z] (got " +
              std::to_string(frame_origin_m.size()) + " values)");
  for (double o : frame_origin_m) require(std::isfinite(o), "ElevationMapperConfig.frame_origin_m must be finite");
  require(min_points_per_cell >= 1,
          "ElevationMapperConfig.min_points_per_cell must be >= 1 (got " + std::to_string(min_points_per_cell) + ")");
  requireNonNegative(downsample_voxel_m, "downsample_voxel_m");
  requireOneOf(outlier_removal, {"radius", "statistical", "none"}, "outlier_removal");
  requirePositive(outlier_radius_m, "outlier_radius_m");
  require(outlier_min_neighbors >= 1, "ElevationMapperConfig.outlier_min_neighbors must be >= 1 (got " +
                                          std::to_string(outlier_min_neighbors) + ")");
  require(outlier_mean_k >= 1,
          "ElevationMapperConfig.outlier_mean_k must be >= 1 (got " + std::to_string(outlier_mean_k) + ")");
  requirePositive(outlier_stddev_mul, "outlier_stddev_mul");
  requirePositive(cluster_tolerance_m, "cluster_tolerance_m");
  require(min_cluster_size >= 1,
          "ElevationMapperConfig.min_cluster_size must be >= 1 (got " + std::to_string(min_cluster_size) + ")");
  require(max_cluster_size >= min_cluster_size, "ElevationMapperConfig.max_cluster_size must be >= min_cluster_size (got " +
                                                    std::to_string(max_cluster_size) + " < " +
                                                    std::to_string(min_cluster_size) + ")");
  requireOneOf(ground_cluster, {"lowest", "largest", "highest"}, "ground_cluster");
  requireOneOf(ground_estimate, {"adaptive", "centroid", "low_band"}, "ground_estimate");
  requirePositive(low_band_m, "low_band_m");
  requirePositive(column_min_height_m, "column_min_height_m");
  requirePositive(column_max_gap_m, "column_max_gap_m");
  requireNonNegative(stem_fit_min_height_m, "stem_fit_min_height_m");
  requirePositive(stem_fit_max_height_m, "stem_fit_max_height_m");
  require(stem_fit_max_height_m > stem_fit_min_height_m,
          "ElevationMapperConfig.stem_fit_max_height_m must be > stem_fit_min_height_m (got " +
              num(stem_fit_max_height_m) + " <= " + num(stem_fit_min_height_m) + ")");
  requirePositive(stem_fit_tolerance_m, "stem_fit_tolerance_m");
  requirePositive(stem_min_radius_m, "stem_min_radius_m");
  require(std::isfinite(stem_max_radius_m) && stem_max_radius_m > stem_min_radius_m,
          "ElevationMapperConfig.stem_max_radius_m must be finite and > stem_min_radius_m (got " +
              num(stem_max_radius_m) + ")");
  require(stem_fit_min_inliers >= 3, "ElevationMapperConfig.stem_fit_min_inliers must be >= 3 (got " +
                                         std::to_string(stem_fit_min_inliers) + ")");
  require(std::isfinite(stem_fit_min_arc_deg) && stem_fit_min_arc_deg >= 0.0 && stem_fit_min_arc_deg <= 360.0,
          "ElevationMapperConfig.stem_fit_min_arc_deg must be in [0, 360] (got " + num(stem_fit_min_arc_deg) + ")");
  require(std::isfinite(stem_fit_max_interior_fraction) && stem_fit_max_interior_fraction >= 0.0,
          "ElevationMapperConfig.stem_fit_max_interior_fraction must be finite and >= 0 (got " +
              num(stem_fit_max_interior_fraction) + ")");
  requirePositive(wall_min_own_height_m, "wall_min_own_height_m");
  require(std::isfinite(wall_max_lean_deg) && wall_max_lean_deg >= 0.0 && wall_max_lean_deg <= 60.0,
          "ElevationMapperConfig.wall_max_lean_deg must be in [0, 60] (0 = off; got " + num(wall_max_lean_deg) + ")");
  requireOneOf(ground_filter, {"envelope", "smrf"}, "ground_filter");
  requirePositive(smrf_window_m, "smrf_window_m");
  requirePositive(smrf_slope, "smrf_slope");
  requireNonNegative(smrf_threshold_m, "smrf_threshold_m");
  requireNonNegative(smrf_scalar, "smrf_scalar");
  requireOneOf(repair, {"interpolate", "mark", "none"}, "repair");
  requirePositive(repair_max_slope, "repair_max_slope");
  requireNonNegative(repair_gap_m, "repair_gap_m");
  requireNonNegative(repair_support_tolerance_m, "repair_support_tolerance_m");
  requirePositive(repair_envelope_radius_m, "repair_envelope_radius_m");
  requireNonNegative(repair_support_max_m, "repair_support_max_m");
  requireNonNegative(repair_fill_max_m, "repair_fill_max_m");
  require(num_threads >= 0, "ElevationMapperConfig.num_threads must be >= 0 (0 = all; got " +
                                std::to_string(num_threads) + ")");
  require(file_chunk_points > 0, "ElevationMapperConfig.file_chunk_points must be > 0");
  // Voxels larger than the tolerance would merge what clustering keeps apart.
  require(downsample_voxel_m <= cluster_tolerance_m,
          "ElevationMapperConfig.downsample_voxel_m must be <= cluster_tolerance_m (got " + num(downsample_voxel_m) +
              " > " + num(cluster_tolerance_m) + ")");
}

}  // namespace sylva::mapping
