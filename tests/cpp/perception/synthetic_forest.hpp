#pragma once
// Synthetic stems for perception tests: noisy cylinder surfaces seen over a partial arc,
// a sloped ground, bushes, branches and crowns (random points in ellipsoids).
#include <Eigen/Core>
#include <cmath>
#include <random>
#include <vector>

#include "sylva/core/point_cloud.hpp"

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

}  // namespace sylva::perception::test
