// The reach of each mapping stage and the halo a tile needs (tile_halo.hpp). The reaches are
// counted in cells, as the stages count them, and follow the code of each stage; the
// seam tests (tests/cpp/mapping/test_tile_halo.cpp) map tiles with exactly this halo.
#include "sylva/mapping/tile_halo.hpp"

#include <algorithm>
#include <cmath>

#include "elevation_detail.hpp"
#include "sylva/core/error.hpp"

namespace sylva::mapping {

namespace {

int ceilCells(double distance_m, double res) { return static_cast<int>(std::ceil(distance_m / res - 1e-9)); }

class Chain {
 public:
  explicit Chain(double res) : res_(res) {}
  /// A stage reading `reach` cells around the output of a stage with total `after`.
  int add(const std::string& stage, int after, int reach, const std::string& why) {
    const int total = after + reach;
    out_.push_back({stage, reach * res_, total * res_, why});
    return total;
  }
  std::vector<StageReach>& stages() { return out_; }

 private:
  double res_;
  std::vector<StageReach> out_;
};

}  // namespace

std::vector<StageReach> stageReaches(const MapPipelineConfig& config) {
  config.validate();
  const ElevationMapperConfig& e = config.elevation;
  const double res = e.resolution_m;
  if (e.outlier_removal == "statistical")
    throw InvalidArgument(
        "requiredHaloM: elevation.outlier_removal 'statistical' has no bounded support (its threshold is a mean "
        "over the whole cloud), so no halo makes tiles equal the whole map; use 'radius' or 'none'");
  Chain ch(res);
  int filter = 0;
  if (e.outlier_removal == "radius")
    filter = ch.add("outlier_removal", 0, ceilCells(e.outlier_radius_m, res),
                    "radius outliers: the points within outlier_radius_m");
  const int cell = ch.add("cell_clusters", filter, 0,
                          "voxel filter, clusters, ground estimate and column test: the cell's own points");
  int stems = cell;
  if (e.stem_fit && e.ground_estimate == "adaptive") {
    const int reach = ceilCells(e.stem_max_radius_m + 2.0 * res, res);
    stems = ch.add("stem_fit", cell, reach + detail::stemGroupMaxCells(e) + 2,
                   "a fit decides cells within stem_max_radius_m + 2 cells of its centre, which lies in its "
                   "group's box (+1 cell); a group is at most stemGroupMaxCells wide and joins cells 2 apart");
  }
  int elevation = std::max(cell, stems);
  if (e.ground_filter == "smrf") {
    // airborne_ground.cpp: the openings by squares of radius k read 2k cells each, the
    // interpolations one window of repair_fill_max_m, the slope and the bilinear terrain one cell.
    const int fill = detail::cellsWithin(e.repair_fill_max_m, res);
    const int low = ch.add("smrf_low_outliers", cell, 2, "3 x 3 closing of the lowest surface");
    const int opened = ch.add("smrf_openings", low, 2 * ceilCells(e.smrf_window_m, res),
                              "openings by squares up to smrf_window_m read twice their radius");
    const int provisional = ch.add("smrf_provisional", opened, fill, "plane interpolation within repair_fill_max_m");
    const int ground = ch.add("smrf_ground", provisional, 2,
                              "slope and bilinear terrain from the neighbours, plane through the 3 x 3 ground layer");
    elevation = std::max(ch.add("smrf_fill", ground, fill, "plane interpolation within repair_fill_max_m"), stems);
  } else if (e.repair != "none") {
    const int floating = std::max(ch.add("repair_envelope", cell, detail::cellsWithin(e.repair_envelope_radius_m, res),
                                         "lower envelope over repair_envelope_radius_m"),
                                  stems);
    const int support = ch.add("repair_support", floating, detail::cellsWithin(e.repair_support_max_m, res),
                               "support chains up to repair_support_max_m");
    elevation = support;
    if (e.repair == "interpolate")
      elevation = ch.add("repair_fill", support, detail::cellsWithin(e.repair_fill_max_m, res),
                         "ring fill up to repair_fill_max_m");
    elevation = std::max(elevation, stems);
  }
  if (e.fill_column_holes) elevation = ch.add("stem_fill", elevation, 3, "three rounds over the 8 neighbours");
  int walls = 0;
  if (e.walls) {
    const int runs = ch.add("wall_runs", filter, 1 + (e.wall_max_lean_deg > 0.0 ? detail::leanChainCells(e) : 0),
                            "the run continues through the 3 x 3 neighbourhood; a leaning stem's staircase of "
                            "runs is at most leanChainCells long");
    const int closing = ch.add("wall_closing", std::max(runs, stems), 2, "3 x 3 dilation, then erosion");
    walls = ch.add("wall_holes", closing, detail::wallHoleMaxCells(e),
                   "a trunk's inside is at most 2 stem_max_radius_m wide, plus its ring of walls");
  }
  const HoleFillingConfig& h = config.hole_filling;
  if (h.max_distance_m > 0.0)
    elevation = ch.add("hole_filling", elevation, std::max(1, detail::cellsWithin(h.max_distance_m, res)),
                       "one ring per pass, max(1, max_distance_m / resolution) passes");
  const TraversabilityConfig& t = config.traversability;
  const int trav = ch.add("traversability", elevation,
                          detail::cellsWithin(t.patchRadiusAt(res), res) + detail::cellsWithin(t.stepFirstRadiusAt(res), res),
                          "the step of the first window over the patch");
  int occupancy = trav;
  if (e.walls && config.occupancy.obstacle_layer == "wall") occupancy = std::max(occupancy, walls);
  ch.add("occupancy", occupancy, 0, "the cell's traversability and wall");
  return std::move(ch.stages());
}

double requiredHaloM(const MapPipelineConfig& config) {
  double halo = 0.0;
  for (const StageReach& s : stageReaches(config)) halo = std::max(halo, s.total_m);
  return halo;
}

}  // namespace sylva::mapping
