#include "sylva/planning/source_frame.hpp"

#include <iomanip>
#include <sstream>

#include "sylva/core/error.hpp"

namespace sylva::planning {

Eigen::Vector2d sourceToMap(const mapping::GridMap& map, const Eigen::Vector2d& source_xy_m) {
  return source_xy_m - map.geoOrigin().head<2>();
}

Pose2 sourceToMap(const mapping::GridMap& map, const Pose2& source_pose) {
  const Eigen::Vector2d p = sourceToMap(map, source_pose.translation());
  return {p.x(), p.y(), source_pose.yaw_rad};
}

Eigen::Vector2d mapToSource(const mapping::GridMap& map, const Eigen::Vector2d& map_xy_m) {
  return map_xy_m + map.geoOrigin().head<2>();
}

Pose2 mapToSource(const mapping::GridMap& map, const Pose2& map_pose) {
  const Eigen::Vector2d p = mapToSource(map, map_pose.translation());
  return {p.x(), p.y(), map_pose.yaw_rad};
}

std::vector<Eigen::Vector2d> targetsInMap(const mapping::GridMap& map, const std::vector<Eigen::Vector2d>& source_xy_m,
                                          const std::string& what) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(source_xy_m.size());
  const Eigen::Vector2d lo = mapToSource(map, map.minCorner());
  const Eigen::Vector2d hi = mapToSource(map, map.maxCorner());
  for (std::size_t i = 0; i < source_xy_m.size(); ++i) {
    const Eigen::Vector2d& s = source_xy_m[i];
    const Eigen::Vector2d m = sourceToMap(map, s);
    if (!s.allFinite() || !map.isInside(m)) {
      std::ostringstream text;
      text << std::fixed << std::setprecision(3) << what << ": tree " << i << " at (" << s.x() << ", " << s.y()
           << ") (source coordinates; map frame (" << m.x() << ", " << m.y() << ")) is outside the map, which covers x "
           << lo.x() << " .. " << hi.x() << ", y " << lo.y() << " .. " << hi.y() << " in source coordinates";
      throw InvalidArgument(text.str());
    }
    out.push_back(m);
  }
  return out;
}

}  // namespace sylva::planning
