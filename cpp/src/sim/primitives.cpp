// Ray/primitive intersection (cone segments with elliptic cross-section, ellipsoids,
// boxes) and the primitive factories. See scene_index.hpp for the compiled forms.
#include "sylva/sim/primitives.hpp"

#include <cmath>

#include "scene_index.hpp"
#include "sylva/core/error.hpp"

namespace sylva::sim {

std::string surfaceClassName(SurfaceClass c) {
  switch (c) {
    case SurfaceClass::Ground: return "ground";
    case SurfaceClass::Trunk: return "trunk";
    case SurfaceClass::Stump: return "stump";
    case SurfaceClass::Log: return "log";
    case SurfaceClass::Rock: return "rock";
    case SurfaceClass::Bush: return "bush";
    case SurfaceClass::Branch: return "branch";
    case SurfaceClass::Crown: return "crown";
    case SurfaceClass::Machine: return "machine";
    case SurfaceClass::None: return "none";
  }
  throw InvalidArgument("surfaceClassName: unknown SurfaceClass code " + std::to_string(static_cast<int>(c)));
}

Primitive Primitive::cone(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius_a_m, double radius_b_m,
                          SurfaceClass c, int object_id) {
  Primitive p;
  p.kind = PrimitiveKind::Cone;
  p.a = a;
  p.b = b;
  p.radius_a_m = radius_a_m;
  p.radius_b_m = radius_b_m;
  p.surface_class = c;
  p.object_id = object_id;
  return p;
}

Primitive Primitive::cylinder(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius_m, SurfaceClass c,
                              int object_id) {
  return cone(a, b, radius_m, radius_m, c, object_id);
}

Primitive Primitive::ellipsoid(const Eigen::Vector3d& center, const Eigen::Vector3d& semi_axes_m,
                               const Eigen::Quaterniond& rotation, SurfaceClass c, int object_id) {
  Primitive p;
  p.kind = PrimitiveKind::Ellipsoid;
  p.center = center;
  p.half_extents_m = semi_axes_m;
  p.rotation = rotation.normalized();
  p.surface_class = c;
  p.object_id = object_id;
  return p;
}

Primitive Primitive::sphere(const Eigen::Vector3d& center, double radius_m, SurfaceClass c, int object_id) {
  return ellipsoid(center, Eigen::Vector3d::Constant(radius_m), Eigen::Quaterniond::Identity(), c, object_id);
}

Primitive Primitive::box(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents_m,
                         const Eigen::Quaterniond& rotation, SurfaceClass c, int object_id) {
  Primitive p;
  p.kind = PrimitiveKind::Box;
  p.center = center;
  p.half_extents_m = half_extents_m;
  p.rotation = rotation.normalized();
  p.surface_class = c;
  p.object_id = object_id;
  return p;
}

void Primitive::validate(const std::string& name) const {
  require(reflectivity >= 0.0f && reflectivity <= 1.0f, name + ".reflectivity must be in [0, 1]");
  require(std::isfinite(foliage_density_per_m) && foliage_density_per_m >= 0.0,
          name + ".foliage_density_per_m must be finite and >= 0");
  if (kind == PrimitiveKind::Cone) {
    require(a.allFinite() && b.allFinite(), name + ": cone end points must be finite");
    require((b - a).norm() > 1e-9, name + ": cone axis has zero length (a == b)");
    require(std::isfinite(radius_a_m) && std::isfinite(radius_b_m) && radius_a_m >= 0.0 && radius_b_m >= 0.0 &&
                radius_a_m + radius_b_m > 0.0,
            name + ": cone radii must be finite, >= 0 and not both 0");
    require(std::abs(ellipticity) < 1.0, name + ".ellipticity must be in (-1, 1)");
    require(foliage_density_per_m == 0.0, name + ": foliage density is only supported on ellipsoids");
  } else {
    require(center.allFinite(), name + ".center must be finite");
    require(half_extents_m.allFinite() && (half_extents_m.array() > 0.0).all(),
            name + ".half_extents_m must be finite and > 0");
    if (kind == PrimitiveKind::Box) {
      require(foliage_density_per_m == 0.0, name + ": foliage density is only supported on ellipsoids");
    }
  }
}

void Primitive::bounds(Eigen::Vector3d& min, Eigen::Vector3d& max) const {
  const CompiledPrimitive c = CompiledPrimitive::compile(*this, 0);
  min = c.lo;
  max = c.hi;
}

bool intersectPrimitive(const Primitive& p, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double min_t,
                        double max_t, double foliage_u, double& t, Eigen::Vector3d& normal) {
  const CompiledPrimitive c = CompiledPrimitive::compile(p, 0);
  return c.intersect(origin, dir, min_t, max_t, foliage_u, t, normal);
}

// ---------------------------------------------------------------------------------------
CompiledPrimitive CompiledPrimitive::compile(const Primitive& p, std::uint64_t hash_id) {
  CompiledPrimitive c;
  c.kind = p.kind;
  c.surface_class = p.surface_class;
  c.object_id = p.object_id;
  c.reflectivity = p.reflectivity;
  c.density = p.foliage_density_per_m;
  c.hash_id = hash_id;
  if (p.kind == PrimitiveKind::Cone) {
    const Eigen::Vector3d axis = p.b - p.a;
    c.length = axis.norm();
    const Eigen::Vector3d w = axis / c.length;
    Eigen::Vector3d u = p.major_axis - p.major_axis.dot(w) * w;
    if (u.norm() < 1e-9) u = w.unitOrthogonal();
    u.normalize();
    const Eigen::Vector3d v = w.cross(u);
    // Rows: scaled u, scaled v, w. Scaling turns the elliptic section into a circle.
    c.m.row(0) = u.transpose() / (1.0 + p.ellipticity);
    c.m.row(1) = v.transpose() / (1.0 - p.ellipticity);
    c.m.row(2) = w.transpose();
    c.origin = p.a;
    c.r0 = p.radius_a_m;
    c.k = (p.radius_b_m - p.radius_a_m) / c.length;
    c.cap_a = p.cap_a;
    c.cap_b = p.cap_b;
    // Bounds: the ends' discs (major semi-axis as a safe radius).
    const double ra = p.radius_a_m * (1.0 + std::abs(p.ellipticity));
    const double rb = p.radius_b_m * (1.0 + std::abs(p.ellipticity));
    for (int i = 0; i < 3; ++i) {
      const double s = std::sqrt(std::max(0.0, 1.0 - w[i] * w[i]));
      c.lo[i] = std::min(p.a[i] - ra * s, p.b[i] - rb * s);
      c.hi[i] = std::max(p.a[i] + ra * s, p.b[i] + rb * s);
    }
  } else {
    const Eigen::Matrix3d r = p.rotation.normalized().toRotationMatrix();
    c.rot = r;
    c.origin = p.center;
    c.half = p.half_extents_m;
    // Local coordinates scaled by the semi-axes: the ellipsoid becomes the unit sphere.
    c.m = c.half.cwiseInverse().asDiagonal() * r.transpose();
    for (int i = 0; i < 3; ++i) {
      // Half width of the rotated shape along world axis i.
      double e = 0.0;
      for (int j = 0; j < 3; ++j) {
        e += (p.kind == PrimitiveKind::Box) ? std::abs(r(i, j)) * c.half[j] : (r(i, j) * c.half[j]) * (r(i, j) * c.half[j]);
      }
      if (p.kind == PrimitiveKind::Ellipsoid) e = std::sqrt(e);
      c.lo[i] = p.center[i] - e;
      c.hi[i] = p.center[i] + e;
    }
  }
  return c;
}

namespace {

// Real roots t0 <= t1 of a t^2 + 2 b t + c = 0 (one root repeated when a == 0).
bool quadraticRoots(double a, double b, double c, double& t0, double& t1) {
  if (std::abs(a) < 1e-14) {
    if (std::abs(b) < 1e-14) return false;
    t0 = t1 = -c / (2.0 * b);
    return true;
  }
  const double disc = b * b - a * c;
  if (disc < 0.0) return false;
  const double sq = std::sqrt(disc);
  // Numerically stable form.
  const double q = -(b + std::copysign(sq, b));
  double x0 = q / a;
  double x1 = (q != 0.0) ? c / q : x0;
  if (x0 > x1) std::swap(x0, x1);
  t0 = x0;
  t1 = x1;
  return true;
}

}  // namespace

bool CompiledPrimitive::intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double min_t, double max_t,
                                  double foliage_u, double& t_out, Eigen::Vector3d& n_out) const {
  const Eigen::Vector3d q0 = m * (o - origin);
  const Eigen::Vector3d qd = m * d;
  if (kind == PrimitiveKind::Cone) {
    // In scaled local coordinates: U^2 + V^2 = (r0 + k W)^2, 0 <= W <= L.
    const double r_o = r0 + k * q0.z();
    const double rd = k * qd.z();
    // Inside a solid: no hit (the sensor is never inside an obstacle by construction).
    if (q0.z() >= 0.0 && q0.z() <= length && r_o >= 0.0 && q0.x() * q0.x() + q0.y() * q0.y() < r_o * r_o) {
      return false;
    }
    double best = max_t;
    bool found = false;
    int which = -1;
    double t0 = 0.0, t1 = 0.0;
    const double qa = qd.x() * qd.x() + qd.y() * qd.y() - rd * rd;
    const double qb = q0.x() * qd.x() + q0.y() * qd.y() - r_o * rd;
    const double qc = q0.x() * q0.x() + q0.y() * q0.y() - r_o * r_o;
    if (quadraticRoots(qa, qb, qc, t0, t1)) {
      for (const double t : {t0, t1}) {
        if (t <= min_t || t >= best) continue;
        const double w = q0.z() + t * qd.z();
        if (w < 0.0 || w > length) continue;
        if (r_o + t * rd < 0.0) continue;  // other nappe of the cone
        best = t;
        found = true;
        which = 0;
        break;
      }
    }
    if (std::abs(qd.z()) > 1e-14) {
      for (int cap = 0; cap < 2; ++cap) {
        if ((cap == 0 && !cap_a) || (cap == 1 && !cap_b)) continue;
        const double wc = cap == 0 ? 0.0 : length;
        const double t = (wc - q0.z()) / qd.z();
        if (t <= min_t || t >= best) continue;
        const double x = q0.x() + t * qd.x();
        const double y = q0.y() + t * qd.y();
        const double rc = r0 + k * wc;
        if (x * x + y * y <= rc * rc) {
          best = t;
          found = true;
          which = 1 + cap;
        }
      }
    }
    if (!found) return false;
    t_out = best;
    const Eigen::Vector3d w_axis = m.row(2).transpose();
    if (which == 0) {
      const Eigen::Vector3d q = q0 + best * qd;
      // Gradient of U^2 + V^2 - r(W)^2 in world coordinates: m^T * (2U, 2V, -2 r k).
      const Eigen::Vector3d g(q.x(), q.y(), -(r0 + k * q.z()) * k);
      n_out = (m.transpose() * g).normalized();
    } else {
      n_out = which == 1 ? -w_axis : w_axis;
    }
    return true;
  }
  if (kind == PrimitiveKind::Ellipsoid) {
    double t0 = 0.0, t1 = 0.0;
    const double qa = qd.squaredNorm();
    const double qb = q0.dot(qd);
    const double qc = q0.squaredNorm() - 1.0;
    if (!quadraticRoots(qa, qb, qc, t0, t1)) return false;
    if (density > 0.0) {
      // Foliage: the ray is stopped at an exponentially distributed depth into the volume.
      const double enter = std::max(t0, min_t);
      const double leave = std::min(t1, max_t);
      if (leave <= enter) return false;
      const double depth = -std::log(std::max(foliage_u, 1e-300)) / density;
      const double t = enter + depth;
      if (t >= leave) return false;
      t_out = t;
      n_out = -d;  // leaves are randomly oriented; treat the return as facing the sensor
      return true;
    }
    if (qc < 0.0) return false;  // origin inside a solid
    double t = t0;
    if (t <= min_t) return false;  // (t1 > t0 > min_t needed since origin is outside)
    if (t >= max_t) return false;
    t_out = t;
    const Eigen::Vector3d q = q0 + t * qd;
    n_out = (m.transpose() * q).normalized();
    return true;
  }
  // Box: slab test in the unit-scaled local frame (box = [-1, 1]^3).
  double tn = -std::numeric_limits<double>::infinity();
  double tf = std::numeric_limits<double>::infinity();
  int axis = -1;
  double sign = 1.0;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(qd[i]) < 1e-15) {
      if (q0[i] < -1.0 || q0[i] > 1.0) return false;
      continue;
    }
    double ta = (-1.0 - q0[i]) / qd[i];
    double tb = (1.0 - q0[i]) / qd[i];
    double s = -1.0;
    if (ta > tb) {
      std::swap(ta, tb);
      s = 1.0;
    }
    if (ta > tn) {
      tn = ta;
      axis = i;
      sign = s;
    }
    tf = std::min(tf, tb);
    if (tn > tf) return false;
  }
  if (axis < 0 || tn <= min_t || tn >= max_t) return false;  // behind, inside, or too far
  t_out = tn;
  n_out = sign * rot.col(axis);
  return true;
}

}  // namespace sylva::sim
