#pragma once
// The trees of a mission in map (source) coordinates: from a CSV or GeoJSON file (an
// expert's selection, or a stand inventory written by `sylva detect`), filtered by rule,
// or given by hand.
#include <Eigen/Core>
#include <limits>
#include <string>
#include <vector>

namespace sylva::mission {

/// A tree of a mission: its id and its stem position (map frame), with DBH and height when known.
struct TargetTree {
  std::string id;                                              ///< unique within a list
  /// Stem position (map frame, m): the stem axis at the ground, as the stand detection gives
  /// it (perception::TreeDetection::position, what `sylva detect` writes). The mission's stem
  /// fit compares its axis with it at the ground; a list of positions taken at another
  /// height (a field inventory's, at breast height) must be moved to the base first.
  Eigen::Vector2d position_m = Eigen::Vector2d::Zero();
  double dbh_m = std::numeric_limits<double>::quiet_NaN();     ///< unknown when NaN
  double height_m = std::numeric_limits<double>::quiet_NaN();  ///< tree height (m); unknown when NaN
  /// A snag: a standing dead stem broken off with no crown, as the stand detection marks it
  /// (perception::TreeDetection::snag; class "snag" in a tree list). The target selection
  /// skips snags unless told to keep them (TargetSelectionConfig::keep_snags).
  bool snag = false;
};

/// CSV with a header naming at least x and y (also accepted: id, z, dbh or dbh_m,
/// height or height_m, class; other columns are ignored), or a GeoJSON FeatureCollection of
/// Point features (properties id, dbh_m, height_m, class). Trees without an id get "t<row>".
/// class (as `sylva detect` and the stand model write it) is "tree" or "snag" (any case);
/// without it every tree is a tree. IoError naming the file and line (or feature) on
/// malformed input, including any other class value; duplicate ids are an error.
std::vector<TargetTree> loadTreeList(const std::string& path);
/// Writes CSV (".csv") or GeoJSON (".geojson" / ".json") by extension, with every tree's class.
void saveTreeList(const std::string& path, const std::vector<TargetTree>& trees);

/// Selection rule for choosing trees from an inventory.
struct TreeSelectionRule {
  double min_dbh_m = 0.0;                                       ///< lower bound of the DBH (m)
  double max_dbh_m = std::numeric_limits<double>::infinity();  ///< upper bound of the DBH (m)
  /// Keep trees within this distance of the polyline (e.g. an alley centre line); empty = anywhere.
  std::vector<Eigen::Vector2d> corridor;
  double corridor_half_width_m = std::numeric_limits<double>::infinity();  ///< distance to the corridor (m)
  std::size_t max_trees = std::numeric_limits<std::size_t>::max();        ///< trees kept at most
};
/// Trees that pass the rule, in input order, at most max_trees.
std::vector<TargetTree> selectTrees(const std::vector<TargetTree>& inventory, const TreeSelectionRule& rule);

}  // namespace sylva::mission
