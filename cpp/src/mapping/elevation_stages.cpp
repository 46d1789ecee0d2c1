// The stages of ElevationMapper in their order, from the accumulated points to the per-cell
// results the layers are made of: bucket, downsample and filter, cluster, runs and walls of
// leaning trunks, stem fits, ground (repair or airborne filter), stem insides, walls. Each
// stage has its own file (declared in elevation_detail.hpp); this one only sequences them,
// times them and releases the points as soon as no stage reads them any more.
#include <algorithm>
#include <vector>

#include "elevation_detail.hpp"
#include "point_buckets.hpp"
#include "sylva/core/error.hpp"

namespace sylva::mapping::detail {

namespace {

void report(const ProgressCallback& progress, const char* stage, double fraction) {
  if (progress) progress(stage, fraction);
}

}  // namespace

StageResults runStages(const ElevationMapperConfig& cfg, const Frame& f, int threads, PointAccumulator& acc,
                       ElevationReport& rep, const ProgressCallback& progress) {
  StageResults out;
  Stopwatch sw;
  std::size_t& peak = out.peak_bytes;
  rep.points_in = acc.size();
  CellBuckets b = acc.bucket(threads, rep.points_in_bounds, peak);
  rep.bucket_s = sw.elapsedSeconds();
  report(progress, "bucket", 1.0);
  if (rep.points_in_bounds == 0)
    throw InvalidArgument("ElevationMapper: no point of the cloud lies inside the map bounds");

  sw.reset();
  // The needed cells (Frame::needed_box; every cell by default) are the map's own.
  for (int iy = f.needed_box.y0; iy < f.needed_box.y1; ++iy)
    for (int ix = f.needed_box.x0; ix < f.needed_box.x1; ++ix)
      rep.cells_with_points += b.count[static_cast<std::size_t>(iy) * static_cast<std::size_t>(f.nx) + static_cast<std::size_t>(ix)] > 0;
  sortAndDownsample(cfg, f, b);
  rep.points_after_downsampling = 0;
  for (std::uint32_t k : b.count) rep.points_after_downsampling += k;
  std::vector<std::uint8_t> removed;
  if (cfg.outlier_removal != "none") {
    removed.assign(b.points.size(), 0);
    if (cfg.outlier_removal == "radius") markRadiusOutliers(cfg, f, b, removed);
    else pclStatisticalOutliers(b, cfg.outlier_mean_k, cfg.outlier_stddev_mul, removed);
  }
  rep.filter_s = sw.elapsedSeconds();
  report(progress, "filter", 1.0);

  sw.reset();
  std::vector<CellResult>& cells = out.cells;
  cells.resize(f.cells());
  clusterCells(cfg, f, b, removed, cells);
  if (cfg.walls) extendRuns(cfg, f, b, removed, cells);
  std::vector<std::uint8_t> leaning;
  if (cfg.walls && cfg.wall_max_lean_deg > 0.0) markLeaningTrunks(cfg, f, b, removed, cells, leaning);
  StemCells& stems = out.stems;
  if (cfg.stem_fit && cfg.ground_estimate == "adaptive") {
    Stopwatch sw_stem;
    fitStems(cfg, f, b, removed, cells, stems, rep);
    rep.stem_s = sw_stem.elapsedSeconds();
  }
  std::vector<float>& elevation = out.elevation;
  std::vector<std::uint8_t>& state = out.state;
  const bool smrf = cfg.ground_filter == "smrf";
  if (smrf) smrfGround(cfg, f, b, removed, cells, elevation, state, rep);
  const std::size_t cell_bytes = cells.size() * sizeof(CellResult);
  peak = std::max(peak, b.points.size() * sizeof(CompactPoint) + removed.size() + cell_bytes +
                            b.start.size() * sizeof(std::uint64_t) + b.count.size() * sizeof(std::uint32_t));
  { CellBuckets().points.swap(b.points); }
  std::vector<std::uint8_t>().swap(removed);
  out.bucket_count.swap(b.count);
  rep.cluster_s = sw.elapsedSeconds();
  report(progress, "cluster", 1.0);

  sw.reset();
  if (!smrf) repairCells(cfg, f, cells, elevation, state, rep);
  if (!stems.inside.empty()) applyStemInside(stems, elevation, state, rep);
  if (cfg.fill_column_holes) fillColumnHoles(f, cells, elevation, state, stems.decided, rep);
  if (cfg.walls) markWalls(cfg, f, cells, stems, leaning, out.wall, rep);
  rep.repair_s = sw.elapsedSeconds();
  report(progress, "repair", 1.0);
  return out;
}

}  // namespace sylva::mapping::detail
