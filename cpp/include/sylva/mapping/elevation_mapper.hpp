#pragma once
// Point cloud -> 2.5D elevation map (paper Sec. "Mapping" and Appendix "Point Cloud to
// Elevation Map Conversion"; reference implementation ANYbotics grid_map_pcl).
//
// Pipeline: one counting-sort pass buckets the points by grid cell (O(1) lookup of a cell's
// points), then per cell and in parallel: voxel downsampling, outlier removal, exact Euclidean
// clustering with a cluster tolerance and min/max cluster size, choice of the ground cluster
// (lowest centroid as in the paper, or the largest / highest), and its ground estimate. A last
// pass over the grid detects cells whose chosen cluster floats (branches or crown with no
// ground return below) from their neighbourhood and repairs or marks them.
// Algorithm notes with the equations: docs/mapping_elevation.md.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/io/point_cloud_io.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

/// Parameters of ElevationMapper (YAML section "elevation"; docs/mapping_elevation.md says
/// where each default comes from). Lengths in metres, in the map frame.
struct ElevationMapperConfig {
  // ---- grid ----
  /// Cell size. Paper Sec. Mapping: "we use the resolution of 10 cm for the grid".
  double resolution_m = 0.1;
  /// Optional map bounds [min_x, min_y, max_x, max_y] in the cloud's (stored) coordinates;
  /// empty = the bounds of the cloud. Points outside are ignored.
  std::vector<double> bounds_m;
  /// Origin [x, y, z] of the cell lattice and of the stored float coordinates, in the cloud's
  /// source coordinates; empty = the map's min corner and the cloud's lowest z. Maps computed
  /// in tiles equal the map of the whole only when every tile computes in one frame (the same
  /// cells, the same float coordinates, the same voxel lattice), so the regional job sets the
  /// region's corner and lowest z for every tile. The map's min corner (bounds_m or the
  /// cloud's) is snapped down to this lattice. Float precision is that of the distance to the
  /// origin: 0.06 mm at 1 km, 1 mm at 16 km.
  std::vector<double> frame_origin_m;
  /// Optional box [min_x, min_y, max_x, max_y] (source coordinates, as bounds_m) of the cells
  /// whose layers are needed: the cells that hold a point of it (a minimum within 1e-6 cells
  /// of a cell edge counts as on it). Each stage then computes only as far around those cells
  /// as they depend on it (the reaches of tile_halo.hpp): SMRF's openings over the cells'
  /// lowest returns within their reach, every other result over the box plus the reach of
  /// the stages after it. The needed cells equal those of the map made without the box, bit
  /// for bit; every other cell is unknown (NaN) in every layer. MapPipeline reads it as the
  /// cells whose every layer (traversability and occupancy too) is needed. A regional job's
  /// tile is mapped on its core plus halo and sets its core here: the outer halo, which only
  /// SMRF's openings read, then costs the openings alone. Empty (the default): every cell.
  std::vector<double> needed_box_m;
  /// Cells with fewer points (after filtering) stay unknown (grid_map_pcl
  /// min_num_points_per_cell = 2: one return alone is too easily a stray).
  int min_points_per_cell = 2;

  // ---- downsampling (paper: "downsampling the input point cloud", VoxelGrid of [rusu2011]) ----
  /// Voxel edge; points of one voxel are replaced by their centroid; 0 = off. grid_map_pcl
  /// has 0.05 m (off by default); we default to 0.02 m, at the range-noise level (1-2 cm) so no
  /// geometry is lost, because handheld clouds hold hundreds of points per cell near the walk
  /// path and per-cell clustering cost grows with the points per tolerance band.
  double downsample_voxel_m = 0.02;

  // ---- outlier removal (paper: "removing the outliers", [rusu2011]) ----
  /// "radius": a point is an outlier with fewer than outlier_min_neighbors other points within
  /// outlier_radius_m (exact 3D distance, searched through the cell buckets: O(N), no tree);
  /// "statistical": PCL StatisticalOutlierRemoval (mean distance to outlier_mean_k neighbours;
  /// slow on millions of points, offered for parity with grid_map_pcl); "none".
  std::string outlier_removal = "radius";
  /// 0.2 m keeps every point of a surface sampled at >= 1 point per 0.1 m cell, while a stray
  /// return (multipath, dust, mixed pixel) is usually farther than that from any surface.
  double outlier_radius_m = 0.2;
  /// Two neighbours: a point and a single partner stray are still removed.
  int outlier_min_neighbors = 2;
  /// grid_map_pcl defaults (mean_K = 10, stddev_threshold = 1.0), used by "statistical".
  int outlier_mean_k = 10;
  double outlier_stddev_mul = 1.0;  ///< "statistical": threshold in standard deviations of the mean distance

  // ---- clustering (paper: Euclidean clusters with a cluster tolerance, [rusu2010]) ----
  /// Points closer than this are in one cluster. grid_map_pcl uses 0.3 m; the paper's appendix
  /// finds smaller values filter clutter better at the cost of thin trees. 0.2 m is about ten
  /// range-noise sigmas (ground never splits) and still bridges the point gaps along a trunk
  /// scanned from a few metres, so a stem stays one column cluster from the ground up.
  double cluster_tolerance_m = 0.2;
  /// Clusters with fewer points are ignored (grid_map_pcl min_num_points = 2).
  int min_cluster_size = 2;
  /// Clusters with more points are ignored (grid_map_pcl max_num_points = 1e6).
  int max_cluster_size = 1000000;
  /// Which cluster gives the elevation: "lowest" (lowest centroid, the paper), "largest" (most
  /// points) or "highest" (highest centroid, a surface model of the top).
  std::string ground_cluster = "lowest";

  // ---- ground estimate of the chosen cluster ----
  /// "centroid": mean z of the cluster (the paper). "low_band": mean z of the cluster's points
  /// within low_band_m above its lowest point. "adaptive": low_band, except in stem cells: the
  /// cell's points rise from the cluster's base in one vertical chain (gaps <= column_max_gap_m)
  /// at least column_min_height_m high, and the cell centre lies on the stem side of the bark;
  /// those get the chain's mean z (the paper's "height of the tree trunk determines the
  /// height"). Default adaptive: a bush standing on the ground merges with it into one cluster
  /// and its centroid would lift the ground by tens of cm, while a stem must stay high.
  std::string ground_estimate = "adaptive";
  /// About 5 range-noise sigmas: the whole noisy ground layer, not the understory above it.
  double low_band_m = 0.1;
  /// Above the tallest understory (bushes up to 1.5 m) plus a margin for a branch just above
  /// it, below any stem seen by a walking scanner (crowns start several metres up).
  double column_min_height_m = 2.0;
  /// Vertical gap that still continues a stem's chain: bark points of a stem scanned from
  /// 5-10 m are a few cm to ~0.3 m apart; a branch over a bush is usually farther.
  double column_max_gap_m = 0.5;
  /// Cells without data or left floating with at least 3 of their 8 neighbours on a stem's
  /// bark chain (the unseen inside of a stem) take the chain height, so stems are solid.
  bool fill_column_holes = true;

  // ---- stem footprints (circle fits to the bark of each stem) ----
  /// Fit a circle to the bark returns of each stem (a group of cells whose chain reaches
  /// column_min_height_m) just above the ground, and decide stem vs ground per cell from it:
  /// cells whose centre is inside the fitted cross-section are the stem's (their unseen inside
  /// included), the other cells of the group take their low-band ground. Without it, a cell
  /// that a stem covers partly can take the bark height (its lowest cluster is ground + bark)
  /// when the per-cell bark side test fails. Stems that give no good fit keep the per-cell test.
  bool stem_fit = true;
  /// Bark band fitted, above the local ground: above ground noise, bumps and most litter, and
  /// below 1 m so that the cross-section is the one at the ground (a stem leaning 4 deg moves
  /// 7 cm per metre; the butt flare widens it by ~15 % at the base, sim and real stems alike).
  double stem_fit_min_height_m = 0.15;
  double stem_fit_max_height_m = 1.0;  ///< top of the fitted bark band above the local ground (m)
  /// RANSAC inlier distance: two range-noise sigmas (1-2 cm) plus bark roughness.
  double stem_fit_tolerance_m = 0.03;
  /// Radii accepted: thinner stems are not obstacles the step test misses; thicker than the
  /// forests the machine works in (paper: DBH 0.2-0.6 m).
  double stem_min_radius_m = 0.04;
  double stem_max_radius_m = 0.6;  ///< largest stem radius fitted (m); also bounds the wall holes filled
  /// A fit needs this many inliers and an arc of at least stem_fit_min_arc_deg seen: a stem
  /// seen from one side only constrains its radius badly (then the per-cell test decides).
  int stem_fit_min_inliers = 15;
  double stem_fit_min_arc_deg = 120.0;  ///< arc of the circle the inliers must cover (deg, in 1/16 sectors)
  /// A stem is hollow to a scanner: at most this many band returns (as a fraction of the
  /// inliers) may lie more than 2 tolerances inside the circle; foliage fails this test.
  double stem_fit_max_interior_fraction = 0.1;

  // ---- walls (trunks as obstacles whatever the ground estimate does) ----
  /// Write layer "wall": 1 where the cell's returns rise in one vertical run (gaps <=
  /// column_max_gap_m) by wall_min_own_height_m, continuing through the cell and its 8
  /// neighbours to at least column_min_height_m, from within column_max_gap_m of the local ground (the lowest return of the cell and its 8 neighbours), where a fitted stem's
  /// cross-section covers the cell centre, and in the cells such walls enclose (up to a
  /// cross-section of stem_max_radius_m). OccupancyConfig::obstacle_layer makes them obstacles.
  /// The same heights as a stem column: above the understory, below any stem seen from the
  /// ground. Without it, a trunk whose cells were given the ground (a scanner that samples
  /// surfaces uniformly returns ground under and beside the bark) is free in the occupancy.
  bool walls = true;
  /// Height the run must rise within the cell itself: above the machine's step limit (about
  /// 0.4 m, TraversabilityConfig::critical_step_m), so the cell holds more than a step; a stem
  /// leaning 11 deg still crosses a 0.1 m cell over 0.5 m of height. Above that, the run may
  /// continue through the 8 neighbours (the bark of a leaning stem moves out of the cell).
  double wall_min_own_height_m = 0.5;
  /// Steepest lean of a stem whose staircase of short runs (the bark of a leaning stem crosses
  /// a 0.1 m column over 0.27 m of height at 20 deg) still makes walls; 0 = off. Forest stems
  /// lean up to about 30 deg (the independent stand model's steepest is 29 deg); a stem leaning
  /// further is a hung-up or fallen tree, a log for the ground. docs/mapping_elevation.md, step 11.
  double wall_max_lean_deg = 30.0;

  // ---- ground filter ----
  /// "envelope": the ground is the chosen cluster of each cell, and floating cells are found
  /// by the lower envelope and repaired (below): ground-based scans, where nearly every cell
  /// near the scanner holds ground returns. "smrf": the simple morphological filter of airborne
  /// scans (Pingel et al. 2013, PDAL filters.smrf): from above most cells of a forest hold only
  /// crown or shrub returns; the ground returns are found on the lowest surface by openings of
  /// growing windows, and the other cells are interpolated from the ground cells within
  /// repair_fill_max_m. mapConfigFor chooses it for airborne clouds.
  std::string ground_filter = "envelope";
  /// Largest window radius of the openings: the widest object (a crown, a thicket) without a
  /// ground return under it that is removed. PDAL's default is 18 m (buildings); forest
  /// crowns are narrower, see docs/mapping_elevation.md ("Airborne ground").
  double smrf_window_m = 18.0;
  /// Slope tolerated by the openings (rise over run): a bump of the lowest surface narrower than
  /// the window counts as an object where it rises more than slope * window radius. PDAL 0.15.
  double smrf_slope = 0.15;
  /// A return is ground within smrf_threshold_m + smrf_scalar * (terrain slope) of the
  /// provisional terrain (Pingel et al. 2013 and PDAL: 0.5 m, 1.25).
  double smrf_threshold_m = 0.5;
  double smrf_scalar = 1.25;  ///< factor of the terrain slope in the ground threshold (see smrf_threshold_m)

  // ---- repair of floating cells (branches/crown with no ground return under them) ----
  /// "interpolate": floating cells get the ground interpolated from their neighbours;
  /// "mark": they become unknown (NaN) in "elevation"; "none": no detection.
  std::string repair = "interpolate";
  /// A cell floats when its chosen cluster's lowest point is more than repair_gap_m above the
  /// cone z_low(n) + repair_max_slope * distance over the cells n within
  /// repair_envelope_radius_m: terrain cannot rise faster than this slope (1.0 = 45 deg,
  /// steeper than drivable forest slopes).
  double repair_max_slope = 1.0;
  /// Reach of that cone (in x and y: a square window). A cluster h above the ground floats
  /// when a ground cell lies within (h - repair_gap_m) / repair_max_slope, so the radius only
  /// has to cover the widest patch without a ground return under a cluster: docs/mapping_elevation.md
  /// ("Bounded supports") has the measurements. Every stage reads a bounded neighbourhood, so
  /// a map computed in tiles with a halo of requiredHaloM() equals the map of the whole.
  double repair_envelope_radius_m = 8.0;
  /// 0.3 m: above range noise and bumps, below the lowest branches worth keeping off the ground.
  double repair_gap_m = 0.3;
  /// A floating cell is still kept (a stump or log top, a ditch rim) when its lowest point is
  /// within this of the top of a kept neighbour's cluster: the surface continues from there.
  double repair_support_tolerance_m = 0.15;
  /// Longest chain of such support from a kept cell. A floating surface is at most
  /// (H - repair_gap_m) / repair_max_slope wide for a step of height H (logs, stumps, boulders,
  /// ditch rims); beyond the chain, cells are interpolated from their neighbours.
  double repair_support_max_m = 2.0;
  /// Floating cells are interpolated ring by ring up to this distance from a known cell; farther
  /// ones stay unknown (ground nobody saw, as HoleFillingConfig leaves wide holes unknown).
  double repair_fill_max_m = 4.0;
  /// Cells whose lowest returns lie on the envelope but are too few for a valid cluster (one
  /// or two ground returns under an overhanging stem, a branch or a bush) take them as ground
  /// instead of the cluster above them (lowest-cluster rule only). On simulated stands nearly all
  /// cells off by more than 0.25 m without it held exactly one ground return.
  bool sparse_ground = true;

  // ---- execution ----
  /// Worker threads; 0 = all. MapPipeline runs its later stages (traversability) on as many.
  /// Results do not depend on it.
  int num_threads = 0;
  /// Points per chunk when streaming from a file.
  std::size_t file_chunk_points = std::size_t{1} << 20;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the field.
  void validate() const;
};

/// A stem cross-section fitted to the bark just above the ground (map frame).
struct StemFootprint {
  Eigen::Vector2d center_m = Eigen::Vector2d::Zero();  ///< centre of the cross-section (map frame, m)
  double radius_m = 0.0;                               ///< radius of the cross-section (m)
  double base_z_m = 0.0;          ///< local ground (low-band z) under the stem's cells
  std::size_t inliers = 0;        ///< bark returns within stem_fit_tolerance_m of the circle
  double rms_m = 0.0;             ///< their RMS distance to the circle
  double arc_deg = 0.0;           ///< arc seen (16 sectors)
};

/// Timings and counts of one conversion.
struct ElevationReport {
  double read_s = 0.0;     ///< reading the file (computeFromFile) or converting the cloud
  double bucket_s = 0.0;   ///< counting sort of the points into cells
  double filter_s = 0.0;   ///< downsampling and outlier removal
  double cluster_s = 0.0;  ///< per-cell clustering and ground estimate
  double repair_s = 0.0;   ///< floating-cell detection and repair
  double total_s = 0.0;   ///< the whole conversion (s, wall time)
  std::uint64_t points_in = 0;            ///< points given or read
  std::uint64_t points_in_bounds = 0;     ///< inside the map bounds
  std::uint64_t points_after_downsampling = 0;  ///< after the voxel filter
  std::uint64_t points_after_filtering = 0;  ///< after outlier removal too
  std::uint64_t cells = 0;                ///< cells of the map (of needed_box_m when it is set, as the counts below)
  std::uint64_t cells_with_points = 0;    ///< cells holding >= 1 point of the input
  std::uint64_t cells_below_min_points = 0;  ///< cells with points, fewer than min_points_per_cell after filtering
  std::uint64_t cells_with_data = 0;      ///< cells with an elevation in "elevation_raw"
  std::uint64_t floating_cells = 0;       ///< detected floating before the support test
  std::uint64_t supported_cells = 0;      ///< floating but kept (stump tops, rims)
  /// Floating or cluster-less cells whose lowest returns lie on the lower envelope and give
  /// their ground (one or two ground returns under an overhanging stem or a branch).
  std::uint64_t sparse_ground_cells = 0;
  std::uint64_t repaired_cells = 0;       ///< "ground_repaired" == 1
  std::uint64_t object_cells = 0;         ///< ground_filter smrf: cells whose lowest return is an object
  std::uint64_t ground_returns = 0;       ///< ground_filter smrf: returns taken as ground
  std::uint64_t column_cells = 0;         ///< cells taken as stem columns (adaptive estimate)
  std::uint64_t hole_filled_cells = 0;    ///< unknown cells inside stems filled (fill_column_holes)
  std::uint64_t stem_groups = 0;          ///< groups of stem-chain cells (stem_fit)
  std::uint64_t stem_groups_too_wide = 0; ///< groups wider than a stem can be: not fitted
  std::uint64_t stems_fitted = 0;         ///< circles accepted (see "stems")
  std::uint64_t stem_cells = 0;           ///< cells whose centre lies in a fitted stem ("stem" = 1)
  std::uint64_t stem_side_cells = 0;      ///< stem-chain cells outside every fit, given the ground
  std::uint64_t wall_cells = 0;           ///< cells with a wall of returns from the ground ("wall" = 1)
  std::uint64_t wall_interior_cells = 0;  ///< cells inside walls or a fitted stem ("wall" = 1)
  std::uint64_t wall_leaning_cells = 0;   ///< of wall_cells: on the staircase of a leaning trunk
  double stem_s = 0.0;                    ///< stem fitting (part of cluster_s)
  std::uint64_t peak_memory_bytes = 0;    ///< estimate of the mapper's own buffers
  int threads = 0;                        ///< threads used (num_threads, or all cores)
  std::vector<StemFootprint> stems;       ///< fitted stems, in grid order of their groups
};

/// Converts point clouds to elevation maps. Layers (names are an API):
///  "elevation" ground estimate after repair; "elevation_raw" before repair;
///  "point_count" points after filtering; "min_z", "max_z" of those points;
///  "cluster_count" valid clusters; "ground_spread" std-dev of the chosen cluster's z;
///  "ground_repaired" 1 repaired/marked, 0 kept, NaN unknown;
///  "stem" 1 where the cell centre lies in a fitted stem cross-section, else 0;
///  "wall" 1 where a wall of returns rises from the ground, inside such walls or in a fitted
///  stem, else 0 (config.walls; an obstacle for OccupancyConfig::obstacle_layer).
/// Elevations are in the map frame; geoOrigin() is the cloud's origin.
class ElevationMapper {
 public:
  /// Validates `config` (InvalidArgument naming the first bad field).
  explicit ElevationMapper(ElevationMapperConfig config);
  /// The configuration in use.
  const ElevationMapperConfig& config() const { return config_; }

  /// InvalidArgument for an empty cloud, a cloud with non-finite points or nothing in bounds.
  GridMap computeMap(const PointCloud& cloud, ElevationReport* report = nullptr,
                     const ProgressCallback& progress = {}) const;
  /// Streams the file through sylva::io::PointCloudReader in chunks of file_chunk_points and
  /// stores points compactly (12 bytes each), so clouds larger than memory as doubles fit.
  /// IoError for unreadable files, InvalidArgument for an empty cloud.
  GridMap computeFromFile(const std::string& path, ElevationReport* report = nullptr,
                          const ProgressCallback& progress = {}) const;
  /// The same from chunks already read: `info` is the file's (bounds, origin, CRS; bounds and
  /// point count known), `next` replaces its argument's content with the next chunk, as
  /// io::PointCloudReader::readChunk does, and returns its size (0 at the end). Equal to
  /// computeFromFile on the file the chunks came from, in the same order. Lets a caller that
  /// has read the file for something else (the cloud profile) map it without decoding it
  /// again.
  using NextChunk = std::function<std::size_t(PointCloud&)>;
  /// The map of the chunks `next` hands out (see NextChunk) of the file `info` describes.
  /// InvalidArgument when `info` has no finite bounds or the chunks hold no point.
  GridMap computeFromChunks(const io::CloudInfo& info, const NextChunk& next, ElevationReport* report = nullptr,
                            const ProgressCallback& progress = {}) const;

 private:
  /// computeFromFile's and computeFromChunks's body; `source` opens the errors' messages.
  GridMap computeStreamed(const std::string& source, const io::CloudInfo& info, const NextChunk& next,
                          ElevationReport* report, const ProgressCallback& progress) const;

  ElevationMapperConfig config_;
};

}  // namespace sylva::mapping
