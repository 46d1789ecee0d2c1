// Forest world generation (paper Sec. 9.2 plus terrain and clutter), ground truth
// rasters and JSON. Every random stream derives from ForestConfig::seed through
// mixSeed(seed, stream), so e.g. changing the rock count does not move the trees.
#include "sylva/sim/forest_world.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "scene_index.hpp"
#include "sim_util.hpp"
#include "stem_geometry.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/sim/lidar.hpp"

namespace sylva::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;
constexpr double kBreastHeight = 1.3;  // DBH is measured 1.3 m above the ground
// Stream ids for mixSeed(seed, stream).
enum Stream : std::uint64_t { kTerrain = 1, kTrees = 2, kBranches = 3, kStumps = 4, kLogs = 5, kRocks = 6, kBushes = 7 };
}  // namespace

std::uint64_t mixSeed(std::uint64_t a, std::uint64_t b) { return splitmix64(splitmix64(a) ^ (b * 0xD1B54A32D192ED03ull)); }

namespace {
// Heights along a generated stem of `height_m` at which its axis and radius are given: below
// the base (the stem meets sloping ground), the butt, breast height, then every 3.5 m.
std::vector<double> stemNodeHeights(double height_m) {
  std::vector<double> s_nodes = {-0.3, 0.0, 0.5, kBreastHeight, 2.5, 4.0, 6.0};
  for (double s = 9.0; s < height_m - 0.5; s += 3.5) s_nodes.push_back(s);
  while (!s_nodes.empty() && s_nodes.back() >= height_m - 0.2) s_nodes.pop_back();
  s_nodes.push_back(height_m);
  return s_nodes;
}
}  // namespace

void addStemPrimitives(const TreeTruth& t, std::vector<Primitive>& out) {
  const Eigen::Vector3d major(std::cos(t.ellipse_azimuth_rad), std::sin(t.ellipse_azimuth_rad), 0.0);
  for (std::size_t k = 0; k + 1 < t.stem_axis.size(); ++k) {
    Primitive p = Primitive::cone(t.stem_axis[k], t.stem_axis[k + 1], t.stem_radius_m[k], t.stem_radius_m[k + 1],
                                  SurfaceClass::Trunk, t.id);
    p.ellipticity = t.ellipticity;
    p.major_axis = major;
    p.cap_a = false;
    p.cap_b = (k + 2 == t.stem_axis.size());
    p.reflectivity = 0.4f;  // bark at 865 nm
    out.push_back(p);
  }
}

Primitive stumpPrimitive(const StumpTruth& s) {
  Primitive prim = Primitive::cylinder(s.base - Eigen::Vector3d(0, 0, 0.3), s.base + Eigen::Vector3d(0, 0, s.height_m),
                                       s.radius_m, SurfaceClass::Stump, s.id);
  prim.cap_a = false;
  prim.reflectivity = 0.45f;
  return prim;
}

Primitive logPrimitive(const LogTruth& l) {
  Primitive prim = Primitive::cylinder(l.end_a, l.end_b, l.radius_m, SurfaceClass::Log, l.id);
  prim.reflectivity = 0.4f;
  return prim;
}

// ---------------------------------------------------------------------------------------
void TerrainConfig::visitFields(FieldVisitor& v) {
  v.field("slope_deg", slope_deg);
  v.field("slope_azimuth_rad", slope_azimuth_rad);
  v.field("bump_amplitude_m", bump_amplitude_m);
  v.field("bump_wavelength_m", bump_wavelength_m);
  v.field("bump_components", bump_components);
  v.field("roughness_amplitude_m", roughness_amplitude_m);
  v.field("roughness_wavelength_m", roughness_wavelength_m);
  v.field("ditch_count", ditch_count);
  v.field("ditch_width_m", ditch_width_m);
  v.field("ditch_depth_m", ditch_depth_m);
}

void TerrainConfig::validate() const {
  require(std::isfinite(slope_deg) && slope_deg >= 0.0 && slope_deg < 60.0,
          "TerrainConfig.slope_deg must be in [0, 60), got " + std::to_string(slope_deg));
  require(std::isfinite(slope_azimuth_rad), "TerrainConfig.slope_azimuth_rad must be finite");
  require(std::isfinite(bump_amplitude_m) && bump_amplitude_m >= 0.0, "TerrainConfig.bump_amplitude_m must be >= 0");
  require(std::isfinite(bump_wavelength_m) && bump_wavelength_m > 0.1, "TerrainConfig.bump_wavelength_m must be > 0.1");
  require(bump_components >= 0 && bump_components <= 64, "TerrainConfig.bump_components must be in [0, 64]");
  require(std::isfinite(roughness_amplitude_m) && roughness_amplitude_m >= 0.0,
          "TerrainConfig.roughness_amplitude_m must be >= 0");
  require(std::isfinite(roughness_wavelength_m) && roughness_wavelength_m > 0.1,
          "TerrainConfig.roughness_wavelength_m must be > 0.1");
  require(ditch_count >= 0 && ditch_count <= 100, "TerrainConfig.ditch_count must be in [0, 100]");
  require(std::isfinite(ditch_width_m) && ditch_width_m > 0.0, "TerrainConfig.ditch_width_m must be > 0");
  require(std::isfinite(ditch_depth_m) && ditch_depth_m >= 0.0, "TerrainConfig.ditch_depth_m must be >= 0");
}

void ForestConfig::applyClutterLevel(const std::string& level) {
  struct Preset { double bushes, branches, logs, stumps, rocks; };
  Preset p{};
  if (level == "none") p = {0, 0, 0, 0, 0};
  else if (level == "low") p = {100, 1, 15, 25, 15};
  else if (level == "medium") p = {300, 2, 40, 60, 40};
  else if (level == "high") p = {700, 4, 100, 150, 100};
  else throw InvalidArgument("clutter level must be one of none, low, medium, high; got '" + level + "'");
  bushes_per_ha = p.bushes;
  low_branches_per_tree = p.branches;
  logs_per_ha = p.logs;
  stumps_per_ha = p.stumps;
  rocks_per_ha = p.rocks;
}

void ForestConfig::visitFields(FieldVisitor& v) {
  v.field("size_x_m", size_x_m);
  v.field("size_y_m", size_y_m);
  v.field("density_trees_per_m2", density_trees_per_m2);
  v.field("layout", layout);
  v.field("alley_width_m", alley_width_m);
  v.field("alley_angle_rad", alley_angle_rad);
  v.field("clearing_size_m", clearing_size_m);
  v.field("trunk_radius_min_m", trunk_radius_min_m);
  v.field("trunk_radius_max_m", trunk_radius_max_m);
  v.field("min_trunk_gap_m", min_trunk_gap_m);
  v.field("tree_height_min_m", tree_height_min_m);
  v.field("tree_height_max_m", tree_height_max_m);
  v.field("crown_base_fraction_min", crown_base_fraction_min);
  v.field("crown_base_fraction_max", crown_base_fraction_max);
  v.field("crown_radius_min_m", crown_radius_min_m);
  v.field("crown_radius_max_m", crown_radius_max_m);
  v.field("crown_foliage_density_per_m", crown_foliage_density_per_m);
  v.field("max_lean_deg", max_lean_deg);
  v.field("max_ellipticity", max_ellipticity);
  v.field("top_radius_fraction", top_radius_fraction);
  v.field("bushes_per_ha", bushes_per_ha);
  v.field("bush_radius_min_m", bush_radius_min_m);
  v.field("bush_radius_max_m", bush_radius_max_m);
  v.field("bush_foliage_density_per_m", bush_foliage_density_per_m);
  v.field("low_branches_per_tree", low_branches_per_tree);
  v.field("logs_per_ha", logs_per_ha);
  v.field("stumps_per_ha", stumps_per_ha);
  v.field("rocks_per_ha", rocks_per_ha);
  v.nested("terrain", terrain);
  v.field("seed", seed);
}

namespace {
void requireRange(double lo, double hi, const char* lo_name, const char* hi_name) {
  require(std::isfinite(lo) && std::isfinite(hi) && lo <= hi,
          std::string("ForestConfig.") + lo_name + " must be <= ForestConfig." + hi_name + " (got " +
              std::to_string(lo) + " > " + std::to_string(hi) + ")");
}
void requireNonNegative(double v, const char* name) {
  require(std::isfinite(v) && v >= 0.0, std::string("ForestConfig.") + name + " must be finite and >= 0, got " +
                                            std::to_string(v));
}
}  // namespace

void ForestConfig::validate() const {
  require(std::isfinite(size_x_m) && size_x_m > 0.0 && size_x_m <= 2000.0,
          "ForestConfig.size_x_m must be in (0, 2000], got " + std::to_string(size_x_m));
  require(std::isfinite(size_y_m) && size_y_m > 0.0 && size_y_m <= 2000.0,
          "ForestConfig.size_y_m must be in (0, 2000], got " + std::to_string(size_y_m));
  require(std::isfinite(density_trees_per_m2) && density_trees_per_m2 >= 0.0 && density_trees_per_m2 <= 2.0,
          "ForestConfig.density_trees_per_m2 must be in [0, 2], got " + std::to_string(density_trees_per_m2));
  require(layout == "uniform" || layout == "alley" || layout == "unstructured",
          "ForestConfig.layout must be 'uniform', 'alley' or 'unstructured', got '" + layout + "'");
  require(std::isfinite(alley_width_m) && alley_width_m >= 2.8,
          "ForestConfig.alley_width_m must be >= 2.8 (paper Sec. 9.2), got " + std::to_string(alley_width_m));
  require(std::isfinite(alley_angle_rad), "ForestConfig.alley_angle_rad must be finite");
  if (layout == "alley") {
    require(alley_width_m < std::min(size_x_m, size_y_m),
            "ForestConfig.alley_width_m must be smaller than the stand, got " + std::to_string(alley_width_m));
  }
  require(std::isfinite(clearing_size_m) && clearing_size_m >= 0.0,
          "ForestConfig.clearing_size_m must be >= 0, got " + std::to_string(clearing_size_m));
  if (layout == "unstructured") {
    require(clearing_size_m < std::min(size_x_m, size_y_m),
            "ForestConfig.clearing_size_m must be smaller than the stand, got " + std::to_string(clearing_size_m));
  }
  require(std::isfinite(trunk_radius_min_m) && trunk_radius_min_m > 0.01,
          "ForestConfig.trunk_radius_min_m must be > 0.01, got " + std::to_string(trunk_radius_min_m));
  requireRange(trunk_radius_min_m, trunk_radius_max_m, "trunk_radius_min_m", "trunk_radius_max_m");
  require(trunk_radius_max_m <= 1.5, "ForestConfig.trunk_radius_max_m must be <= 1.5");
  requireNonNegative(min_trunk_gap_m, "min_trunk_gap_m");
  require(tree_height_min_m > 2.0, "ForestConfig.tree_height_min_m must be > 2 (stems reach above breast height)");
  requireRange(tree_height_min_m, tree_height_max_m, "tree_height_min_m", "tree_height_max_m");
  require(crown_base_fraction_min > 0.0 && crown_base_fraction_max < 1.0,
          "ForestConfig.crown_base_fraction_min/max must be in (0, 1)");
  requireRange(crown_base_fraction_min, crown_base_fraction_max, "crown_base_fraction_min", "crown_base_fraction_max");
  require(crown_radius_min_m > 0.0, "ForestConfig.crown_radius_min_m must be > 0");
  requireRange(crown_radius_min_m, crown_radius_max_m, "crown_radius_min_m", "crown_radius_max_m");
  requireNonNegative(crown_foliage_density_per_m, "crown_foliage_density_per_m");
  require(std::isfinite(max_lean_deg) && max_lean_deg >= 0.0 && max_lean_deg <= 30.0,
          "ForestConfig.max_lean_deg must be in [0, 30]");
  require(std::isfinite(max_ellipticity) && max_ellipticity >= 0.0 && max_ellipticity <= 0.5,
          "ForestConfig.max_ellipticity must be in [0, 0.5]");
  require(std::isfinite(top_radius_fraction) && top_radius_fraction > 0.0 && top_radius_fraction <= 1.0,
          "ForestConfig.top_radius_fraction must be in (0, 1]");
  requireNonNegative(bushes_per_ha, "bushes_per_ha");
  require(bush_radius_min_m > 0.05, "ForestConfig.bush_radius_min_m must be > 0.05");
  requireRange(bush_radius_min_m, bush_radius_max_m, "bush_radius_min_m", "bush_radius_max_m");
  requireNonNegative(bush_foliage_density_per_m, "bush_foliage_density_per_m");
  requireNonNegative(low_branches_per_tree, "low_branches_per_tree");
  requireNonNegative(logs_per_ha, "logs_per_ha");
  requireNonNegative(stumps_per_ha, "stumps_per_ha");
  requireNonNegative(rocks_per_ha, "rocks_per_ha");
  require(seed >= 0, "ForestConfig.seed must be >= 0");
  terrain.validate();
}

// ---------------------------------------------------------------------------------------
Terrain::Terrain(const TerrainConfig& config, const Eigen::Vector2d& size_m, std::uint64_t seed)
    : center_(0.5 * size_m) {
  Rng rng(seed);
  const double tan_slope = std::tan(config.slope_deg * kDeg);
  slope_ = tan_slope * Eigen::Vector2d(std::cos(config.slope_azimuth_rad), std::sin(config.slope_azimuth_rad));
  lipschitz_ = tan_slope;
  const auto addWaves = [&](double amplitude, double wavelength) {
    if (config.bump_components == 0 || amplitude <= 0.0) return;
    std::vector<Wave> w;
    double sum = 0.0;
    for (int i = 0; i < config.bump_components; ++i) {
      const double a = rng.uniform(0.5, 1.5);
      const double lambda = wavelength * rng.uniform(0.6, 1.6);
      const double dir = rng.uniform(0.0, 2.0 * M_PI);
      const double k = 2.0 * M_PI / lambda;
      w.push_back({a, k * std::cos(dir), k * std::sin(dir), rng.uniform(0.0, 2.0 * M_PI)});
      sum += a;
    }
    for (Wave& x : w) {
      x.amplitude_m *= amplitude / sum;  // component amplitudes sum to `amplitude`
      lipschitz_ += x.amplitude_m * std::hypot(x.kx, x.ky);
      waves_.push_back(x);
    }
  };
  addWaves(config.bump_amplitude_m, config.bump_wavelength_m);
  addWaves(config.roughness_amplitude_m, config.roughness_wavelength_m);
  for (int i = 0; i < config.ditch_count; ++i) {
    Ditch d;
    d.point = center_ + Eigen::Vector2d(rng.uniform(-0.35, 0.35) * size_m.x(), rng.uniform(-0.35, 0.35) * size_m.y());
    const double dir = rng.uniform(0.0, M_PI);
    d.normal = Eigen::Vector2d(-std::sin(dir), std::cos(dir));
    d.width_m = config.ditch_width_m;
    d.depth_m = config.ditch_depth_m;
    lipschitz_ += d.depth_m * M_PI / d.width_m;
    ditches_.push_back(d);
  }
  offset_m_ = rawHeight(center_.x(), center_.y());
}

double Terrain::rawHeight(double x, double y) const {
  double h = slope_.x() * (x - center_.x()) + slope_.y() * (y - center_.y());
  for (const Wave& w : waves_) h += w.amplitude_m * std::sin(w.kx * x + w.ky * y + w.phase_rad);
  for (const Ditch& d : ditches_) {
    const double s = d.normal.x() * (x - d.point.x()) + d.normal.y() * (y - d.point.y());
    if (std::abs(s) < 0.5 * d.width_m) h -= 0.5 * d.depth_m * (1.0 + std::cos(2.0 * M_PI * s / d.width_m));
  }
  return h;
}

Terrain::Terrain(const TerrainGrid& grid) {
  grid.validate();
  grid_ = std::make_shared<const TerrainGrid>(grid);
  center_ = 0.5 * (grid.origin_m + grid.maxCorner());
  lipschitz_ = grid.lipschitz();
}

double Terrain::height(double x, double y) const {
  if (grid_) return grid_->height(x, y);
  return rawHeight(x, y) - offset_m_;
}

std::vector<double> Terrain::sampleGrid(const Eigen::Vector2d& origin, double res, int nx, int ny) const {
  const std::size_t sx = static_cast<std::size_t>(nx), sy = static_cast<std::size_t>(ny);
  std::vector<double> out(sx * sy);
  if (grid_) {
    for (std::size_t j = 0; j < sy; ++j)
      for (std::size_t i = 0; i < sx; ++i)
        out[j * sx + i] = grid_->height(origin.x() + static_cast<double>(i) * res, origin.y() + static_cast<double>(j) * res);
    return out;
  }
  for (std::size_t j = 0; j < sy; ++j) {
    const double y = origin.y() + static_cast<double>(j) * res;
    for (std::size_t i = 0; i < sx; ++i) {
      const double x = origin.x() + static_cast<double>(i) * res;
      out[j * sx + i] = slope_.x() * (x - center_.x()) + slope_.y() * (y - center_.y()) - offset_m_;
    }
  }
  // sin(kx x + ky y + phi) = sin(kx x) cos(ky y + phi) + cos(kx x) sin(ky y + phi).
  std::vector<double> sxv(sx), cxv(sx);
  for (const Wave& w : waves_) {
    for (std::size_t i = 0; i < sx; ++i) {
      const double a = w.kx * (origin.x() + static_cast<double>(i) * res);
      sxv[i] = std::sin(a);
      cxv[i] = std::cos(a);
    }
    for (std::size_t j = 0; j < sy; ++j) {
      const double b = w.ky * (origin.y() + static_cast<double>(j) * res) + w.phase_rad;
      const double sb = w.amplitude_m * std::sin(b), cb = w.amplitude_m * std::cos(b);
      double* row = out.data() + j * sx;
      for (std::size_t i = 0; i < sx; ++i) row[i] += sxv[i] * cb + cxv[i] * sb;
    }
  }
  for (const Ditch& d : ditches_) {
    for (std::size_t j = 0; j < sy; ++j) {
      const double y = origin.y() + static_cast<double>(j) * res;
      for (std::size_t i = 0; i < sx; ++i) {
        const double x = origin.x() + static_cast<double>(i) * res;
        const double s = d.normal.x() * (x - d.point.x()) + d.normal.y() * (y - d.point.y());
        if (std::abs(s) < 0.5 * d.width_m) out[j * sx + i] -= 0.5 * d.depth_m * (1.0 + std::cos(2.0 * M_PI * s / d.width_m));
      }
    }
  }
  return out;
}

Eigen::Vector2d Terrain::gradient(double x, double y) const {
  if (grid_) return grid_->gradient(x, y);
  Eigen::Vector2d g = slope_;
  for (const Wave& w : waves_) {
    const double c = w.amplitude_m * std::cos(w.kx * x + w.ky * y + w.phase_rad);
    g += c * Eigen::Vector2d(w.kx, w.ky);
  }
  for (const Ditch& d : ditches_) {
    const double s = d.normal.x() * (x - d.point.x()) + d.normal.y() * (y - d.point.y());
    if (std::abs(s) < 0.5 * d.width_m) {
      // d/ds of -D/2 (1 + cos(2 pi s / w)) = D pi / w sin(2 pi s / w)
      g += d.depth_m * M_PI / d.width_m * std::sin(2.0 * M_PI * s / d.width_m) * d.normal;
    }
  }
  return g;
}

std::string Terrain::toJson() const {
  std::ostringstream o;
  if (grid_) {
    o << "{\"formula\": \"h(x,y) bilinear between the heights at the nodes origin + (i, j) * resolution_m\", "
      << "\"origin\": " << jsonVec(grid_->origin_m) << ", \"resolution_m\": " << jsonNumber(grid_->resolution_m)
      << ", \"nodes_x\": " << grid_->nodes_x << ", \"nodes_y\": " << grid_->nodes_y << "}";
    return o.str();
  }
  o << "{\"formula\": \"h(x,y) = sx*(x-cx) + sy*(y-cy) + sum_i a_i*sin(kx_i*x + ky_i*y + phase_i) - "
       "sum_j [|s_j| < w_j/2] * depth_j/2*(1+cos(2*pi*s_j/w_j)) - offset, s_j = n_j . ((x,y) - p_j)\", "
    << "\"center\": " << jsonVec(center_) << ", \"slope\": " << jsonVec(slope_)
    << ", \"offset_m\": " << jsonNumber(offset_m_) << ", \"waves\": [";
  for (std::size_t i = 0; i < waves_.size(); ++i) {
    const Wave& w = waves_[i];
    o << (i ? ", " : "") << "{\"a\": " << jsonNumber(w.amplitude_m) << ", \"kx\": " << jsonNumber(w.kx)
      << ", \"ky\": " << jsonNumber(w.ky) << ", \"phase\": " << jsonNumber(w.phase_rad) << "}";
  }
  o << "], \"ditches\": [";
  for (std::size_t i = 0; i < ditches_.size(); ++i) {
    const Ditch& d = ditches_[i];
    o << (i ? ", " : "") << "{\"p\": " << jsonVec(d.point) << ", \"n\": " << jsonVec(d.normal)
      << ", \"w\": " << jsonNumber(d.width_m) << ", \"depth\": " << jsonNumber(d.depth_m) << "}";
  }
  o << "]}";
  return o.str();
}

// ---------------------------------------------------------------------------------------
ForestWorld::ForestWorld() = default;
ForestWorld::~ForestWorld() = default;
ForestWorld::ForestWorld(const ForestWorld&) = default;
ForestWorld& ForestWorld::operator=(const ForestWorld&) = default;
ForestWorld::ForestWorld(ForestWorld&&) noexcept = default;
ForestWorld& ForestWorld::operator=(ForestWorld&&) noexcept = default;

Eigen::Vector3d ForestWorld::terrainNormal(double x, double y) const {
  const Eigen::Vector2d g = terrain_.gradient(x, y);
  return Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
}

Eigen::Vector2d ForestWorld::alleyPoint() const {
  return {stand_min_.x() + 0.5 * config_.size_x_m, stand_min_.y() + 0.5 * config_.size_y_m};
}
Eigen::Vector2d ForestWorld::alleyDirection() const {
  return {std::cos(config_.alley_angle_rad), std::sin(config_.alley_angle_rad)};
}

/// Builds the world; a struct (friend of ForestWorld) so the steps share state.
struct WorldBuilder {
  const ForestConfig& cfg;
  ForestWorld& w;
  Eigen::Vector2d size, center, alley_dir, alley_normal;
  double stocked_area = 0.0;
  // Spatial hash of placed footprints (trees, stumps) for spacing checks.
  struct Disc { Eigen::Vector2d c; double r; };
  std::unordered_map<std::int64_t, std::vector<Disc>> discs;
  double hash_cell = 2.0;
  double max_disc_r = 0.0;

  WorldBuilder(const ForestConfig& c, ForestWorld& world) : cfg(c), w(world) {
    size = {c.size_x_m, c.size_y_m};
    center = 0.5 * size;
    alley_dir = {std::cos(c.alley_angle_rad), std::sin(c.alley_angle_rad)};
    alley_normal = {-alley_dir.y(), alley_dir.x()};
    layout_code = c.layout == "alley" ? 1 : (c.layout == "unstructured" ? 2 : 0);
  }

  std::int64_t key(int ix, int iy) const { return (static_cast<std::int64_t>(ix) << 32) ^ static_cast<std::uint32_t>(iy); }
  void addDisc(const Eigen::Vector2d& c, double r) {
    discs[key(static_cast<int>(std::floor(c.x() / hash_cell)), static_cast<int>(std::floor(c.y() / hash_cell)))]
        .push_back({c, r});
    max_disc_r = std::max(max_disc_r, r);
  }
  /// Distance from p to the nearest placed disc's rim (negative inside), +inf if none near.
  bool clearOfDiscs(const Eigen::Vector2d& p, double r, double gap) const {
    const double reach = r + gap + max_disc_r;
    const int x0 = static_cast<int>(std::floor((p.x() - reach) / hash_cell));
    const int x1 = static_cast<int>(std::floor((p.x() + reach) / hash_cell));
    const int y0 = static_cast<int>(std::floor((p.y() - reach) / hash_cell));
    const int y1 = static_cast<int>(std::floor((p.y() + reach) / hash_cell));
    for (int x = x0; x <= x1; ++x)
      for (int y = y0; y <= y1; ++y) {
        const auto it = discs.find(key(x, y));
        if (it == discs.end()) continue;
        for (const Disc& d : it->second)
          if ((d.c - p).norm() < d.r + r + gap) return false;
      }
    return true;
  }
  /// Inside the alley or clearing widened by `margin`.
  int layout_code = 0;  // 0 uniform, 1 alley, 2 unstructured (no string compares in hot loops)
  bool reserved(const Eigen::Vector2d& p, double margin) const {
    if (layout_code == 0) return false;
    if (layout_code == 1) return std::abs(alley_normal.dot(p - center)) < 0.5 * cfg.alley_width_m + margin;
    const double h = 0.5 * cfg.clearing_size_m + margin;  // unstructured: the central clearing
    return std::abs(p.x() - center.x()) < h && std::abs(p.y() - center.y()) < h;
  }
  bool inStand(const Eigen::Vector2d& p, double margin) const {
    return p.x() >= margin && p.y() >= margin && p.x() <= size.x() - margin && p.y() <= size.y() - margin;
  }

  void computeStockedArea() {
    // Numerical area of the stand outside the alley / clearing (exact enough at 400^2 samples).
    const int n = 400;
    int free = 0;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        if (!reserved({(i + 0.5) * size.x() / n, (j + 0.5) * size.y() / n}, 0.0)) ++free;
    stocked_area = size.x() * size.y() * free / (static_cast<double>(n) * n);
  }

  static Eigen::Vector3d stemPoint(const TreeTruth& t, double s, double* radius = nullptr) {
    // Piecewise linear along the stem nodes, by height above the base along the stem.
    const auto& a = t.stem_axis;
    const Eigen::Vector3d base(t.position.x(), t.position.y(), t.base_z);
    for (std::size_t k = 0; k + 1 < a.size(); ++k) {
      const double s0 = (a[k] - base).norm() * (a[k].z() < base.z() ? -1.0 : 1.0);
      const double s1 = (a[k + 1] - base).norm() * (a[k + 1].z() < base.z() ? -1.0 : 1.0);
      if (s <= s1 || k + 2 == a.size()) {
        const double f = std::clamp((s - s0) / std::max(s1 - s0, 1e-9), 0.0, 1.0);
        if (radius) *radius = t.stem_radius_m[k] + f * (t.stem_radius_m[k + 1] - t.stem_radius_m[k]);
        return a[k] + f * (a[k + 1] - a[k]);
      }
    }
    if (radius) *radius = t.stem_radius_m.back();
    return a.back();
  }

  void placeTrees() {
    const double expected = cfg.density_trees_per_m2 * stocked_area;
    Rng count_rng(mixSeed(static_cast<std::uint64_t>(cfg.seed), kTrees));
    const std::uint64_t n = count_rng.poisson(expected);
    int dropped = 0;
    for (std::uint64_t i = 0; i < n; ++i) {
      Rng r(mixSeed(mixSeed(static_cast<std::uint64_t>(cfg.seed), kTrees), i + 1));
      TreeTruth t;
      const double radius = r.uniform(cfg.trunk_radius_min_m, cfg.trunk_radius_max_m);
      const double span = cfg.trunk_radius_max_m - cfg.trunk_radius_min_m;
      const double frac = span > 0.0 ? (radius - cfg.trunk_radius_min_m) / span : 0.5;
      t.height_m = (cfg.tree_height_min_m + frac * (cfg.tree_height_max_m - cfg.tree_height_min_m)) * r.uniform(0.9, 1.1);
      t.height_m = std::max(t.height_m, 2.5);
      t.lean_rad = r.uniform(0.0, cfg.max_lean_deg * kDeg);
      t.lean_azimuth_rad = r.uniform(-M_PI, M_PI);
      t.ellipticity = r.uniform(0.0, cfg.max_ellipticity);
      const double ell_az = r.uniform(0.0, M_PI);
      t.ellipse_azimuth_rad = ell_az;
      t.crown_base_height_m = t.height_m * r.uniform(cfg.crown_base_fraction_min, cfg.crown_base_fraction_max);
      t.crown_radius_m = r.uniform(cfg.crown_radius_min_m, cfg.crown_radius_max_m);
      const double bow = r.uniform(0.0, 0.004) * t.height_m;
      const double bow_az = r.uniform(-M_PI, M_PI);
      const Eigen::Vector3d axis(std::sin(t.lean_rad) * std::cos(t.lean_azimuth_rad),
                                 std::sin(t.lean_rad) * std::sin(t.lean_azimuth_rad), std::cos(t.lean_rad));
      const double foot = radius * (1.0 + t.ellipticity) * 1.15;  // flare included
      // Lateral shift of the stem 3 m up (machine height): keeps alleys free where it matters.
      const Eigen::Vector2d shift3 = 3.0 / std::max(axis.z(), 1e-6) * axis.head<2>();
      bool placed = false;
      for (int attempt = 0; attempt < 300 && !placed; ++attempt) {
        const Eigen::Vector2d p(r.uniform(0.0, size.x()), r.uniform(0.0, size.y()));
        if (reserved(p, foot) || reserved(p + shift3, foot)) continue;
        if (!clearOfDiscs(p, foot, cfg.min_trunk_gap_m)) continue;
        t.position = p;
        placed = true;
      }
      if (!placed) {
        ++dropped;
        continue;
      }
      addDisc(t.position, foot);
      t.id = static_cast<int>(w.trees_.size());
      t.base_z = w.terrain_.height(t.position.x(), t.position.y());
      const Eigen::Vector3d base(t.position.x(), t.position.y(), t.base_z);
      const Eigen::Vector3d bow_dir(std::cos(bow_az), std::sin(bow_az), 0.0);
      for (const double s : stemNodeHeights(t.height_m)) {
        const double sc = std::clamp(s, 0.0, t.height_m);
        t.stem_axis.push_back(base + s * axis + bow * std::sin(M_PI * sc / t.height_m) * bow_dir);
        double rs;
        if (s <= kBreastHeight) rs = radius * (1.0 + 0.15 * (kBreastHeight - s) / kBreastHeight);  // butt flare
        else rs = radius * (1.0 - (1.0 - cfg.top_radius_fraction) * (s - kBreastHeight) / (t.height_m - kBreastHeight));
        t.stem_radius_m.push_back(rs);
      }
      t.dbh_m = 2.0 * radius;
      t.breast_height_center = t.stem_axis[3];
      addStemPrimitives(t, w.primitives_);
      // Crown: a foliage ellipsoid from the crown base to the top.
      const double half_h = 0.5 * (t.height_m - t.crown_base_height_m);
      Primitive crown = Primitive::ellipsoid(stemPoint(t, t.crown_base_height_m + half_h),
                                             Eigen::Vector3d(t.crown_radius_m, t.crown_radius_m, half_h),
                                             Eigen::Quaterniond::Identity(), SurfaceClass::Crown, t.id);
      crown.foliage_density_per_m = cfg.crown_foliage_density_per_m;
      crown.reflectivity = 0.55f;  // leaves/needles are bright in the near infrared
      if (cfg.crown_foliage_density_per_m > 0.0) w.primitives_.push_back(crown);
      w.trees_.push_back(std::move(t));
    }
    if (dropped > 0) {
      logWarning("ForestWorld: " + std::to_string(dropped) + " of " + std::to_string(n) +
                 " trees could not be placed with the requested gap (stand too dense)");
    }
  }

  void placeBranches() {
    for (const TreeTruth& t : w.trees_) {
      Rng r(mixSeed(mixSeed(static_cast<std::uint64_t>(cfg.seed), kBranches), static_cast<std::uint64_t>(t.id) + 1));
      const std::uint64_t n = r.poisson(cfg.low_branches_per_tree);
      for (std::uint64_t b = 0; b < n; ++b) {
        const double top = std::max(1.2, std::min(t.crown_base_height_m, 5.0));
        const double s = r.uniform(1.0, top);
        double rs = 0.0;
        const Eigen::Vector3d on_axis = stemPoint(t, s, &rs);
        const double len = r.uniform(0.5, 2.0);
        const double rad = r.uniform(0.015, 0.04);
        for (int attempt = 0; attempt < 6; ++attempt) {
          const double az = r.uniform(-M_PI, M_PI);
          const double el = r.uniform(-0.2, 0.35);
          const Eigen::Vector3d dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
          const Eigen::Vector3d start = on_axis + 0.5 * rs * dir;
          const Eigen::Vector3d end = start + len * dir;
          // Machines clear alleys and the clearing of branches.
          if (reserved(end.head<2>(), 0.1) || reserved(start.head<2>() + 0.5 * len * dir.head<2>(), 0.1)) continue;
          if (end.z() < w.terrain_.height(end.x(), end.y()) + 0.2) continue;
          BranchTruth bt{static_cast<int>(w.branches_.size()), t.id, start, end, rad};
          Primitive p = Primitive::cone(start, end, rad, 0.4 * rad, SurfaceClass::Branch, bt.id);
          p.cap_a = false;
          p.reflectivity = 0.4f;
          w.primitives_.push_back(p);
          w.branches_.push_back(bt);
          break;
        }
      }
    }
  }

  Eigen::Vector2d randomFreePoint(Rng& r, double margin, bool& ok, int tries = 100) const {
    for (int k = 0; k < tries; ++k) {
      const Eigen::Vector2d p(r.uniform(margin, size.x() - margin), r.uniform(margin, size.y() - margin));
      if (!reserved(p, margin)) {
        ok = true;
        return p;
      }
    }
    ok = false;
    return Eigen::Vector2d::Zero();
  }

  void placeStumps() {
    Rng r(mixSeed(static_cast<std::uint64_t>(cfg.seed), kStumps));
    const std::uint64_t n = r.poisson(cfg.stumps_per_ha * stocked_area / 1e4);
    for (std::uint64_t i = 0; i < n; ++i) {
      const double rad = r.uniform(0.1, 0.3);
      const double h = r.uniform(0.15, 0.6);
      for (int attempt = 0; attempt < 50; ++attempt) {
        bool ok = false;
        const Eigen::Vector2d p = randomFreePoint(r, rad + 0.05, ok);
        if (!ok || !clearOfDiscs(p, rad, 0.1)) continue;
        addDisc(p, rad);
        StumpTruth s{static_cast<int>(w.stumps_.size()), {p.x(), p.y(), w.terrain_.height(p.x(), p.y())}, rad, h};
        w.primitives_.push_back(stumpPrimitive(s));
        w.stumps_.push_back(s);
        break;
      }
    }
  }

  void placeLogs() {
    Rng r(mixSeed(static_cast<std::uint64_t>(cfg.seed), kLogs));
    const std::uint64_t n = r.poisson(cfg.logs_per_ha * stocked_area / 1e4);
    for (std::uint64_t i = 0; i < n; ++i) {
      const double rad = r.uniform(0.08, 0.25);
      const double len = r.uniform(2.0, 8.0);
      for (int attempt = 0; attempt < 50; ++attempt) {
        const double yaw = r.uniform(0.0, M_PI);
        const Eigen::Vector2d dir(std::cos(yaw), std::sin(yaw));
        bool ok = false;
        const Eigen::Vector2d c = randomFreePoint(r, rad, ok);
        if (!ok) continue;
        bool clear = true;
        for (int k = 0; k <= 16 && clear; ++k) {
          const Eigen::Vector2d q = c + (k / 16.0 - 0.5) * len * dir;
          clear = inStand(q, rad) && !reserved(q, rad) && clearOfDiscs(q, rad, 0.05);
        }
        if (!clear) continue;
        const Eigen::Vector2d a2 = c - 0.5 * len * dir, b2 = c + 0.5 * len * dir;
        LogTruth lt{static_cast<int>(w.logs_.size()),
                    {a2.x(), a2.y(), w.terrain_.height(a2.x(), a2.y()) + 0.85 * rad},
                    {b2.x(), b2.y(), w.terrain_.height(b2.x(), b2.y()) + 0.85 * rad},
                    rad};
        w.primitives_.push_back(logPrimitive(lt));
        w.logs_.push_back(lt);
        break;
      }
    }
  }

  void placeRocks() {
    Rng r(mixSeed(static_cast<std::uint64_t>(cfg.seed), kRocks));
    const std::uint64_t n = r.poisson(cfg.rocks_per_ha * stocked_area / 1e4);
    for (std::uint64_t i = 0; i < n; ++i) {
      const double a = r.uniform(0.2, 0.6);
      const Eigen::Vector3d semi(a, a * r.uniform(0.6, 1.0), a * r.uniform(0.4, 0.8));
      const double yaw = r.uniform(0.0, M_PI);
      const double sink = r.uniform(-0.2, 0.4);
      for (int attempt = 0; attempt < 50; ++attempt) {
        bool ok = false;
        const Eigen::Vector2d p = randomFreePoint(r, a, ok);
        if (!ok || !clearOfDiscs(p, a, 0.1)) continue;
        RockTruth rt{static_cast<int>(w.rocks_.size()),
                     {p.x(), p.y(), w.terrain_.height(p.x(), p.y()) + sink * semi.z()}, semi, yaw};
        Primitive prim = Primitive::ellipsoid(rt.center, semi,
                                              Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())),
                                              SurfaceClass::Rock, rt.id);
        prim.reflectivity = 0.35f;
        w.primitives_.push_back(prim);
        w.rocks_.push_back(rt);
        break;
      }
    }
  }

  void placeBushes() {
    Rng r(mixSeed(static_cast<std::uint64_t>(cfg.seed), kBushes));
    const std::uint64_t n = r.poisson(cfg.bushes_per_ha * stocked_area / 1e4);
    for (std::uint64_t i = 0; i < n; ++i) {
      const double rad = r.uniform(cfg.bush_radius_min_m, cfg.bush_radius_max_m);
      const Eigen::Vector3d semi(rad, rad * r.uniform(0.7, 1.0), rad * r.uniform(0.6, 1.0));
      const double yaw = r.uniform(0.0, M_PI);
      bool ok = false;
      const Eigen::Vector2d p = randomFreePoint(r, rad, ok);
      if (!ok) continue;
      BushTruth bt{static_cast<int>(w.bushes_.size()),
                   {p.x(), p.y(), w.terrain_.height(p.x(), p.y()) + 0.7 * semi.z()}, semi, yaw};
      Primitive prim = Primitive::ellipsoid(bt.center, semi,
                                            Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())),
                                            SurfaceClass::Bush, bt.id);
      prim.foliage_density_per_m = cfg.bush_foliage_density_per_m;
      prim.reflectivity = 0.5f;
      if (cfg.bush_foliage_density_per_m <= 0.0) continue;
      w.primitives_.push_back(prim);
      w.bushes_.push_back(bt);
    }
  }
};

ForestWorld ForestWorld::generate(const ForestConfig& config) {
  config.validate();
  ForestWorld w;
  w.config_ = config;
  const Eigen::Vector2d size(config.size_x_m, config.size_y_m);
  w.terrain_ = Terrain(config.terrain, size, mixSeed(static_cast<std::uint64_t>(config.seed), kTerrain));
  w.stand_max_ = size;
  WorldBuilder b(config, w);
  b.computeStockedArea();
  b.placeTrees();
  b.placeBranches();
  b.placeStumps();
  b.placeLogs();
  b.placeRocks();
  b.placeBushes();
  w.buildIndex();
  return w;
}

void ForestWorld::buildIndex() {
  if (const TerrainGrid* grid = terrain_.grid()) {
    // A stand from elsewhere: the terrain's own nodes (the marcher's grid is the terrain),
    // primitives indexed over the stand plus what its stems lean out of it.
    double reach = 0.0;
    for (const Primitive& p : primitives_) {
      Eigen::Vector3d lo, hi;
      p.bounds(lo, hi);
      reach = std::max({reach, stand_min_.x() - lo.x(), stand_min_.y() - lo.y(), hi.x() - stand_max_.x(),
                        hi.y() - stand_max_.y()});
    }
    const Eigen::Vector2d margin = Eigen::Vector2d::Constant(reach + 1.0);
    index_ = std::make_shared<const SceneIndex>(primitives_, terrain_, stand_min_ - margin, stand_max_ + margin, 1.0,
                                                stand_min_, stand_max_, grid->resolution_m);
    return;
  }
  const Eigen::Vector2d size(config_.size_x_m, config_.size_y_m);
  // Terrain grid fine enough that bilinear interpolation stays far below sensor noise,
  // but bounded in memory for large stands.
  const double terrain_res = std::max(0.05, std::sqrt(size.x() * size.y() / 4.0e6));
  const double margin = config_.crown_radius_max_m + 1.0;  // crowns reach over the border
  // Primitives are indexed over the stand plus a margin; ground exists inside the stand only.
  index_ = std::make_shared<const SceneIndex>(primitives_, terrain_, Eigen::Vector2d(-margin, -margin),
                                              size + Eigen::Vector2d(margin, margin), 1.0, Eigen::Vector2d::Zero(),
                                              size, terrain_res);
}

bool ForestWorld::raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& unit_dir, double max_range_m,
                          std::uint64_t ray_seed, RayHit& hit, const std::vector<Primitive>& extra) const {
  if (!index_) throw InvalidArgument("ForestWorld.raycast: the world is empty (use ForestWorld::generate)");
  require(origin.allFinite() && unit_dir.allFinite() && std::abs(unit_dir.norm() - 1.0) < 1e-6,
          "ForestWorld.raycast: origin must be finite and unit_dir a unit vector");
  require(max_range_m > 0.0, "ForestWorld.raycast: max_range_m must be > 0");
  std::vector<CompiledPrimitive> compiled;
  compiled.reserve(extra.size());
  for (std::size_t i = 0; i < extra.size(); ++i) {
    extra[i].validate("extra primitive " + std::to_string(i));
    compiled.push_back(CompiledPrimitive::compile(extra[i], splitmix64(0xE0000000ull + i)));
  }
  return index_->raycast(origin, unit_dir, max_range_m, ray_seed, compiled, hit, terrain_);
}

}  // namespace sylva::sim

namespace sylva::sim {

ForestWorld ForestWorld::withTreesHidden(const std::vector<int>& tree_ids) const {
  std::vector<int> hidden_branches;
  for (int id : tree_ids) {
    const bool known = std::any_of(trees_.begin(), trees_.end(), [&](const TreeTruth& t) { return t.id == id; });
    require(known, "ForestWorld.withTreesHidden: no tree with id " + std::to_string(id));
    for (const auto& b : branches_)
      if (b.tree_id == id) hidden_branches.push_back(b.id);
  }
  auto contains = [](const std::vector<int>& v, int x) { return std::find(v.begin(), v.end(), x) != v.end(); };
  ForestWorld w(*this);
  w.primitives_.erase(std::remove_if(w.primitives_.begin(), w.primitives_.end(),
                                     [&](const Primitive& p) {
                                       return (p.surface_class == SurfaceClass::Trunk && contains(tree_ids, p.object_id)) ||
                                              (p.surface_class == SurfaceClass::Branch &&
                                               contains(hidden_branches, p.object_id));
                                     }),
                      w.primitives_.end());
  w.buildIndex();
  return w;
}

}  // namespace sylva::sim
