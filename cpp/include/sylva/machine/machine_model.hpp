#pragma once
// Geometry of the harvester (HEAP / Menzi Muck M545) used by planning and control:
// collision footprints, arm reach, turning radius and body dimensions. Everything is in
// the base frame (REP 103: x forward, y left, z up) whose origin is the cabin's slewing
// axis on the ground plane. Kinematics, hydraulic limits and the Machine interface are
// separate files of this module; this struct only holds the geometry, loadable from YAML.
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/polygon.hpp"

namespace sylva::machine {

/// The harvester's geometry for planning and control (base frame, metres).
struct MachineModel {
  std::string name = "heap";  ///< the machine's name (reports, logs)

  // ---- footprints: polygons in the base frame as flat [x0, y0, x1, y1, ...] lists ----
  /// Path-planning footprint: the chassis with the arm retracted, 2.4 m wide (paper Sec. 9.2,
  /// "the harvester path planning footprint has a width of 2.4 m"); length 6.2 m from the
  /// M545 dimensions (wheel legs folded for driving), slewing axis 0.4 m ahead of the middle.
  /// It must contain the tyres (machine::requireFootprintsHoldTyres, which the machine file
  /// loaders call): 1.9 m track + 0.5 m tyres = 2.4 m.
  std::vector<double> path_footprint_xy = {3.1, 1.2, -3.1, 1.2, -3.1, -1.2, 3.1, -1.2};
  /// Approach-pose footprint: wider in the middle so the cabin with the retracted arm can
  /// turn (paper Fig. "footprints": "wider in the middle"; 4.8 m at its widest, Sec. 9.2).
  std::vector<double> approach_footprint_xy = {3.1, 1.2,  1.4,  2.4,  -1.4, 2.4,  -3.1, 1.2,
                                               -3.1, -1.2, -1.4, -2.4, 1.4, -2.4, 3.1, -1.2};

  // ---- arm ----
  /// Horizontal distance from the slewing axis to the gripper at full extension
  /// (paper Sec. 9.2: "HEAP has a reach of about 8 m").
  double arm_reach_m = 8.0;
  /// Closest the gripper can grab a trunk from the slewing axis (the boom cannot fold
  /// closer than the cabin front; M545 geometry, about the cabin radius plus a margin).
  double arm_min_reach_m = 3.0;
  /// Width of the vertical slab of the cabin's x-z plane the arm sweeps (boom, stick and
  /// gripper 0.9 m wide plus 0.3 m margin; paper Sec. 8.2 "the arm always stays within a slab").
  double arm_slab_width_m = 1.2;
  /// Height of the boom above the ground when extended towards a trunk (grab height).
  double arm_height_m = 1.5;
  /// Horizontal extent of the retracted arm ahead of the slewing axis (used for the cabin
  /// turn in the grab manoeuvre check): measured on the kinematics' retract pose, links,
  /// gripper and open jaws (HeapKinematics::armOutline: the jaws, 2.45 + 0.45 m); the machine
  /// file loaders refuse a value 5 cm or more off it (requireRetractedArmInFootprint).
  double arm_retracted_reach_m = 2.9;

  // ---- chassis / cabin ----
  /// Turning radius the planners plan with (paper Sec. 8.2: "set to 8.3 m"): the radius of a
  /// plan's arcs. Must be above the follower's smallest radius (the steering limit, 4.65 m for
  /// HEAP), which steers tighter than the plan to correct errors on those arcs.
  double turning_radius_m = 8.3;
  /// Overall body dimensions (M545 data sheet order of magnitude).
  double length_m = 6.2;
  double width_m = 2.4;   ///< overall width (the path footprint's)
  double height_m = 3.2;  ///< overall height (cabin top)
  /// Radius of the circle the cabin body sweeps when slewing (tail swing), <= half the
  /// approach footprint's widest width.
  double cabin_swing_radius_m = 2.0;
  /// Height of the cabin floor above ground (bottom of the slewing cabin body).
  double cabin_bottom_height_m = 1.0;
  /// Height of the cabin top.
  double cabin_top_height_m = 3.2;

  /// `path_footprint_xy` as a polygon (base frame, m).
  Polygon2 pathFootprint() const;
  /// `approach_footprint_xy` as a polygon (base frame, m).
  Polygon2 approachFootprint() const;

  /// The HEAP defaults above (the same values as config/machines/heap.yaml).
  static MachineModel heapDefault() { return MachineModel{}; }
  /// Loads a machine YAML file (unknown keys are an error; missing keys keep the HEAP
  /// defaults) and validates it. IoError if unreadable, InvalidArgument if invalid.
  static MachineModel fromYaml(const std::string& path);
  /// fromYaml() from YAML text; errors name `source`.
  static MachineModel fromYamlText(const std::string& yaml_text, const std::string& source = "<yaml>");
  /// The fields as YAML (loads back with fromYamlText).
  std::string toYaml() const;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the field when a value is out of its domain.
  void validate() const;
};

/// Converts a flat [x0, y0, x1, y1, ...] list into a polygon (InvalidArgument naming
/// `field` on an odd count or fewer than 3 vertices).
Polygon2 polygonFromFlat(const std::vector<double>& xy, const char* field);
/// The vertices of `polygon` as a flat [x0, y0, x1, y1, ...] list (m).
std::vector<double> polygonToFlat(const Polygon2& polygon);

}  // namespace sylva::machine
