// Python bindings of sylva::perception: tree detection, stem fitting, stand mode, local map
// assembly and the self-filter. Clouds may be given as sylva.core.PointCloud or as (N, 3) arrays.
#include "bind_common.hpp"
#include "sylva/perception/known_diameter_stem.hpp"
#include "sylva/perception/local_map.hpp"
#include "sylva/perception/stand_detector.hpp"
#include "sylva/perception/stand_setup.hpp"
#include "sylva/perception/stem_fitter.hpp"
#include "sylva/perception/tree_detector.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::perception;

namespace {

// Binds every scalar/string/vector field listed by visitFields as a read-write property
// (nested sections are bound as their own classes by the caller).
template <class C>
struct PropertyBinder : FieldVisitor {
  py::class_<C>& cls;
  C* base;
  PropertyBinder(py::class_<C>& c, C* b) : cls(c), base(b) {}
  template <class T>
  void add(const char* name, T& value) {
    const std::ptrdiff_t off = reinterpret_cast<char*>(&value) - reinterpret_cast<char*>(base);
    cls.def_property(
        name, [off](const C& c) { return *reinterpret_cast<const T*>(reinterpret_cast<const char*>(&c) + off); },
        [off](C& c, const T& v) { *reinterpret_cast<T*>(reinterpret_cast<char*>(&c) + off) = v; });
  }
  void field(const char* n, double& v) override { add(n, v); }
  void field(const char* n, float& v) override { add(n, v); }
  void field(const char* n, int& v) override { add(n, v); }
  void field(const char* n, std::int64_t& v) override { add(n, v); }
  void field(const char* n, std::size_t& v) override { add(n, v); }
  void field(const char* n, bool& v) override { add(n, v); }
  void field(const char* n, std::string& v) override { add(n, v); }
  void field(const char* n, std::vector<double>& v) override { add(n, v); }
  void section(const char*, const std::function<void(FieldVisitor&)>&) override {}
};

template <class C>
py::class_<C> bindConfig(py::module_& m, const char* name, const char* doc) {
  py::class_<C> cls(m, name, doc);
  cls.def(py::init<>());
  static C prototype;
  PropertyBinder<C> binder(cls, &prototype);
  prototype.visitFields(binder);
  bindings::addConfigYaml(cls);
  return cls;
}

PointCloud asCloud(const py::object& obj) {
  if (py::isinstance<PointCloud>(obj)) return obj.cast<PointCloud>();
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(1) != 3)
    throw InvalidArgument("cloud must be a sylva.core.PointCloud or an array of shape (N, 3)");
  PointMatrix m(a.shape(0), 3);
  std::memcpy(m.data(), a.data(), sizeof(double) * static_cast<std::size_t>(a.size()));
  return PointCloud(std::move(m));
}

std::optional<Eigen::Vector2d> asXY(const py::object& obj) {
  if (obj.is_none()) return std::nullopt;
  auto v = obj.cast<std::vector<double>>();
  if (v.size() != 2) throw InvalidArgument("expected_xy must be (x, y)");
  return Eigen::Vector2d(v[0], v[1]);
}

py::dict statsDict(const DetectionStats& s) {
  py::dict d;
  d["input_points"] = s.input_points;
  d["cropped_points"] = s.cropped_points;
  d["band_points"] = s.band_points;
  d["clusters"] = s.clusters;
  d["rejected_size"] = s.rejected_size;
  d["rejected_width"] = s.rejected_width;
  d["rejected_alignment"] = s.rejected_alignment;
  d["rejected_height"] = s.rejected_height;
  d["slice_circles"] = s.slice_circles;
  d["stems"] = s.stems;
  d["rejected_short_stems"] = s.rejected_short_stems;
  d["merged_duplicates"] = s.merged_duplicates;
  d["time_s"] = s.time_s;
  return d;
}

// (N, 3) positions, DBH, heights and scores of a list of detections, offset by origin.
py::dict treeArrays(const std::vector<TreeDetection>& trees, const Eigen::Vector3d& origin) {
  const auto n = static_cast<py::ssize_t>(trees.size());
  py::array_t<double> pos({n, py::ssize_t{3}});
  py::array_t<double> dbh(n), height(n), score(n), grasp(n), stem_top(n);
  py::array_t<bool> snag(n);
  auto P = pos.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const auto& t = trees[static_cast<std::size_t>(i)];
    for (int k = 0; k < 3; ++k) P(i, k) = t.position[k] + origin[k];
    dbh.mutable_at(i) = t.dbh_m;
    height.mutable_at(i) = t.height_m;
    score.mutable_at(i) = t.score;
    grasp.mutable_at(i) = t.grasp_diameter_m;
    stem_top.mutable_at(i) = t.stem_top_m;
    snag.mutable_at(i) = t.snag;
  }
  py::dict d;
  d["positions"] = pos;
  d["dbh_m"] = dbh;
  d["height_m"] = height;
  d["score"] = score;
  d["grasp_diameter_m"] = grasp;
  d["stem_top_m"] = stem_top;
  d["snag"] = snag;
  return d;
}

// A detection as a dict of its scalar fields (the inventory's and the stem search's; not the
// fits' details), to travel between processes and be stored as JSON by sylva.region.
py::dict treeState(const TreeDetection& t) {
  py::dict d;
  d["position"] = std::vector<double>{t.position.x(), t.position.y(), t.position.z()};
  d["breast_height_xy"] = std::vector<double>{t.breast_height_xy.x(), t.breast_height_xy.y()};
  d["dbh_m"] = t.dbh_m;
  d["grasp_diameter_m"] = t.grasp_diameter_m;
  d["height_m"] = t.height_m;
  d["stem_top_m"] = t.stem_top_m;
  d["snag"] = t.snag;
  d["score"] = t.score;
  d["gravity_alignment"] = t.gravity_alignment;
  d["ellipse_semi_axes_m"] = std::vector<double>{t.ellipse_semi_axes_m.x(), t.ellipse_semi_axes_m.y()};
  d["ellipse_angle_rad"] = t.ellipse_angle_rad;
  d["num_points"] = t.num_points;
  d["num_slices"] = t.num_slices;
  d["search_slice_m"] = t.search_slice_m;
  d["fit_slice_m"] = t.fit_slice_m;
  d["source"] = static_cast<int>(t.source);
  return d;
}

TreeDetection treeFromState(const py::dict& d) {
  for (const char* k : {"position", "breast_height_xy", "dbh_m", "grasp_diameter_m", "height_m", "stem_top_m", "snag",
                        "score", "gravity_alignment", "ellipse_semi_axes_m", "ellipse_angle_rad", "num_points",
                        "num_slices", "search_slice_m", "fit_slice_m", "source"})
    if (!d.contains(k)) throw InvalidArgument(std::string("TreeDetection state: no '") + k + "'");
  auto vec = [&](const char* k, std::size_t n) {
    auto v = d[k].cast<std::vector<double>>();
    if (v.size() != n) throw InvalidArgument(std::string("TreeDetection state: ") + k + " must hold " + std::to_string(n) + " numbers");
    return v;
  };
  TreeDetection t;
  const auto p = vec("position", 3), b = vec("breast_height_xy", 2), e = vec("ellipse_semi_axes_m", 2);
  t.position = Eigen::Vector3d(p[0], p[1], p[2]);
  t.breast_height_xy = Eigen::Vector2d(b[0], b[1]);
  t.dbh_m = d["dbh_m"].cast<double>();
  t.grasp_diameter_m = d["grasp_diameter_m"].cast<double>();
  t.height_m = d["height_m"].cast<double>();
  t.stem_top_m = d["stem_top_m"].cast<double>();
  t.snag = d["snag"].cast<bool>();
  t.score = d["score"].cast<double>();
  t.gravity_alignment = d["gravity_alignment"].cast<double>();
  t.ellipse_semi_axes_m = Eigen::Vector2d(e[0], e[1]);
  t.ellipse_angle_rad = d["ellipse_angle_rad"].cast<double>();
  t.num_points = d["num_points"].cast<int>();
  t.num_slices = d["num_slices"].cast<int>();
  t.search_slice_m = d["search_slice_m"].cast<double>();
  t.fit_slice_m = d["fit_slice_m"].cast<double>();
  const int source = d["source"].cast<int>();
  if (source != 0 && source != 1) throw InvalidArgument("TreeDetection state: source must be 0 or 1");
  t.source = static_cast<DetectionSource>(source);
  return t;
}

}  // namespace

void bind_perception(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Tree detection (paper Sec. 6), stem fitting (DBH), whole-stand inventories, local map assembly.";

  bindConfig<StemFitterConfig>(m, "StemFitterConfig", "RANSAC circle fits on trunk slices.");
  bindConfig<TreeDetectorConfig>(m, "TreeDetectorConfig", "Tree detector thresholds (paper defaults).")
      .def_readwrite("stem", &TreeDetectorConfig::stem);
  bindConfig<StandDetectorConfig>(m, "StandDetectorConfig", "Tiling of the whole-stand mode.")
      .def_readwrite("detector", &StandDetectorConfig::detector);
  bindConfig<LocalMapAssemblerConfig>(m, "LocalMapAssemblerConfig", "Sweep stitching.");
  bindConfig<SelfFilterConfig>(m, "SelfFilterConfig", "Machine self-filter.");

  py::class_<CircleFit>(m, "CircleFit", "A circle fitted to a slice.")
      .def_readonly("ok", &CircleFit::ok)
      .def_readonly("centre", &CircleFit::centre)
      .def_readonly("radius_m", &CircleFit::radius_m)
      .def_readonly("diameter_m", &CircleFit::diameter_m)
      .def_readonly("height_m", &CircleFit::height_m)
      .def_readonly("num_points", &CircleFit::num_points)
      .def_readonly("num_inliers", &CircleFit::num_inliers)
      .def_readonly("inlier_ratio", &CircleFit::inlier_ratio)
      .def_readonly("arc_coverage", &CircleFit::arc_coverage)
      .def_readonly("rms_residual_m", &CircleFit::rms_residual_m)
      .def_readonly("score", &CircleFit::score)
      .def("__repr__", [](const CircleFit& c) {
        return "CircleFit(ok=" + std::string(c.ok ? "True" : "False") + ", diameter_m=" + std::to_string(c.diameter_m) +
               ", arc_coverage=" + std::to_string(c.arc_coverage) + ", score=" + std::to_string(c.score) + ")";
      });

  py::class_<EllipticSection>(m, "EllipticSection", "Elliptic stem cross-section (mean diameter, shape).")
      .def_readonly("ok", &EllipticSection::ok)
      .def_readonly("centre", &EllipticSection::centre)
      .def_readonly("mean_diameter_m", &EllipticSection::mean_diameter_m)
      .def_readonly("height_m", &EllipticSection::height_m)
      .def_readonly("ellipticity", &EllipticSection::ellipticity)
      .def_readonly("major_azimuth_rad", &EllipticSection::major_azimuth_rad)
      .def_readonly("num_inliers", &EllipticSection::num_inliers)
      .def_readonly("num_slices", &EllipticSection::num_slices)
      .def_readonly("rms_residual_m", &EllipticSection::rms_residual_m);

  py::class_<StemFit>(m, "StemFit")
      .def_readonly("breast_height", &StemFit::breast_height)
      .def_readonly("grasp_height", &StemFit::grasp_height)
      .def_readonly("slices", &StemFit::slices)
      .def_readonly("axis_ok", &StemFit::axis_ok)
      .def_readonly("base_xy", &StemFit::base_xy)
      .def_readonly("lean_per_m", &StemFit::lean_per_m)
      .def_readonly("breast_section", &StemFit::breast_section)
      .def_readonly("grasp_section", &StemFit::grasp_section)
      .def_property_readonly("dbh_m", &StemFit::dbh_m)
      .def_property_readonly("grasp_diameter_m", &StemFit::graspDiameter,
                             "Grasp-height diameter in m: the elliptic section's, else the circle's, else NaN.");

  py::class_<StemFitter>(m, "StemFitter", "RANSAC (PCL SACMODEL_CIRCLE2D) + geometric refinement on slices.")
      .def(py::init<const StemFitterConfig&>(), py::arg("config") = StemFitterConfig{})
      .def_property_readonly("config", &StemFitter::config)
      .def("fit_circle", [](const StemFitter& f, const Eigen::MatrixXd& xy) { return f.fitCircle(xy); }, py::arg("points"),
           "Fits a circle to the x-y of an (N, 2) or (N, 3) array.")
      .def("fit_stem",
           [](const StemFitter& f, const py::object& cloud, const std::vector<double>& heights, double lo, double hi,
              double spacing) { return f.fitStem(asCloud(cloud).xyz(), heights, lo, hi, spacing); },
           py::arg("points"), py::arg("heights"), py::arg("min_height_m") = 0.3, py::arg("max_height_m") = 3.0,
           py::arg("slice_spacing_m") = 0.25, "Fits a stem from points and their heights above ground.");

  bindConfig<KnownDiameterStemConfig>(m, "KnownDiameterStemConfig", "Axis fit of a stem of known diameter.");
  py::class_<KnownDiameterStemFit>(m, "KnownDiameterStemFit", "Axis of a stem of known diameter.")
      .def_readonly("ok", &KnownDiameterStemFit::ok)
      .def_readonly("why", &KnownDiameterStemFit::why)
      .def_readonly("base_xy", &KnownDiameterStemFit::base_xy)
      .def_readonly("lean_per_m", &KnownDiameterStemFit::lean_per_m)
      .def_readonly("ground_z_m", &KnownDiameterStemFit::ground_z_m)
      .def_readonly("band_points", &KnownDiameterStemFit::band_points)
      .def_readonly("inliers", &KnownDiameterStemFit::inliers)
      .def_readonly("arc_coverage", &KnownDiameterStemFit::arc_coverage)
      .def_readonly("rms_residual_m", &KnownDiameterStemFit::rms_residual_m)
      .def_readonly("shadowed_points", &KnownDiameterStemFit::shadowed_points)
      .def_readonly("candidates", &KnownDiameterStemFit::candidates)
      .def("centre_at", &KnownDiameterStemFit::centreAt, py::arg("height_above_ground_m"));
  m.def(
      "fit_stem_with_known_diameter",
      [](const py::object& cloud, const Eigen::Vector2d& seed, double seed_height_m, const Eigen::Vector2d& viewpoint,
         double diameter_m, const KnownDiameterStemConfig& config) {
        return fitStemWithKnownDiameter(asCloud(cloud).xyz(), seed, seed_height_m, viewpoint, diameter_m, config);
      },
      py::arg("points"), py::arg("seed_xy"), py::arg("seed_height_m"), py::arg("viewpoint_xy"), py::arg("diameter_m"),
      py::arg("config") = KnownDiameterStemConfig{},
      "Axis of a stem of known diameter near seed_xy, the axis' x-y at seed_height_m above the ground (0 for the "
      "stand detection's positions; gravity-aligned points; viewpoint_xy: where the sensors looked from).");

  py::class_<TreeDetection>(m, "TreeDetection", "One detected tree (stored coordinates of the input cloud).")
      .def_readonly("position", &TreeDetection::position)
      .def_readonly("breast_height_xy", &TreeDetection::breast_height_xy)
      .def_readonly("dbh_m", &TreeDetection::dbh_m)
      .def_readonly("grasp_diameter_m", &TreeDetection::grasp_diameter_m)
      .def_readonly("height_m", &TreeDetection::height_m)
      .def_readonly("stem_top_m", &TreeDetection::stem_top_m)
      .def_readonly("snag", &TreeDetection::snag)
      .def_property_readonly("tree_class", [](const TreeDetection& t) { return treeClassName(t); },
                             "\"snag\" or \"tree\": the inventory files' class column.")
      .def_readonly("score", &TreeDetection::score)
      .def_readonly("gravity_alignment", &TreeDetection::gravity_alignment)
      .def_readonly("ellipse_semi_axes_m", &TreeDetection::ellipse_semi_axes_m)
      .def_readonly("ellipse_angle_rad", &TreeDetection::ellipse_angle_rad)
      .def_readonly("num_points", &TreeDetection::num_points)
      .def_readonly("num_slices", &TreeDetection::num_slices)
      .def_readonly("search_slice_m", &TreeDetection::search_slice_m)
      .def_readonly("fit_slice_m", &TreeDetection::fit_slice_m)
      .def_property_readonly("source", [](const TreeDetection& t) { return detectionSourceName(t.source); })
      .def_readonly("dbh_fit", &TreeDetection::dbh_fit)
      .def_readonly("grasp_fit", &TreeDetection::grasp_fit)
      .def_readonly("dbh_section", &TreeDetection::dbh_section)
      .def("to_dict", &treeState, "The scalar fields as a dict (not the fits' details).")
      .def_static("from_dict", &treeFromState, py::arg("state"), "A detection with the fields of to_dict().")
      .def(py::pickle(&treeState, &treeFromState))
      .def("__repr__", [](const TreeDetection& t) {
        return "TreeDetection(x=" + std::to_string(t.position.x()) + ", y=" + std::to_string(t.position.y()) +
               ", dbh_m=" + std::to_string(t.dbh_m) + ", source=" + detectionSourceName(t.source) + ")";
      });

  py::class_<DetectionResult>(m, "DetectionResult")
      .def_property_readonly("status", [](const DetectionResult& r) { return detectionStatusName(r.status); })
      .def_readonly("trees", &DetectionResult::trees)
      .def_readonly("target_index", &DetectionResult::target_index)
      .def_property_readonly("target", [](const DetectionResult& r) -> py::object {
        return r.target() ? py::cast(*r.target()) : py::none();
      })
      .def_property_readonly("stats", [](const DetectionResult& r) { return statsDict(r.stats); })
      .def("arrays", [](const DetectionResult& r) { return treeArrays(r.trees, Eigen::Vector3d::Zero()); },
           "dict of numpy arrays: positions (N, 3), dbh_m, height_m, score, grasp_diameter_m.");

  py::class_<GroundGrid>(m, "GroundGrid",
                         "Coarse ground model for height normalisation (k-th lowest point per cell, slope-aware).")
      .def_static(
          "build",
          [](const py::object& points, double cell_m, int kth_lowest, double max_step_m) {
            const PointCloud c = asCloud(points);
            require(!c.empty(), "GroundGrid.build: the point cloud is empty");
            return GroundGrid::build(c.xyz(), cell_m, kth_lowest, max_step_m);
          },
          py::arg("points"), py::arg("cell_m") = 1.0, py::arg("kth_lowest") = 3, py::arg("max_step_m") = 0.6)
      .def_static("flat", &GroundGrid::flat, py::arg("z"))
      .def("height", &GroundGrid::height, py::arg("x"), py::arg("y"))
      .def("heights_above_ground",
           [](const GroundGrid& g, const py::object& points) {
             const PointCloud c = asCloud(points);
             const std::vector<double> h = g.heightsAboveGround(c.xyz());
             return py::array_t<double>(static_cast<py::ssize_t>(h.size()), h.data());
           },
           py::arg("points"), "Height above the ground of every point (stored coordinates).")
      .def_property_readonly("cell_size", &GroundGrid::cellSize);

  py::class_<TreeDetector>(m, "TreeDetector", "Trunk detector for local maps (paper Sec. 6) with stem search.")
      .def(py::init<const TreeDetectorConfig&>(), py::arg("config") = TreeDetectorConfig{})
      .def_property_readonly("config", &TreeDetector::config)
      .def("detect",
           [](const TreeDetector& d, const py::object& cloud, const py::object& expected_xy,
              const py::object& to_gravity) {
             Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
             if (!to_gravity.is_none()) t.matrix() = to_gravity.cast<Eigen::Matrix4d>();
             PointCloud c = asCloud(cloud);
             auto xy = asXY(expected_xy);
             py::gil_scoped_release release;
             return d.detect(c, xy, t);
           },
           py::arg("cloud"), py::arg("expected_xy") = py::none(), py::arg("cloud_to_gravity") = py::none(),
           "Detects trees; cloud_to_gravity is a 4x4 matrix (identity when None).");

  py::class_<StandDetectionResult>(m, "StandDetectionResult")
      .def(py::init([](std::vector<TreeDetection> trees, const Eigen::Vector3d& origin, const std::string& crs_wkt,
                       std::size_t points) {
             StandDetectionResult r;
             r.trees = std::move(trees);
             r.origin = origin;
             r.crs_wkt = crs_wkt;
             r.points = points;
             return r;
           }),
           py::arg("trees"), py::arg("origin") = Eigen::Vector3d::Zero().eval(), py::arg("crs_wkt") = "",
           py::arg("points") = 0, "A result of trees found otherwise (a regional job's), for the writers and the diagnosis.")
      .def_readonly("trees", &StandDetectionResult::trees)
      .def_readonly("origin", &StandDetectionResult::origin)
      .def_readonly("crs_wkt", &StandDetectionResult::crs_wkt)
      .def_readonly("points", &StandDetectionResult::points)
      .def_readonly("tiles", &StandDetectionResult::tiles)
      .def_readonly("strips", &StandDetectionResult::strips)
      .def_readonly("time_s", &StandDetectionResult::time_s)
      .def("arrays", [](const StandDetectionResult& r) { return treeArrays(r.trees, r.origin); },
           "dict of numpy arrays in absolute coordinates (origin added).")
      .def("write_csv", [](const StandDetectionResult& r, const std::string& p) { writeTreesCsv(p, r.trees, r.origin); },
           py::arg("path"), "The trees as write_trees_csv writes them (absolute coordinates); OSError when unwritable.")
      .def("write_geojson",
           [](const StandDetectionResult& r, const std::string& p) { writeTreesGeoJson(p, r.trees, r.origin, r.crs_wkt); },
           py::arg("path"), "The trees as write_trees_geojson writes them, with the file's crs_wkt.");

  py::class_<StandTileGrid>(m, "StandTileGrid", "The tile grid of a stand detection (stored coordinates).")
      .def(py::init([](const Eigen::Vector2d& min, int nx, int ny, double size) {
             require(nx >= 1 && ny >= 1 && size > 0, "StandTileGrid: nx, ny must be >= 1 and size > 0");
             return StandTileGrid{min, nx, ny, size};
           }),
           py::arg("min"), py::arg("nx"), py::arg("ny"), py::arg("size"))
      .def_readonly("min", &StandTileGrid::min)
      .def_readonly("nx", &StandTileGrid::nx)
      .def_readonly("ny", &StandTileGrid::ny)
      .def_readonly("size", &StandTileGrid::size);
  auto candidateState = [](const StandTileCandidate& c) {
    py::dict d = treeState(c.det);
    d["tile"] = c.tile;
    d["in_core"] = c.in_core;
    return d;
  };
  auto candidateFromState = [](const py::dict& d) {
    StandTileCandidate c;
    c.det = treeFromState(d);
    c.tile = d["tile"].cast<std::size_t>();
    c.in_core = d["in_core"].cast<bool>();
    return c;
  };
  py::class_<StandTileCandidate>(m, "StandTileCandidate", "A detection of one stand tile in or near its core.")
      .def_readonly("det", &StandTileCandidate::det)
      .def_readonly("tile", &StandTileCandidate::tile)
      .def_readonly("in_core", &StandTileCandidate::in_core)
      .def("to_dict", candidateState, "The detection's to_dict() with tile and in_core.")
      .def_static("from_dict", candidateFromState, py::arg("state"), "A candidate with the fields of to_dict().")
      .def(py::pickle(candidateState, candidateFromState));
  m.def(
      "resolve_stand_borders",
      [](std::vector<StandTileCandidate> c, double merge_distance_m) {
        return resolveStandBorders(std::move(c), merge_distance_m);
      },
      py::arg("candidates"), py::arg("merge_distance_m"),
      "The stand's trees from its tiles' candidates: each tree once (the detector's border rule).");

  py::class_<StandDetector>(m, "StandDetector", "Whole-stand detection in overlapping tiles (TBB).")
      .def(py::init<const StandDetectorConfig&>(), py::arg("config") = StandDetectorConfig{})
      .def_property_readonly("config", &StandDetector::config)
      .def("detect",
           [](const StandDetector& d, const py::object& cloud) {
             PointCloud c = asCloud(cloud);
             py::gil_scoped_release release;
             return d.detect(c);
           },
           py::arg("cloud"))
      .def("detect_file",
           [](const StandDetector& d, const std::string& path) {
             py::gil_scoped_release release;
             return d.detectFile(path);
           },
           py::arg("path"), "Reads (streaming when large) and detects a point cloud file.")
      .def("tile_grid", &StandDetector::tileGrid, py::arg("min"), py::arg("max"),
           py::arg("origin") = Eigen::Vector3d::Zero().eval(),
           "The tile grid over stored bounds of a cloud with this origin (the grid detect() lays).")
      .def(
          "detect_tiles",
          [](const StandDetector& d, const py::object& cloud, const StandTileGrid& grid, int col0, int col1, int row0,
             int row1, int threads) {
            PointCloud c = asCloud(cloud);
            py::gil_scoped_release release;
            return d.detectTiles(c, grid, col0, col1, row0, row1, threads);
          },
          py::arg("cloud"), py::arg("grid"), py::arg("col0"), py::arg("col1"), py::arg("row0"), py::arg("row1"),
          py::arg("threads") = 0,
          "Candidates of the tiles [col0, col1) x [row0, row1) of grid from a cloud holding their points plus the "
          "overlap; resolve_stand_borders of every tile's candidates is detect()'s result.");

  py::class_<StandSetupRequest>(m, "StandSetupRequest", "Sensor asked for (\"auto\" = from the data).")
      .def(py::init([](const std::string& sensor) {
             StandSetupRequest r;
             r.sensor = sensor;
             r.validate();
             return r;
           }),
           py::arg("sensor") = "auto")
      .def_readwrite("sensor", &StandSetupRequest::sensor, "\"auto\", \"als\", \"mls\" or \"tls\"")
      .def("validate", &StandSetupRequest::validate);
  py::class_<StandSetup>(m, "StandSetup", "Stand-detection parameters chosen from a cloud's profile, with the reasons.")
      .def_readonly("config", &StandSetup::config)
      .def_readonly("sensor", &StandSetup::sensor)
      .def_readonly("geometry", &StandSetup::geometry)
      .def_readonly("sensor_from_profile", &StandSetup::sensor_from_profile)
      .def_readonly("choices", &StandSetup::choices);
  m.def("stand_detector_config_for", &standDetectorConfigFor, py::arg("profile"),
        py::arg("request") = StandSetupRequest(), py::arg("base") = StandDetectorConfig(),
        "Stand-detection parameters for a cloud with this profile (sylva.mapping.profile_cloud).");
  m.def("apply_stand_config_yaml",
        py::overload_cast<StandDetectorConfig&, const std::string&, const std::string&>(&applyConfigYaml),
        py::arg("config"), py::arg("yaml_text"), py::arg("source") = "<yaml>",
        "Applies YAML over a StandDetectorConfig: the keys it names replace the values, the others stay.");
  m.def("diagnose_stand_detection", &diagnoseStandDetection, py::arg("result"), py::arg("setup"), py::arg("profile"),
        py::arg("few_trees_per_ha") = 30.0, "Why a stand detection found nothing or very little, and what to do.");
  py::class_<StandDetectionRequest>(m, "StandDetectionRequest", "What profile_and_detect needs besides the cloud.")
      .def(py::init<>())
      .def_readwrite("setup", &StandDetectionRequest::setup)
      .def_readwrite("config_yaml", &StandDetectionRequest::config_yaml)
      .def_readwrite("config_source", &StandDetectionRequest::config_source)
      .def_readwrite("single_pass_max_points", &StandDetectionRequest::single_pass_max_points)
      .def_readwrite("picture_max_points", &StandDetectionRequest::picture_max_points);
  py::class_<ProfiledStandDetection>(m, "ProfiledStandDetection",
                                     "A stand detection with parameters from the data: profile, setup, result, warnings.")
      .def_readonly("profile", &ProfiledStandDetection::profile)
      .def_readonly("setup", &ProfiledStandDetection::setup)
      .def_readonly("result", &ProfiledStandDetection::result)
      .def_readonly("warnings", &ProfiledStandDetection::warnings)
      .def_readonly("picture_xyz", &ProfiledStandDetection::picture_xyz)
      .def_readonly("file_passes", &ProfiledStandDetection::file_passes);
  m.def("profile_and_detect_file", &profileAndDetectFile, py::arg("path"),
        py::arg("request") = StandDetectionRequest(), py::arg("progress") = ProgressCallback(),
        py::call_guard<py::gil_scoped_release>(),
        "Profiles the file, chooses the parameters, applies request.config_yaml, detects the stand and diagnoses.");
  m.def(
      "profile_and_detect",
      [](const py::object& cloud, const StandDetectionRequest& request, const ProgressCallback& progress) {
        const PointCloud c = asCloud(cloud);
        py::gil_scoped_release release;
        return profileAndDetect(c, request, progress);
      },
      py::arg("cloud"), py::arg("request") = StandDetectionRequest(), py::arg("progress") = ProgressCallback(),
      "profile_and_detect_file for an in-memory cloud (PointCloud or (N, 3) array).");

  m.def("write_trees_csv", [](const std::string& p, const std::vector<TreeDetection>& t, const Eigen::Vector3d& o) {
    writeTreesCsv(p, t, o);
  }, py::arg("path"), py::arg("trees"), py::arg("origin") = Eigen::Vector3d::Zero().eval());
  m.def("write_trees_geojson",
        [](const std::string& p, const std::vector<TreeDetection>& t, const Eigen::Vector3d& o, const std::string& crs) {
          writeTreesGeoJson(p, t, o, crs);
        },
        py::arg("path"), py::arg("trees"), py::arg("origin") = Eigen::Vector3d::Zero().eval(), py::arg("crs_wkt") = "",
        "GeoJSON FeatureCollection of the trees (stored coordinates + origin), crs_wkt recorded when given; OSError "
        "when unwritable.");

  py::class_<SweepScan>(m, "SweepScan", "One scan of the sweep (sensor frame) with the joint state.")
      .def(py::init<>())
      .def_property("points", [](const SweepScan& s) { return s.points; },
                    [](SweepScan& s, const py::object& c) { s.points = asCloud(c); })
      .def_readwrite("sensor", &SweepScan::sensor)
      .def_readwrite("chassis_roll_rad", &SweepScan::chassis_roll_rad)
      .def_readwrite("chassis_pitch_rad", &SweepScan::chassis_pitch_rad)
      .def_readwrite("cabin_yaw_rad", &SweepScan::cabin_yaw_rad)
      .def_readwrite("cabin_yaw_rate_radps", &SweepScan::cabin_yaw_rate_radps)
      .def_readwrite("cabin_yaw_stamp_s", &SweepScan::cabin_yaw_stamp_s);

  py::class_<LocalMapAssembler>(m, "LocalMapAssembler", "Stitches sweep scans from joint states (ICP fallback).")
      .def(py::init<const LocalMapAssemblerConfig&>(), py::arg("config") = LocalMapAssemblerConfig{})
      .def("set_sensor_extrinsic",
           [](LocalMapAssembler& a, const std::string& s, const Eigen::Matrix4d& m4) {
             Eigen::Isometry3d t;
             t.matrix() = m4;
             a.setSensorExtrinsic(s, t);
           },
           py::arg("sensor"), py::arg("cabin_T_sensor"))
      .def("sensor_pose",
           [](const LocalMapAssembler& a, const std::string& s, double r, double p, double y) {
             return Eigen::Matrix4d(a.sensorPose(s, r, p, y).matrix());
           },
           py::arg("sensor"), py::arg("roll_rad"), py::arg("pitch_rad"), py::arg("yaw_rad"))
      .def("assemble", [](const LocalMapAssembler& a, const std::vector<SweepScan>& scans) {
        LocalMapReport rep;
        PointCloud c = a.assemble(scans, &rep);
        py::dict d;
        d["scans"] = rep.scans;
        d["scans_by_icp"] = rep.scans_by_icp;
        d["points_in"] = rep.points_in;
        d["points_out"] = rep.points_out;
        return py::make_tuple(c, d);
      }, py::arg("scans"), "Returns (cloud, report dict).");

  py::class_<BodyShape>(m, "BodyShape", "A box or cylinder of the machine body in the base frame.")
      .def_static("box",
                  [](const std::string& n, const Eigen::Matrix4d& pose, const Eigen::Vector3d& he) {
                    Eigen::Isometry3d t;
                    t.matrix() = pose;
                    return BodyShape::box(n, t, he);
                  },
                  py::arg("name"), py::arg("pose"), py::arg("half_extents_m"))
      .def_static("cylinder", &BodyShape::cylinder, py::arg("name"), py::arg("a"), py::arg("b"), py::arg("radius_m"))
      .def_readonly("name", &BodyShape::name)
      .def("contains", &BodyShape::contains, py::arg("point"), py::arg("padding_m") = 0.0);

  py::class_<SelfFilter>(m, "SelfFilter", "Removes points on the machine body.")
      .def(py::init<const SelfFilterConfig&>(), py::arg("config") = SelfFilterConfig{})
      .def("set_shapes", &SelfFilter::setShapes, py::arg("shapes"))
      .def("keep_mask", [](const SelfFilter& f, const py::object& c) { return f.keepMask(asCloud(c)); }, py::arg("cloud"))
      .def("filter", [](const SelfFilter& f, const py::object& c) {
        auto r = f.filter(asCloud(c));
        return py::make_tuple(r.cloud, r.removed);
      }, py::arg("cloud"), "Returns (filtered cloud, number removed).");
}
