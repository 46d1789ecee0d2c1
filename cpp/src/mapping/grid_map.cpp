#include "sylva/mapping/grid_map.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"

namespace sylva::mapping {

GridMap::GridMap(const Eigen::Vector2d& min_corner_m, double resolution_m, int cells_x, int cells_y)
    : min_corner_m_(min_corner_m), resolution_m_(resolution_m), cells_x_(cells_x), cells_y_(cells_y) {
  require(std::isfinite(resolution_m) && resolution_m > 0.0,
          "GridMap: resolution_m must be finite and > 0, got " + std::to_string(resolution_m));
  require(cells_x > 0 && cells_y > 0, "GridMap: cell counts must be > 0, got " + std::to_string(cells_x) + " x " +
                                          std::to_string(cells_y));
  require(min_corner_m.allFinite(), "GridMap: min corner must be finite");
}

GridMap GridMap::fromBounds(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m, double resolution_m) {
  require(min_m.allFinite() && max_m.allFinite(), "GridMap::fromBounds: bounds must be finite");
  require((max_m.array() >= min_m.array()).all(), "GridMap::fromBounds: max must be >= min in x and y");
  require(resolution_m > 0.0, "GridMap::fromBounds: resolution_m must be > 0");
  const Eigen::Vector2d extent = (max_m - min_m) / resolution_m;
  // A point exactly on max belongs to the last cell: floor + 1 cells.
  const double nx = std::floor(extent.x()) + 1.0;
  const double ny = std::floor(extent.y()) + 1.0;
  require(nx * ny < 2.0e9, "GridMap::fromBounds: grid of " + std::to_string(nx) + " x " + std::to_string(ny) +
                               " cells is too large");
  return GridMap(min_m, resolution_m, static_cast<int>(nx), static_cast<int>(ny));
}

CellIndex GridMap::indexUnchecked(const Eigen::Vector2d& position) const {
  const Eigen::Vector2d f = ((position - min_corner_m_) / resolution_m_).array().floor();
  return {static_cast<int>(f.x()), static_cast<int>(f.y())};
}

bool GridMap::index(const Eigen::Vector2d& position, CellIndex& out) const {
  if (!isInside(position)) return false;
  CellIndex idx = indexUnchecked(position);
  idx = idx.min(CellIndex(cells_x_ - 1, cells_y_ - 1)).max(CellIndex(0, 0));
  out = idx;
  return true;
}

Eigen::Vector2d GridMap::position(const CellIndex& index) const {
  return min_corner_m_ + resolution_m_ * (index.cast<double>() + 0.5).matrix();
}

bool GridMap::isInside(const Eigen::Vector2d& p) const {
  const Eigen::Vector2d max = maxCorner();
  return p.allFinite() && p.x() >= min_corner_m_.x() && p.y() >= min_corner_m_.y() && p.x() < max.x() &&
         p.y() < max.y();
}

Layer& GridMap::add(const std::string& name, float fill) {
  require(!name.empty(), "GridMap::add: layer name must not be empty");
  if (!has(name)) order_.push_back(name);
  Layer& layer = layers_[name];
  layer.setConstant(cells_y_, cells_x_, fill);
  return layer;
}

Layer& GridMap::add(const std::string& name, const Layer& data) {
  require(data.rows() == cells_y_ && data.cols() == cells_x_,
          "GridMap::add: layer '" + name + "' has shape " + std::to_string(data.rows()) + " x " +
              std::to_string(data.cols()) + ", the map is " + std::to_string(cells_y_) + " x " +
              std::to_string(cells_x_) + " (cells_y x cells_x)");
  require(!name.empty(), "GridMap::add: layer name must not be empty");
  if (!has(name)) order_.push_back(name);
  Layer& layer = layers_[name];
  layer = data;
  return layer;
}

void GridMap::erase(const std::string& name) {
  if (layers_.erase(name) != 0) order_.erase(std::find(order_.begin(), order_.end(), name));
}

namespace {
std::string unknownLayerMessage(const std::string& name, const std::vector<std::string>& order) {
  std::string m = "GridMap: no layer '" + name + "' (layers:";
  for (const auto& n : order) m += " " + n;
  return m + ")";
}
}  // namespace

Layer& GridMap::get(const std::string& name) {
  auto it = layers_.find(name);
  if (it == layers_.end()) throw InvalidArgument(unknownLayerMessage(name, order_));
  return it->second;
}

const Layer& GridMap::get(const std::string& name) const {
  auto it = layers_.find(name);
  if (it == layers_.end()) throw InvalidArgument(unknownLayerMessage(name, order_));
  return it->second;
}

float GridMap::atPosition(const std::string& name, const Eigen::Vector2d& position) const {
  const Layer& layer = get(name);
  CellIndex idx;
  if (!index(position, idx)) return kUnknown;
  return layer(idx.y(), idx.x());
}

GridMap GridMap::subMap(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m) const {
  CellIndex lo = indexUnchecked(min_m);
  CellIndex hi = indexUnchecked(max_m);
  lo = lo.max(CellIndex(0, 0));
  hi = hi.min(CellIndex(cells_x_ - 1, cells_y_ - 1));
  require((hi >= lo).all() && cells_x_ > 0, "GridMap::subMap: the box does not overlap the map");
  const int nx = hi.x() - lo.x() + 1;
  const int ny = hi.y() - lo.y() + 1;
  GridMap sub(min_corner_m_ + resolution_m_ * lo.cast<double>().matrix(), resolution_m_, nx, ny);
  sub.geo_origin_ = geo_origin_;
  sub.crs_wkt_ = crs_wkt_;
  for (const auto& name : order_) {
    sub.add(name, Layer(get(name).block(lo.y(), lo.x(), ny, nx)));
  }
  return sub;
}

GridMap GridMap::emptyLike() const {
  GridMap m = *this;
  m.layers_.clear();
  m.order_.clear();
  return m;
}

bool GridMap::sameGeometry(const GridMap& o) const {
  return cells_x_ == o.cells_x_ && cells_y_ == o.cells_y_ && resolution_m_ == o.resolution_m_ &&
         min_corner_m_ == o.min_corner_m_;
}

}  // namespace sylva::mapping
