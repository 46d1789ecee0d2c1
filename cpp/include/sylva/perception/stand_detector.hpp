#pragma once
// Whole-stand tree detection (inventory, mission-planning aid; paper Sec. 9.3.1): the stand
// is cut into square tiles that overlap; each tile (core + overlap) gets its own ground grid
// and TreeDetector run, in parallel with TBB; a detection is kept only by the tile whose
// core contains its position, so trees on tile borders are reported exactly once. Files
// larger than memory are streamed in strips of tile rows (one pass over the file per strip).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/perception/tree_detector.hpp"

namespace sylva::perception {

/// Parameters of the whole-stand detection: the tiles, streaming, and the tree detector
/// each tile runs.
struct StandDetectorConfig {
  double tile_size_m = 20.0;     ///< tile core edge in m (a few hundred thousand points per tile at MLS density)
  /// Overlap on each side in m: more than half the widest accepted cluster (2.5 m / 2) plus the
  /// cluster tolerance, so every tree in a core is whole in its tile.
  double tile_overlap_m = 1.5;
  /// [x, y] in source coordinates (stored + origin) on which the tile grid and the tiles'
  /// ground cells are anchored: tile borders lie at anchor + k tile_size_m, ground cell
  /// borders at anchor + k detector.ground_cell_m. Empty: [0, 0], the source frame's own
  /// lattice. A tile's detection depends on which points it holds, so the grid must not
  /// depend on where a file's bounding box starts: on a fixed lattice a stand's trees are the
  /// same whether its file holds more or less around them, and every part of one survey (a
  /// regional job's tiles, one file, all files in one process) is cut on the same grid.
  std::vector<double> tile_anchor_xy_m;
  /// z is already height above ground (a normalised cloud): the ground is the plane z = 0 of
  /// the source frame, not a ground grid (which would take a cloud's lowest returns for
  /// ground, its stem bases and shrubs where the ground points were removed).
  bool z_is_height_above_ground = false;
  /// Streaming: a file of more points is read in strips of tile rows of about this many points.
  std::size_t max_points_in_memory = 40000000;
  /// Points per streamed chunk.
  std::size_t chunk_points = std::size_t{1} << 20;
  /// Stand mode keeps only stem-confirmed detections: over a whole plot, unfitted clusters
  /// (stumps, bush clumps) were the only false positives in `sylva eval detection`. Without
  /// them the paper's clusters add nothing the stem search misses (the same stems, on the
  /// simulator, the real plots and uniformly sampled stands) at a third of a dense tile's time.
  TreeDetectorConfig detector = [] {
    TreeDetectorConfig c;
    c.keep_unfitted_clusters = false;
    c.use_cluster_pipeline = false;
    return c;
  }();

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("tile_size_m", tile_size_m);
    v.field("tile_overlap_m", tile_overlap_m);
    v.field("tile_anchor_xy_m", tile_anchor_xy_m);
    v.field("z_is_height_above_ground", z_is_height_above_ground);
    v.field("max_points_in_memory", max_points_in_memory);
    v.field("chunk_points", chunk_points);
    v.nested("detector", detector);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// The trees of a stand and how they were found.
struct StandDetectionResult {
  /// Detections in the cloud's stored coordinates; add `origin` for the source frame.
  std::vector<TreeDetection> trees;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< the cloud's origin (source frame, m)
  std::string crs_wkt;    ///< the file's coordinate reference system (WKT), empty when unknown
  std::size_t points = 0;  ///< points of the cloud
  int tiles = 0;           ///< tiles of the grid (empty ones included)
  int strips = 1;        ///< file passes (1 when the stand fits in memory)
  double time_s = 0.0;   ///< wall time of the detection in s
};

/// The tile grid of a stand detection: nx x ny cores of `size` from `min` (stored coordinates),
/// tiles numbered row-major from 0.
struct StandTileGrid {
  Eigen::Vector2d min = Eigen::Vector2d::Zero();  ///< the first tile's lower corner (stored coordinates, m)
  int nx = 1;           ///< tiles along x
  int ny = 1;           ///< tiles along y
  double size = 20.0;   ///< tile core edge in m (StandDetectorConfig::tile_size_m)
};

/// A detection of one tile in or near its core (within merge_distance_m / 2): the border
/// candidates of neighbouring tiles are resolved by resolveStandBorders().
struct StandTileCandidate {
  TreeDetection det;      ///< the detection (stored coordinates of the cloud)
  std::size_t tile = 0;  ///< global tile index (row-major over the whole grid)
  bool in_core = false;  ///< the position lies in the tile's own core
};

/// Detects every tree of a stand once, in overlapping tiles (see the file's comment).
class StandDetector {
 public:
  /// Validates `config` (InvalidArgument); its detector's crop box is dropped (the tiles crop).
  explicit StandDetector(const StandDetectorConfig& config = {});
  /// The configuration in use.
  const StandDetectorConfig& config() const { return config_; }

  /// Detects every tree of an in-memory cloud (gravity-aligned, z up).
  StandDetectionResult detect(const PointCloud& cloud, const ProgressCallback& progress = {}) const;
  /// Detects every tree of a point cloud file (any format sylva::io reads), streaming in
  /// strips when the file holds more than max_points_in_memory points. IoError on bad files.
  StandDetectionResult detectFile(const std::string& path, const ProgressCallback& progress = {}) const;

  /// The tile grid laid over stored bounds [min, max] of a cloud whose origin is `origin`
  /// (config().tile_anchor_xy_m is in source coordinates): the grid detect() uses.
  StandTileGrid tileGrid(const Eigen::Vector2d& min, const Eigen::Vector2d& max,
                         const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) const;
  /// The candidates of the tiles [col0, col1) x [row0, row1) of `grid` from a cloud holding
  /// at least those tiles' points plus tile_overlap_m (more points are ignored), in tile order:
  /// a part of a stand detection (detect() is resolveStandBorders of all tiles' candidates).
  /// `threads`: at most this many threads (0: all). InvalidArgument for a range off the grid.
  std::vector<StandTileCandidate> detectTiles(const PointCloud& cloud, const StandTileGrid& grid, int col0, int col1,
                                              int row0, int row1, int threads = 0,
                                              const ProgressCallback& progress = {}) const;

 private:
  StandDetectorConfig config_;
};

/// Exactly once: a tree is reported by the tile whose core holds its estimate; estimates of
/// one tree by two tiles (closer than merge_distance_m) are one tree, the in-core one first,
/// then the lower tile index. Deterministic and independent of the candidates' order between
/// tiles; the result is in tile order.
std::vector<TreeDetection> resolveStandBorders(std::vector<StandTileCandidate> candidates, double merge_distance_m);

/// "snag" for a snag (TreeDetection::snag), else "tree": the class column of the inventory
/// files, the values the stand model's truth list uses.
const char* treeClassName(const TreeDetection& tree);

/// CSV with header id,x,y,z,dbh_m,height_m,score,source,grasp_diameter_m,breast_height_x,
/// breast_height_y,stem_top_m,class (absolute coordinates: stored + origin; x, y, z the stem
/// axis at the ground, breast_height_x/y its centre at 1.3 m, where inventories measure a
/// stem; empty dbh when not fitted; class tree or snag, so that a selection can keep or skip
/// snags). IoError when the file cannot be written.
void writeTreesCsv(const std::string& path, const std::vector<TreeDetection>& trees,
                   const Eigen::Vector3d& origin = Eigen::Vector3d::Zero());
/// GeoJSON FeatureCollection of Points [x, y, z] with the same properties (breast_height_xy
/// as [x, y]); `crs_wkt` is
/// recorded as a "crs_wkt" member when not empty.
void writeTreesGeoJson(const std::string& path, const std::vector<TreeDetection>& trees,
                       const Eigen::Vector3d& origin = Eigen::Vector3d::Zero(), const std::string& crs_wkt = "");

}  // namespace sylva::perception
