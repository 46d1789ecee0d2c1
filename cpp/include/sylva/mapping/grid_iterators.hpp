#pragma once
// Iterators over the cells of a GridMap (grid_map library style): a submap (index box),
// a polygon, a circle and a line segment. A cell belongs to a polygon or circle when its
// centre does (Polygon2::contains: points on an edge are inside); a line visits every
// cell the segment touches (a supercover: a segment crossing exactly through a cell corner
// also visits both cells beside the corner). Everything is clipped to the map.
//
//   for (PolygonIterator it(map, polygon); !it.isPastEnd(); ++it) { CellIndex idx = *it; }
//   for (CellIndex idx : PolygonCells(map, polygon)) { ... }
//
// The iterators are cheap to copy; they keep a pointer to the map, which must outlive them.
// Order: submap, polygon and circle iterate row by row (iy outer, ix inner, matching the
// layer memory); a line goes from its start to its end.
#include <Eigen/Core>
#include <vector>

#include "sylva/core/polygon.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

/// End marker of the cell ranges (an iterator compares unequal to it until it is past the end).
struct CellsEnd {};

/// Cells of an index box [start, start + size), clipped to the map.
class SubmapIterator {
 public:
  /// Cells of the index box [start, start + size) of `map` (which must outlive the iterator).
  SubmapIterator(const GridMap& map, const CellIndex& start, const CellIndex& size);
  /// Cells overlapping the box [min_m, max_m] (map frame, m).
  SubmapIterator(const GridMap& map, const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m);
  /// The current cell.
  CellIndex operator*() const { return current_; }
  /// Moves to the next cell.
  SubmapIterator& operator++();
  /// Whether every cell has been visited.
  bool isPastEnd() const { return past_end_; }
  /// True until the iterator is past the end (range-based for).
  bool operator!=(CellsEnd) const { return !past_end_; }

 private:
  void initialise(CellIndex lo, CellIndex hi, const GridMap& map);
  CellIndex lo_{0, 0}, hi_{-1, -1}, current_{0, 0};
  bool past_end_ = true;
};

/// Cells whose centre is inside (or on the boundary of) a polygon in map coordinates.
/// Throws InvalidArgument for a polygon with < 3 vertices, non-finite vertices or no area.
class PolygonIterator {
 public:
  /// Cells of `map` (which must outlive the iterator) whose centre is in `polygon` (map frame, m).
  PolygonIterator(const GridMap& map, const Polygon2& polygon);
  /// The current cell.
  CellIndex operator*() const { return *box_; }
  /// Moves to the next cell.
  PolygonIterator& operator++();
  /// Whether every cell has been visited.
  bool isPastEnd() const { return box_.isPastEnd(); }
  /// True until the iterator is past the end (range-based for).
  bool operator!=(CellsEnd) const { return !isPastEnd(); }

 private:
  bool currentInside() const;
  const GridMap* map_;
  Polygon2 polygon_;
  SubmapIterator box_;
};

/// Cells whose centre is within `radius_m` of `centre` (map coordinates).
class CircleIterator {
 public:
  /// Cells of `map` (which must outlive the iterator) whose centre lies within radius_m (m)
  /// of `centre` (map frame, m).
  CircleIterator(const GridMap& map, const Eigen::Vector2d& centre, double radius_m);
  /// The current cell.
  CellIndex operator*() const { return *box_; }
  /// Moves to the next cell.
  CircleIterator& operator++();
  /// Whether every cell has been visited.
  bool isPastEnd() const { return box_.isPastEnd(); }
  /// True until the iterator is past the end (range-based for).
  bool operator!=(CellsEnd) const { return !isPastEnd(); }

 private:
  bool currentInside() const;
  const GridMap* map_;
  Eigen::Vector2d centre_;
  double radius2_;
  SubmapIterator box_;
};

/// Every cell the segment [start, end] (map coordinates) touches, from start to end,
/// each once; cells outside the map are skipped.
class LineIterator {
 public:
  /// Cells of `map` the segment from start_m to end_m (map frame, m) touches.
  LineIterator(const GridMap& map, const Eigen::Vector2d& start_m, const Eigen::Vector2d& end_m);
  /// The segment between two cell centres (the cells need not be inside the map).
  LineIterator(const GridMap& map, const CellIndex& start, const CellIndex& end);
  /// The current cell.
  CellIndex operator*() const { return cells_[next_]; }
  /// Moves to the next cell.
  LineIterator& operator++() {
    ++next_;
    return *this;
  }
  /// Whether every cell has been visited.
  bool isPastEnd() const { return next_ >= cells_.size(); }
  /// True until the iterator is past the end (range-based for).
  bool operator!=(CellsEnd) const { return !isPastEnd(); }

 private:
  void trace(const GridMap& map, Eigen::Vector2d a, Eigen::Vector2d b);
  std::vector<CellIndex> cells_;  // a segment has few cells; tracing them up front keeps ++ trivial
  std::size_t next_ = 0;
};

/// A range over an iterator, for range-based for loops and for collecting the cells.
template <class Iterator>
class CellRange {
 public:
  /// The range of the cells `begin` visits.
  explicit CellRange(Iterator begin) : begin_(std::move(begin)) {}
  /// An iterator at the first cell.
  Iterator begin() const { return begin_; }
  /// The end marker.
  CellsEnd end() const { return {}; }
  /// Every cell of the range, in the iterator's order.
  std::vector<CellIndex> toVector() const {
    std::vector<CellIndex> out;
    for (Iterator it = begin_; !it.isPastEnd(); ++it) out.push_back(*it);
    return out;
  }

 private:
  Iterator begin_;
};

/// The cells of SubmapIterator as a range.
class SubmapCells : public CellRange<SubmapIterator> {
 public:
  /// Cells of the index box [start, start + size), clipped to the map.
  SubmapCells(const GridMap& map, const CellIndex& start, const CellIndex& size)
      : CellRange(SubmapIterator(map, start, size)) {}
  /// Cells overlapping the box [min_m, max_m] (map frame, m).
  SubmapCells(const GridMap& map, const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m)
      : CellRange(SubmapIterator(map, min_m, max_m)) {}
};

/// The cells of PolygonIterator as a range.
class PolygonCells : public CellRange<PolygonIterator> {
 public:
  /// Cells whose centre is in `polygon` (map frame, m).
  PolygonCells(const GridMap& map, const Polygon2& polygon) : CellRange(PolygonIterator(map, polygon)) {}
};

/// The cells of CircleIterator as a range.
class CircleCells : public CellRange<CircleIterator> {
 public:
  /// Cells whose centre lies within radius_m (m) of `centre` (map frame, m).
  CircleCells(const GridMap& map, const Eigen::Vector2d& centre, double radius_m)
      : CellRange(CircleIterator(map, centre, radius_m)) {}
};

/// The cells of LineIterator as a range.
class LineCells : public CellRange<LineIterator> {
 public:
  /// Cells the segment from start_m to end_m (map frame, m) touches.
  LineCells(const GridMap& map, const Eigen::Vector2d& start_m, const Eigen::Vector2d& end_m)
      : CellRange(LineIterator(map, start_m, end_m)) {}
  /// Cells the segment between the centres of two cells touches.
  LineCells(const GridMap& map, const CellIndex& start, const CellIndex& end)
      : CellRange(LineIterator(map, start, end)) {}
};

}  // namespace sylva::mapping
