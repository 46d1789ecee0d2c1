// Stand-detection parameters from a cloud's profile, and the diagnosis of a stand detection
// that found nothing or very little. Rules and reasons: stand_setup.hpp, docs/detection.md.
#include "sylva/perception/stand_setup.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <utility>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/text_format.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::perception {

namespace {

// A ground cell should hold about this many ground returns: the cell value is the 3rd-lowest
// point, and with a dozen ground returns the 3rd lowest is a ground return even where a few
// low returns are missing (P(< 3 | Poisson 12) = 0.05 %).
constexpr double kGroundReturnsPerCell = 12.0;
// Ground cells no smaller than 1 m (finer than the trunk spacing buys nothing: the heights
// feed 0.1-0.6 m slabs) and no larger than 3 m (coarser loses the relief under a stem).
constexpr double kMinGroundCellM = 1.0;
constexpr double kMaxGroundCellM = 3.0;

}  // namespace

void StandSetupRequest::validate() const {
  require(sensor == "auto" || sensor == "als" || sensor == "mls" || sensor == "tls",
          "StandSetupRequest.sensor must be one of \"auto\", \"als\", \"mls\", \"tls\" (got \"" + sensor + "\")");
}

StandSetup standDetectorConfigFor(const mapping::CloudProfile& profile, const StandSetupRequest& request,
                                  const StandDetectorConfig& base) {
  request.validate();
  StandSetup s;
  s.config = base;
  s.sensor_from_profile = request.sensor == "auto";
  s.geometry = s.sensor_from_profile
                   ? profile.geometry
                   : (request.sensor == "als" ? mapping::SensorGeometry::Airborne : mapping::SensorGeometry::Ground);
  const bool airborne = s.geometry == mapping::SensorGeometry::Airborne;
  s.sensor = s.sensor_from_profile ? (airborne ? "als" : "ground") : request.sensor;
  s.choices.push_back(s.sensor_from_profile
                          ? format("sensor: %s from the cloud's geometry (%.0f %% of the returns 1-3 m above the "
                                   "ground on vertical surfaces; --sensor overrides)",
                                   airborne ? "airborne (als)" : "ground-based (mls/tls)", 100.0 * profile.vertical_fraction)
                          : "sensor: " + request.sensor + " (as requested)");
  TreeDetectorConfig& d = s.config.detector;
  if (profile.z_normalised) {
    s.config.z_is_height_above_ground = true;
    s.choices.push_back(format("ground: the plane z = 0, since z is already height above ground (%.0f %% of the "
                               "lowest returns within 0.3 m of z = 0)",
                               100.0 * profile.normalised_column_fraction));
  } else {
    s.config.z_is_height_above_ground = false;
    d.ground_mode = "grid";
    const double rho = profile.ground_points_per_m2;
    const double want = rho > 0.0 ? std::sqrt(kGroundReturnsPerCell / rho) : kMaxGroundCellM;
    d.ground_cell_m = std::clamp(0.5 * std::ceil(2.0 * want - 1e-9), kMinGroundCellM, kMaxGroundCellM);
    s.choices.push_back(format("ground_cell_m = %.1f: about %.0f ground returns per cell at %.1f ground returns/m^2 "
                               "(relief %.1f m, median slope %.0f %%: each cell's ground is a plane through its "
                               "neighbours' low points)",
                               d.ground_cell_m, rho * d.ground_cell_m * d.ground_cell_m, rho, profile.relief_m,
                               100.0 * profile.slope_p50));
  }
  std::string slabs;
  for (double v : d.coarse_slice_thicknesses_m) slabs += format(", %.2f", v);
  s.choices.push_back(format("stem search in slabs of %.2f (fine)%s m and stem fits in slices of about %d points: "
                             "the same at any density (this cloud: %.0f points/m^2)",
                             d.stem.slice_thickness_m, slabs.c_str(), d.fit_points_per_slice, profile.points_per_m2));
  s.config.validate();
  return s;
}

void applyConfigYaml(StandDetectorConfig& config, const std::string& yaml_text, const std::string& source) {
  loadYamlFields(yaml_text, source, [&config](FieldVisitor& v) { config.visitFields(v); });
  config.validate();
}

std::vector<std::string> diagnoseStandDetection(const StandDetectionResult& result, const StandSetup& setup,
                                                const mapping::CloudProfile& profile, double few_trees_per_ha) {
  std::vector<std::string> out;
  const double ha = profile.area_m2 / 1e4;
  const double per_ha = ha > 0.0 ? static_cast<double>(result.trees.size()) / ha : 0.0;
  if (!result.trees.empty() && per_ha >= few_trees_per_ha) return out;
  out.push_back(format("found %zu trees on %.2f ha (%.0f per ha; forests hold hundreds to thousands)",
                       result.trees.size(), ha, per_ha));
  if (profile.band_points < 200) {
    out.push_back(format("only %llu returns lie 1-3 m above the cloud's lowest surface: there are no trunks to "
                         "fit; is the cloud cropped above the stems, or the ground only, or is z not up (z spans "
                         "%.1f to %.1f m)?",
                         static_cast<unsigned long long>(profile.band_points), profile.min_m.z(), profile.max_m.z()));
  }
  if (setup.geometry == mapping::SensorGeometry::Airborne) {
    out.push_back(format("the cloud %s airborne (%.0f %% of the returns 1-3 m above the ground on vertical "
                         "surfaces): an airborne scan rarely samples trunks below the crowns; use a ground-based "
                         "(mls/tls) scan, or --sensor mls/tls if this is one",
                         setup.sensor_from_profile ? "looks" : "is declared", 100.0 * profile.vertical_fraction));
  }
  if (!setup.config.z_is_height_above_ground && profile.normalised_column_fraction > 0.5) {
    out.push_back(format("%.0f %% of the lowest returns lie within 0.3 m of z = 0: if z is already height above "
                         "ground with the ground points removed, set z_is_height_above_ground: true in --config",
                         100.0 * profile.normalised_column_fraction));
  }
  if (profile.ground_points_per_m2 < 1.0 && !setup.config.z_is_height_above_ground) {
    out.push_back(format("the ground holds %.2f returns/m^2: heights above ground come from a %.1f m grid of few "
                         "returns and may be off; a cloud with its ground points, or z as height above ground, helps",
                         profile.ground_points_per_m2, setup.config.detector.ground_cell_m));
  }
  out.push_back("stems are searched 0.35-3.05 m above the ground as circles in slabs (0.1-0.6 m thick) that "
                "line up vertically over at least 0.8 m; a trunk needs about 5 returns per 0.6 m of its height "
                "there");
  return out;
}

namespace {

ProfiledStandDetection detectWithProfile(mapping::CloudProfile profile, const StandDetectionRequest& request,
                                         const std::function<StandDetectionResult(const StandDetector&)>& run) {
  ProfiledStandDetection out;
  out.profile = std::move(profile);
  out.setup = standDetectorConfigFor(out.profile, request.setup);
  if (!request.config_yaml.empty()) {
    applyConfigYaml(out.setup.config, request.config_yaml, request.config_source);
    out.setup.choices.push_back("the keys of " + request.config_source + " override the choices above");
  }
  out.result = run(StandDetector(out.setup.config));
  out.warnings = diagnoseStandDetection(out.result, out.setup, out.profile);
  return out;
}

}  // namespace

ProfiledStandDetection profileAndDetect(const PointCloud& cloud, const StandDetectionRequest& request,
                                        const ProgressCallback& progress) {
  return detectWithProfile(mapping::profileCloud(cloud), request,
                           [&](const StandDetector& d) { return d.detect(cloud, progress); });
}

ProfiledStandDetection profileAndDetectFile(const std::string& path, const StandDetectionRequest& request,
                                            const ProgressCallback& progress) {
  const io::CloudInfo header = io::PointCloudReader::open(path)->info();
  const bool single_pass = header.format == io::CloudFormat::Laz && header.point_count_known &&
                           header.point_count <= request.single_pass_max_points;
  const std::size_t step =
      request.picture_max_points == 0 || !header.point_count_known
          ? 1
          : std::max<std::size_t>(1, static_cast<std::size_t>(header.point_count) / request.picture_max_points);
  std::vector<Eigen::RowVector3d> picture;
  std::size_t seen = 0;
  // The profile's pass: the picture's every step-th point and, for a single pass, every
  // point in the frame of the file's origin (the chunks may carry their own origins).
  PointMatrix kept(single_pass ? static_cast<Eigen::Index>(header.point_count) : 0, 3);
  Eigen::Index filled = 0;
  io::CloudInfo info;
  mapping::CloudProfile profile = mapping::profileCloudFile(path, {}, [&](PointCloud& chunk) {
    const Eigen::Vector3d shift = chunk.origin() - header.origin;
    const PointMatrix& xyz = chunk.xyz();
    if (request.picture_max_points > 0)
      for (std::size_t i = (step - seen % step) % step; i < chunk.size(); i += step)
        picture.push_back(xyz.row(static_cast<Eigen::Index>(i)) + chunk.origin().transpose());
    seen += chunk.size();
    if (single_pass) {
      if (filled + xyz.rows() > kept.rows())
        throw IoError(path, "holds more points than its header's " + std::to_string(header.point_count));
      kept.middleRows(filled, xyz.rows()) = xyz.rowwise() + shift.transpose();
      filled += xyz.rows();
    }
  }, &info);
  ProfiledStandDetection out = detectWithProfile(std::move(profile), request, [&](const StandDetector& d) {
    if (!single_pass) return d.detectFile(path, progress);
    kept.conservativeResize(filled, 3);  // the reader drops points with non-finite coordinates
    PointCloud cloud(std::move(kept));
    cloud.setOrigin(header.origin);
    StandDetectionResult r = d.detect(cloud, progress);
    r.crs_wkt = info.crs_wkt;
    return r;
  });
  out.file_passes = single_pass ? 1 : 1 + out.result.strips;
  out.picture_xyz.resize(static_cast<Eigen::Index>(picture.size()), 3);
  for (std::size_t i = 0; i < picture.size(); ++i) out.picture_xyz.row(static_cast<Eigen::Index>(i)) = picture[i];
  return out;
}

}  // namespace sylva::perception
