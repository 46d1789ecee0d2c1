#pragma once
// What a point cloud is, measured from the cloud itself, before any parameter is chosen:
// how dense it is, how dense its ground is, how much relief it has, whether z is already
// height above ground, and whether it was seen from above (airborne) or from the ground
// (mobile / terrestrial). mapConfigFor() (map_setup.hpp) turns a profile into mapping
// parameters; the stand detection uses the same profile for its own.
//
// How each field is measured (docs/mapping.md, "Profile of a cloud", has the equations):
//
//  * Lowest surface. The points are binned into square columns of `column_m`, the smallest
//    of 0.25, 0.5, 1, 2, 4, ... m at which the median occupied column holds at least 8
//    points (so an empty column means "no data", not a Poisson gap: P(0 | 8) = 0.03 %).
//    z0(c) is the lowest z of column c. A point's height above ground is h = z - z0(c). A
//    column is terrain unless z0(c) lies more than a 45 deg rise + 0.5 m above the lowest of
//    its 8 neighbours (then it holds only crown or stem returns); relief and slope use the
//    terrain columns.
//  * Ground layer. A point is in the ground layer when h <= 0.3 m + s(c) * column_m * sqrt 2,
//    with s(c) = min(1, max |z0(c) - z0(n)| / column_m over the 4 neighbours n): the
//    lowest return of a column lies at its downhill corner, so the allowance grows with the
//    local slope.
//  * Densities are per m^2 of occupied area (occupied columns x column_m^2), not of the
//    bounding box, so a round plot or a corridor is not diluted by its empty corners.
//  * Vertical surfaces. The points with h in [1, 3] m (the "band", above shrubs' bases and
//    below most crowns) are put in 0.1 x 0.1 x 0.1 m voxels. An xy column of 0.1 m is a
//    vertical surface when at least 5 of its 20 voxels are occupied (0.5 m of wall).
//    `vertical_fraction` is the share of band points in such columns. A scanner on the
//    ground sees trunks side-on: their bark fills such columns. From above, a 0.1 m column
//    receives about rho * 0.01 pulses (rho per m^2); 5 returns in distinct 0.1 m slots of one
//    column are then rare (Poisson: < 0.4 % of columns even at 100 returns/m^2 in the band).
//  * Normalised heights: the lowest surface lies at z = 0 everywhere (|z0| <= 0.3 m in at
//    least 80 % of the columns, over at least 4 columns).
//  * Geometry: ground-based when the band holds >= 200 points and vertical_fraction >= 0.1;
//    airborne when it holds >= 200 points and vertical_fraction < 0.1; with fewer band points
//    (bare ground) airborne when the cloud has < 100 points/m^2 or >= 10 % multiple returns.
//
// Clouds of more than `max_sample_points` are profiled on every k-th point for the band
// and ground-layer measures (counts are scaled back by k); bounds, counts, columns and
// returns always use every point.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sylva/core/point_cloud.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::mapping {

/// Where the scanner was: above the canopy, or on the ground among the stems.
enum class SensorGeometry {
  Airborne,  ///< ALS (aircraft, UAV): looks down, sees the ground between crowns, few vertical surfaces
  Ground,    ///< MLS / TLS: dense, sees trunks side-on (bark walls), occludes behind them
};
/// "airborne" or "ground".
std::string toString(SensorGeometry geometry);

/// What a point cloud looks like to the map setup (MapSetup): density, ground layer, relief,
/// returns and scan geometry, measured on the cloud before mapping it.
struct CloudProfile {
  // ---- counts and extent (source coordinates: origin + stored xyz) ----
  std::uint64_t points = 0;                 ///< finite points profiled
  Eigen::Vector3d min_m = Eigen::Vector3d::Zero();  ///< lower corner of the points' bounds (m)
  Eigen::Vector3d max_m = Eigen::Vector3d::Zero();  ///< upper corner of the points' bounds (m)
  double column_m = 0.0;                    ///< column size of the lowest surface (see above)
  std::uint64_t columns_occupied = 0;       ///< columns holding >= 1 point
  double area_m2 = 0.0;                     ///< columns_occupied * column_m^2
  double points_per_m2 = 0.0;               ///< points / area_m2
  double ground_points_per_m2 = 0.0;        ///< ground-layer points / area_m2
  double ground_fraction = 0.0;             ///< ground-layer points / points
  /// Mean spacing of ground returns, 1 / sqrt(ground_points_per_m2) [m].
  double ground_spacing_m = 0.0;

  // ---- returns ----
  bool has_return_numbers = false;          ///< the source carries return numbers
  double multiple_return_fraction = 0.0;    ///< share of points with return number > 1

  // ---- terrain (from the lowest surface z0) ----
  double relief_m = 0.0;                    ///< 98th - 2nd percentile of z0 over the terrain columns
  double slope_p50 = 0.0;                   ///< median of s(c) (rise / run, capped at 1)
  double slope_p90 = 0.0;                   ///< 90th percentile of s(c)
  bool z_normalised = false;                ///< z is already height above ground
  double normalised_column_fraction = 0.0;  ///< share of columns with |z0| <= 0.3 m

  // ---- scan geometry ----
  std::uint64_t band_points = 0;            ///< points 1-3 m above the lowest surface (scaled)
  double vertical_fraction = 0.0;           ///< share of band points on vertical surfaces
  SensorGeometry geometry = SensorGeometry::Ground;  ///< airborne or ground-based, from vertical_fraction
  /// One sentence per decision above with the figures it rests on (for terminals and summaries).
  std::vector<std::string> evidence;

  /// Expected points of a square cell of `resolution_m` on the occupied area.
  double pointsPerCell(double resolution_m) const { return points_per_m2 * resolution_m * resolution_m; }
  /// Expected ground-layer points of such a cell.
  double groundPointsPerCell(double resolution_m) const {
    return ground_points_per_m2 * resolution_m * resolution_m;
  }
};

/// How profileCloud / profileCloudFile sample and stream the cloud.
struct CloudProfileConfig {
  /// Above this many points, the band and ground-layer measures use every k-th point (the
  /// counts, columns and bounds still use all): 4 M points keep the profile well under a
  /// second while every trunk keeps hundreds of band returns.
  std::size_t max_sample_points = std::size_t{4} << 20;
  /// Points per chunk when streaming a file.
  std::size_t file_chunk_points = std::size_t{1} << 20;
  /// Threads decoding the file (io::ReadOptions::threads; 0: every core of the caller's
  /// arena). profileAndMapFile puts its request's elevation.num_threads here, so that the
  /// profile's pass decodes on the threads the map runs on.
  std::size_t read_threads = 0;

  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Profiles an in-memory cloud. InvalidArgument for an empty cloud or non-finite points.
CloudProfile profileCloud(const PointCloud& cloud, const CloudProfileConfig& config = {});
/// Profiles a point cloud file by streaming it (never holding it as doubles). IoError for
/// an unreadable file, InvalidArgument for a file without points.
CloudProfile profileCloudFile(const std::string& path, const CloudProfileConfig& config = {});
/// The same, handing each chunk to `visit` once it is profiled (the visitor may take the
/// chunk's content) and the file's info to `info` (bounds found by a first pass for XYZ/CSV):
/// a caller that needs the points too (profileAndMapFile) reads a compressed file once.
using ProfiledChunkVisitor = std::function<void(PointCloud& chunk)>;
/// profileCloudFile with a visitor of the chunks (see ProfiledChunkVisitor); `info`, when
/// given, receives the file's header information. Errors as profileCloudFile(path, config).
CloudProfile profileCloudFile(const std::string& path, const CloudProfileConfig& config,
                              const ProfiledChunkVisitor& visit, io::CloudInfo* info = nullptr);

}  // namespace sylva::mapping
