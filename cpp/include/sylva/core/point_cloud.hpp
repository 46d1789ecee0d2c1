#pragma once
// The point cloud of sylva: contiguous N x 3 coordinates (row-major doubles, so numpy
// sees an (N, 3) float64 array without a copy) plus optional per-point attributes.
// Coordinates may be re-centred: the true coordinate of point i is origin + xyz.row(i).
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace sylva {

/// N x 3 coordinates, one point a row (x, y, z in metres), row-major.
using PointMatrix = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Points with optional per-point attributes. The frame is the producer's: the sensor
/// frame for a LidarScan, the map (or the file's projected) frame for a map cloud; the
/// stored coordinates are relative to origin().
class PointCloud {
 public:
  /// An empty cloud.
  PointCloud() = default;
  /// A cloud of the given coordinates (m), origin zero, no attributes.
  explicit PointCloud(PointMatrix xyz) : xyz_(std::move(xyz)) {}

  /// Number of points.
  std::size_t size() const { return static_cast<std::size_t>(xyz_.rows()); }
  /// Whether the cloud has no point.
  bool empty() const { return xyz_.rows() == 0; }

  /// Stored coordinates (m, relative to origin()).
  const PointMatrix& xyz() const { return xyz_; }
  /// Stored coordinates (m, relative to origin()), writable; keep the attributes' lengths in step.
  PointMatrix& xyz() { return xyz_; }
  /// Stored coordinates of point `i` (m, relative to origin()); no bounds check.
  Eigen::Vector3d point(std::size_t i) const { return xyz_.row(static_cast<Eigen::Index>(i)).transpose(); }

  /// Offset added to every stored coordinate to get the coordinate in the source frame
  /// (e.g. projected UTM metres of a LAS file); zero when coordinates are absolute.
  const Eigen::Vector3d& origin() const { return origin_; }
  /// Sets the offset (m) without moving the stored coordinates.
  void setOrigin(const Eigen::Vector3d& origin) { origin_ = origin; }

  // Optional attributes: each is either empty or holds exactly size() values.
  std::vector<float> intensity;              ///< return strength, sensor units
  std::vector<std::uint8_t> classification;  ///< ASPRS LAS class (2 = ground)
  std::vector<std::uint8_t> return_number;   ///< 1 = first return
  std::vector<double> timestamp;             ///< seconds (GPS time for LAS)

  bool hasIntensity() const { return !intensity.empty(); }            ///< whether `intensity` is present
  bool hasClassification() const { return !classification.empty(); }  ///< whether `classification` is present
  bool hasReturnNumber() const { return !return_number.empty(); }     ///< whether `return_number` is present
  bool hasTimestamp() const { return !timestamp.empty(); }            ///< whether `timestamp` is present

  /// Resizes coordinates and every present attribute, keeping the first min(n, size()) points.
  void resize(std::size_t n);
  /// Reserves room for n points in coordinates and present attributes.
  void reserve(std::size_t n);
  /// Throws InvalidArgument if an attribute is present with the wrong length or a
  /// coordinate is not finite; `name` identifies the cloud in the message.
  void validate(const char* name = "point cloud") const;
  /// Keeps points whose mask entry is true, in order (attributes follow).
  PointCloud select(const std::vector<bool>& keep) const;
  /// Keeps the points with the given indices, in the given order.
  PointCloud select(const std::vector<std::size_t>& indices) const;
  /// Appends another cloud; attributes present in one cloud only are filled with defaults.
  /// The other cloud's origin is reconciled with this one's.
  void append(const PointCloud& other);
  /// Axis-aligned bounds `min`, `max` (m) of the stored coordinates (not including the origin).
  void bounds(Eigen::Vector3d& min, Eigen::Vector3d& max) const;

 private:
  PointMatrix xyz_;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
};

}  // namespace sylva
