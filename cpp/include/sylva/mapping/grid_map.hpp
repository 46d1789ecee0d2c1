#pragma once
// GridMap: a layered 2.5D grid, the one map container of sylva (elevation,
// traversability, occupancy, ... are float layers over the same geometry; NaN = unknown).
//
// Geometry: cell (ix, iy) covers [min_x + ix*res, min_x + (ix+1)*res) x
// [min_y + iy*res, ...). Layers are row-major float matrices indexed (iy, ix), so numpy
// sees them as arrays of shape (cells_y, cells_x) with row 0 at the smallest y.
// Coordinates are in the map frame; geoOrigin() is added to get the source coordinates
// (e.g. projected metres of the LAS file the map came from).
#include <Eigen/Core>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace sylva::mapping {

/// One layer of a GridMap: cellsY() x cellsX() floats, row-major, indexed (iy, ix), row 0 at
/// the smallest y (numpy: an array of shape (cells_y, cells_x)).
using Layer = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CellIndex = Eigen::Array2i;  ///< (ix, iy)

/// The value of an unknown cell (NaN): no data, or not computed.
constexpr float kUnknown = std::numeric_limits<float>::quiet_NaN();

/// A layered 2.5D grid, the one map container of sylva: float layers (elevation,
/// traversability, occupancy, ...) over one geometry, in the map frame (source coordinates
/// minus geoOrigin()). Cell (ix, iy) covers [min_x + ix res, min_x + (ix + 1) res) x
/// [min_y + iy res, min_y + (iy + 1) res).
class GridMap {
 public:
  /// An empty map (no cells, no layers).
  GridMap() = default;
  /// A map of cells_x x cells_y cells of resolution_m (m) from min_corner_m (map frame, m).
  /// Throws InvalidArgument unless resolution > 0 and both cell counts are > 0.
  GridMap(const Eigen::Vector2d& min_corner_m, double resolution_m, int cells_x, int cells_y);
  /// Smallest grid of cells of resolution_m (m) covering [min_m, max_m] (map frame, m; cells
  /// aligned to min_m).
  static GridMap fromBounds(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m, double resolution_m);

  /// Edge length of a cell (m).
  double resolution() const { return resolution_m_; }
  /// Number of cells along x (columns).
  int cellsX() const { return cells_x_; }
  /// Number of cells along y (rows).
  int cellsY() const { return cells_y_; }
  /// cellsX() * cellsY().
  std::size_t cellCount() const { return static_cast<std::size_t>(cells_x_) * static_cast<std::size_t>(cells_y_); }
  /// Lower corner of cell (0, 0) (map frame, m).
  const Eigen::Vector2d& minCorner() const { return min_corner_m_; }
  /// Upper corner of the last cell (map frame, m).
  Eigen::Vector2d maxCorner() const { return min_corner_m_ + resolution_m_ * Eigen::Vector2d(cells_x_, cells_y_); }
  /// Extent of the map along x and y (m).
  Eigen::Vector2d lengthM() const { return resolution_m_ * Eigen::Vector2d(cells_x_, cells_y_); }

  /// Cell containing `position` (map frame, m); false (index untouched) outside the map.
  bool index(const Eigen::Vector2d& position, CellIndex& index) const;
  /// Cell index of `position` (map frame, m) by flooring, without a bounds check (may be outside).
  CellIndex indexUnchecked(const Eigen::Vector2d& position) const;
  /// Centre of a cell (map frame, m; any index, inside or not).
  Eigen::Vector2d position(const CellIndex& index) const;
  /// Whether `position` (map frame, m) lies in a cell of the map.
  bool isInside(const Eigen::Vector2d& position) const;
  /// Whether `index` is a cell of the map.
  bool isValidIndex(const CellIndex& index) const {
    return index.x() >= 0 && index.y() >= 0 && index.x() < cells_x_ && index.y() < cells_y_;
  }

  // ---- layers (kept in insertion order) ----
  /// Adds a layer `name` filled with `fill` (replacing an existing one of that name).
  Layer& add(const std::string& name, float fill = kUnknown);
  /// Adds or replaces a layer with data of exactly cellsY() x cellsX().
  Layer& add(const std::string& name, const Layer& data);
  /// Whether a layer `name` exists.
  bool has(const std::string& name) const { return layers_.count(name) != 0; }
  /// Removes the layer `name` (nothing when there is none).
  void erase(const std::string& name);
  /// The layers' names, in insertion order.
  const std::vector<std::string>& layerNames() const { return order_; }
  /// The layer `name`. Throws InvalidArgument naming the layer and listing the ones that exist.
  Layer& get(const std::string& name);
  /// The layer `name` (read-only); throws as get().
  const Layer& get(const std::string& name) const;
  /// Value of layer `name` at a cell (no bounds check of the index).
  float at(const std::string& name, const CellIndex& index) const { return get(name)(index.y(), index.x()); }
  /// Writable value of layer `name` at a cell (no bounds check of the index).
  float& at(const std::string& name, const CellIndex& index) { return get(name)(index.y(), index.x()); }
  /// Value of layer `name` in the cell containing `position` (map frame, m), NaN outside the map.
  float atPosition(const std::string& name, const Eigen::Vector2d& position) const;

  /// The cells overlapping [min_m, max_m] (map frame, m) as a new map with every layer (clipped to this
  /// map). Throws InvalidArgument if the box does not overlap the map.
  GridMap subMap(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m) const;
  /// Same geometry, no layers.
  GridMap emptyLike() const;
  /// Whether `other` has the same corner, resolution and cell counts.
  bool sameGeometry(const GridMap& other) const;

  /// Offset from map coordinates to the source coordinates (m; z included, for elevation).
  const Eigen::Vector3d& geoOrigin() const { return geo_origin_; }
  /// Sets geoOrigin() (m, source coordinates of the map frame's origin).
  void setGeoOrigin(const Eigen::Vector3d& origin) { geo_origin_ = origin; }
  /// Coordinate reference system as WKT, empty when unknown.
  const std::string& crsWkt() const { return crs_wkt_; }
  /// Sets crsWkt() (WKT text, empty when unknown).
  void setCrsWkt(const std::string& wkt) { crs_wkt_ = wkt; }

 private:
  Eigen::Vector2d min_corner_m_ = Eigen::Vector2d::Zero();
  double resolution_m_ = 1.0;
  int cells_x_ = 0;
  int cells_y_ = 0;
  std::map<std::string, Layer> layers_;
  std::vector<std::string> order_;
  Eigen::Vector3d geo_origin_ = Eigen::Vector3d::Zero();
  std::string crs_wkt_;
};

}  // namespace sylva::mapping
