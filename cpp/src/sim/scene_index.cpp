// Uniform 2D grid over the world's primitives (2D DDA per ray) and the terrain
// heightfield marcher (Lipschitz-bounded sphere tracing + Illinois refinement).
#include "scene_index.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"

namespace sylva::sim {

// ---------------------------------------------------------------------------------------
HeightGrid::HeightGrid(const Terrain& terrain, const Eigen::Vector2d& min, const Eigen::Vector2d& max,
                       double resolution_m)
    : min_(min), max_(max), res_(resolution_m), inv_res_(1.0 / resolution_m) {
  nx_ = static_cast<int>(std::ceil((max.x() - min.x()) * inv_res_)) + 1;
  ny_ = static_cast<int>(std::ceil((max.y() - min.y()) * inv_res_)) + 1;
  h_ = terrain.sampleGrid(min, res_, nx_, ny_);
  max_h_ = *std::max_element(h_.begin(), h_.end());
  // The bilinear surface's gradient is bounded by the largest node differences per axis.
  double gx = 0.0, gy = 0.0;
  for (int j = 0; j < ny_; ++j) {
    for (int i = 0; i < nx_; ++i) {
      const std::size_t id = static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(i);
      if (i + 1 < nx_) gx = std::max(gx, std::abs(h_[id + 1] - h_[id]));
      if (j + 1 < ny_) gy = std::max(gy, std::abs(h_[id + static_cast<std::size_t>(nx_)] - h_[id]));
    }
  }
  lipschitz_ = std::hypot(gx, gy) * inv_res_ * 1.001 + 1e-9;
}

double HeightGrid::height(double x, double y) const {
  const double fx = std::clamp((x - min_.x()) * inv_res_, 0.0, static_cast<double>(nx_ - 1));
  const double fy = std::clamp((y - min_.y()) * inv_res_, 0.0, static_cast<double>(ny_ - 1));
  const int ix = std::min(static_cast<int>(fx), nx_ - 2);
  const int iy = std::min(static_cast<int>(fy), ny_ - 2);
  const double ax = fx - ix, ay = fy - iy;
  const std::size_t id = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix);
  const std::size_t nx = static_cast<std::size_t>(nx_);
  const double h00 = h_[id], h10 = h_[id + 1], h01 = h_[id + nx], h11 = h_[id + nx + 1];
  return (1.0 - ay) * ((1.0 - ax) * h00 + ax * h10) + ay * ((1.0 - ax) * h01 + ax * h11);
}

bool HeightGrid::raycast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double max_t, double& t_hit) const {
  // Clip to the grid rectangle: the world has no ground outside the stand.
  double t0 = 0.0, t1 = max_t;
  for (int i = 0; i < 2; ++i) {
    if (std::abs(d[i]) < 1e-15) {
      if (o[i] < min_[i] || o[i] > max_[i]) return false;
      continue;
    }
    double ta = (min_[i] - o[i]) / d[i];
    double tb = (max_[i] - o[i]) / d[i];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t1 <= t0) return false;
  const auto f = [&](double t) { return o.z() + t * d.z() - height(o.x() + t * d.x(), o.y() + t * d.y()); };
  const double dxy = std::hypot(d.x(), d.y());
  const double den = lipschitz_ * dxy - d.z();
  if (den <= 0.0) return false;  // the ray rises faster than the terrain can
  double t = t0;
  double ft = f(t);
  if (ft <= 0.0) return false;  // starts below the ground
  for (int it = 0; it < 4000 && t < t1; ++it) {
    if (d.z() >= 0.0 && o.z() + t * d.z() > max_h_) return false;
    // Sphere-tracing step (cannot overshoot) with a floor that grows with range.
    const double step = std::max(ft / den, 0.01 + 0.004 * t);
    const double tn = std::min(t + step, t1);
    const double fn = f(tn);
    if (fn <= 0.0) {
      // Illinois regula falsi on [t, tn].
      double lo = t, hi = tn, flo = ft, fhi = fn, c = tn;
      int side = 0;
      for (int k = 0; k < 40; ++k) {
        c = lo - flo * (hi - lo) / (fhi - flo);
        const double fc = f(c);
        if (fc > 0.0) {
          lo = c;
          flo = fc;
          if (side == -1) fhi *= 0.5;
          side = -1;
        } else {
          hi = c;
          fhi = fc;
          if (side == 1) flo *= 0.5;
          side = 1;
        }
        if (hi - lo < 1e-7 || std::abs(fc) < 1e-7) break;
      }
      t_hit = c;
      return true;
    }
    t = tn;
    ft = fn;
  }
  return false;
}

// ---------------------------------------------------------------------------------------
SceneIndex::SceneIndex(const std::vector<Primitive>& primitives, const Terrain& terrain, const Eigen::Vector2d& min,
                       const Eigen::Vector2d& max, double cell_size_m, const Eigen::Vector2d& terrain_min,
                       const Eigen::Vector2d& terrain_max, double terrain_resolution_m)
    : min_(min), cell_(cell_size_m), terrain_grid_(terrain, terrain_min, terrain_max, terrain_resolution_m) {
  nx_ = std::max(1, static_cast<int>(std::ceil((max.x() - min.x()) / cell_)));
  ny_ = std::max(1, static_cast<int>(std::ceil((max.y() - min.y()) / cell_)));
  prims_.reserve(primitives.size());
  z_lo_ = std::numeric_limits<double>::infinity();
  z_hi_ = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < primitives.size(); ++i) {
    prims_.push_back(CompiledPrimitive::compile(primitives[i], splitmix64(i + 0x5157ull)));
    z_lo_ = std::min(z_lo_, prims_.back().lo.z());
    z_hi_ = std::max(z_hi_, prims_.back().hi.z());
  }
  const std::size_t cells = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  std::vector<std::uint32_t> counts(cells + 1, 0);
  const auto cellRange = [&](const CompiledPrimitive& p, int& x0, int& x1, int& y0, int& y1) {
    x0 = std::clamp(static_cast<int>(std::floor((p.lo.x() - min_.x()) / cell_)), 0, nx_ - 1);
    x1 = std::clamp(static_cast<int>(std::floor((p.hi.x() - min_.x()) / cell_)), 0, nx_ - 1);
    y0 = std::clamp(static_cast<int>(std::floor((p.lo.y() - min_.y()) / cell_)), 0, ny_ - 1);
    y1 = std::clamp(static_cast<int>(std::floor((p.hi.y() - min_.y()) / cell_)), 0, ny_ - 1);
  };
  for (const CompiledPrimitive& p : prims_) {
    int x0, x1, y0, y1;
    cellRange(p, x0, x1, y0, y1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) ++counts[static_cast<std::size_t>(y) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(x) + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) counts[c + 1] += counts[c];
  cell_start_ = counts;
  cell_items_.resize(cell_start_.back());
  std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < prims_.size(); ++i) {
    int x0, x1, y0, y1;
    cellRange(prims_[i], x0, x1, y0, y1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        cell_items_[fill[static_cast<std::size_t>(y) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(x)]++] =
            static_cast<std::uint32_t>(i);
  }
  if (prims_.empty()) {
    z_lo_ = 0.0;
    z_hi_ = 0.0;
  }
}

bool SceneIndex::raycast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double max_t, std::uint64_t ray_seed,
                         const std::vector<CompiledPrimitive>& extra, RayHit& hit, const Terrain& terrain) const {
  constexpr double kMinT = 1e-9;
  double best = max_t;
  const CompiledPrimitive* best_p = nullptr;
  Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
  // Terrain first: it bounds the range, so the grid walk below stops at the ground.
  bool ground = false;
  {
    double tt = 0.0;
    if (terrain_grid_.raycast(o, d, best, tt) && tt < best) {
      best = tt;
      ground = true;
    }
  }
  double t = 0.0;
  Eigen::Vector3d n;
  const auto test = [&](const CompiledPrimitive& p) {
    const double u = p.density > 0.0 ? hashUniform(splitmix64(ray_seed ^ p.hash_id)) : 0.5;
    if (p.intersect(o, d, kMinT, best, u, t, n)) {
      best = t;
      best_p = &p;
      best_n = n;
      ground = false;  // something stands in front of the ground hit
    }
  };
  for (const CompiledPrimitive& p : extra) test(p);

  // 2D DDA over the grid cells the ray's ground projection crosses.
  if (!prims_.empty()) {
    const Eigen::Vector2d gmax = min_ + cell_ * Eigen::Vector2d(nx_, ny_);
    double t0 = 0.0, t1 = best;
    bool inside = true;
    for (int i = 0; i < 2 && inside; ++i) {
      if (std::abs(d[i]) < 1e-15) {
        if (o[i] < min_[i] || o[i] >= gmax[i]) inside = false;
        continue;
      }
      double ta = (min_[i] - o[i]) / d[i];
      double tb = (gmax[i] - o[i]) / d[i];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (inside && t1 > t0) {
      const Eigen::Vector3d p0 = o + t0 * d;
      int ix = std::clamp(static_cast<int>(std::floor((p0.x() - min_.x()) / cell_)), 0, nx_ - 1);
      int iy = std::clamp(static_cast<int>(std::floor((p0.y() - min_.y()) / cell_)), 0, ny_ - 1);
      const int sx = d.x() > 0.0 ? 1 : -1;
      const int sy = d.y() > 0.0 ? 1 : -1;
      const double inf = std::numeric_limits<double>::infinity();
      double tmx = inf, tmy = inf, tdx = inf, tdy = inf;
      if (std::abs(d.x()) > 1e-15) {
        const double bx = min_.x() + (ix + (sx > 0 ? 1 : 0)) * cell_;
        tmx = (bx - o.x()) / d.x();
        tdx = cell_ / std::abs(d.x());
      }
      if (std::abs(d.y()) > 1e-15) {
        const double by = min_.y() + (iy + (sy > 0 ? 1 : 0)) * cell_;
        tmy = (by - o.y()) / d.y();
        tdy = cell_ / std::abs(d.y());
      }
      double t_in = t0;
      for (int guard = 0; guard < (nx_ + ny_) * 2 + 4; ++guard) {
        const double t_out = std::min({tmx, tmy, t1, best});
        const double za = o.z() + t_in * d.z(), zb = o.z() + t_out * d.z();
        const double zmin = std::min(za, zb), zmax = std::max(za, zb);
        if ((zmin > z_hi_ && d.z() >= 0.0) || (zmax < z_lo_ && d.z() <= 0.0)) break;
        const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix);
        for (std::uint32_t k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
          const CompiledPrimitive& p = prims_[cell_items_[k]];
          if (p.hi.z() < zmin || p.lo.z() > zmax) continue;
          test(p);
        }
        if (best <= t_out || t_out >= t1) break;
        if (tmx < tmy) {
          ix += sx;
          t_in = tmx;
          tmx += tdx;
        } else {
          iy += sy;
          t_in = tmy;
          tmy += tdy;
        }
        if (ix < 0 || iy < 0 || ix >= nx_ || iy >= ny_) break;
      }
    }
  }

  if (!ground && best_p == nullptr) return false;
  hit.range_m = best;
  hit.point = o + best * d;
  if (ground) {
    const Eigen::Vector2d g = terrain.gradient(hit.point.x(), hit.point.y());
    hit.normal = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
    hit.surface_class = SurfaceClass::Ground;
    hit.object_id = -1;
    hit.reflectivity = 0.3f;  // litter/soil at 865 nm
  } else {
    hit.normal = best_n;
    hit.surface_class = best_p->surface_class;
    hit.object_id = best_p->object_id;
    hit.reflectivity = best_p->reflectivity;
  }
  if (hit.normal.dot(d) > 0.0) hit.normal = -hit.normal;
  return true;
}

}  // namespace sylva::sim
