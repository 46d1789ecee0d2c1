#include "sylva/core/point_cloud.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva {
namespace {

template <class T>
void resizeIfPresent(std::vector<T>& v, std::size_t n) {
  if (!v.empty()) v.resize(n);
}

template <class T>
void checkLength(const std::vector<T>& v, std::size_t n, const char* name, const char* attr) {
  if (!v.empty() && v.size() != n) {
    throw InvalidArgument(std::string(name) + ": attribute '" + attr + "' has " + std::to_string(v.size()) +
                          " values for " + std::to_string(n) + " points");
  }
}

template <class T>
void appendAttribute(std::vector<T>& dst, std::size_t dst_points, const std::vector<T>& src, std::size_t src_points) {
  if (dst.empty() && src.empty()) return;
  if (dst.empty()) dst.assign(dst_points, T{});
  if (src.empty()) {
    dst.resize(dst_points + src_points, T{});
  } else {
    dst.insert(dst.end(), src.begin(), src.end());
  }
}

template <class T, class Pred>
std::vector<T> selectAttribute(const std::vector<T>& v, std::size_t count, Pred&& index_of) {
  std::vector<T> out;
  if (v.empty()) return out;
  out.reserve(count);
  for (std::size_t k = 0; k < count; ++k) out.push_back(v[index_of(k)]);
  return out;
}

}  // namespace

void PointCloud::resize(std::size_t n) {
  const Eigen::Index old_rows = xyz_.rows();
  xyz_.conservativeResize(static_cast<Eigen::Index>(n), 3);
  if (static_cast<Eigen::Index>(n) > old_rows) xyz_.bottomRows(static_cast<Eigen::Index>(n) - old_rows).setZero();
  resizeIfPresent(intensity, n);
  resizeIfPresent(classification, n);
  resizeIfPresent(return_number, n);
  resizeIfPresent(timestamp, n);
}

void PointCloud::reserve(std::size_t n) {
  if (!intensity.empty()) intensity.reserve(n);
  if (!classification.empty()) classification.reserve(n);
  if (!return_number.empty()) return_number.reserve(n);
  if (!timestamp.empty()) timestamp.reserve(n);
}

void PointCloud::validate(const char* name) const {
  const std::size_t n = size();
  checkLength(intensity, n, name, "intensity");
  checkLength(classification, n, name, "classification");
  checkLength(return_number, n, name, "return_number");
  checkLength(timestamp, n, name, "timestamp");
  for (Eigen::Index i = 0; i < xyz_.rows(); ++i) {
    if (!xyz_.row(i).allFinite()) {
      throw InvalidArgument(std::string(name) + ": point " + std::to_string(i) + " has a non-finite coordinate");
    }
  }
  if (!origin_.allFinite()) throw InvalidArgument(std::string(name) + ": origin is not finite");
}

PointCloud PointCloud::select(const std::vector<bool>& keep) const {
  if (keep.size() != size()) {
    throw InvalidArgument("PointCloud::select: mask has " + std::to_string(keep.size()) + " entries for " +
                          std::to_string(size()) + " points");
  }
  std::vector<std::size_t> indices;
  indices.reserve(size());
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (keep[i]) indices.push_back(i);
  }
  return select(indices);
}

PointCloud PointCloud::select(const std::vector<std::size_t>& indices) const {
  PointCloud out;
  out.origin_ = origin_;
  out.xyz_.resize(static_cast<Eigen::Index>(indices.size()), 3);
  for (std::size_t k = 0; k < indices.size(); ++k) {
    if (indices[k] >= size()) {
      throw InvalidArgument("PointCloud::select: index " + std::to_string(indices[k]) + " out of range for " +
                            std::to_string(size()) + " points");
    }
    out.xyz_.row(static_cast<Eigen::Index>(k)) = xyz_.row(static_cast<Eigen::Index>(indices[k]));
  }
  auto idx = [&](std::size_t k) { return indices[k]; };
  out.intensity = selectAttribute(intensity, indices.size(), idx);
  out.classification = selectAttribute(classification, indices.size(), idx);
  out.return_number = selectAttribute(return_number, indices.size(), idx);
  out.timestamp = selectAttribute(timestamp, indices.size(), idx);
  return out;
}

void PointCloud::append(const PointCloud& other) {
  const std::size_t n0 = size();
  const std::size_t n1 = other.size();
  if (n0 == 0 && n1 > 0 && intensity.empty() && classification.empty() && return_number.empty() &&
      timestamp.empty()) {
    *this = other;
    return;
  }
  const Eigen::Vector3d shift = other.origin_ - origin_;
  xyz_.conservativeResize(static_cast<Eigen::Index>(n0 + n1), 3);
  for (std::size_t i = 0; i < n1; ++i) {
    xyz_.row(static_cast<Eigen::Index>(n0 + i)) =
        other.xyz_.row(static_cast<Eigen::Index>(i)) + shift.transpose();
  }
  appendAttribute(intensity, n0, other.intensity, n1);
  appendAttribute(classification, n0, other.classification, n1);
  appendAttribute(return_number, n0, other.return_number, n1);
  appendAttribute(timestamp, n0, other.timestamp, n1);
}

void PointCloud::bounds(Eigen::Vector3d& min, Eigen::Vector3d& max) const {
  if (empty()) {
    min.setConstant(std::numeric_limits<double>::quiet_NaN());
    max = min;
    return;
  }
  min = xyz_.colwise().minCoeff().transpose();
  max = xyz_.colwise().maxCoeff().transpose();
}

}  // namespace sylva
