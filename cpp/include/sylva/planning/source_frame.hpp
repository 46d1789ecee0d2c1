#pragma once
// Poses and tree positions between a map's source coordinates and its map frame. Every
// verb's output (`sylva detect`'s tree list, `sylva sim world`'s ground truth, a GIS layer)
// is in the cloud's own coordinates, e.g. projected easting and northing; `sylva map` keeps
// the numbers small by planning in the map frame = source - GridMap::geoOrigin(). `sylva plan`
// and Python callers convert here, so that no user subtracts the origin by hand.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sylva/core/pose.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::planning {

/// A point (m) of the source coordinates in the map frame: source - geoOrigin() (x, y).
Eigen::Vector2d sourceToMap(const mapping::GridMap& map, const Eigen::Vector2d& source_xy_m);
/// A pose of the source coordinates in the map frame (the frames differ by a translation:
/// the yaw is kept).
Pose2 sourceToMap(const mapping::GridMap& map, const Pose2& source_pose);
/// A point (m) of the map frame in source coordinates: map + geoOrigin() (x, y).
Eigen::Vector2d mapToSource(const mapping::GridMap& map, const Eigen::Vector2d& map_xy_m);
/// A pose of the map frame in source coordinates (yaw kept).
Pose2 mapToSource(const mapping::GridMap& map, const Pose2& map_pose);

/// Tree positions (m) in source coordinates as map-frame targets. InvalidArgument naming
/// `what` (the input they came from, e.g. the tree-list file), the tree's index and both
/// coordinates when a position is not finite or lies outside the map's extent: a target
/// off the map cannot be planned and usually means the list belongs to another map.
std::vector<Eigen::Vector2d> targetsInMap(const mapping::GridMap& map, const std::vector<Eigen::Vector2d>& source_xy_m,
                                          const std::string& what);

}  // namespace sylva::planning
