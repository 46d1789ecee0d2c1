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

/// What a correction does to the cells of its polygon.
enum class CorrectionMode {
  Traversable,     ///< cells inside get traversability 1
  NotTraversable,  ///< cells inside get traversability 0
  Unknown,         ///< cells inside get NaN (unknown)
};

/// "traversable", "not_traversable", "unknown".
std::string toString(CorrectionMode mode);
/// Inverse of toString; throws InvalidArgument listing the valid names.
CorrectionMode correctionModeFromString(const std::string& name);

/// One operator correction: a polygon and what it makes of the cells inside.
struct MapCorrection {
  Polygon2 polygon;  ///< source coordinates (m)
  CorrectionMode mode = CorrectionMode::Traversable;  ///< what the cells inside become
  std::string note;  ///< free text of the operator (why the correction was made)
};

/// The operator's corrections of a map, in list order, stored in source coordinates.
class MapCorrections {
 public:
  /// Appends a correction of polygon_source (source coordinates, m) with `mode` and `note`.
  /// Throws InvalidArgument for an invalid polygon (< 3 vertices, non-finite, no area).
  void add(const Polygon2& polygon_source, CorrectionMode mode, const std::string& note = {});
  /// The corrections, in list order.
  const std::vector<MapCorrection>& corrections() const { return corrections_; }
  /// Number of corrections.
  std::size_t size() const { return corrections_.size(); }
  /// Whether there is no correction.
  bool empty() const { return corrections_.empty(); }
  /// Removes every correction.
  void clear() { corrections_.clear(); }

  /// Sets the cells of `layer` whose centres lie in each polygon (in list order: a later
  /// polygon wins where they overlap). Returns the number of cell writes. Throws
  /// InvalidArgument if the layer does not exist.
  std::size_t apply(GridMap& map, const std::string& layer = "traversability") const;

  /// The corrections as a GeoJSON FeatureCollection (the file format above).
  std::string toGeoJson() const;
  /// Parses GeoJSON text; `source` names the input in errors (IoError with byte offset
  /// for malformed JSON, InvalidArgument for a bad mode or polygon).
  static MapCorrections fromGeoJson(const std::string& text, const std::string& source = "<geojson>");
  /// Writes toGeoJson() to `path`; IoError when the file cannot be written.
  void save(const std::string& path) const;
  /// Reads a GeoJSON file; IoError when it cannot be read or is malformed, InvalidArgument
  /// for a bad mode or polygon (as fromGeoJson).
  static MapCorrections load(const std::string& path);

 private:
  std::vector<MapCorrection> corrections_;
};

}  // namespace sylva::mapping
