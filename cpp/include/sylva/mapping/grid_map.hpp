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

using Layer = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CellIndex = Eigen::Array2i;  ///< (ix, iy)

constexpr float kUnknown = std::numeric_limits<float>::quiet_NaN();

class GridMap {
 public:
  GridMap() = default;
  /// Throws InvalidArgument unless resolution > 0 and both cell counts are > 0.
  GridMap(const Eigen::Vector2d& min_corner_m, double resolution_m, int cells_x, int cells_y);
  /// Smallest grid of the given resolution covering [min, max] (cells aligned to min).
  static GridMap fromBounds(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m, double resolution_m);

  double resolution() const { return resolution_m_; }
  int cellsX() const { return cells_x_; }
  int cellsY() const { return cells_y_; }
  std::size_t cellCount() const { return static_cast<std::size_t>(cells_x_) * static_cast<std::size_t>(cells_y_); }
  const Eigen::Vector2d& minCorner() const { return min_corner_m_; }
  Eigen::Vector2d maxCorner() const { return min_corner_m_ + resolution_m_ * Eigen::Vector2d(cells_x_, cells_y_); }
  Eigen::Vector2d lengthM() const { return resolution_m_ * Eigen::Vector2d(cells_x_, cells_y_); }

  /// Cell containing `position`; false (index untouched) outside the map.
  bool index(const Eigen::Vector2d& position, CellIndex& index) const;
  /// Cell index by flooring, without a bounds check (may be outside).
  CellIndex indexUnchecked(const Eigen::Vector2d& position) const;
  /// Centre of a cell (any index, inside or not).
  Eigen::Vector2d position(const CellIndex& index) const;
  bool isInside(const Eigen::Vector2d& position) const;
  bool isValidIndex(const CellIndex& index) const {
    return index.x() >= 0 && index.y() >= 0 && index.x() < cells_x_ && index.y() < cells_y_;
  }

  // ---- layers (kept in insertion order) ----
  /// Adds a layer filled with `fill` (replacing an existing one of that name).
  Layer& add(const std::string& name, float fill = kUnknown);
  /// Adds or replaces a layer with data of exactly cellsY() x cellsX().
  Layer& add(const std::string& name, const Layer& data);
  bool has(const std::string& name) const { return layers_.count(name) != 0; }
  void erase(const std::string& name);
  const std::vector<std::string>& layerNames() const { return order_; }
  /// Throws InvalidArgument naming the layer and listing the ones that exist.
  Layer& get(const std::string& name);
  const Layer& get(const std::string& name) const;
  float at(const std::string& name, const CellIndex& index) const { return get(name)(index.y(), index.x()); }
  float& at(const std::string& name, const CellIndex& index) { return get(name)(index.y(), index.x()); }
  /// Value of the cell containing `position`, NaN outside the map.
  float atPosition(const std::string& name, const Eigen::Vector2d& position) const;

  /// The cells overlapping [min, max] as a new map with every layer (clipped to this
  /// map). Throws InvalidArgument if the box does not overlap the map.
  GridMap subMap(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m) const;
  /// Same geometry, no layers.
  GridMap emptyLike() const;
  bool sameGeometry(const GridMap& other) const;

  /// Offset from map coordinates to the source coordinates (z included, for elevation).
  const Eigen::Vector3d& geoOrigin() const { return geo_origin_; }
  void setGeoOrigin(const Eigen::Vector3d& origin) { geo_origin_ = origin; }
  /// Coordinate reference system as WKT, empty when unknown.
  const std::string& crsWkt() const { return crs_wkt_; }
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
