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

namespace {

/// The totals (cells) of the elevation mapper's stages a later stage or a margin reads.
struct ElevationTotals {
  int cell = 0;       ///< the clustering pass (the filtered points of each cell)
  int openings = -1;  ///< SMRF's object flags (-1 without SMRF)
  int elevation = 0;  ///< the elevation layers
  int walls = 0;      ///< the wall layer (0 without walls)
};

/// Adds the elevation mapper's stages to `ch`. `openings_reach`: false counts SMRF's
/// low-outlier closing and openings as reaching nothing, for the margin of the results they
/// do not read (neededMargins).
ElevationTotals elevationChain(Chain& ch, const ElevationMapperConfig& e, bool openings_reach) {
  const double res = e.resolution_m;
  ElevationTotals out;
  int filter = 0;
  if (e.outlier_removal == "radius")
    filter = ch.add("outlier_removal", 0, ceilCells(e.outlier_radius_m, res),
                    "radius outliers: the points within outlier_radius_m");
  const int cell = ch.add("cell_clusters", filter, 0,
                          "voxel filter, clusters, ground estimate and column test: the cell's own points");
  out.cell = cell;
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
    const int low = ch.add("smrf_low_outliers", cell, openings_reach ? 2 : 0, "3 x 3 closing of the lowest surface");
    const int opened = ch.add("smrf_openings", low, openings_reach ? 2 * ceilCells(e.smrf_window_m, res) : 0,
                              "openings by squares up to smrf_window_m read twice their radius");
    out.openings = opened;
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
  out.elevation = elevation;
  if (e.walls) {
    const int runs = ch.add("wall_runs", filter, 1 + (e.wall_max_lean_deg > 0.0 ? detail::leanChainCells(e) : 0),
                            "the run continues through the 3 x 3 neighbourhood; a leaning stem's staircase of "
                            "runs is at most leanChainCells long");
    const int closing = ch.add("wall_closing", std::max(runs, stems), 2, "3 x 3 dilation, then erosion");
    out.walls = ch.add("wall_holes", closing, detail::wallHoleMaxCells(e),
                       "a trunk's inside is at most 2 stem_max_radius_m wide, plus its ring of walls");
  }
  return out;
}

int holeFillingCells(const MapPipelineConfig& config) {
  const HoleFillingConfig& h = config.hole_filling;
  return h.max_distance_m > 0.0 ? std::max(1, detail::cellsWithin(h.max_distance_m, config.elevation.resolution_m)) : 0;
}

int traversabilityCells(const MapPipelineConfig& config) {
  const TraversabilityConfig& t = config.traversability;
  const double res = config.elevation.resolution_m;
  return detail::cellsWithin(t.patchRadiusAt(res), res) + detail::cellsWithin(t.stepFirstRadiusAt(res), res);
}

void requireBoundedSupport(const ElevationMapperConfig& e) {
  if (e.outlier_removal == "statistical")
    throw InvalidArgument(
        "requiredHaloM: elevation.outlier_removal 'statistical' has no bounded support (its threshold is a mean "
        "over the whole cloud), so no halo makes tiles equal the whole map; use 'radius' or 'none'");
}

}  // namespace

std::vector<StageReach> stageReaches(const MapPipelineConfig& config) {
  config.validate();
  const ElevationMapperConfig& e = config.elevation;
  requireBoundedSupport(e);
  Chain ch(e.resolution_m);
  const ElevationTotals el = elevationChain(ch, e, true);
  int elevation = el.elevation;
  if (config.hole_filling.max_distance_m > 0.0)
    elevation = ch.add("hole_filling", elevation, holeFillingCells(config),
                       "one ring per pass, max(1, max_distance_m / resolution) passes");
  const int trav = ch.add("traversability", elevation, traversabilityCells(config),
                          "the step of the first window over the patch");
  int occupancy = trav;
  if (e.walls && config.occupancy.obstacle_layer == "wall") occupancy = std::max(occupancy, el.walls);
  ch.add("occupancy", occupancy, 0, "the cell's traversability and wall");
  return std::move(ch.stages());
}

namespace detail {

NeededMargins neededMargins(const ElevationMapperConfig& e) {
  requireBoundedSupport(e);
  // A stage's output is needed as far around the needed cells as the stages after it read,
  // which is at most the largest total of an output less the stage's own total.
  Chain all(e.resolution_m), without(e.resolution_m);
  const ElevationTotals full = elevationChain(all, e, true);
  const ElevationTotals cut = elevationChain(without, e, false);
  NeededMargins m;
  if (full.openings >= 0) m.openings = std::max(full.elevation, full.walls) - full.openings;
  m.cells = std::max(cut.elevation, cut.walls) - cut.cell;
  return m;
}

int afterElevationCells(const MapPipelineConfig& config) {
  return holeFillingCells(config) + traversabilityCells(config);
}

}  // namespace detail

double requiredHaloM(const MapPipelineConfig& config) {
  double halo = 0.0;
  for (const StageReach& s : stageReaches(config)) halo = std::max(halo, s.total_m);
  return halo;
}

}  // namespace sylva::mapping
