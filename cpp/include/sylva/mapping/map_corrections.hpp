#pragma once
// Manual corrections of a traversability map (paper Sec. "Traversability Estimation":
// thick vegetation occluding the ground makes false obstacles, which the operator
// corrected by hand in about two minutes). A correction is a polygon in the *source*
// coordinates (the cloud's, e.g. projected metres; map = source - geoOrigin) with a mode.
// Because they are stored in source coordinates, independent of any grid, the operator's
// edits survive re-computing the map from a new cloud: Traversability::compute applies
// them after every computation.
//
// File format: GeoJSON (RFC 7946 FeatureCollection), so the polygons can be drawn and
// edited in QGIS over the exported GeoTIFF. Each Feature has a Polygon (outer ring used;
// holes are rejected) or MultiPolygon geometry and properties
// {"mode": "traversable" | "not_traversable" | "unknown", "note": "..."}.
#include <string>
#include <vector>

#include "sylva/core/polygon.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

enum class CorrectionMode {
  Traversable,     ///< cells inside get traversability 1
  NotTraversable,  ///< cells inside get traversability 0
  Unknown,         ///< cells inside get NaN (unknown)
};

/// "traversable", "not_traversable", "unknown".
std::string toString(CorrectionMode mode);
/// Inverse of toString; throws InvalidArgument listing the valid names.
CorrectionMode correctionModeFromString(const std::string& name);

struct MapCorrection {
  Polygon2 polygon;  ///< source coordinates
  CorrectionMode mode = CorrectionMode::Traversable;
  std::string note;
};

class MapCorrections {
 public:
  /// Throws InvalidArgument for an invalid polygon (< 3 vertices, non-finite, no area).
  void add(const Polygon2& polygon_source, CorrectionMode mode, const std::string& note = {});
  const std::vector<MapCorrection>& corrections() const { return corrections_; }
  std::size_t size() const { return corrections_.size(); }
  bool empty() const { return corrections_.empty(); }
  void clear() { corrections_.clear(); }

  /// Sets the cells of `layer` whose centres lie in each polygon (in list order: a later
  /// polygon wins where they overlap). Returns the number of cell writes. Throws
  /// InvalidArgument if the layer does not exist.
  std::size_t apply(GridMap& map, const std::string& layer = "traversability") const;

  std::string toGeoJson() const;
  /// Parses GeoJSON text; `source` names the input in errors (IoError with byte offset
  /// for malformed JSON, InvalidArgument for a bad mode or polygon).
  static MapCorrections fromGeoJson(const std::string& text, const std::string& source = "<geojson>");
  void save(const std::string& path) const;
  static MapCorrections load(const std::string& path);

 private:
  std::vector<MapCorrection> corrections_;
};

}  // namespace sylva::mapping
