#pragma once
// Geometric primitives of the simulated world and ray/primitive intersection.
//
// Three kinds cover a forest and a machine body:
//  - Cone: a tapered, optionally elliptic, cylinder segment from centre `a` (radius
//    `radius_a_m`) to centre `b` (radius `radius_b_m`); with equal radii it is a cylinder.
//    Stems (as a chain of cones, so they lean, taper and sweep), branches, logs, stumps,
//    and the machine's arm links / legs.
//  - Ellipsoid: centre, semi-axes and rotation. Solid (rocks) or a foliage volume (crowns,
//    bushes): a ray crossing foliage is stopped with probability 1 - exp(-density * length),
//    the stopping point sampled from a seeded hash of (ray, primitive) so results do not
//    depend on traversal order or thread count.
//  - Box: centre, half extents and rotation (machine body boxes, or anything rectangular).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>

namespace sylva::sim {

/// Ground-truth class of a surface. Codes are stable (written to JSON and GridMap layers).
enum class SurfaceClass : std::uint8_t {
  Ground = 0,    ///< terrain
  Trunk = 1,     ///< tree stem
  Stump = 2,
  Log = 3,       ///< fallen log / deadwood on the ground
  Rock = 4,
  Bush = 5,      ///< understory foliage (stands on the ground: its GridMap cells are ground)
  Branch = 6,    ///< low branch on a stem
  Crown = 7,     ///< tree crown foliage
  Machine = 8,   ///< an extra obstacle passed per scan (e.g. the machine's own body)
  None = 255,    ///< no return
};
/// "ground", "trunk", ... (the names used in JSON); InvalidArgument for an unknown code.
std::string surfaceClassName(SurfaceClass c);

/// The shape of a primitive.
enum class PrimitiveKind : std::uint8_t {
  Cone = 0,       ///< a (possibly elliptic) truncated cone, capped or open
  Ellipsoid = 1,  ///< a solid ellipsoid or a foliage volume
  Box = 2,        ///< a rotated box
};

/// One primitive. Build with the factory functions; fields are public for inspection.
struct Primitive {
  PrimitiveKind kind = PrimitiveKind::Cone;  ///< the shape
  SurfaceClass surface_class = SurfaceClass::Machine;  ///< what a return from it is (ground truth)
  /// Id of the object the primitive belongs to (tree id, log index, ...), -1 if none.
  int object_id = -1;
  /// Fraction of the emitted power returned at normal incidence, in [0, 1].
  float reflectivity = 0.5f;
  /// 0 = solid; > 0 = foliage volume with this extinction coefficient (1/m). Ellipsoids only.
  double foliage_density_per_m = 0.0;

  // Cone: axis from a to b, radius at a and at b. Cross-section semi-axes are
  // r*(1+ellipticity) along `major_axis` (projected perpendicular to the axis) and
  // r*(1-ellipticity) across it, so the mean diameter stays 2r.
  Eigen::Vector3d a = Eigen::Vector3d::Zero();  ///< cone axis start (m, world frame)
  Eigen::Vector3d b = Eigen::Vector3d::UnitZ();  ///< cone axis end (m, world frame)
  double radius_a_m = 0.1;  ///< cone radius at a
  double radius_b_m = 0.1;  ///< cone radius at b
  double ellipticity = 0.0;  ///< cone cross-section ellipticity (see above)
  Eigen::Vector3d major_axis = Eigen::Vector3d::UnitX();  ///< direction of the cone's major semi-axis
  bool cap_a = true;  ///< closed by a disc at a
  bool cap_b = true;  ///< closed by a disc at b

  // Ellipsoid and Box: centre, semi-axes / half extents and rotation (local -> world).
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< ellipsoid / box centre (m, world frame)
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Constant(0.5);  ///< ellipsoid semi-axes / box half extents
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  ///< ellipsoid / box local axes in the world frame

  /// A truncated cone from `a` to `b` (m) with radii `radius_a_m`, `radius_b_m`, both ends capped.
  static Primitive cone(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius_a_m, double radius_b_m,
                        SurfaceClass c = SurfaceClass::Machine, int object_id = -1);
  /// A capped cylinder from `a` to `b` (m) of radius `radius_m`.
  static Primitive cylinder(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius_m,
                            SurfaceClass c = SurfaceClass::Machine, int object_id = -1);
  /// A solid ellipsoid at `center` (m) with `semi_axes_m` along its local axes, turned by `rotation`.
  static Primitive ellipsoid(const Eigen::Vector3d& center, const Eigen::Vector3d& semi_axes_m,
                             const Eigen::Quaterniond& rotation, SurfaceClass c = SurfaceClass::Machine,
                             int object_id = -1);
  /// A solid sphere at `center` (m) of radius `radius_m`.
  static Primitive sphere(const Eigen::Vector3d& center, double radius_m, SurfaceClass c = SurfaceClass::Machine,
                          int object_id = -1);
  /// A box at `center` (m) with `half_extents_m` along its local axes, turned by `rotation`.
  static Primitive box(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents_m,
                       const Eigen::Quaterniond& rotation, SurfaceClass c = SurfaceClass::Machine,
                       int object_id = -1);

  /// Throws InvalidArgument (naming `name`) for non-finite values, negative radii, a
  /// degenerate cone axis, |ellipticity| >= 1, or a density on a non-ellipsoid.
  void validate(const std::string& name = "primitive") const;
  /// Axis-aligned bounding box.
  void bounds(Eigen::Vector3d& min, Eigen::Vector3d& max) const;
};

/// The closest return of a ray.
struct RayHit {
  double range_m = 0.0;                          ///< distance along the unit direction
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< the return point (m, world frame)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit, facing the ray origin
  SurfaceClass surface_class = SurfaceClass::None;  ///< what was hit
  int object_id = -1;  ///< id of the object hit (-1 for the terrain)
  float reflectivity = 0.0f;  ///< reflectivity of the surface hit, in [0, 1]
};

/// Intersects a ray with one primitive: true if it is hit within (min_t, max_t); on a hit
/// `t` and `normal` are set (normal not yet flipped towards the origin). `foliage_u` is a
/// uniform number in (0, 1) used only for foliage volumes (the stopping depth is
/// -log(u)/density into the volume). A ray starting inside a solid primitive reports no hit.
bool intersectPrimitive(const Primitive& p, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double min_t,
                        double max_t, double foliage_u, double& t, Eigen::Vector3d& normal);

}  // namespace sylva::sim
