#pragma once
// The local map of the scanning manoeuvre (paper Sec. 6): the cabin turns +-30 deg in yaw
// with the chassis still while the cabin LiDARs stream; LocalMapAssembler stitches the
// scans from the chassis roll/pitch and the cabin yaw (joint readings, not registration),
// optionally refining with ICP when joint readings are missing. SelfFilter removes the
// points that hit the machine itself, from shapes the caller computes from the machine
// geometry and joint state (the machine model lives in sylva::machine, above nothing here).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/point_cloud.hpp"

namespace sylva::perception {

/// One scan of the sweep, in the sensor frame, with the joint state at its time.
struct SweepScan {
  PointCloud points;               ///< sensor frame
  std::string sensor;              ///< name of the sensor (a key of the extrinsics)
  double chassis_roll_rad = 0.0;   ///< IMU roll of the base
  double chassis_pitch_rad = 0.0;  ///< IMU pitch of the base
  /// Cabin (turret) yaw from its joint encoder; empty when the reading is missing (the scan
  /// is then placed by ICP against the map so far, started from the last known yaw).
  std::optional<double> cabin_yaw_rad;
  /// The cabin keeps turning during the 0.1 s revolution (the sweep is continuous): with a
  /// rate and per-point timestamps, point i is placed at yaw cabin_yaw_rad + rate * (t_i -
  /// cabin_yaw_stamp_s) (at 0.15 rad/s and 5 m range the smear would otherwise be 7 cm).
  double cabin_yaw_rate_radps = 0.0;
  /// Time of the cabin_yaw_rad reading on the clock of the point timestamps; NaN: the
  /// first point's timestamp.
  double cabin_yaw_stamp_s = std::numeric_limits<double>::quiet_NaN();
};

/// How sweep scans are stitched into a local map (frames: base, cabin, sensor, local).
struct LocalMapAssemblerConfig {
  /// base -> cabin joint origin (the turret axis is the cabin z axis), metres, [x, y, z].
  std::vector<double> cabin_joint_xyz_m{0.0, 0.0, 1.2};  // M545: turret about 1.2 m above the base frame
  /// Box crop in the cabin frame to the arm's reach (paper Sec. 6), [x_min, y_min, z_min, x_max, y_max, z_max];
  /// empty: no crop. The M545 boom reaches about 8 m.
  std::vector<double> cabin_crop_box_m{-1.0, -8.0, -3.0, 8.0, 8.0, 8.0};
  /// Density cap of the assembled map (one point per voxel), 0 = off.
  double voxel_size_m = 0.02;
  /// Sensor points closer than this are dropped (the sensor's own housing, rain drops).
  double min_range_m = 0.5;
  /// ICP for scans without a cabin yaw reading.
  double icp_max_correspondence_m = 0.5;
  int icp_max_iterations = 40;  ///< ICP iterations per scan

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("cabin_joint_xyz_m", cabin_joint_xyz_m);
    v.field("cabin_crop_box_m", cabin_crop_box_m);
    v.field("voxel_size_m", voxel_size_m);
    v.field("min_range_m", min_range_m);
    v.field("icp_max_correspondence_m", icp_max_correspondence_m);
    v.field("icp_max_iterations", icp_max_iterations);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// What an assembly did.
struct LocalMapReport {
  std::size_t scans = 0;            ///< scans assembled
  std::size_t scans_by_icp = 0;     ///< scans placed by ICP (no yaw reading)
  std::size_t points_in = 0;        ///< sensor points given
  std::size_t points_out = 0;       ///< points of the local map (after range drop, crop and density cap)
  std::vector<double> icp_fitness;  ///< per ICP scan, mean squared distance m^2
};

/// Stitches sweep scans into a gravity-aligned local map: frame `local` has its origin at the
/// base frame origin, z against gravity and x along the base heading.
///   local_T_sensor = R(roll, pitch) * T(cabin_joint) * Rz(cabin_yaw) * cabin_T_sensor
class LocalMapAssembler {
 public:
  /// Validates `config` (InvalidArgument).
  explicit LocalMapAssembler(const LocalMapAssemblerConfig& config = {});
  /// The configuration in use.
  const LocalMapAssemblerConfig& config() const { return config_; }

  /// Extrinsic calibration cabin_T_sensor of a sensor.
  void setSensorExtrinsic(const std::string& sensor, const Eigen::Isometry3d& cabin_T_sensor);
  /// local_T_sensor for a scan given its yaw (InvalidArgument for an unknown sensor).
  Eigen::Isometry3d sensorPose(const std::string& sensor, double roll_rad, double pitch_rad, double yaw_rad) const;
  /// base-frame points -> local (gravity-aligned): applies roll and pitch only.
  Eigen::Isometry3d localFromBase(double roll_rad, double pitch_rad) const;

  /// Assembles the scans; the first scan must have a cabin yaw. InvalidArgument for an
  /// unknown sensor or a first scan without yaw.
  PointCloud assemble(const std::vector<SweepScan>& scans, LocalMapReport* report = nullptr) const;

 private:
  LocalMapAssemblerConfig config_;
  std::vector<std::pair<std::string, Eigen::Isometry3d>> extrinsics_;
};

/// A shape of the machine body in the base frame, computed by the caller from the machine
/// geometry and joint state (boom, stick, tool, legs, wheels, cabin).
struct BodyShape {
  /// The shape's geometry.
  enum class Kind { Box = 0, Cylinder = 1 };
  Kind kind = Kind::Box;  ///< box or cylinder
  std::string name;       ///< the body part ("boom", "cabin", ...), for the per-shape counts
  /// Box: base_T_box (centre and orientation) and half extents.
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Constant(0.5);  ///< box half extents along its axes (m)
  /// Cylinder: axis from a to b (base frame) and radius.
  Eigen::Vector3d a = Eigen::Vector3d::Zero();   ///< cylinder axis start (base frame, m)
  Eigen::Vector3d b = Eigen::Vector3d::UnitZ();  ///< cylinder axis end (base frame, m)
  double radius_m = 0.1;                         ///< cylinder radius (m)

  /// A box with base_T_box `pose` and half extents (m).
  static BodyShape box(const std::string& name, const Eigen::Isometry3d& pose, const Eigen::Vector3d& half_extents_m);
  /// A cylinder from a to b (base frame, m) of radius radius_m.
  static BodyShape cylinder(const std::string& name, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            double radius_m);
  /// True when p (base frame) is inside the shape grown by padding_m.
  bool contains(const Eigen::Vector3d& p, double padding_m) const;
};

/// The machine self-filter's margin.
struct SelfFilterConfig {
  /// Shapes are grown by this margin: link geometry and joint readings are not exact and
  /// LiDAR returns at edges smear (robot_self_filter uses a padding too).
  double padding_m = 0.10;
  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) { v.field("padding_m", padding_m); }
  /// Throws InvalidArgument for a negative padding.
  void validate() const { require(padding_m >= 0, "SelfFilterConfig.padding_m must be >= 0"); }
};

/// The points left after the self-filter and what was removed.
struct SelfFilterResult {
  PointCloud cloud;                 ///< points outside every shape
  std::size_t removed = 0;          ///< points inside a shape
  std::vector<std::size_t> removed_per_shape;  ///< first shape that contained the point
};

/// Removes the returns of the machine's own body (its shapes in the base frame).
class SelfFilter {
 public:
  /// Validates `config` (InvalidArgument).
  explicit SelfFilter(const SelfFilterConfig& config = {});
  /// The configuration in use.
  const SelfFilterConfig& config() const { return config_; }
  /// The body's shapes for the current joint state (base frame).
  void setShapes(std::vector<BodyShape> shapes);
  /// The shapes in use.
  const std::vector<BodyShape>& shapes() const { return shapes_; }
  /// Mask: true for points that are NOT on the machine. `base_T_cloud` maps the cloud's
  /// coordinates into the base frame.
  std::vector<bool> keepMask(const PointCloud& cloud,
                             const Eigen::Isometry3d& base_T_cloud = Eigen::Isometry3d::Identity()) const;
  /// The cloud without the points inside a shape (same coordinates as `cloud`).
  SelfFilterResult filter(const PointCloud& cloud,
                          const Eigen::Isometry3d& base_T_cloud = Eigen::Isometry3d::Identity()) const;

 private:
  SelfFilterConfig config_;
  std::vector<BodyShape> shapes_;
};

}  // namespace sylva::perception
