// Python bindings of sylva::sim: forest worlds with ground truth, the LiDAR simulator and
// the handheld mapping walk. Long computations release the GIL.
#include <cstring>

#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/handheld_walk.hpp"
#include "sylva/sim/lidar.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::sim;

namespace {

template <class T>
py::array_t<T> toArray(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), sizeof(T) * v.size());
  return a;
}

ScanFrame parseFrame(const std::string& s) {
  if (s == "sensor") return ScanFrame::Sensor;
  if (s == "world") return ScanFrame::World;
  throw InvalidArgument("frame must be 'sensor' or 'world', got '" + s + "'");
}

// All trees as a dict of numpy arrays (one entry per tree), handy for vectorised evaluation.
py::dict treesArrays(const ForestWorld& w) {
  const auto& t = w.trees();
  const py::ssize_t n = static_cast<py::ssize_t>(t.size());
  py::array_t<int> id(n);
  py::array_t<double> pos({n, py::ssize_t(2)}), bh({n, py::ssize_t(3)}), base_z(n), dbh(n), h(n), lean(n), ell(n);
  auto ri = id.mutable_unchecked<1>();
  auto rp = pos.mutable_unchecked<2>();
  auto rb = bh.mutable_unchecked<2>();
  auto rz = base_z.mutable_unchecked<1>();
  auto rd = dbh.mutable_unchecked<1>();
  auto rh = h.mutable_unchecked<1>();
  auto rl = lean.mutable_unchecked<1>();
  auto re = ell.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const TreeTruth& x = t[static_cast<std::size_t>(i)];
    ri(i) = x.id;
    rp(i, 0) = x.position.x();
    rp(i, 1) = x.position.y();
    for (int k = 0; k < 3; ++k) rb(i, k) = x.breast_height_center[k];
    rz(i) = x.base_z;
    rd(i) = x.dbh_m;
    rh(i) = x.height_m;
    rl(i) = x.lean_rad;
    re(i) = x.ellipticity;
  }
  py::dict d;
  d["id"] = id;
  d["position"] = pos;
  d["breast_height_center"] = bh;
  d["base_z"] = base_z;
  d["dbh_m"] = dbh;
  d["height_m"] = h;
  d["lean_rad"] = lean;
  d["ellipticity"] = ell;
  return d;
}

}  // namespace

// The simulated machine's bindings live in bindings/sim/bind_sim_machine.cpp (registered after this).

void bind_sim(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Simulated forests with ground truth, a LiDAR simulator and the handheld mapping walk.";

  py::enum_<SurfaceClass>(m, "SurfaceClass", "Ground-truth class codes (stable; used in JSON and GridMap layers).")
      .value("GROUND", SurfaceClass::Ground)
      .value("TRUNK", SurfaceClass::Trunk)
      .value("STUMP", SurfaceClass::Stump)
      .value("LOG", SurfaceClass::Log)
      .value("ROCK", SurfaceClass::Rock)
      .value("BUSH", SurfaceClass::Bush)
      .value("BRANCH", SurfaceClass::Branch)
      .value("CROWN", SurfaceClass::Crown)
      .value("MACHINE", SurfaceClass::Machine)
      .value("NONE", SurfaceClass::None);
  m.def("surface_class_name", [](int code) { return surfaceClassName(static_cast<SurfaceClass>(code)); },
        py::arg("code"));

  py::enum_<PrimitiveKind>(m, "PrimitiveKind")
      .value("CONE", PrimitiveKind::Cone)
      .value("ELLIPSOID", PrimitiveKind::Ellipsoid)
      .value("BOX", PrimitiveKind::Box);

  py::class_<Primitive>(m, "Primitive", "A cone segment, ellipsoid or box (e.g. the machine body for a scan).")
      .def(py::init<>())
      .def_static("cone", &Primitive::cone, py::arg("a"), py::arg("b"), py::arg("radius_a_m"), py::arg("radius_b_m"),
                  py::arg("surface_class") = SurfaceClass::Machine, py::arg("object_id") = -1)
      .def_static("cylinder", &Primitive::cylinder, py::arg("a"), py::arg("b"), py::arg("radius_m"),
                  py::arg("surface_class") = SurfaceClass::Machine, py::arg("object_id") = -1)
      .def_static("ellipsoid",
                  [](const Eigen::Vector3d& c, const Eigen::Vector3d& s, const Eigen::Vector4d& q_wxyz, SurfaceClass k,
                     int id) { return Primitive::ellipsoid(c, s, Eigen::Quaterniond(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]), k, id); },
                  py::arg("center"), py::arg("semi_axes_m"), py::arg("quaternion_wxyz") = Eigen::Vector4d(1, 0, 0, 0),
                  py::arg("surface_class") = SurfaceClass::Machine, py::arg("object_id") = -1)
      .def_static("sphere", &Primitive::sphere, py::arg("center"), py::arg("radius_m"),
                  py::arg("surface_class") = SurfaceClass::Machine, py::arg("object_id") = -1)
      .def_static("box",
                  [](const Eigen::Vector3d& c, const Eigen::Vector3d& h, const Eigen::Vector4d& q_wxyz, SurfaceClass k,
                     int id) { return Primitive::box(c, h, Eigen::Quaterniond(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]), k, id); },
                  py::arg("center"), py::arg("half_extents_m"), py::arg("quaternion_wxyz") = Eigen::Vector4d(1, 0, 0, 0),
                  py::arg("surface_class") = SurfaceClass::Machine, py::arg("object_id") = -1)
      .def_readwrite("kind", &Primitive::kind)
      .def_readwrite("surface_class", &Primitive::surface_class)
      .def_readwrite("object_id", &Primitive::object_id)
      .def_readwrite("reflectivity", &Primitive::reflectivity)
      .def_readwrite("foliage_density_per_m", &Primitive::foliage_density_per_m)
      .def_readwrite("a", &Primitive::a)
      .def_readwrite("b", &Primitive::b)
      .def_readwrite("radius_a_m", &Primitive::radius_a_m)
      .def_readwrite("radius_b_m", &Primitive::radius_b_m)
      .def_readwrite("ellipticity", &Primitive::ellipticity)
      .def_readwrite("major_axis", &Primitive::major_axis)
      .def_readwrite("cap_a", &Primitive::cap_a)
      .def_readwrite("cap_b", &Primitive::cap_b)
      .def_readwrite("center", &Primitive::center)
      .def_readwrite("half_extents_m", &Primitive::half_extents_m)
      .def("validate", &Primitive::validate, py::arg("name") = "primitive")
      .def("bounds", [](const Primitive& p) {
        Eigen::Vector3d lo, hi;
        p.bounds(lo, hi);
        return py::make_tuple(lo, hi);
      });

  py::class_<RayHit>(m, "RayHit")
      .def(py::init<>())
      .def_readonly("range_m", &RayHit::range_m)
      .def_readonly("point", &RayHit::point)
      .def_readonly("normal", &RayHit::normal)
      .def_readonly("surface_class", &RayHit::surface_class)
      .def_readonly("object_id", &RayHit::object_id)
      .def_readonly("reflectivity", &RayHit::reflectivity);

  py::class_<TerrainConfig> terrain_cfg(m, "TerrainConfig", "Slope, bumps, roughness and ditches of the stand.");
  terrain_cfg.def(py::init<>())
      .def_readwrite("slope_deg", &TerrainConfig::slope_deg)
      .def_readwrite("slope_azimuth_rad", &TerrainConfig::slope_azimuth_rad)
      .def_readwrite("bump_amplitude_m", &TerrainConfig::bump_amplitude_m)
      .def_readwrite("bump_wavelength_m", &TerrainConfig::bump_wavelength_m)
      .def_readwrite("bump_components", &TerrainConfig::bump_components)
      .def_readwrite("roughness_amplitude_m", &TerrainConfig::roughness_amplitude_m)
      .def_readwrite("roughness_wavelength_m", &TerrainConfig::roughness_wavelength_m)
      .def_readwrite("ditch_count", &TerrainConfig::ditch_count)
      .def_readwrite("ditch_width_m", &TerrainConfig::ditch_width_m)
      .def_readwrite("ditch_depth_m", &TerrainConfig::ditch_depth_m);
  bindings::addConfigYaml(terrain_cfg);

  py::class_<ForestConfig> forest_cfg(m, "ForestConfig", "Forest world generator config (paper Sec. 9.2 + clutter).");
  forest_cfg.def(py::init<>())
      .def_readwrite("size_x_m", &ForestConfig::size_x_m)
      .def_readwrite("size_y_m", &ForestConfig::size_y_m)
      .def_readwrite("density_trees_per_m2", &ForestConfig::density_trees_per_m2)
      .def_readwrite("layout", &ForestConfig::layout)
      .def_readwrite("alley_width_m", &ForestConfig::alley_width_m)
      .def_readwrite("alley_angle_rad", &ForestConfig::alley_angle_rad)
      .def_readwrite("clearing_size_m", &ForestConfig::clearing_size_m)
      .def_readwrite("trunk_radius_min_m", &ForestConfig::trunk_radius_min_m)
      .def_readwrite("trunk_radius_max_m", &ForestConfig::trunk_radius_max_m)
      .def_readwrite("min_trunk_gap_m", &ForestConfig::min_trunk_gap_m)
      .def_readwrite("tree_height_min_m", &ForestConfig::tree_height_min_m)
      .def_readwrite("tree_height_max_m", &ForestConfig::tree_height_max_m)
      .def_readwrite("crown_base_fraction_min", &ForestConfig::crown_base_fraction_min)
      .def_readwrite("crown_base_fraction_max", &ForestConfig::crown_base_fraction_max)
      .def_readwrite("crown_radius_min_m", &ForestConfig::crown_radius_min_m)
      .def_readwrite("crown_radius_max_m", &ForestConfig::crown_radius_max_m)
      .def_readwrite("crown_foliage_density_per_m", &ForestConfig::crown_foliage_density_per_m)
      .def_readwrite("max_lean_deg", &ForestConfig::max_lean_deg)
      .def_readwrite("max_ellipticity", &ForestConfig::max_ellipticity)
      .def_readwrite("top_radius_fraction", &ForestConfig::top_radius_fraction)
      .def_readwrite("bushes_per_ha", &ForestConfig::bushes_per_ha)
      .def_readwrite("bush_radius_min_m", &ForestConfig::bush_radius_min_m)
      .def_readwrite("bush_radius_max_m", &ForestConfig::bush_radius_max_m)
      .def_readwrite("bush_foliage_density_per_m", &ForestConfig::bush_foliage_density_per_m)
      .def_readwrite("low_branches_per_tree", &ForestConfig::low_branches_per_tree)
      .def_readwrite("logs_per_ha", &ForestConfig::logs_per_ha)
      .def_readwrite("stumps_per_ha", &ForestConfig::stumps_per_ha)
      .def_readwrite("rocks_per_ha", &ForestConfig::rocks_per_ha)
      .def_readwrite("terrain", &ForestConfig::terrain)
      .def_readwrite("seed", &ForestConfig::seed)
      .def("apply_clutter_level", &ForestConfig::applyClutterLevel, py::arg("level"),
           "Sets the clutter fields to 'none', 'low', 'medium' (default) or 'high'.");
  bindings::addConfigYaml(forest_cfg);

  py::class_<TreeTruth>(m, "TreeTruth", "Ground truth of one tree (stem as a chain of tapered cones).")
      .def_readonly("id", &TreeTruth::id)
      .def_readonly("position", &TreeTruth::position)
      .def_readonly("base_z", &TreeTruth::base_z)
      .def_readonly("breast_height_center", &TreeTruth::breast_height_center)
      .def_readonly("dbh_m", &TreeTruth::dbh_m)
      .def_readonly("height_m", &TreeTruth::height_m)
      .def_readonly("lean_rad", &TreeTruth::lean_rad)
      .def_readonly("lean_azimuth_rad", &TreeTruth::lean_azimuth_rad)
      .def_readonly("ellipticity", &TreeTruth::ellipticity)
      .def_readonly("ellipse_azimuth_rad", &TreeTruth::ellipse_azimuth_rad)
      .def_readonly("crown_base_height_m", &TreeTruth::crown_base_height_m)
      .def_readonly("crown_radius_m", &TreeTruth::crown_radius_m)
      .def_readonly("stem_axis", &TreeTruth::stem_axis)
      .def_readonly("stem_radius_m", &TreeTruth::stem_radius_m)
      .def("__repr__", [](const TreeTruth& t) {
        return "TreeTruth(id=" + std::to_string(t.id) + ", x=" + std::to_string(t.position.x()) +
               ", y=" + std::to_string(t.position.y()) + ", dbh_m=" + std::to_string(t.dbh_m) + ")";
      });
  py::class_<StumpTruth>(m, "StumpTruth")
      .def(py::init([](const Eigen::Vector3d& base, double radius_m, double height_m) {
             return StumpTruth{0, base, radius_m, height_m};
           }),
           py::arg("base"), py::arg("radius_m"), py::arg("height_m"),
           "A stump for StandDescription.stumps: base centre at the terrain (x, y, z), radius, height (m).")
      .def_readonly("id", &StumpTruth::id)
      .def_readonly("base", &StumpTruth::base)
      .def_readonly("radius_m", &StumpTruth::radius_m)
      .def_readonly("height_m", &StumpTruth::height_m);
  py::class_<LogTruth>(m, "LogTruth")
      .def(py::init([](const Eigen::Vector3d& end_a, const Eigen::Vector3d& end_b, double radius_m) {
             return LogTruth{0, end_a, end_b, radius_m};
           }),
           py::arg("end_a"), py::arg("end_b"), py::arg("radius_m"),
           "A lying log for StandDescription.logs: the centres of its ends (x, y, z) and its radius (m).")
      .def_readonly("id", &LogTruth::id)
      .def_readonly("end_a", &LogTruth::end_a)
      .def_readonly("end_b", &LogTruth::end_b)
      .def_readonly("radius_m", &LogTruth::radius_m);
  py::class_<RockTruth>(m, "RockTruth")
      .def_readonly("id", &RockTruth::id)
      .def_readonly("center", &RockTruth::center)
      .def_readonly("semi_axes_m", &RockTruth::semi_axes_m)
      .def_readonly("yaw_rad", &RockTruth::yaw_rad);
  py::class_<BushTruth>(m, "BushTruth")
      .def_readonly("id", &BushTruth::id)
      .def_readonly("center", &BushTruth::center)
      .def_readonly("semi_axes_m", &BushTruth::semi_axes_m)
      .def_readonly("yaw_rad", &BushTruth::yaw_rad);
  py::class_<BranchTruth>(m, "BranchTruth")
      .def_readonly("id", &BranchTruth::id)
      .def_readonly("tree_id", &BranchTruth::tree_id)
      .def_readonly("start", &BranchTruth::start)
      .def_readonly("end", &BranchTruth::end)
      .def_readonly("radius_m", &BranchTruth::radius_m);

  py::class_<TerrainGrid>(m, "TerrainGrid", "A terrain given as heights at the nodes of a regular grid (bilinear).")
      .def(py::init([](const Eigen::Vector2d& origin_m, double resolution_m,
                       const py::array_t<double, py::array::c_style | py::array::forcecast>& heights) {
             if (heights.ndim() != 2) throw InvalidArgument("TerrainGrid: heights must be a 2-D array (rows along y)");
             TerrainGrid g;
             g.origin_m = origin_m;
             g.resolution_m = resolution_m;
             g.nodes_y = static_cast<int>(heights.shape(0));
             g.nodes_x = static_cast<int>(heights.shape(1));
             g.heights_m.assign(heights.data(), heights.data() + heights.size());
             g.validate();
             return g;
           }),
           py::arg("origin_m"), py::arg("resolution_m"), py::arg("heights"),
           "Node (i, j) at origin_m + (i, j) * resolution_m has height heights[j, i] (rows along y, the first at "
           "origin_m's y). ValueError for holes (non-finite heights), fewer than 2 x 2 nodes or a bad resolution.")
      .def_readonly("origin_m", &TerrainGrid::origin_m)
      .def_readonly("resolution_m", &TerrainGrid::resolution_m)
      .def_readonly("nodes_x", &TerrainGrid::nodes_x)
      .def_readonly("nodes_y", &TerrainGrid::nodes_y)
      .def_property_readonly("heights", [](const TerrainGrid& g) {
             py::array_t<double> a({static_cast<py::ssize_t>(g.nodes_y), static_cast<py::ssize_t>(g.nodes_x)});
             if (!g.heights_m.empty()) std::memcpy(a.mutable_data(), g.heights_m.data(), sizeof(double) * g.heights_m.size());
             return a;
           }, "The node heights (nodes_y, nodes_x).")
      .def("max_corner", &TerrainGrid::maxCorner, "The last node's position (m).")
      .def("contains", &TerrainGrid::contains, py::arg("x"), py::arg("y"))
      .def("height", &TerrainGrid::height, py::arg("x"), py::arg("y"), "Bilinear height (m); clamped outside the grid.")
      .def("gradient", &TerrainGrid::gradient, py::arg("x"), py::arg("y"))
      .def("lipschitz", &TerrainGrid::lipschitz, "An upper bound of the gradient's norm.")
      .def("validate", &TerrainGrid::validate);

  py::class_<StandTree>(m, "StandTree", "A tree of a stand described elsewhere (ForestWorld.from_stand).")
      .def(py::init([](const Eigen::Vector3d& base, double dbh_m, double height_m, double lean_rad,
                       double lean_azimuth_rad, const std::vector<Eigen::Vector3d>& axis) {
             StandTree t;
             t.base = base;
             t.dbh_m = dbh_m;
             t.height_m = height_m;
             t.lean_rad = lean_rad;
             t.lean_azimuth_rad = lean_azimuth_rad;
             t.axis = axis;
             return t;
           }),
           py::arg("base"), py::arg("dbh_m"), py::arg("height_m"), py::arg("lean_rad") = 0.0,
           py::arg("lean_azimuth_rad") = 0.0, py::arg("axis") = std::vector<Eigen::Vector3d>{},
           "base (x, y, z) of the stem at the ground, DBH and height (m); the axis above the base (points bottom up) "
           "or, without it, a straight stem leaning lean_rad towards lean_azimuth_rad.")
      .def_readwrite("base", &StandTree::base)
      .def_readwrite("dbh_m", &StandTree::dbh_m)
      .def_readwrite("height_m", &StandTree::height_m)
      .def_readwrite("lean_rad", &StandTree::lean_rad)
      .def_readwrite("lean_azimuth_rad", &StandTree::lean_azimuth_rad)
      .def_readwrite("axis", &StandTree::axis);

  py::class_<StandDescription>(m, "StandDescription",
                               "A stand sylva::sim did not generate: trees, stumps, logs and a terrain grid in one frame.")
      .def(py::init<>())
      .def_readwrite("terrain", &StandDescription::terrain)
      .def_readwrite("trees", &StandDescription::trees)
      .def_readwrite("stumps", &StandDescription::stumps)
      .def_readwrite("logs", &StandDescription::logs)
      .def_readwrite("top_radius_fraction", &StandDescription::top_radius_fraction)
      .def("validate", &StandDescription::validate);

  py::class_<ForestWorld>(m, "ForestWorld", "A generated forest stand with ground truth (immutable).")
      .def_static("generate", &ForestWorld::generate, py::arg("config"), py::call_guard<py::gil_scoped_release>())
      .def_static("from_stand", &ForestWorld::fromStand, py::arg("stand"), py::call_guard<py::gil_scoped_release>(),
                  "The world of a stand described elsewhere (StandDescription; validated: ValueError naming the input).")
      .def_property_readonly("config", &ForestWorld::config)
      .def_property_readonly("stand_min", &ForestWorld::standMin, "Lower-left corner of the stand (m).")
      .def_property_readonly("stand_max", &ForestWorld::standMax, "Upper-right corner of the stand (m).")
      .def("terrain_height",
           [](const ForestWorld& w, const py::object& x, const py::object& y) -> py::object {
             if ((py::isinstance<py::float_>(x) || py::isinstance<py::int_>(x)) &&
                 (py::isinstance<py::float_>(y) || py::isinstance<py::int_>(y))) {
               return py::float_(w.terrainHeight(x.cast<double>(), y.cast<double>()));
             }
             // Arrays (broadcast like numpy): returns an array of the broadcast shape.
             const py::sequence b = py::module_::import("numpy").attr("broadcast_arrays")(x, y);
             const auto ax = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(b[0]);
             const auto ay = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(b[1]);
             if (!ax || !ay) throw InvalidArgument("terrain_height: x and y must be numbers or numeric arrays");
             py::array_t<double> out(std::vector<py::ssize_t>(ax.shape(), ax.shape() + ax.ndim()));
             const double* px = ax.data();
             const double* py_ = ay.data();
             double* po = out.mutable_data();
             for (py::ssize_t i = 0; i < ax.size(); ++i) po[i] = w.terrainHeight(px[i], py_[i]);
             return std::move(out);
           },
           py::arg("x"), py::arg("y"), "True terrain height at (x, y); x, y may be numpy arrays (broadcast).")
      .def("terrain_gradient", [](const ForestWorld& w, double x, double y) { return w.terrain().gradient(x, y); },
           py::arg("x"), py::arg("y"), "(dh/dx, dh/dy) of the terrain at world (x, y) (m).")
      .def("terrain_normal", &ForestWorld::terrainNormal, py::arg("x"), py::arg("y"))
      .def("terrain_json", [](const ForestWorld& w) { return w.terrain().toJson(); },
           "The terrain function's parameters as JSON (a consumer can re-evaluate it).")
      .def_property_readonly("trees", &ForestWorld::trees)
      .def_property_readonly("stumps", &ForestWorld::stumps)
      .def_property_readonly("logs", &ForestWorld::logs)
      .def_property_readonly("rocks", &ForestWorld::rocks)
      .def_property_readonly("bushes", &ForestWorld::bushes)
      .def_property_readonly("branches", &ForestWorld::branches)
      .def_property_readonly("primitives", &ForestWorld::primitives)
      .def("trees_arrays", &treesArrays, "Trees as a dict of numpy arrays (id, position, dbh_m, height_m, ...).")
      .def("alley_point", &ForestWorld::alleyPoint)
      .def("alley_direction", &ForestWorld::alleyDirection)
      .def("raycast",
           [](const ForestWorld& w, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double max_range_m,
              std::uint64_t seed, const std::vector<Primitive>& extra) -> py::object {
             RayHit hit;
             if (!w.raycast(o, d.normalized(), max_range_m, seed, hit, extra)) return py::none();
             return py::cast(hit);
           },
           py::arg("origin"), py::arg("direction"), py::arg("max_range_m") = 100.0, py::arg("ray_seed") = 0,
           py::arg("extra") = std::vector<Primitive>{}, "Closest return (RayHit) or None.")
      .def("raycast_many",
           [](const ForestWorld& w, const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& o,
              const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& d, double max_range_m,
              std::uint64_t seed) {
             if (o.rows() != d.rows()) throw InvalidArgument("raycast_many: origins and directions differ in length");
             Eigen::VectorXd range(o.rows());
             Eigen::VectorXi cls(o.rows());
             {
               py::gil_scoped_release release;
               for (Eigen::Index i = 0; i < o.rows(); ++i) {
                 RayHit hit;
                 const bool ok = w.raycast(o.row(i).transpose(), d.row(i).transpose().normalized(), max_range_m,
                                           mixSeed(seed, static_cast<std::uint64_t>(i)), hit);
                 range[i] = ok ? hit.range_m : std::numeric_limits<double>::quiet_NaN();
                 cls[i] = ok ? static_cast<int>(hit.surface_class) : static_cast<int>(SurfaceClass::None);
               }
             }
             return py::make_tuple(range, cls);
           },
           py::arg("origins"), py::arg("directions"), py::arg("max_range_m") = 100.0, py::arg("seed") = 0,
           "Ranges (NaN = no return) and SurfaceClass codes for N rays.")
      .def("ground_truth_map", &ForestWorld::groundTruthMap, py::arg("resolution_m"),
           py::call_guard<py::gil_scoped_release>(),
           "GridMap with layers terrain_height, surface_class, trunk_diameter, tree_id, obstacle, object_height, bush.")
      .def("ground_truth_json", &ForestWorld::groundTruthJson, py::arg("terrain_grid_resolution_m") = 0.5);

  py::class_<LidarModel> lidar_model(m, "LidarModel", "Spinning multi-beam LiDAR model.");
  lidar_model.def(py::init<>())
      .def_readwrite("name", &LidarModel::name)
      .def_readwrite("beams", &LidarModel::beams)
      .def_readwrite("vertical_fov_min_rad", &LidarModel::vertical_fov_min_rad)
      .def_readwrite("vertical_fov_max_rad", &LidarModel::vertical_fov_max_rad)
      .def_readwrite("horizontal_samples", &LidarModel::horizontal_samples)
      .def_readwrite("horizontal_fov_rad", &LidarModel::horizontal_fov_rad)
      .def_readwrite("min_range_m", &LidarModel::min_range_m)
      .def_readwrite("max_range_m", &LidarModel::max_range_m)
      .def_readwrite("range_noise_sigma_m", &LidarModel::range_noise_sigma_m)
      .def_readwrite("dropout_probability", &LidarModel::dropout_probability)
      .def_readwrite("rate_hz", &LidarModel::rate_hz)
      .def_static("ouster_os1_64", &LidarModel::ousterOs1_64, "The Ouster OS-1 64 of the handheld sensor module.")
      .def_static("velodyne_vlp16", &LidarModel::velodyneVlp16)
      .def_static("vlp16", &LidarModel::velodyneVlp16, "velodyne_vlp16() under a short name.")
      .def("rays_per_scan", &LidarModel::raysPerScan);
  bindings::addConfigYaml(lidar_model);

  py::enum_<ScanFrame>(m, "ScanFrame").value("SENSOR", ScanFrame::Sensor).value("WORLD", ScanFrame::World);

  py::class_<LidarScan>(m, "LidarScan")
      .def_readonly("cloud", &LidarScan::cloud)
      .def_property_readonly("surface_class", [](const LidarScan& s) { return toArray(s.surface_class); })
      .def_property_readonly("object_id", [](const LidarScan& s) { return toArray(s.object_id); })
      .def_property_readonly("beam", [](const LidarScan& s) { return toArray(s.beam); })
      .def_property_readonly("column", [](const LidarScan& s) { return toArray(s.column); })
      .def_readonly("rays_cast", &LidarScan::rays_cast);

  py::class_<LidarSimulator>(m, "LidarSimulator", "Ray casts a LidarModel against a ForestWorld.")
      .def(py::init<LidarModel>(), py::arg("model") = LidarModel::ousterOs1_64())
      .def_property_readonly("model", &LidarSimulator::model)
      .def("ray_direction", &LidarSimulator::rayDirection, py::arg("beam"), py::arg("column"))
      .def("scan",
           [](const LidarSimulator& sim, const ForestWorld& w, const Pose3& start, const py::object& end,
              std::uint64_t seed, const std::string& frame, double start_time_s,
              const std::vector<Primitive>& extra) {
             ScanOptions opt;
             opt.frame = parseFrame(frame);
             opt.start_time_s = start_time_s;
             opt.extra_primitives = extra;
             const Pose3 pose_end = end.is_none() ? start : end.cast<Pose3>();
             py::gil_scoped_release release;
             return sim.scan(w, start, pose_end, seed, opt);
           },
           py::arg("world"), py::arg("sensor_pose_start"), py::arg("sensor_pose_end") = py::none(),
           py::arg("seed") = 0, py::arg("frame") = "sensor", py::arg("start_time_s") = 0.0,
           py::arg("extra_primitives") = std::vector<Primitive>{},
           "One revolution from pose_start to pose_end (None = static). frame: 'sensor' (skewed, as a driver "
           "gives) or 'world'.");
  m.def("interpolate_pose", &interpolatePose, py::arg("a"), py::arg("b"), py::arg("s"));

  py::class_<HandheldWalkConfig> walk_cfg(m, "HandheldWalkConfig", "The handheld mapping walk (paper Sec. 3.1).");
  walk_cfg.def(py::init<>())
      .def_readwrite("lane_spacing_m", &HandheldWalkConfig::lane_spacing_m)
      .def_readwrite("border_margin_m", &HandheldWalkConfig::border_margin_m)
      .def_readwrite("walking_speed_mps", &HandheldWalkConfig::walking_speed_mps)
      .def_readwrite("sensor_height_m", &HandheldWalkConfig::sensor_height_m)
      .def_readwrite("gait_bob_amplitude_m", &HandheldWalkConfig::gait_bob_amplitude_m)
      .def_readwrite("gait_frequency_hz", &HandheldWalkConfig::gait_frequency_hz)
      .def_readwrite("sway_amplitude_rad", &HandheldWalkConfig::sway_amplitude_rad)
      .def_readwrite("sensor_pitch_rad", &HandheldWalkConfig::sensor_pitch_rad)
      .def_readwrite("keyframe_spacing_m", &HandheldWalkConfig::keyframe_spacing_m)
      .def_readwrite("trunk_clearance_m", &HandheldWalkConfig::trunk_clearance_m)
      .def_readwrite("voxel_size_m", &HandheldWalkConfig::voxel_size_m)
      .def_readwrite("drift_m_per_sqrt_m", &HandheldWalkConfig::drift_m_per_sqrt_m)
      .def_readwrite("lidar", &HandheldWalkConfig::lidar)
      .def_readwrite("seed", &HandheldWalkConfig::seed);
  bindings::addConfigYaml(walk_cfg);

  py::class_<MappingRun>(m, "MappingRun")
      .def_readonly("cloud", &MappingRun::cloud)
      .def_property_readonly("surface_class", [](const MappingRun& r) { return toArray(r.surface_class); })
      .def_readonly("trajectory", &MappingRun::trajectory)
      .def_readonly("trajectory_time_s", &MappingRun::trajectory_time_s)
      .def_readonly("rays_cast", &MappingRun::rays_cast)
      .def_readonly("raw_points", &MappingRun::raw_points)
      .def_readonly("walk_length_m", &MappingRun::walk_length_m);

  m.def("simulate_handheld_walk", &simulateHandheldWalk, py::arg("world"), py::arg("config") = HandheldWalkConfig(),
        py::arg("progress") = ProgressCallback(), py::call_guard<py::gil_scoped_release>(),
        "Simulates the handheld mapping walk; progress(stage, fraction) is called per keyframe.");
  m.def("handheld_walk_path", &handheldWalkPath, py::arg("world"), py::arg("config") = HandheldWalkConfig());
  m.def("voxel_downsample_indices", &voxelDownsampleIndices, py::arg("xyz"), py::arg("voxel_size_m"));
  m.def("mix_seed", &mixSeed, py::arg("a"), py::arg("b"));
}
