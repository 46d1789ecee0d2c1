// ForestWorld::fromStand: the simulator's world of a stand described elsewhere (an external
// stand model's trees, stumps, logs and terrain grid), and the description's validation.
#include <algorithm>
#include <cmath>
#include <string>

#include "stem_geometry.hpp"
#include "sylva/core/error.hpp"
#include "sylva/sim/forest_world.hpp"

namespace sylva::sim {

namespace {

constexpr double kBreastHeight = 1.3;  // DBH is measured 1.3 m above the base

std::string xy(const Eigen::Vector3d& p) { return "(" + std::to_string(p.x()) + ", " + std::to_string(p.y()) + ")"; }

std::string gridExtent(const TerrainGrid& g) {
  const Eigen::Vector2d hi = g.maxCorner();
  return "[" + std::to_string(g.origin_m.x()) + ", " + std::to_string(hi.x()) + "] x [" +
         std::to_string(g.origin_m.y()) + ", " + std::to_string(hi.y()) + "]";
}

void requireOnGrid(const TerrainGrid& g, const Eigen::Vector3d& p, const std::string& what) {
  require(p.allFinite(), "StandDescription." + what + " is not finite");
  require(g.contains(p.x(), p.y()), "StandDescription." + what + " " + xy(p) + " lies outside the terrain grid " +
                                        gridExtent(g));
}

// Heights (above the base, vertical) of a described stem's nodes: every 0.5 m from below the
// base to 6 m and at breast height (where the machine grabs, a curved stem's chord stays
// within millimetres of its curve), every 1.5 m above, and the top.
std::vector<double> standStemNodeHeights(double height_m) {
  std::vector<double> h = {-0.3};
  for (double s = 0.0; s <= 6.0 && s < height_m - 0.2; s += 0.5) {
    if (s == 1.5) h.push_back(kBreastHeight);
    h.push_back(s);
  }
  if (height_m - 0.2 > kBreastHeight && h.back() < kBreastHeight) h.push_back(kBreastHeight);
  for (double s = h.back() + 1.5; s < height_m - 0.2; s += 1.5) h.push_back(s);
  h.push_back(height_m);
  return h;
}

// The polyline base, axis... at height h above the base (vertical), extended along its first
// segment below the base and its last one above the top.
Eigen::Vector3d axisAt(const std::vector<Eigen::Vector3d>& line, double h) {
  const double z = line.front().z() + h;
  std::size_t k = 1;
  while (k + 1 < line.size() && line[k].z() < z) ++k;
  const Eigen::Vector3d& a = line[k - 1];
  const Eigen::Vector3d& b = line[k];
  return a + (z - a.z()) / (b.z() - a.z()) * (b - a);
}

}  // namespace

void StandDescription::validate() const {
  terrain.validate();
  require(std::isfinite(top_radius_fraction) && top_radius_fraction > 0.0 && top_radius_fraction <= 1.0,
          "StandDescription.top_radius_fraction must be in (0, 1], got " + std::to_string(top_radius_fraction));
  for (std::size_t i = 0; i < trees.size(); ++i) {
    const StandTree& t = trees[i];
    const std::string name = "trees[" + std::to_string(i) + "]";
    requireOnGrid(terrain, t.base, name + ".base");
    require(std::isfinite(t.dbh_m) && t.dbh_m > 0.0 && t.dbh_m <= 3.0,
            "StandDescription." + name + ".dbh_m must be in (0, 3] m, got " + std::to_string(t.dbh_m));
    require(std::isfinite(t.height_m) && t.height_m > 2.0 && t.height_m <= 150.0,
            "StandDescription." + name + ".height_m must be in (2, 150] m (stems reach above breast height), got " +
                std::to_string(t.height_m));
    require(std::isfinite(t.lean_rad) && t.lean_rad >= 0.0 && t.lean_rad < M_PI / 3.0 && std::isfinite(t.lean_azimuth_rad),
            "StandDescription." + name + ".lean_rad must be in [0, 60) deg and lean_azimuth_rad finite");
    double z = t.base.z();
    for (std::size_t k = 0; k < t.axis.size(); ++k) {
      require(t.axis[k].allFinite() && t.axis[k].z() > z,
              "StandDescription." + name + ".axis[" + std::to_string(k) +
                  "] must be finite and higher than the point before it (the axis rises from the base)");
      z = t.axis[k].z();
    }
  }
  for (std::size_t i = 0; i < stumps.size(); ++i) {
    const StumpTruth& s = stumps[i];
    const std::string name = "stumps[" + std::to_string(i) + "]";
    requireOnGrid(terrain, s.base, name + ".base");
    require(std::isfinite(s.radius_m) && s.radius_m > 0.0 && std::isfinite(s.height_m) && s.height_m > 0.0,
            "StandDescription." + name + ": radius_m and height_m must be finite and > 0");
  }
  for (std::size_t i = 0; i < logs.size(); ++i) {
    const LogTruth& l = logs[i];
    const std::string name = "logs[" + std::to_string(i) + "]";
    requireOnGrid(terrain, l.end_a, name + ".end_a");
    requireOnGrid(terrain, l.end_b, name + ".end_b");
    require(std::isfinite(l.radius_m) && l.radius_m > 0.0 && (l.end_b - l.end_a).norm() > 1e-6,
            "StandDescription." + name + ": radius_m must be finite and > 0 and the ends distinct");
  }
}

ForestWorld ForestWorld::fromStand(const StandDescription& stand) {
  stand.validate();
  ForestWorld w;
  w.terrain_ = Terrain(stand.terrain);
  w.stand_min_ = stand.terrain.origin_m;
  w.stand_max_ = stand.terrain.maxCorner();
  ForestConfig& c = w.config_;
  c.size_x_m = w.stand_max_.x() - w.stand_min_.x();
  c.size_y_m = w.stand_max_.y() - w.stand_min_.y();
  c.layout = "uniform";
  c.density_trees_per_m2 = static_cast<double>(stand.trees.size()) / (c.size_x_m * c.size_y_m);
  c.top_radius_fraction = stand.top_radius_fraction;
  c.applyClutterLevel("none");
  c.crown_foliage_density_per_m = 0.0;  // no crowns: the description gives none
  c.seed = 0;
  for (std::size_t i = 0; i < stand.trees.size(); ++i) {
    const StandTree& in = stand.trees[i];
    std::vector<Eigen::Vector3d> line = {in.base};
    if (in.axis.empty()) {
      const Eigen::Vector3d dir(std::sin(in.lean_rad) * std::cos(in.lean_azimuth_rad),
                                std::sin(in.lean_rad) * std::sin(in.lean_azimuth_rad), std::cos(in.lean_rad));
      line.push_back(in.base + dir / dir.z());  // 1 m up; the line goes on along it
    } else {
      line.insert(line.end(), in.axis.begin(), in.axis.end());
    }
    TreeTruth t;
    t.id = static_cast<int>(i);
    t.position = in.base.head<2>();
    t.base_z = in.base.z();
    t.dbh_m = in.dbh_m;
    t.height_m = in.height_m;
    const double radius = 0.5 * in.dbh_m;
    for (const double s : standStemNodeHeights(in.height_m)) {
      t.stem_axis.push_back(axisAt(line, s));
      t.stem_radius_m.push_back(s <= kBreastHeight ? radius
                                                   : radius * (1.0 - (1.0 - stand.top_radius_fraction) * (s - kBreastHeight) /
                                                                         (in.height_m - kBreastHeight)));
    }
    t.breast_height_center = axisAt(line, kBreastHeight);
    t.lean_rad = in.lean_rad;
    t.lean_azimuth_rad = in.lean_azimuth_rad;
    addStemPrimitives(t, w.primitives_);
    w.trees_.push_back(std::move(t));
  }
  for (std::size_t i = 0; i < stand.stumps.size(); ++i) {
    StumpTruth s = stand.stumps[i];
    s.id = static_cast<int>(i);
    w.primitives_.push_back(stumpPrimitive(s));
    w.stumps_.push_back(s);
  }
  for (std::size_t i = 0; i < stand.logs.size(); ++i) {
    LogTruth l = stand.logs[i];
    l.id = static_cast<int>(i);
    w.primitives_.push_back(logPrimitive(l));
    w.logs_.push_back(l);
  }
  w.buildIndex();
  return w;
}

}  // namespace sylva::sim
