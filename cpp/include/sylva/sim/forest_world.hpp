#pragma once
// Seeded, deterministic forest worlds with ground truth (paper Sec. 9.2 "Planning":
// tree count ~ Poisson(density * area), positions and radii uniform; a forest alley at
// least 2.8 m wide, or an unstructured stand with a 10 x 10 m clearing in the middle),
// plus what real stands have: sloped, bumpy terrain with ditches; stumps, rocks, fallen
// logs, understory bushes, low branches; leaning, tapering, slightly elliptic stems with
// crowns. The same config and seed always give the same world.
//
// World frame: x in [0, size_x_m], y in [0, size_y_m], z up; terrain height is 0 at the
// centre of the stand. ForestWorld::fromStand builds a world from a stand described
// elsewhere instead (given trees, stumps, logs and a terrain node grid, in their own frame).
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/sim/primitives.hpp"
#include "sylva/sim/terrain_grid.hpp"

namespace sylva::sim {

/// The ground of a simulated stand: slope, bumps, roughness and ditches.
struct TerrainConfig {
  /// Mean slope of the stand; forest operations with wheeled machines run up to ~30 deg,
  /// the paper's test sites were gently sloped (a few degrees).
  double slope_deg = 4.0;
  /// Direction of steepest ascent (rad, counter-clockwise from +x).
  double slope_azimuth_rad = 0.0;
  /// Large bumps: sum of `bump_components` seeded plane waves, total amplitude (m, the
  /// sum of the component amplitudes) and mean wavelength (m).
  double bump_amplitude_m = 0.25;
  double bump_wavelength_m = 8.0;  ///< see bump_amplitude_m
  int bump_components = 6;  ///< see bump_amplitude_m
  /// Small-scale roughness (same construction, shorter waves).
  double roughness_amplitude_m = 0.04;
  double roughness_wavelength_m = 1.2;  ///< see roughness_amplitude_m
  /// Straight ditches (drainage, wheel ruts) across the stand with a cosine profile.
  int ditch_count = 1;
  double ditch_width_m = 1.2;  ///< see ditch_count
  double ditch_depth_m = 0.3;  ///< see ditch_count

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// A simulated forest stand: size, layout, trees, clutter and terrain.
struct ForestConfig {
  double size_x_m = 40.0;  ///< stand size; the demo maps a 40 x 40 m stand
  double size_y_m = 40.0;  ///< see size_x_m
  /// Trees per m^2 of stocked area (outside alley / clearing). Paper Sec. 9.2 evaluates
  /// 0.01-0.3; its forest patch was ~0.14.
  double density_trees_per_m2 = 0.14;
  /// "uniform" (trees everywhere), "alley" (a straight forest alley along x through the
  /// middle, free of trunks and clutter) or "unstructured" (a clearing in the middle).
  std::string layout = "alley";
  double alley_width_m = 4.0;      ///< paper: at least 2.8 m (harvester path footprint 2.4 m)
  double alley_angle_rad = 0.0;    ///< alley direction (0 = along x), through the stand centre
  double clearing_size_m = 10.0;   ///< paper: 10 x 10 m clear area for the start pose
  /// Trunk radius at breast height (1.3 m), uniform (paper); typical harvest stems 0.2-0.5 m DBH.
  double trunk_radius_min_m = 0.10;
  double trunk_radius_max_m = 0.25;  ///< see trunk_radius_min_m
  /// Minimal free gap between neighbouring trunks (m); positions are resampled to keep it.
  double min_trunk_gap_m = 0.2;
  /// Tree height grows linearly with radius between these (m) plus +-10 % noise.
  double tree_height_min_m = 14.0;
  double tree_height_max_m = 28.0;  ///< see tree_height_min_m
  /// Crown: base at this fraction of the height (uniform range), radius uniform (m).
  double crown_base_fraction_min = 0.45;
  double crown_base_fraction_max = 0.65;  ///< see crown_base_fraction_min
  double crown_radius_min_m = 1.5;  ///< see crown_base_fraction_min
  double crown_radius_max_m = 3.0;  ///< see crown_base_fraction_min
  /// Foliage extinction coefficient (1/m): a 2 m path through a crown stops ~45 % of rays.
  double crown_foliage_density_per_m = 0.3;
  /// Stems: maximal lean from vertical (uniform in [0, max]), maximal cross-section
  /// ellipticity (semi-axes r(1+e), r(1-e)), taper to this fraction of the DBH radius at the top.
  double max_lean_deg = 4.0;
  double max_ellipticity = 0.08;  ///< see max_lean_deg
  double top_radius_fraction = 0.15;  ///< see max_lean_deg
  /// Clutter (per hectare of stocked area, or per tree); see applyClutterLevel().
  double bushes_per_ha = 300.0;
  double bush_radius_min_m = 0.4;  ///< bush size, uniform in [min, max]
  double bush_radius_max_m = 1.2;  ///< see bush_radius_min_m
  double bush_foliage_density_per_m = 2.0;  ///< foliage extinction coefficient of a bush (1/m)
  double low_branches_per_tree = 2.0;  ///< dead low branches per tree (mean)
  double logs_per_ha = 40.0;  ///< lying logs per hectare
  double stumps_per_ha = 60.0;  ///< stumps per hectare
  double rocks_per_ha = 40.0;  ///< rocks per hectare
  TerrainConfig terrain;  ///< the ground
  /// Every random choice derives from this seed (and nothing else).
  std::int64_t seed = 1;

  /// Sets the clutter fields to a preset: "none", "low", "medium" (the defaults) or "high".
  void applyClutterLevel(const std::string& level);
  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// A tree's ground truth. The stem is a chain of tapered, slightly elliptic cones along
/// `stem_axis` (points from the base upwards) with radii `stem_radius_m` at those points.
struct TreeTruth {
  int id = 0;  ///< tree id (RayHit::object_id of its stem and crown)
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  ///< stem centre at the ground (x, y)
  double base_z = 0.0;                                 ///< terrain height at `position`
  /// Stem centre at breast height (1.3 m above the base, along the stem); differs from
  /// `position` by the lean.
  Eigen::Vector3d breast_height_center = Eigen::Vector3d::Zero();
  double dbh_m = 0.0;           ///< mean diameter at breast height
  double height_m = 0.0;        ///< from base to top
  double lean_rad = 0.0;        ///< angle of the stem from vertical
  double lean_azimuth_rad = 0.0;  ///< direction the stem leans to (counter-clockwise from +x)
  double ellipticity = 0.0;     ///< cross-section semi-axes r(1+e), r(1-e)
  double ellipse_azimuth_rad = 0.0;  ///< direction of the major semi-axis
  double crown_base_height_m = 0.0;  ///< height of the crown base above the stem base
  double crown_radius_m = 0.0;  ///< crown radius
  std::vector<Eigen::Vector3d> stem_axis;  ///< stem axis points from the base upwards (world frame, m)
  std::vector<double> stem_radius_m;  ///< stem radius at each axis point (mean of the semi-axes)
};

/// A stump's ground truth (a cylinder standing on the terrain; world frame, m).
struct StumpTruth {
  int id = 0;                                      ///< object id (RayHit::object_id)
  Eigen::Vector3d base = Eigen::Vector3d::Zero();  ///< centre of the bottom at the terrain
  double radius_m = 0;                             ///< cylinder radius
  double height_m = 0;                             ///< height above the base
};
/// A lying log's ground truth (a cylinder between two end centres; world frame, m).
struct LogTruth {
  int id = 0;                                       ///< object id (RayHit::object_id)
  Eigen::Vector3d end_a = Eigen::Vector3d::Zero();  ///< centre of one end
  Eigen::Vector3d end_b = Eigen::Vector3d::Zero();  ///< centre of the other end
  double radius_m = 0;                              ///< cylinder radius
};
/// A rock's ground truth (an ellipsoid turned about z; world frame, m).
struct RockTruth {
  int id = 0;                                             ///< object id (RayHit::object_id)
  Eigen::Vector3d center = Eigen::Vector3d::Zero();       ///< ellipsoid centre
  Eigen::Vector3d semi_axes_m = Eigen::Vector3d::Zero();  ///< semi-axes before the turn
  double yaw_rad = 0;                                     ///< turn about z
};
/// A bush's ground truth (a foliage ellipsoid turned about z; world frame, m).
struct BushTruth {
  int id = 0;                                             ///< object id (RayHit::object_id)
  Eigen::Vector3d center = Eigen::Vector3d::Zero();       ///< ellipsoid centre
  Eigen::Vector3d semi_axes_m = Eigen::Vector3d::Zero();  ///< semi-axes before the turn
  double yaw_rad = 0;                                     ///< turn about z
};
/// A low dead branch's ground truth (a cylinder from the stem outwards; world frame, m).
struct BranchTruth {
  int id = 0;                                       ///< object id (RayHit::object_id)
  int tree_id = 0;                                  ///< the tree it grows from
  Eigen::Vector3d start = Eigen::Vector3d::Zero();  ///< at the stem
  Eigen::Vector3d end = Eigen::Vector3d::Zero();    ///< the free end
  double radius_m = 0;                              ///< branch radius
};

/// Terrain height function: slope + seeded plane waves - ditches (all smooth) for a generated
/// stand, or the bilinear surface of a TerrainGrid for a described one.
class Terrain {
 public:
  Terrain() = default;
  /// Terrain of a stand [0, size.x] x [0, size.y]; height 0 at the stand centre.
  Terrain(const TerrainConfig& config, const Eigen::Vector2d& size_m, std::uint64_t seed);
  /// The bilinear surface over the nodes of `grid` (validated first; InvalidArgument).
  explicit Terrain(const TerrainGrid& grid);
  /// The node grid of a terrain built from one, else nullptr (an analytic terrain).
  const TerrainGrid* grid() const { return grid_.get(); }
  /// Terrain height (m) at world (x, y) (m).
  double height(double x, double y) const;
  /// (dh/dx, dh/dy).
  Eigen::Vector2d gradient(double x, double y) const;
  /// Heights at the nodes (origin + (i, j) * res), row-major (j, i), nx * ny values; same
  /// values as height() (up to rounding), computed separably (fast for fine grids).
  std::vector<double> sampleGrid(const Eigen::Vector2d& origin, double res, int nx, int ny) const;
  /// An upper bound of |gradient| (used by the ray marcher).
  double lipschitz() const { return lipschitz_; }
  /// Parameters as a JSON object (so a consumer can re-evaluate the function).
  std::string toJson() const;

  /// One plane wave of the bumps or the roughness: amplitude * sin(kx x + ky y + phase).
  struct Wave {
    double amplitude_m;  ///< amplitude
    double kx;           ///< wave number along x (rad/m)
    double ky;           ///< wave number along y (rad/m)
    double phase_rad;    ///< phase
  };
  /// One straight ditch with a cosine profile across it.
  struct Ditch {
    Eigen::Vector2d point;   ///< a point on the ditch's centre line (m)
    Eigen::Vector2d normal;  ///< unit normal of the centre line
    double width_m;          ///< full width of the profile
    double depth_m;          ///< depth at the centre line
  };

 private:
  double rawHeight(double x, double y) const;
  Eigen::Vector2d center_ = Eigen::Vector2d::Zero();
  double offset_m_ = 0.0;  // raw height at the centre (subtracted)
  Eigen::Vector2d slope_ = Eigen::Vector2d::Zero();  // dh/dx, dh/dy of the plane
  std::vector<Wave> waves_;
  std::vector<Ditch> ditches_;
  double lipschitz_ = 0.0;
  std::shared_ptr<const TerrainGrid> grid_;  // set: the terrain is this grid's bilinear surface
};

/// A tree of a stand described elsewhere (ForestWorld::fromStand), world frame, m.
struct StandTree {
  /// Stem centre at the ground (x, y, z).
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
  double dbh_m = 0.0;     ///< diameter at breast height (1.3 m above the base)
  double height_m = 0.0;  ///< top above the base (vertical)
  /// Lean from vertical at breast height and its direction (counter-clockwise from +x): the
  /// straight stem's when `axis` is empty; with an axis, the truth's record of it (as given).
  double lean_rad = 0.0;
  double lean_azimuth_rad = 0.0;  ///< see lean_rad
  /// The stem axis above the base, bottom up (z increasing from base.z); empty: straight
  /// with the lean. Beyond its last point the axis goes on along its last segment.
  std::vector<Eigen::Vector3d> axis;
};

/// A stand to simulate that sylva::sim did not generate: its trees, stumps, logs and terrain
/// in one frame (e.g. a map's frame), for ForestWorld::fromStand.
struct StandDescription {
  TerrainGrid terrain;  ///< the ground; every tree, stump and log stands on its rectangle
  std::vector<StandTree> trees;  ///< the trees (ids are their indices)
  std::vector<StumpTruth> stumps;  ///< stumps (ids are reassigned to the indices)
  std::vector<LogTruth> logs;  ///< lying logs (ids are reassigned to the indices)
  /// Stem taper: the radius is the DBH's from the base to breast height, then falls
  /// linearly to this fraction of it at the top (ForestConfig::top_radius_fraction's default).
  double top_radius_fraction = 0.15;

  /// Throws InvalidArgument naming the first bad input: the terrain (TerrainGrid::validate),
  /// a tree, stump or log outside the terrain grid or with a non-finite or out-of-range value,
  /// an axis that does not rise.
  void validate() const;
};

class LidarSimulator;
class SceneIndex;  // uniform 2D grid over the primitives (implementation detail)

/// A generated forest. Immutable after generate(); raycast() is thread-safe.
class ForestWorld {
 public:
  /// Generates the world (validates the config first).
  static ForestWorld generate(const ForestConfig& config);
  /// The world of a stand described elsewhere (validated first; InvalidArgument): its trees
  /// as tapered cone chains along their axes (no crowns), stumps and logs as cylinders, the
  /// terrain grid's bilinear surface. Its config() is the "uniform" layout with the grid's
  /// size and no generated clutter; standMin()/standMax() give the grid's rectangle.
  static ForestWorld fromStand(const StandDescription& stand);
  /// An empty world (no stand; use generate()).
  ForestWorld();
  ~ForestWorld();
  /// A deep copy (the scene index is rebuilt).
  ForestWorld(const ForestWorld&);
  /// A deep copy (the scene index is rebuilt).
  ForestWorld& operator=(const ForestWorld&);
  /// Moves the world.
  ForestWorld(ForestWorld&&) noexcept;
  /// Moves the world.
  ForestWorld& operator=(ForestWorld&&) noexcept;

  /// The configuration it was generated from.
  const ForestConfig& config() const { return config_; }
  /// Lower-left corner of the stand (world frame, m): (0, 0) for a generated world.
  const Eigen::Vector2d& standMin() const { return stand_min_; }
  /// Upper-right corner of the stand (world frame, m): (size_x_m, size_y_m) when generated.
  const Eigen::Vector2d& standMax() const { return stand_max_; }
  /// The terrain function.
  const Terrain& terrain() const { return terrain_; }
  /// Terrain height (m) at world (x, y) (m).
  double terrainHeight(double x, double y) const { return terrain_.height(x, y); }
  /// Unit terrain normal at world (x, y) (m), pointing up.
  Eigen::Vector3d terrainNormal(double x, double y) const;

  /// Every tree.
  const std::vector<TreeTruth>& trees() const { return trees_; }
  /// Every stump.
  const std::vector<StumpTruth>& stumps() const { return stumps_; }
  /// Every lying log.
  const std::vector<LogTruth>& logs() const { return logs_; }
  /// Every rock.
  const std::vector<RockTruth>& rocks() const { return rocks_; }
  /// Every bush.
  const std::vector<BushTruth>& bushes() const { return bushes_; }
  /// Every low branch.
  const std::vector<BranchTruth>& branches() const { return branches_; }
  /// Every primitive of the world (stems, crowns, clutter).
  const std::vector<Primitive>& primitives() const { return primitives_; }

  /// Alley centre line (point and unit direction); only meaningful for layout "alley" (the
  /// stand's centre otherwise).
  Eigen::Vector2d alleyPoint() const;
  /// Unit direction of the alley centre line (see alleyPoint()).
  Eigen::Vector2d alleyDirection() const;

  /// Closest return along `unit_dir` from `origin` within (0, max_range_m], against the
  /// terrain, every world primitive and `extra` (e.g. the machine body for this scan).
  /// `ray_seed` drives the foliage sampling (same seed -> same result).
  bool raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& unit_dir, double max_range_m,
               std::uint64_t ray_seed, RayHit& hit, const std::vector<Primitive>& extra = {}) const;

  /// Ground truth on a grid covering the stand. Layers:
  ///  "terrain_height" (m, at the cell centre), "surface_class" (SurfaceClass code of what
  ///  stands on the cell centre: trunk cross-section at breast height, stump, log or rock
  ///  footprint; ground otherwise, including under bushes), "trunk_diameter" (DBH of the
  ///  trunk on the cell, NaN elsewhere), "tree_id" (NaN if none), "obstacle" (1 for
  ///  trunk/stump/log/rock cells, else 0), "object_height" (top of the object above the
  ///  terrain, 0 for ground), "bush" (1 under a bush).
  mapping::GridMap groundTruthMap(double resolution_m) const;
  /// Everything as JSON: config, terrain parameters (and a height grid at
  /// `terrain_grid_resolution_m`), trees, clutter. Stable key names; see docs/sim.md.
  std::string groundTruthJson(double terrain_grid_resolution_m = 0.5) const;
  /// A copy in which the stems and low branches of these trees are invisible to ray casts
  /// (crowns and ground truth stay): the world a LiDAR sees when the detector must miss
  /// them. InvalidArgument for an unknown tree id.
  ForestWorld withTreesHidden(const std::vector<int>& tree_ids) const;

 private:
  void buildIndex();
  ForestConfig config_;
  Terrain terrain_;
  std::vector<TreeTruth> trees_;
  std::vector<StumpTruth> stumps_;
  std::vector<LogTruth> logs_;
  std::vector<RockTruth> rocks_;
  std::vector<BushTruth> bushes_;
  std::vector<BranchTruth> branches_;
  std::vector<Primitive> primitives_;
  Eigen::Vector2d stand_min_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d stand_max_ = Eigen::Vector2d::Zero();
  std::shared_ptr<const SceneIndex> index_;
  friend struct WorldBuilder;
  friend class LidarSimulator;  // casts whole scans against index_ with precompiled extras
};

}  // namespace sylva::sim
