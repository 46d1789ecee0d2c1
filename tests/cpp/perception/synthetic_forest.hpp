#pragma once
// Synthetic stems for perception tests: noisy cylinder surfaces seen over a partial arc,
// a sloped ground, bushes, branches and crowns (random points in ellipsoids).
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "sylva/core/point_cloud.hpp"
#include "sylva/perception/tree_detector.hpp"

namespace sylva::perception::test {

struct SynStem {
  Eigen::Vector2d xy;
  double radius;
  double height = 8.0;
  double arc_deg = 360.0;       ///< visible arc, centred on the direction `view_rad`
  double view_rad = 0.0;
};

struct SynScene {
  std::vector<SynStem> stems;
  double slope = 0.0;           ///< ground z = slope * x
  double noise_m = 0.005;
  double spacing_m = 0.02;      ///< surface sampling step
  int bushes = 0;
  bool branches = false;
  bool crowns = false;
  Eigen::Vector2d extent{6.0, 6.0};
  unsigned seed = 1;
};

inline double groundZ(const SynScene& s, double x) { return s.slope * x; }

inline PointCloud makeScene(const SynScene& s) {
  std::mt19937 rng(s.seed);
  std::normal_distribution<double> n(0.0, s.noise_m);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> pts;
  for (double x = 0; x <= s.extent.x(); x += 0.05)
    for (double y = 0; y <= s.extent.y(); y += 0.05) pts.emplace_back(x, y, groundZ(s, x) + n(rng));
  const double pi = 3.14159265358979323846;
  for (const auto& st : s.stems) {
    const double z0 = groundZ(s, st.xy.x());
    const double dphi = s.spacing_m / st.radius;
    const double half = st.arc_deg * pi / 360.0;
    for (double z = 0.0; z <= st.height; z += s.spacing_m)
      for (double phi = -half; phi <= half; phi += dphi) {
        double a = st.view_rad + phi;
        double r = st.radius + n(rng);
        pts.emplace_back(st.xy.x() + r * std::cos(a), st.xy.y() + r * std::sin(a), z0 + z);
      }
    if (s.branches) {
      // Two horizontal branches per stem, 1.6 m and 2.4 m up, 1.2 m long.
      for (double hb : {1.6, 2.4}) {
        double dir = u(rng) * 2 * pi;
        for (double t = st.radius; t < st.radius + 1.2; t += 0.02)
          for (double k = 0; k < 6; ++k) {
            double a = k / 6.0 * 2 * pi;
            pts.emplace_back(st.xy.x() + t * std::cos(dir) + 0.03 * std::cos(a) * -std::sin(dir),
                             st.xy.y() + t * std::sin(dir) + 0.03 * std::cos(a) * std::cos(dir),
                             z0 + hb + 0.03 * std::sin(a));
          }
      }
    }
    if (s.crowns) {
      for (int k = 0; k < 6000; ++k) {
        Eigen::Vector3d d(u(rng) * 2 - 1, u(rng) * 2 - 1, u(rng) * 2 - 1);
        if (d.norm() > 1) continue;
        pts.emplace_back(st.xy.x() + 2.5 * d.x(), st.xy.y() + 2.5 * d.y(), z0 + st.height * 0.75 + 2.0 * d.z());
      }
    }
  }
  for (int b = 0; b < s.bushes; ++b) {
    Eigen::Vector2d c(u(rng) * s.extent.x(), u(rng) * s.extent.y());
    for (int k = 0; k < 4000; ++k) {
      Eigen::Vector3d d(u(rng) * 2 - 1, u(rng) * 2 - 1, u(rng) * 2 - 1);
      if (d.norm() > 1) continue;
      pts.emplace_back(c.x() + 0.7 * d.x(), c.y() + 0.7 * d.y(), groundZ(s, c.x()) + 0.7 + 0.7 * d.z());
    }
  }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return PointCloud(std::move(m));
}

/// A stand sampled uniformly on its surfaces (no ray casting, no occlusion): every m^2 of
/// ground, bark and crown gets on average `points_per_m2` points, the way a mesh-sampling
/// forest generator writes clouds. Trunks taper and lean; crowns are cone volumes starting
/// at `crown_base_m`.
struct UniformStand {
  struct Stem {
    Eigen::Vector2d base;  ///< x-y at the ground
    double dbh_m;
    double lean_deg;
    double lean_azimuth_rad;
    Eigen::Vector2d breastHeight() const {
      const double t = std::tan(lean_deg * 3.14159265358979323846 / 180.0);
      return base + 1.3 * t * Eigen::Vector2d(std::cos(lean_azimuth_rad), std::sin(lean_azimuth_rad));
    }
  };
  std::vector<Stem> stems;
  PointCloud cloud;
};

struct UniformStandOptions {
  double size_m = 24.0;
  double points_per_m2 = 40.0;
  double slope = 0.1;          ///< ground z = slope x + 0.2 sin(x / 4) cos(y / 5)
  bool flat_ground = false;    ///< ground z = 0 (a cloud whose z is height above ground)
  double crown_base_m = 5.0;
  unsigned seed = 1;
};

/// Samples the given stems (and ground and crowns) uniformly.
inline UniformStand sampleUniformStand(std::vector<UniformStand::Stem> stems, const UniformStandOptions& o) {
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.005);
  const double pi = 3.14159265358979323846;
  const double size_m = o.size_m, points_per_m2 = o.points_per_m2, crown_base_m = o.crown_base_m;
  auto poisson = [&](double mean) { return static_cast<int>(std::poisson_distribution<int>(mean)(rng)); };
  auto ground = [&](double x, double y) {
    return o.flat_ground ? 0.0 : o.slope * x + 0.2 * std::sin(x / 4.0) * std::cos(y / 5.0);
  };
  UniformStand st;
  st.stems = std::move(stems);
  std::vector<Eigen::Vector3d> pts;
  for (int k = poisson(points_per_m2 * size_m * size_m); k > 0; --k) {
    const double x = u(rng) * size_m, y = u(rng) * size_m;
    pts.emplace_back(x, y, ground(x, y) + noise(rng));
  }
  for (const auto& s : st.stems) {
    const double height = 14.0, r0 = 0.5 * s.dbh_m, taper = 0.006;  // radius loss per m
    const double t = std::tan(s.lean_deg * pi / 180.0);
    const Eigen::Vector2d lean = t * Eigen::Vector2d(std::cos(s.lean_azimuth_rad), std::sin(s.lean_azimuth_rad));
    const double z0 = ground(s.base.x(), s.base.y());
    for (int k = poisson(points_per_m2 * 2 * pi * r0 * height); k > 0; --k) {
      const double h = u(rng) * height, a = 2 * pi * u(rng);
      // The section perpendicular to the axis is the circle; horizontally it is r / cos.
      const double r = r0 + taper * (1.3 - h) + noise(rng);
      const Eigen::Vector2d c = s.base + lean * h;
      const Eigen::Vector2d d(std::cos(a), std::sin(a));
      const Eigen::Vector2d along = t > 0 ? Eigen::Vector2d(lean / t) : Eigen::Vector2d::UnitX();
      const Eigen::Vector2d q = c + r * (d + (std::sqrt(1.0 + t * t) - 1.0) * d.dot(along) * along);
      pts.emplace_back(q.x(), q.y(), z0 + h);
    }
    // Crown: a cone volume from crown_base_m to the top, 2.5 m radius at its base.
    const double crown_area = pi * 2.5 * std::hypot(2.5, height - crown_base_m);
    for (int k = poisson(points_per_m2 * crown_area); k > 0; --k) {
      const double f = std::sqrt(u(rng)), a = 2 * pi * u(rng);
      const double h = height - f * (height - crown_base_m), r = 2.5 * f * std::sqrt(u(rng));
      const Eigen::Vector2d c = s.base + lean * h;
      pts.emplace_back(c.x() + r * std::cos(a), c.y() + r * std::sin(a), z0 + h);
    }
  }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  st.cloud = PointCloud(std::move(m));
  return st;
}

/// `n_stems` stems at least 2 m apart, DBH 0.15-0.5 m, lean up to `max_lean_deg`.
inline UniformStand makeUniformStand(int n_stems, const UniformStandOptions& o, double max_lean_deg = 8.0) {
  std::mt19937 rng(o.seed + 1000u);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double pi = 3.14159265358979323846;
  std::vector<UniformStand::Stem> stems;
  while (static_cast<int>(stems.size()) < n_stems) {
    const Eigen::Vector2d p(1.0 + u(rng) * (o.size_m - 2.0), 1.0 + u(rng) * (o.size_m - 2.0));
    bool free = true;
    for (const auto& q : stems) free = free && (q.base - p).norm() > 2.0;
    if (free) stems.push_back({p, 0.15 + 0.35 * u(rng), max_lean_deg * u(rng), 2 * pi * u(rng)});
  }
  return sampleUniformStand(std::move(stems), o);
}

/// Detections scored against true stems at breast height: greedy nearest pairs within
/// `radius_m`, one detection per stem.
struct StandScore {
  int tp = 0, fp = 0, fn = 0;
  double dbh_rmse_m = 0.0;
  double recall() const { return tp + fn > 0 ? static_cast<double>(tp) / (tp + fn) : 0.0; }
  double precision() const { return tp + fp > 0 ? static_cast<double>(tp) / (tp + fp) : 0.0; }
};

template <class Detection>
StandScore scoreStand(const std::vector<Detection>& det, const std::vector<Eigen::Vector2d>& true_xy,
                      const std::vector<double>& true_dbh, double radius_m = 0.5) {
  struct Pair { double d; std::size_t i, j; };
  std::vector<Pair> pairs;
  for (std::size_t i = 0; i < det.size(); ++i)
    for (std::size_t j = 0; j < true_xy.size(); ++j) {
      const double d = (det[i].breast_height_xy - true_xy[j]).norm();
      if (d <= radius_m) pairs.push_back({d, i, j});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.d < b.d; });
  std::vector<bool> used_d(det.size(), false), used_t(true_xy.size(), false);
  StandScore s;
  double ss = 0.0;
  int n = 0;
  for (const auto& p : pairs) {
    if (used_d[p.i] || used_t[p.j]) continue;
    used_d[p.i] = used_t[p.j] = true;
    ++s.tp;
    if (std::isfinite(det[p.i].dbh_m)) {
      ss += std::pow(det[p.i].dbh_m - true_dbh[p.j], 2);
      ++n;
    }
  }
  s.fp = static_cast<int>(det.size()) - s.tp;
  s.fn = static_cast<int>(true_xy.size()) - s.tp;
  s.dbh_rmse_m = n > 0 ? std::sqrt(ss / n) : std::numeric_limits<double>::infinity();
  return s;
}

inline StandScore scoreStand(const std::vector<TreeDetection>& det, const UniformStand& st) {
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> dbh;
  for (const auto& s : st.stems) {
    xy.push_back(s.breastHeight());
    dbh.push_back(s.dbh_m);
  }
  return scoreStand(det, xy, dbh);
}

}  // namespace sylva::perception::test
