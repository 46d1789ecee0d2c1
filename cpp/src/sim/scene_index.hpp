#pragma once
// Internal: compiled primitives, a uniform 2D grid over them, and the terrain heightfield
// ray marcher. Not installed.
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>

#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/primitives.hpp"

namespace sylva::sim {

/// A primitive in the form the intersection code wants (local frame precomputed).
struct CompiledPrimitive {
  PrimitiveKind kind = PrimitiveKind::Cone;
  SurfaceClass surface_class = SurfaceClass::Machine;
  int object_id = -1;
  float reflectivity = 0.5f;
  double density = 0.0;
  std::uint64_t hash_id = 0;  ///< mixed with the ray seed for foliage sampling
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();  ///< world -> (scaled) local
  Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d half = Eigen::Vector3d::Ones();
  double length = 1.0, r0 = 0.1, k = 0.0;
  bool cap_a = true, cap_b = true;
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();

  static CompiledPrimitive compile(const Primitive& p, std::uint64_t hash_id);
  bool intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double min_t, double max_t, double foliage_u,
                 double& t, Eigen::Vector3d& n) const;
};

/// The terrain sampled on a fine grid (bilinear in between) for fast ray marching. The
/// analytic Terrain stays the ground truth; the grid differs from it by far less than the
/// sensor noise (see docs/sim.md).
class HeightGrid {
 public:
  HeightGrid() = default;
  HeightGrid(const Terrain& terrain, const Eigen::Vector2d& min, const Eigen::Vector2d& max, double resolution_m);
  double height(double x, double y) const;
  /// First crossing of the ray with the heightfield within (0, max_t) inside the grid's
  /// rectangle; sets t.
  bool raycast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double max_t, double& t) const;
  double maxHeight() const { return max_h_; }

 private:
  Eigen::Vector2d min_ = Eigen::Vector2d::Zero(), max_ = Eigen::Vector2d::Zero();
  double res_ = 0.1, inv_res_ = 10.0;
  int nx_ = 0, ny_ = 0;
  std::vector<double> h_;
  double lipschitz_ = 1.0;
  double max_h_ = 0.0;
};

class SceneIndex {
 public:
  /// Indexes `primitives` over [min, max] with square cells; the terrain is sampled over
  /// [terrain_min, terrain_max] (no ground outside).
  SceneIndex(const std::vector<Primitive>& primitives, const Terrain& terrain, const Eigen::Vector2d& min,
             const Eigen::Vector2d& max, double cell_size_m, const Eigen::Vector2d& terrain_min,
             const Eigen::Vector2d& terrain_max, double terrain_resolution_m);
  /// Closest hit among world primitives, terrain and `extra` within (0, max_t).
  bool raycast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double max_t, std::uint64_t ray_seed,
               const std::vector<CompiledPrimitive>& extra, RayHit& hit, const Terrain& terrain) const;

 private:
  std::vector<CompiledPrimitive> prims_;
  std::vector<std::uint32_t> cell_start_;  // CSR over cells (nx * ny + 1)
  std::vector<std::uint32_t> cell_items_;
  Eigen::Vector2d min_ = Eigen::Vector2d::Zero();
  double cell_ = 1.0;
  int nx_ = 0, ny_ = 0;
  double z_lo_ = 0.0, z_hi_ = 0.0;  // vertical extent of all primitives
  HeightGrid terrain_grid_;
};

/// splitmix64 finaliser.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
/// Uniform in (0, 1) from a hash.
inline double hashUniform(std::uint64_t h) {
  return (static_cast<double>(h >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

}  // namespace sylva::sim
