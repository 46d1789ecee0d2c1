// Whole-stand detection: overlapping tiles, TBB over tiles, strips for files larger than memory.
#include "sylva/perception/stand_detector.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <sstream>

#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::perception {

void StandDetectorConfig::validate() const {
  require(tile_size_m > 0 && std::isfinite(tile_size_m), "StandDetectorConfig.tile_size_m must be > 0");
  require(tile_overlap_m >= 0 && tile_overlap_m < tile_size_m,
          "StandDetectorConfig.tile_overlap_m must be in [0, tile_size_m)");
  require(tile_anchor_xy_m.empty() ||
              (tile_anchor_xy_m.size() == 2 && std::isfinite(tile_anchor_xy_m[0]) && std::isfinite(tile_anchor_xy_m[1])),
          "StandDetectorConfig.tile_anchor_xy_m must be empty or two finite numbers [x, y], got " +
              std::to_string(tile_anchor_xy_m.size()) + " value(s)");
  require(max_points_in_memory >= 1000, "StandDetectorConfig.max_points_in_memory must be >= 1000");
  require(chunk_points > 0, "StandDetectorConfig.chunk_points must be > 0");
  detector.validate();
}

StandDetector::StandDetector(const StandDetectorConfig& config) : config_(config) {
  // The tiles are the crop in stand mode.
  config_.detector.crop_box_xy_m.clear();
  config_.validate();
}

namespace {

// The point of the source frame the tile grid (and the tiles' ground cells) are anchored on,
// in stored coordinates.
Eigen::Vector2d tileLattice(const StandDetectorConfig& cfg, const Eigen::Vector3d& origin) {
  const Eigen::Vector2d a = cfg.tile_anchor_xy_m.empty()
                                ? Eigen::Vector2d::Zero()
                                : Eigen::Vector2d(cfg.tile_anchor_xy_m[0], cfg.tile_anchor_xy_m[1]);
  return a - origin.head<2>();
}

// Detects the tiles [col0, col1) x [row0, row1) of `grid` from `pts` (which hold at least
// those tiles' points plus the overlap). Results are concatenated in tile order: independent
// of the number of threads and of how the grid is cut into blocks.
std::vector<StandTileCandidate> detectBlock(const PointMatrix& pts, const StandTileGrid& grid, int col0, int col1,
                                            int row0, int row1, const StandDetectorConfig& cfg,
                                            const TreeDetector& detector, const Eigen::Vector3d& origin,
                                            const ProgressCallback& progress, int& tiles_done_total, int tiles_total) {
  const int rows = row1 - row0, cols = col1 - col0;
  const auto ntiles = static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows);
  std::vector<std::vector<std::uint32_t>> members(ntiles);
  const double ov = cfg.tile_overlap_m, ts = grid.size;
  for (Eigen::Index i = 0; i < pts.rows(); ++i) {
    const double x = pts(i, 0) - grid.min.x(), y = pts(i, 1) - grid.min.y();
    // The clamps to the whole grid first, then to the block: a point's tiles do not depend
    // on the block it is detected in.
    int ix0 = std::max(col0, std::max(0, static_cast<int>(std::floor((x - ov) / ts))));
    int ix1 = std::min(col1 - 1, std::min(grid.nx - 1, static_cast<int>(std::floor((x + ov) / ts))));
    int iy0 = std::max(row0, std::max(0, static_cast<int>(std::floor((y - ov) / ts))));
    int iy1 = std::min(row1 - 1, std::min(grid.ny - 1, static_cast<int>(std::floor((y + ov) / ts))));
    for (int iy = iy0; iy <= iy1; ++iy)
      for (int ix = ix0; ix <= ix1; ++ix)
        members[static_cast<std::size_t>(iy - row0) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(ix - col0)]
            .push_back(static_cast<std::uint32_t>(i));
  }
  std::vector<std::vector<StandTileCandidate>> per_tile(ntiles);
  // Two tiles estimate a tree on their common border from different points and ground grids:
  // the estimates differ by a fraction of a millimetre and may fall on opposite sides of the
  // border (then neither core holds its own tile's estimate). Candidates within this margin
  // of the core are kept and resolved across tiles.
  const double margin = 0.5 * cfg.detector.merge_distance_m;
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  tbb::parallel_for(std::size_t{0}, ntiles, [&](std::size_t t) {
    const auto& idx = members[t];
    const int ix = col0 + static_cast<int>(t % static_cast<std::size_t>(cols));
    const int iy = row0 + static_cast<int>(t / static_cast<std::size_t>(cols));
    if (idx.size() >= 10) {
      PointMatrix tile(static_cast<Eigen::Index>(idx.size()), 3);
      for (std::size_t k = 0; k < idx.size(); ++k) tile.row(static_cast<Eigen::Index>(k)) = pts.row(idx[k]);
      // Stored coordinates are source minus origin: z = 0 of the source is -origin.z() here.
      // The ground cells lie on the source frame's lattice (as the tiles): a tile's ground does
      // not depend on which points of its neighbourhood the cloud holds.
      GroundGrid ground = cfg.z_is_height_above_ground ? GroundGrid::flat(-origin.z())
                          : cfg.detector.ground_mode == "flat"
                              ? GroundGrid::flat(cfg.detector.ground_z_m)
                              : GroundGrid::build(tile, cfg.detector.ground_cell_m, 3, 0.6, tileLattice(cfg, origin));
      DetectionResult r = detector.detectPoints(tile, ground);
      const double cx0 = grid.min.x() + ix * ts, cy0 = grid.min.y() + iy * ts;
      for (auto& d : r.trees) {
        const double x = d.position.x(), y = d.position.y();
        auto inside = [&](double m) {
          const bool in_x = (x >= cx0 - m || ix == 0) && (x < cx0 + ts + m || ix == grid.nx - 1);
          const bool in_y = (y >= cy0 - m || iy == 0) && (y < cy0 + ts + m || iy == grid.ny - 1);
          return in_x && in_y;
        };
        if (!inside(margin)) continue;
        StandTileCandidate c;
        c.in_core = inside(0.0);
        c.tile = static_cast<std::size_t>(iy) * static_cast<std::size_t>(grid.nx) + static_cast<std::size_t>(ix);
        c.det = std::move(d);
        per_tile[t].push_back(std::move(c));
      }
    }
    int n = ++done;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress("detect tiles", static_cast<double>(tiles_done_total + n) / std::max(1, tiles_total));
    }
  });
  tiles_done_total += static_cast<int>(ntiles);
  std::vector<StandTileCandidate> out;
  for (auto& v : per_tile)
    for (auto& d : v) out.push_back(std::move(d));
  return out;
}

// Tiles from the anchor's lattice line at or below `mn` to the first at or beyond `mx`.
StandTileGrid makeGrid(const Eigen::Vector2d& mn, const Eigen::Vector2d& mx, double ts, const Eigen::Vector2d& anchor) {
  StandTileGrid g;
  g.size = ts;
  g.min = anchor + ((mn - anchor) / ts).array().floor().matrix() * ts;
  g.nx = std::max(1, static_cast<int>(std::ceil((mx.x() - g.min.x()) / ts - 1e-9)));
  g.ny = std::max(1, static_cast<int>(std::ceil((mx.y() - g.min.y()) / ts - 1e-9)));
  return g;
}

}  // namespace

std::vector<TreeDetection> resolveStandBorders(std::vector<StandTileCandidate> cands, double merge_distance_m) {
  std::stable_sort(cands.begin(), cands.end(), [](const StandTileCandidate& a, const StandTileCandidate& b) {
    if (a.in_core != b.in_core) return a.in_core;
    return a.tile < b.tile;
  });
  // Spatial hash of the accepted positions (cells of merge_distance_m).
  const double cell = std::max(merge_distance_m, 1e-3);
  std::unordered_map<std::int64_t, std::vector<std::size_t>> hash;
  auto key = [&](long long cx, long long cy) { return static_cast<std::int64_t>(cx * 73856093LL ^ cy * 19349663LL); };
  std::vector<const StandTileCandidate*> kept;
  for (const auto& c : cands) {
    const long long cx = static_cast<long long>(std::floor(c.det.position.x() / cell));
    const long long cy = static_cast<long long>(std::floor(c.det.position.y() / cell));
    bool dup = false;
    for (long long dy = -1; dy <= 1 && !dup; ++dy)
      for (long long dx = -1; dx <= 1 && !dup; ++dx) {
        auto it = hash.find(key(cx + dx, cy + dy));
        if (it == hash.end()) continue;
        for (std::size_t k : it->second) {
          const StandTileCandidate& o = *kept[k];
          if (o.tile != c.tile && (o.det.position.head<2>() - c.det.position.head<2>()).norm() < merge_distance_m) {
            dup = true;
            break;
          }
        }
      }
    // A border candidate nobody else reported in its own core stays (its tree would be lost).
    if (dup) continue;
    hash[key(cx, cy)].push_back(kept.size());
    kept.push_back(&c);
  }
  // Back to tile order (then the detector's order within a tile).
  std::vector<TreeDetection> out;
  std::vector<const StandTileCandidate*> sorted = kept;
  std::stable_sort(sorted.begin(), sorted.end(), [&](const StandTileCandidate* a, const StandTileCandidate* b) {
    if (a->tile != b->tile) return a->tile < b->tile;
    return a < b;  // same tile: their order in `cands` (in-core first, then detector order)
  });
  out.reserve(sorted.size());
  for (const auto* c : sorted) out.push_back(c->det);
  return out;
}


StandTileGrid StandDetector::tileGrid(const Eigen::Vector2d& min, const Eigen::Vector2d& max,
                                      const Eigen::Vector3d& origin) const {
  return makeGrid(min, max, config_.tile_size_m, tileLattice(config_, origin));
}

std::vector<StandTileCandidate> StandDetector::detectTiles(const PointCloud& cloud, const StandTileGrid& grid, int col0,
                                                           int col1, int row0, int row1, int threads,
                                                           const ProgressCallback& progress) const {
  cloud.validate("StandDetector.detectTiles cloud");
  require(grid.nx >= 1 && grid.ny >= 1 && grid.size == config_.tile_size_m,
          "StandDetector.detectTiles: the grid is not one of this detector's (tile size " +
              std::to_string(grid.size) + " m, the config's " + std::to_string(config_.tile_size_m) + " m)");
  require(0 <= col0 && col0 < col1 && col1 <= grid.nx && 0 <= row0 && row0 < row1 && row1 <= grid.ny,
          "StandDetector.detectTiles: tiles [" + std::to_string(col0) + ", " + std::to_string(col1) + ") x [" +
              std::to_string(row0) + ", " + std::to_string(row1) + ") are not in the " + std::to_string(grid.nx) +
              " x " + std::to_string(grid.ny) + " grid");
  require(threads >= 0, "StandDetector.detectTiles: threads must be >= 0");
  TreeDetector detector(config_.detector);
  int done = 0;
  const int total = (col1 - col0) * (row1 - row0);
  auto run = [&] {
    return detectBlock(cloud.xyz(), grid, col0, col1, row0, row1, config_, detector, cloud.origin(), progress, done,
                       total);
  };
  if (threads == 0) return run();
  tbb::task_arena arena(threads);
  return arena.execute(run);
}

StandDetectionResult StandDetector::detect(const PointCloud& cloud, const ProgressCallback& progress) const {
  Stopwatch watch;
  cloud.validate("StandDetector.detect cloud");
  StandDetectionResult res;
  res.origin = cloud.origin();
  res.points = cloud.size();
  if (cloud.empty()) return res;
  Eigen::Vector3d mn, mx;
  cloud.bounds(mn, mx);
  const StandTileGrid grid = tileGrid(mn.head<2>(), mx.head<2>(), cloud.origin());
  res.trees = resolveStandBorders(detectTiles(cloud, grid, 0, grid.nx, 0, grid.ny, 0, progress),
                                  config_.detector.merge_distance_m);
  res.tiles = grid.nx * grid.ny;
  res.time_s = watch.elapsedSeconds();
  return res;
}

StandDetectionResult StandDetector::detectFile(const std::string& path, const ProgressCallback& progress) const {
  Stopwatch watch;
  io::ReadOptions opts;
  opts.read_attributes = false;
  opts.chunk_points = config_.chunk_points;
  auto reader = io::PointCloudReader::open(path, opts);
  const io::CloudInfo info = reader->info();
  const bool bounded = info.point_count_known && info.min.allFinite() && info.max.allFinite();
  if (!bounded || info.point_count <= config_.max_points_in_memory) {
    reader.reset();
    PointCloud cloud = io::readPointCloud(path, opts);
    StandDetectionResult r = detect(cloud, progress);
    r.crs_wkt = info.crs_wkt;
    r.time_s = watch.elapsedSeconds();
    return r;
  }
  // Strips of whole tile rows: each strip (plus overlap) must fit in max_points_in_memory,
  // estimated from the mean density (x1.5 for uneven density).
  StandDetectionResult res;
  res.origin = info.origin;
  res.crs_wkt = info.crs_wkt;
  res.points = info.point_count;
  const Eigen::Vector2d mn = (info.min - info.origin).head<2>(), mx = (info.max - info.origin).head<2>();
  const StandTileGrid grid = tileGrid(mn, mx, info.origin);
  const double area = std::max(1.0, (mx.x() - mn.x()) * (mx.y() - mn.y()));
  const double density = static_cast<double>(info.point_count) / area;
  const double row_points = density * (mx.x() - mn.x()) * config_.tile_size_m * 1.5;
  const int rows_per_strip = std::max(1, static_cast<int>(static_cast<double>(config_.max_points_in_memory) / row_points));
  TreeDetector detector(config_.detector);
  int done = 0;
  res.strips = 0;
  std::vector<StandTileCandidate> cands;
  for (int row0 = 0; row0 < grid.ny; row0 += rows_per_strip) {
    const int row1 = std::min(grid.ny, row0 + rows_per_strip);
    const double y0 = grid.min.y() + row0 * grid.size - config_.tile_overlap_m;
    const double y1 = grid.min.y() + row1 * grid.size + config_.tile_overlap_m;
    auto strip_reader = io::PointCloudReader::open(path, opts);
    PointMatrix strip(0, 3);
    std::vector<Eigen::RowVector3d> buf;
    PointCloud chunk;
    while (strip_reader->readChunk(chunk, config_.chunk_points) > 0) {
      const Eigen::Vector3d shift = chunk.origin() - info.origin;
      for (std::size_t i = 0; i < chunk.size(); ++i) {
        Eigen::Vector3d p = chunk.point(i) + shift;
        if (p.y() >= y0 && p.y() <= y1) buf.push_back(p.transpose());
      }
    }
    strip.resize(static_cast<Eigen::Index>(buf.size()), 3);
    for (std::size_t i = 0; i < buf.size(); ++i) strip.row(static_cast<Eigen::Index>(i)) = buf[i];
    buf.clear();
    buf.shrink_to_fit();
    auto trees = detectBlock(strip, grid, 0, grid.nx, row0, row1, config_, detector, info.origin, progress, done,
                             grid.nx * grid.ny);
    for (auto& t : trees) cands.push_back(std::move(t));
    ++res.strips;
  }
  res.trees = resolveStandBorders(std::move(cands), config_.detector.merge_distance_m);
  res.tiles = grid.nx * grid.ny;
  res.time_s = watch.elapsedSeconds();
  return res;
}

namespace {
std::string num(double v, int prec) {
  if (!std::isfinite(v)) return "";
  std::ostringstream s;
  s << std::fixed << std::setprecision(prec) << v;
  return s.str();
}
std::string jnum(double v, int prec) {
  std::string s = num(v, prec);
  return s.empty() ? "null" : s;
}
}  // namespace

const char* treeClassName(const TreeDetection& tree) { return tree.snag ? "snag" : "tree"; }

void writeTreesCsv(const std::string& path, const std::vector<TreeDetection>& trees, const Eigen::Vector3d& origin) {
  std::ostringstream o;
  o << "id,x,y,z,dbh_m,height_m,score,source,grasp_diameter_m,breast_height_x,breast_height_y,stem_top_m,class\n";
  for (std::size_t i = 0; i < trees.size(); ++i) {
    const auto& t = trees[i];
    Eigen::Vector3d p = t.position + origin;
    const Eigen::Vector2d b = t.breast_height_xy + origin.head<2>();
    o << i << ',' << num(p.x(), 3) << ',' << num(p.y(), 3) << ',' << num(p.z(), 3) << ',' << num(t.dbh_m, 3) << ','
      << num(t.height_m, 2) << ',' << num(t.score, 3) << ',' << detectionSourceName(t.source) << ','
      << num(t.grasp_diameter_m, 3) << ',' << num(b.x(), 3) << ',' << num(b.y(), 3) << ',' << num(t.stem_top_m, 2)
      << ',' << treeClassName(t) << '\n';
  }
  writeTextFile(path, o.str());
}

void writeTreesGeoJson(const std::string& path, const std::vector<TreeDetection>& trees, const Eigen::Vector3d& origin,
                       const std::string& crs_wkt) {
  std::ostringstream o;
  o << "{\"type\": \"FeatureCollection\",";
  if (!crs_wkt.empty()) {
    std::string esc;
    for (char c : crs_wkt) {
      if (c == '"' || c == '\\') esc += '\\';
      if (c == '\n') { esc += "\\n"; continue; }
      esc += c;
    }
    o << " \"crs_wkt\": \"" << esc << "\",";
  }
  o << " \"features\": [";
  for (std::size_t i = 0; i < trees.size(); ++i) {
    const auto& t = trees[i];
    Eigen::Vector3d p = t.position + origin;
    o << (i ? "," : "") << "\n  {\"type\": \"Feature\", \"geometry\": {\"type\": \"Point\", \"coordinates\": ["
      << num(p.x(), 3) << ", " << num(p.y(), 3) << ", " << num(p.z(), 3) << "]}, \"properties\": {\"id\": " << i
      << ", \"dbh_m\": " << jnum(t.dbh_m, 3) << ", \"height_m\": " << jnum(t.height_m, 2) << ", \"score\": "
      << jnum(t.score, 3) << ", \"source\": \"" << detectionSourceName(t.source) << "\", \"grasp_diameter_m\": "
      << jnum(t.grasp_diameter_m, 3) << ", \"breast_height_xy\": [" << jnum(t.breast_height_xy.x() + origin.x(), 3)
      << ", " << jnum(t.breast_height_xy.y() + origin.y(), 3) << "], \"stem_top_m\": " << jnum(t.stem_top_m, 2)
      << ", \"class\": \"" << treeClassName(t) << "\"}}";
  }
  o << "\n]}\n";
  writeTextFile(path, o.str());
}

}  // namespace sylva::perception
