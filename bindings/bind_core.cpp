// Python bindings of sylva::core: poses, point clouds, polygons, logging.
#include <cstring>

#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/polygon.hpp"
#include "sylva/core/pose.hpp"

namespace py = pybind11;
using namespace sylva;

namespace {

PointCloud cloudFromArray(const py::array_t<double, py::array::c_style | py::array::forcecast>& xyz) {
  if (xyz.ndim() != 2 || xyz.shape(1) != 3) {
    throw InvalidArgument("PointCloud: xyz must have shape (N, 3), got ndim=" + std::to_string(xyz.ndim()) +
                          (xyz.ndim() == 2 ? " shape[1]=" + std::to_string(xyz.shape(1)) : std::string()));
  }
  PointMatrix m(xyz.shape(0), 3);
  std::memcpy(m.data(), xyz.data(), sizeof(double) * static_cast<std::size_t>(xyz.size()));
  return PointCloud(std::move(m));
}

}  // namespace

void bind_core(py::module_& root, py::module_& m) {
  m.doc() = "Poses, point clouds, polygons, errors and logging.";

  py::class_<Pose2>(m, "Pose2", "A pose in the plane: x, y (m) and yaw (rad).")
      .def(py::init<>())
      .def(py::init<double, double, double>(), py::arg("x"), py::arg("y"), py::arg("yaw_rad") = 0.0)
      .def_readwrite("x", &Pose2::x)
      .def_readwrite("y", &Pose2::y)
      .def_readwrite("yaw_rad", &Pose2::yaw_rad)
      .def("inverse", &Pose2::inverse)
      .def("transform", &Pose2::transform, py::arg("point"))
      .def("__mul__", &Pose2::operator*)
      .def("to_tuple", [](const Pose2& p) { return py::make_tuple(p.x, p.y, p.yaw_rad); }, "(x, y, yaw_rad).")
      .def("__repr__", [](const Pose2& p) {
        return "Pose2(x=" + std::to_string(p.x) + ", y=" + std::to_string(p.y) + ", yaw_rad=" +
               std::to_string(p.yaw_rad) + ")";
      });

  py::class_<Pose3>(m, "Pose3", "A pose in space: translation and unit quaternion (w, x, y, z).")
      .def(py::init<>())
      .def_static("from_rpy", &Pose3::fromRpy, py::arg("translation"), py::arg("roll_rad"), py::arg("pitch_rad"),
                  py::arg("yaw_rad"))
      .def_static("from_matrix", [](const Eigen::Matrix4d& t) {
        Eigen::Isometry3d iso;
        iso.matrix() = t;
        return Pose3(iso);
      }, py::arg("matrix"), "From a 4 x 4 homogeneous transform (its rotation part must be a rotation).")
      .def_readwrite("translation", &Pose3::translation)
      .def_property("quaternion_wxyz",
                    [](const Pose3& p) { return Eigen::Vector4d(p.rotation.w(), p.rotation.x(), p.rotation.y(), p.rotation.z()); },
                    [](Pose3& p, const Eigen::Vector4d& q) { p.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized(); },
                    "The rotation as a unit quaternion (w, x, y, z); set values are normalised.")
      .def("matrix", [](const Pose3& p) { return Eigen::Matrix4d(p.isometry().matrix()); },
           "The pose as a 4 x 4 homogeneous transform.")
      .def("rpy", &Pose3::rpy)
      .def("inverse", &Pose3::inverse)
      .def("transform", &Pose3::transform, py::arg("point"))
      .def("to_pose2", &Pose3::toPose2)
      .def("__mul__", &Pose3::operator*);

  m.def("wrap_angle", &wrapAngle, py::arg("angle_rad"), "Wraps an angle to (-pi, pi].");

  py::class_<PointCloud>(m, "PointCloud",
                         "Points as an (N, 3) float64 array (xyz, a view without copy) plus optional "
                         "attributes; true coordinates are origin + xyz.")
      .def(py::init<>())
      .def(py::init(&cloudFromArray), py::arg("xyz"))
      .def("__len__", &PointCloud::size)
      .def_property(
          "xyz", [](PointCloud& c) -> PointMatrix& { return c.xyz(); },
          [](PointCloud& c, const py::array_t<double, py::array::c_style | py::array::forcecast>& a) {
            PointCloud tmp = cloudFromArray(a);
            if (tmp.size() != c.size() && (c.hasIntensity() || c.hasClassification() || c.hasReturnNumber() ||
                                           c.hasTimestamp())) {
              throw InvalidArgument("PointCloud.xyz: new coordinates have " + std::to_string(tmp.size()) +
                                    " points but the attributes have " + std::to_string(c.size()));
            }
            c.xyz() = std::move(tmp.xyz());
          },
          py::return_value_policy::reference_internal)
      .def_property("origin", &PointCloud::origin, &PointCloud::setOrigin)
      .def_readwrite("intensity", &PointCloud::intensity)
      .def_readwrite("classification", &PointCloud::classification)
      .def_readwrite("return_number", &PointCloud::return_number)
      .def_readwrite("timestamp", &PointCloud::timestamp)
      .def("validate", &PointCloud::validate, py::arg("name") = "point cloud")
      .def("select", py::overload_cast<const std::vector<std::size_t>&>(&PointCloud::select, py::const_),
           py::arg("indices"))
      .def("select_mask", py::overload_cast<const std::vector<bool>&>(&PointCloud::select, py::const_),
           py::arg("mask"), "Keeps the points whose mask entry is true, in order (attributes follow).")
      .def("append", &PointCloud::append, py::arg("other"))
      .def("bounds", [](const PointCloud& c) {
        Eigen::Vector3d lo, hi;
        c.bounds(lo, hi);
        return py::make_tuple(lo, hi);
      });

  py::class_<Polygon2>(m, "Polygon2", "A simple polygon in the plane, vertices in order.")
      .def(py::init<>())
      .def(py::init<std::vector<Eigen::Vector2d>>(), py::arg("vertices"))
      .def_static("rectangle", &Polygon2::rectangle, py::arg("length_x_m"), py::arg("width_y_m"),
                  py::arg("centre") = Eigen::Vector2d::Zero())
      .def_static("circle", &Polygon2::circle, py::arg("centre"), py::arg("radius_m"), py::arg("segments") = 32)
      .def_property_readonly("vertices", &Polygon2::vertices)
      .def("contains", &Polygon2::contains, py::arg("point"))
      .def("area", &Polygon2::area)
      .def("transformed", &Polygon2::transformed, py::arg("pose"))
      .def("validate", &Polygon2::validate, py::arg("name") = "polygon");

  py::enum_<LogLevel>(m, "LogLevel")
      .value("DEBUG", LogLevel::Debug)
      .value("INFO", LogLevel::Info)
      .value("WARNING", LogLevel::Warning)
      .value("ERROR", LogLevel::Error)
      .value("OFF", LogLevel::Off);
  m.def("set_log_level", &setLogLevel, py::arg("level"));
  root.attr("Pose2") = m.attr("Pose2");
  root.attr("Pose3") = m.attr("Pose3");
  root.attr("PointCloud") = m.attr("PointCloud");
  root.attr("Polygon2") = m.attr("Polygon2");
}
