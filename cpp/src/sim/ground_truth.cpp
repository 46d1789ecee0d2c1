// Ground truth of a ForestWorld: per-cell rasters (GridMap) and a JSON document.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "sim_util.hpp"
#include "sylva/core/error.hpp"
#include "sylva/sim/forest_world.hpp"

namespace sylva::sim {

namespace {

// Visits the cells whose centres fall in [lo, hi] (clipped to the map).
template <class F>
void forCells(const mapping::GridMap& g, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, F&& f) {
  const double res = g.resolution();
  const Eigen::Vector2d m = g.minCorner();
  const int x0 = std::max(0, static_cast<int>(std::floor((lo.x() - m.x()) / res - 0.5)));
  const int y0 = std::max(0, static_cast<int>(std::floor((lo.y() - m.y()) / res - 0.5)));
  const int x1 = std::min(g.cellsX() - 1, static_cast<int>(std::ceil((hi.x() - m.x()) / res - 0.5)));
  const int y1 = std::min(g.cellsY() - 1, static_cast<int>(std::ceil((hi.y() - m.y()) / res - 0.5)));
  for (int iy = y0; iy <= y1; ++iy)
    for (int ix = x0; ix <= x1; ++ix) f(ix, iy, g.position(mapping::CellIndex(ix, iy)));
}

double segmentDistance2d(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b, double& s) {
  const Eigen::Vector2d ab = b - a;
  s = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
  return (p - (a + s * ab)).norm();
}

}  // namespace

mapping::GridMap ForestWorld::groundTruthMap(double resolution_m) const {
  require(std::isfinite(resolution_m) && resolution_m > 0.0,
          "ForestWorld.groundTruthMap: resolution_m must be > 0, got " + std::to_string(resolution_m));
  const int nx = static_cast<int>(std::ceil(config_.size_x_m / resolution_m - 1e-9));
  const int ny = static_cast<int>(std::ceil(config_.size_y_m / resolution_m - 1e-9));
  require(static_cast<double>(nx) * ny <= 1.0e8, "ForestWorld.groundTruthMap: resolution_m too fine (> 1e8 cells)");
  mapping::GridMap g(stand_min_, resolution_m, nx, ny);
  mapping::Layer& height = g.add("terrain_height", 0.0f);
  mapping::Layer& cls = g.add("surface_class", static_cast<float>(SurfaceClass::Ground));
  mapping::Layer& dia = g.add("trunk_diameter", mapping::kUnknown);
  mapping::Layer& tid = g.add("tree_id", mapping::kUnknown);
  mapping::Layer& obstacle = g.add("obstacle", 0.0f);
  mapping::Layer& top = g.add("object_height", 0.0f);
  mapping::Layer& bush = g.add("bush", 0.0f);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const Eigen::Vector2d c = g.position(mapping::CellIndex(ix, iy));
      height(iy, ix) = static_cast<float>(terrain_.height(c.x(), c.y()));
    }
  // Lower priority first; trunks last so they win where objects overlap.
  for (const BushTruth& b : bushes_) {
    const double r = b.semi_axes_m.head<2>().maxCoeff();
    forCells(g, b.center.head<2>() - Eigen::Vector2d::Constant(r), b.center.head<2>() + Eigen::Vector2d::Constant(r),
             [&](int ix, int iy, const Eigen::Vector2d& c) {
               // Conservative circular footprint with the smaller semi-axis (the bush is rotated).
               if ((c - b.center.head<2>()).norm() <= b.semi_axes_m.head<2>().minCoeff()) bush(iy, ix) = 1.0f;
             });
  }
  const auto mark = [&](int ix, int iy, SurfaceClass k, float object_top) {
    cls(iy, ix) = static_cast<float>(k);
    obstacle(iy, ix) = 1.0f;
    top(iy, ix) = object_top;
  };
  for (const RockTruth& rk : rocks_) {
    const double r = rk.semi_axes_m.head<2>().maxCoeff();
    const Eigen::Rotation2Dd rot(-rk.yaw_rad);
    forCells(g, rk.center.head<2>() - Eigen::Vector2d::Constant(r), rk.center.head<2>() + Eigen::Vector2d::Constant(r),
             [&](int ix, int iy, const Eigen::Vector2d& c) {
               const Eigen::Vector2d q = rot * (c - rk.center.head<2>());
               const double e = std::pow(q.x() / rk.semi_axes_m.x(), 2) + std::pow(q.y() / rk.semi_axes_m.y(), 2);
               if (e >= 1.0) return;
               const double zt = rk.center.z() + rk.semi_axes_m.z() * std::sqrt(1.0 - e);
               const double above = zt - static_cast<double>(height(iy, ix));
               if (above > 0.0) mark(ix, iy, SurfaceClass::Rock, static_cast<float>(above));
             });
  }
  for (const LogTruth& l : logs_) {
    const Eigen::Vector2d a = l.end_a.head<2>(), b = l.end_b.head<2>();
    const Eigen::Vector2d r = Eigen::Vector2d::Constant(l.radius_m);
    forCells(g, a.cwiseMin(b) - r, a.cwiseMax(b) + r, [&](int ix, int iy, const Eigen::Vector2d& c) {
      double s = 0.0;
      if (segmentDistance2d(c, a, b, s) > l.radius_m) return;
      const double z_axis = l.end_a.z() + s * (l.end_b.z() - l.end_a.z());
      mark(ix, iy, SurfaceClass::Log, static_cast<float>(z_axis + l.radius_m - static_cast<double>(height(iy, ix))));
    });
  }
  for (const StumpTruth& st : stumps_) {
    const Eigen::Vector2d r = Eigen::Vector2d::Constant(st.radius_m);
    forCells(g, st.base.head<2>() - r, st.base.head<2>() + r, [&](int ix, int iy, const Eigen::Vector2d& c) {
      if ((c - st.base.head<2>()).norm() > st.radius_m) return;
      mark(ix, iy, SurfaceClass::Stump, static_cast<float>(st.base.z() + st.height_m - static_cast<double>(height(iy, ix))));
    });
  }
  for (const TreeTruth& t : trees_) {
    // Cross-section at breast height: ellipse with semi-axes r(1+e), r(1-e).
    const double r = 0.5 * t.dbh_m;
    const Eigen::Vector2d c0 = t.breast_height_center.head<2>();
    const double reach = r * (1.0 + t.ellipticity);
    const Eigen::Vector2d major(std::cos(t.ellipse_azimuth_rad), std::sin(t.ellipse_azimuth_rad));
    const Eigen::Vector2d minor(-major.y(), major.x());
    forCells(g, c0 - Eigen::Vector2d::Constant(reach), c0 + Eigen::Vector2d::Constant(reach),
             [&](int ix, int iy, const Eigen::Vector2d& c) {
               const Eigen::Vector2d d = c - c0;
               const double u = d.dot(major) / (r * (1.0 + t.ellipticity));
               const double v = d.dot(minor) / (r * (1.0 - t.ellipticity));
               if (u * u + v * v > 1.0) return;
               mark(ix, iy, SurfaceClass::Trunk, static_cast<float>(t.base_z + t.height_m - static_cast<double>(height(iy, ix))));
               dia(iy, ix) = static_cast<float>(t.dbh_m);
               tid(iy, ix) = static_cast<float>(t.id);
             });
  }
  return g;
}

std::string ForestWorld::groundTruthJson(double terrain_grid_resolution_m) const {
  require(std::isfinite(terrain_grid_resolution_m) && terrain_grid_resolution_m > 0.0,
          "ForestWorld.groundTruthJson: terrain_grid_resolution_m must be > 0");
  std::ostringstream o;
  ForestConfig cfg = config_;
  JsonFieldWriter cw;
  cfg.visitFields(cw);
  // A generated world spans [0, size]; a described stand's rectangle is its terrain grid's,
  // anywhere in the caller's frame (stand_min, stand_max below).
  o << "{\n\"format\": \"sylva.sim.ground_truth\",\n\"version\": 1,\n\"frame\": "
    << jsonString(terrain_.grid() ? "map (x, y in [stand_min, stand_max], z up)" : "map (x, y in [0, size], z up)")
    << ",\n";
  if (terrain_.grid()) o << "\"stand_min\": " << jsonVec(stand_min_) << ", \"stand_max\": " << jsonVec(stand_max_) << ",\n";
  o << "\"config\": " << cw.text() << ",\n";
  o << "\"surface_classes\": {";
  for (int k = 0; k <= 8; ++k) o << (k ? ", " : "") << "\"" << k << "\": " << jsonString(surfaceClassName(static_cast<SurfaceClass>(k)));
  o << "},\n";
  o << "\"stand\": {\"size_x_m\": " << jsonNumber(config_.size_x_m) << ", \"size_y_m\": " << jsonNumber(config_.size_y_m)
    << ", \"layout\": " << jsonString(config_.layout);
  if (config_.layout == "alley") {
    o << ", \"alley\": {\"point\": " << jsonVec(alleyPoint()) << ", \"direction\": " << jsonVec(alleyDirection())
      << ", \"width_m\": " << jsonNumber(config_.alley_width_m) << "}";
  }
  if (config_.layout == "unstructured") {
    o << ", \"clearing\": {\"center\": " << jsonVec(alleyPoint()) << ", \"size_m\": " << jsonNumber(config_.clearing_size_m)
      << "}";
  }
  o << "},\n";
  // Terrain: the analytic parameters and a node grid (heights at x = i * res, y = j * res).
  const int gx = static_cast<int>(std::ceil(config_.size_x_m / terrain_grid_resolution_m - 1e-9)) + 1;
  const int gy = static_cast<int>(std::ceil(config_.size_y_m / terrain_grid_resolution_m - 1e-9)) + 1;
  o << "\"terrain\": {\"function\": " << terrain_.toJson() << ",\n \"grid\": {\"origin\": " << jsonVec(stand_min_)
    << ", \"resolution_m\": "
    << jsonNumber(terrain_grid_resolution_m) << ", \"nodes_x\": " << gx << ", \"nodes_y\": " << gy
    << ", \"heights_rows_y\": [";
  for (int j = 0; j < gy; ++j) {
    o << (j ? ",\n  [" : "\n  [");
    for (int i = 0; i < gx; ++i) {
      o << (i ? ", " : "")
        << jsonNumber(std::round(terrain_.height(stand_min_.x() + i * terrain_grid_resolution_m,
                                               stand_min_.y() + j * terrain_grid_resolution_m) * 1e5) / 1e5);
    }
    o << "]";
  }
  o << "]}},\n";
  o << "\"trees\": [";
  for (std::size_t i = 0; i < trees_.size(); ++i) {
    const TreeTruth& t = trees_[i];
    o << (i ? ",\n " : "\n ") << "{\"id\": " << t.id << ", \"x\": " << jsonNumber(t.position.x())
      << ", \"y\": " << jsonNumber(t.position.y()) << ", \"base_z\": " << jsonNumber(t.base_z)
      << ", \"dbh_m\": " << jsonNumber(t.dbh_m) << ", \"height_m\": " << jsonNumber(t.height_m)
      << ", \"breast_height_center\": " << jsonVec(t.breast_height_center) << ", \"lean_rad\": " << jsonNumber(t.lean_rad)
      << ", \"lean_azimuth_rad\": " << jsonNumber(t.lean_azimuth_rad) << ", \"ellipticity\": " << jsonNumber(t.ellipticity)
      << ", \"ellipse_azimuth_rad\": " << jsonNumber(t.ellipse_azimuth_rad)
      << ", \"crown_base_height_m\": " << jsonNumber(t.crown_base_height_m)
      << ", \"crown_radius_m\": " << jsonNumber(t.crown_radius_m) << ", \"stem_axis\": [";
    for (std::size_t k = 0; k < t.stem_axis.size(); ++k) o << (k ? ", " : "") << jsonVec(t.stem_axis[k]);
    o << "], \"stem_radius_m\": [";
    for (std::size_t k = 0; k < t.stem_radius_m.size(); ++k) o << (k ? ", " : "") << jsonNumber(t.stem_radius_m[k]);
    o << "]}";
  }
  o << "],\n\"stumps\": [";
  for (std::size_t i = 0; i < stumps_.size(); ++i) {
    const StumpTruth& s = stumps_[i];
    o << (i ? ",\n " : "\n ") << "{\"id\": " << s.id << ", \"base\": " << jsonVec(s.base)
      << ", \"radius_m\": " << jsonNumber(s.radius_m) << ", \"height_m\": " << jsonNumber(s.height_m) << "}";
  }
  o << "],\n\"logs\": [";
  for (std::size_t i = 0; i < logs_.size(); ++i) {
    const LogTruth& l = logs_[i];
    o << (i ? ",\n " : "\n ") << "{\"id\": " << l.id << ", \"end_a\": " << jsonVec(l.end_a) << ", \"end_b\": "
      << jsonVec(l.end_b) << ", \"radius_m\": " << jsonNumber(l.radius_m) << "}";
  }
  o << "],\n\"rocks\": [";
  for (std::size_t i = 0; i < rocks_.size(); ++i) {
    const RockTruth& r = rocks_[i];
    o << (i ? ",\n " : "\n ") << "{\"id\": " << r.id << ", \"center\": " << jsonVec(r.center)
      << ", \"semi_axes_m\": " << jsonVec(r.semi_axes_m) << ", \"yaw_rad\": " << jsonNumber(r.yaw_rad) << "}";
  }
  o << "],\n\"bushes\": [";
  for (std::size_t i = 0; i < bushes_.size(); ++i) {
    const BushTruth& b = bushes_[i];
    o << (i ? ",\n " : "\n ") << "{\"id\": " << b.id << ", \"center\": " << jsonVec(b.center)
      << ", \"semi_axes_m\": " << jsonVec(b.semi_axes_m) << ", \"yaw_rad\": " << jsonNumber(b.yaw_rad) << "}";
  }
  o << "],\n\"branches\": [";
  for (std::size_t i = 0; i < branches_.size(); ++i) {
    const BranchTruth& b = branches_[i];
    o << (i ? ",\n " : "\n ") << "{\"id\": " << b.id << ", \"tree_id\": " << b.tree_id << ", \"start\": "
      << jsonVec(b.start) << ", \"end\": " << jsonVec(b.end) << ", \"radius_m\": " << jsonNumber(b.radius_m) << "}";
  }
  o << "]\n}\n";
  return o.str();
}

}  // namespace sylva::sim
