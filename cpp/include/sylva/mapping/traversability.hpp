#pragma once
// Geometric traversability of an elevation map (paper Sec. "Traversability Estimation",
// following Wermelinger et al. 2016, "Navigation planning for legged robots in challenging
// terrain"): slope, roughness and step height over local patches, each mapped to [0, 1]
// as 1 - value / critical (clamped), combined as a weighted sum. The trunks of trees come
// out as obstacles by their step height alone (no trunk segmentation).
// Equations and the choice of critical values: docs/mapping_traversability.md.
//
// Layers written (names are an API, constants below):
//   "slope"          [rad]  angle between the patch's fitted plane normal and z
//   "roughness"      [m]    standard deviation of the patch about that plane
//   "step_height"    [m]    step height after the second pass (see config)
//   "traversability" [0,1]  1 = safe to drive, 0 = not; NaN = unknown (policy "ignore")
#include <cstddef>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

class MapCorrections;

/// Names of the layers of the traversability and occupancy stages (an API).
namespace layers {
inline constexpr const char* kElevation = "elevation";            ///< ground height (m, map frame)
inline constexpr const char* kSlope = "slope";                    ///< slope of the patch (rad)
inline constexpr const char* kRoughness = "roughness";            ///< roughness of the patch (m)
inline constexpr const char* kStepHeight = "step_height";         ///< step height (m)
inline constexpr const char* kTraversability = "traversability";  ///< 0 (not) .. 1 (safe), NaN unknown
inline constexpr const char* kOccupancy = "occupancy";            ///< 1 obstacle, 0 free, NaN unknown
}  // namespace layers

/// What an unknown (NaN) elevation cell means.
enum class UnknownPolicy {
  Obstacle,  ///< a patch with any unknown cell (or an unknown centre) is not traversable (0)
  Free,      ///< unknown cells are left out of the patches; an unknown cell without enough known neighbours is 1
  Ignore,    ///< unknown cells are left out; a cell (even an unknown one) is evaluated if enough known cells remain, else NaN
};
/// "obstacle", "free", "ignore".
std::string toString(UnknownPolicy policy);
/// Inverse of toString; throws InvalidArgument listing the valid names.
UnknownPolicy unknownPolicyFromString(const std::string& name);

/// Parameters of Traversability (YAML section "traversability"; lengths in m).
struct TraversabilityConfig {
  std::string elevation_layer = layers::kElevation;  ///< the input layer (heights, m)
  double patch_radius_m = 0.3;       ///< radius of the patch of each cell (m); paper Sec. traversability: local terrain patches of 0.3 m radius
  double step_first_radius_m = 0.15;  ///< radius of the step filter's first window (m); Wermelinger 2016, 1st window: the 8 neighbours at 0.1 m cells
  double critical_slope_deg = 30.0;  ///< slope (deg) at which the slope term reaches 0; Wermelinger 2016 uses 30 deg; HEAP's chassis control handles less, risk of slipping above
  double critical_step_m = 0.4;      ///< step (m) at which the step term reaches 0: the assumed step HEAP's legged chassis crosses (0.3-0.4 m); the step obstacle threshold (docs)
  double critical_roughness_m = 0.1;  ///< roughness (m) at which the roughness term reaches 0: a Wermelinger-style limit scaled to HEAP (unused by default weights)
  int step_critical_cells = 5;       ///< Wermelinger 2016: cells of the second window above the critical step needed for the full step height
  /// First-window step measured from the window's least-squares plane instead of raw max - min.
  /// Off at the paper's 0.1 m cells (Wermelinger's filter); mapConfigFor turns it on where the
  /// window is so wide that a drivable slope alone spans more than the critical step.
  bool step_relative_to_plane = false;
  double weight_slope = 0.2;         ///< weight of the slope term; paper: 20 % slope (prevents slipping on steep slopes)
  double weight_step = 0.8;          ///< weight of the step term; paper: 80 % step (chassis control overcomes slopes and rough ground)
  double weight_roughness = 0.0;     ///< weight of the roughness term; paper: slope + step only
  std::string unknown_policy = "ignore";  ///< "obstacle", "free" or "ignore" (UnknownPolicy): evaluate from the known cells; planners treat NaN via OccupancyConfig
  double min_known_fraction = 0.5;   ///< "ignore": share of a patch's in-map cells that must be known

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
  /// unknown_policy as an enum (InvalidArgument for an unknown name).
  UnknownPolicy unknownPolicy() const { return unknownPolicyFromString(unknown_policy); }
  /// The radii used on a map of this resolution: the patch covers at least the 3 x 3
  /// neighbourhood, the first step window at least the 8 neighbours (see compute()).
  double patchRadiusAt(double resolution_m) const;
  /// The first step window's radius (m) on a map of resolution_m (m).
  double stepFirstRadiusAt(double resolution_m) const;
};

/// Counts and time of one Traversability::compute.
struct TraversabilityResult {
  std::size_t cells = 0;          ///< cells in the map
  std::size_t cells_known = 0;    ///< cells with a finite traversability
  std::size_t corrected_cells = 0;  ///< cell writes by the corrections
  double time_s = 0.0;            ///< wall time (s)
};

/// Slope, roughness, step height and traversability of an elevation map.
class Traversability {
 public:
  /// Validates `config` (InvalidArgument naming the first bad field).
  explicit Traversability(TraversabilityConfig config = {});
  /// The configuration in use.
  const TraversabilityConfig& config() const { return config_; }

  /// Computes the four layers from the elevation layer, replacing existing ones, then
  /// applies `corrections` (if given) to "traversability". Parallel over rows (TBB); the
  /// result does not depend on the thread count. Throws InvalidArgument if the elevation
  /// layer is missing.
  TraversabilityResult compute(GridMap& map, const MapCorrections* corrections = nullptr) const;

 private:
  TraversabilityConfig config_;
};

}  // namespace sylva::mapping
