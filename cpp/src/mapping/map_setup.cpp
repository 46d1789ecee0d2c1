// Mapping parameters from a cloud's profile, and the diagnosis of empty or mostly unknown
// maps. Rules and reasons: map_setup.hpp and docs/mapping.md.
#include "sylva/mapping/map_setup.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/text_format.hpp"

namespace sylva::mapping {

namespace {

// Ground-based default cell: the paper's ("we use the resolution of 10 cm for the grid").
constexpr double kGroundResolutionM = 0.1;
// Airborne default cell: the usual cell of a terrain model from ALS at 1-20 points/m^2.
constexpr double kAirborneResolutionM = 1.0;
// A cell needs 2 points (grid_map_pcl) only when its ground gets >= 4 returns on average:
// then P(fewer than 2 | Poisson 4) = 9 %; below that, most ground cells would be unknown.
constexpr double kTwoPointsMinGroundPerCell = 4.0;
// The radius filter keeps a ground point when it expects >= 4 x the neighbours it needs
// (P(< 2 | Poisson 8) = 0.3 % of ground points lost).
constexpr double kNeighbourMargin = 4.0;
// Holes up to this many mean ground spacings are gaps of the sampling: a terrain model
// interpolates across them (a 2-spacing gap between returns is common; P(no return within
// 1 spacing of a point) = e^-pi = 4 % for Poisson sampling, within 2 spacings 3e-6).
constexpr double kFillSpacings = 2.0;

/// The smallest of 0.1, 0.2, 0.25, 0.5, 1, 2, 5, 10 m at or above x (a readable suggestion).
double niceCell(double x) {
  for (double v : {0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0})
    if (v + 1e-9 >= x) return v;
  return std::ceil(x);
}

/// Radius at which a ground point expects kNeighbourMargin x `need` neighbours.
double neededRadius(double ground_per_m2, int need) {
  if (!(ground_per_m2 > 0.0)) return std::numeric_limits<double>::infinity();
  return std::sqrt(kNeighbourMargin * need / (M_PI * ground_per_m2));
}

}  // namespace

void MapSetupRequest::validate() const {
  require(sensor == "auto" || sensor == "als" || sensor == "mls" || sensor == "tls",
          "MapSetupRequest.sensor must be one of \"auto\", \"als\", \"mls\", \"tls\" (got \"" + sensor + "\")");
  require(std::isfinite(resolution_m) && resolution_m >= 0.0,
          "MapSetupRequest.resolution_m must be finite and >= 0 (0 = the sensor's default; got " +
              std::to_string(resolution_m) + ")");
}

MapSetup mapConfigFor(const CloudProfile& profile, const MapSetupRequest& request) {
  request.validate();
  MapSetup s;
  s.sensor_from_profile = request.sensor == "auto";
  s.geometry = s.sensor_from_profile ? profile.geometry
                                     : (request.sensor == "als" ? SensorGeometry::Airborne : SensorGeometry::Ground);
  s.sensor = s.sensor_from_profile ? (s.geometry == SensorGeometry::Airborne ? "als" : "ground") : request.sensor;
  const bool airborne = s.geometry == SensorGeometry::Airborne;
  s.choices.push_back(s.sensor_from_profile
                          ? std::string("sensor: ") + (airborne ? "airborne (als)" : "ground-based (mls/tls)") +
                                " from the cloud's geometry (--sensor overrides)"
                          : "sensor: " + request.sensor + " (as requested)");

  ElevationMapperConfig& e = s.config.elevation;
  const double res = request.resolution_m > 0.0 ? request.resolution_m
                                                : (airborne ? kAirborneResolutionM : kGroundResolutionM);
  e.resolution_m = res;
  s.choices.push_back(request.resolution_m > 0.0
                          ? format("resolution_m = %.3g (as requested)", res)
                          : format(airborne ? "resolution_m = %.3g: the usual cell of an airborne terrain model"
                                         : "resolution_m = %.3g: the paper's cell for ground-based scans",
                                res));

  // Points a cell needs.
  const double ground_per_cell = profile.groundPointsPerCell(res);
  if (ground_per_cell < kTwoPointsMinGroundPerCell) {
    e.min_points_per_cell = 1;
    e.min_cluster_size = 1;
    s.choices.push_back(format("min_points_per_cell = min_cluster_size = 1: the ground gives about %.2g returns per "
                            "%.3g m cell (fewer than 4, so asking for 2 would leave most ground cells unknown)",
                            ground_per_cell, res));
  } else {
    s.choices.push_back(format("min_points_per_cell = %d: the ground gives about %.3g returns per cell", e.min_points_per_cell,
                            ground_per_cell));
  }

  // Outlier filter radius from the ground's point spacing.
  const double r_need = neededRadius(profile.ground_points_per_m2, e.outlier_min_neighbors);
  const double r_max = std::max(0.5, 2.0 * res);
  if (airborne) {
    // Under a closed canopy an airborne scan's ground returns are isolated: the radius filter
    // took them for strays (lasr_bcts_3 at 0.5 m: 14 % of the points, and the cells' ground
    // from metres up). The morphological filter has its own test of low outliers, and a high
    // stray is an object to it like a crown.
    e.outlier_removal = "none";
    s.choices.push_back("outlier filter off: under a canopy an airborne scan's ground returns are isolated, and the "
                        "morphological ground filter tests low outliers itself");
  } else if (r_need <= e.outlier_radius_m) {
    s.choices.push_back(format("outlier filter: radius %.2g m (a ground point expects %.3g neighbours in it)", e.outlier_radius_m,
                            profile.ground_points_per_m2 * M_PI * e.outlier_radius_m * e.outlier_radius_m));
  } else if (r_need <= r_max) {
    e.outlier_radius_m = std::ceil(r_need * 100.0) / 100.0;
    s.choices.push_back(format("outlier filter: radius %.2g m, where a ground point expects %.0f neighbours (the ground has "
                            "%.3g points/m^2)",
                            e.outlier_radius_m, kNeighbourMargin * e.outlier_min_neighbors, profile.ground_points_per_m2));
  } else {
    e.outlier_removal = "none";
    s.choices.push_back(format("outlier filter off: at %.3g ground points/m^2 a ground point would need a radius of %.2g m "
                            "to have neighbours, where a stray cannot be told from sparse sampling",
                            profile.ground_points_per_m2, r_need));
  }

  if (airborne) {
    // From above, no trunk is seen side-on: there is no bark wall to fit or fill, and the
    // lowest band of each cell is its ground.
    e.ground_estimate = "low_band";
    e.stem_fit = false;
    e.fill_column_holes = false;
    s.choices.push_back("ground_estimate = low_band, stem_fit and fill_column_holes off: an airborne scan sees no trunk "
                        "side-on");
    // Most cells of a forest hold no ground return from above; their lowest return is a shrub
    // or a crown, which the floating-cell repair keeps wherever it lies within its slope cone
    // of a ground cell (a rough surface of vegetation that the traversability reads as steps).
    e.ground_filter = "smrf";
    s.choices.push_back("ground_filter = smrf: from above most cells hold no ground return; the morphological filter "
                        "finds the ground returns and interpolates the other cells");
  }
  // Terrain steeper than the envelope's slope would float real ground cells.
  if (profile.slope_p90 > e.repair_max_slope) {
    e.repair_max_slope = std::ceil(profile.slope_p90 * 1.5 * 10.0) / 10.0;
    s.choices.push_back(format("repair_max_slope = %.2g: 1.5 x the 90th percentile slope of the lowest surface (%.0f %%)",
                            e.repair_max_slope, 100.0 * profile.slope_p90));
  }

  // At coarse cells a drivable slope alone spans more than a step across the first step
  // window (its diagonal is 2 sqrt 2 cells): measure steps from the window's plane there.
  TraversabilityConfig& t = s.config.traversability;
  const double slope_span = 2.0 * std::sqrt(2.0) * res * std::tan(t.critical_slope_deg * M_PI / 180.0);
  if (slope_span > t.critical_step_m) {
    t.step_relative_to_plane = true;
    s.choices.push_back(format("traversability.step_relative_to_plane: at %.3g m cells a %.0f deg slope spans "
                                       "%.2g m across the step window, more than the %.2g m critical step",
                                       res, t.critical_slope_deg, slope_span, t.critical_step_m));
  }
  // Gaps between ground returns are sampling gaps, not unseen terrain, up to a few spacings.
  HoleFillingConfig& h = s.config.hole_filling;
  const double fill = kFillSpacings * profile.ground_spacing_m;
  if (fill > h.max_distance_m) {
    h.max_distance_m = std::ceil(fill * 10.0) / 10.0;
    s.choices.push_back(format("hole_filling.max_distance_m = %.2g: %.0f x the mean spacing of ground returns "
                                       "(%.2g m), so the gaps between them are filled",
                                       h.max_distance_m, kFillSpacings, profile.ground_spacing_m));
  }
  s.config.validate();
  return s;
}

void applyConfigYaml(MapPipelineConfig& config, const std::string& yaml_text, const std::string& source) {
  loadYamlFields(yaml_text, source, [&config](FieldVisitor& v) { config.visitFields(v); });
  config.validate();
}

std::vector<std::string> diagnoseMap(const MapPipelineResult& result, const MapPipelineConfig& config,
                                     const CloudProfile* profile) {
  std::vector<std::string> out;
  const ElevationReport& r = result.elevation;
  const ElevationMapperConfig& e = config.elevation;
  const double res = e.resolution_m;
  const double with_points = static_cast<double>(r.cells_with_points);
  const double with_data = static_cast<double>(r.cells_with_data);
  std::string advice;
  if (profile) {
    // Cells at least as large as the mean spacing of ground returns hold one on average.
    const double suggest = niceCell(profile->ground_spacing_m);
    advice = format("; the cloud has %.3g points/m^2 (%.3g on the ground)", profile->points_per_m2, profile->ground_points_per_m2);
    // The airborne setup (mapConfigFor's, which --sensor als asks for) is recognised by its
    // ground filter: advising it when it is already in effect would send the user in a circle.
    const bool advise_als = profile->geometry == SensorGeometry::Airborne && e.ground_filter != "smrf";
    if (advise_als) advice += ", it looks airborne: use --sensor als";
    if (suggest > res) advice += format(advise_als ? ", or --resolution %.3g" : ": use --resolution %.3g", suggest);
  }
  if (with_points > 0 && with_data < 0.5 * with_points) {
    std::string cause;
    const double after_ds = static_cast<double>(r.points_after_downsampling);
    const double removed = after_ds > 0 ? 1.0 - static_cast<double>(r.points_after_filtering) / after_ds : 0.0;
    if (e.outlier_removal != "none" && removed >= 0.5) {
      cause = "the " + e.outlier_removal +
              format(" outlier filter removed %.0f %% of the points (radius %.2g m, ", 100.0 * removed, e.outlier_radius_m) +
              std::to_string(e.outlier_min_neighbors) + " neighbours needed); set elevation.outlier_removal: none";
    } else if (static_cast<double>(r.cells_below_min_points) >= 0.5 * with_points) {
      cause = format("%.0f cells hold fewer than min_points_per_cell = ", static_cast<double>(r.cells_below_min_points)) +
              std::to_string(e.min_points_per_cell) + " points; set elevation.min_points_per_cell: 1";
    } else {
      cause = format("%.0f cells float (no ground return under vegetation) and %.0f have no valid cluster",
                  static_cast<double>(r.repaired_cells), static_cast<double>(r.cells_with_points - r.cells_with_data));
    }
    out.push_back(format("%.0f of %.0f cells holding points have an elevation: ", with_data, with_points) + cause + advice);
  }
  // Traversability needs enough known cells in a patch.
  const GridMap& map = result.map;
  if (map.has(config.traversability.elevation_layer) && map.has("traversability")) {
    const Layer& elev = map.get(config.traversability.elevation_layer);
    const Layer& trav = map.get("traversability");
    std::size_t known = 0, trav_known = 0;
    for (Eigen::Index i = 0; i < elev.size(); ++i) {
      if (std::isnan(elev.data()[i])) continue;
      ++known;
      trav_known += !std::isnan(trav.data()[i]);
    }
    if (known > 0 && static_cast<double>(trav_known) < 0.5 * static_cast<double>(known))
      out.push_back(format("traversability is known in %.0f of %.0f cells with an elevation: the cells with an "
                                   "elevation are too sparse for its patches (radius %.3g m)",
                                   static_cast<double>(trav_known), static_cast<double>(known),
                                   config.traversability.patch_radius_m) +
                    advice);
  }
  const double cells = static_cast<double>(r.cells);
  if (cells > 0 && with_points < 0.5 * cells) {
    if (profile && profile->pointsPerCell(res) < 2.0)
      out.push_back(format("only %.0f of %.0f cells hold a point: the cloud gives %.2g points per %.3g m cell, "
                                   "so most cells are empty",
                                   with_points, cells, profile->pointsPerCell(res), res) +
                    advice);
    else
      out.push_back(format("only %.0f of %.0f cells hold a point (the cloud covers %.0f %% of its bounding box); "
                                   "the rest is unknown for want of data",
                                   with_points, cells, 100.0 * with_points / cells));
  }
  return out;
}

}  // namespace sylva::mapping
