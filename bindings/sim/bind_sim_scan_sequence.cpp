// Python bindings of sim::simulateScanSequence (scan sequences with ground truth and a
// drifting odometry prior). Registered after bind_sim, whose HandheldWalkConfig it nests.
#include "bind_common.hpp"
#include "sylva/sim/scan_sequence.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::sim;

void bind_sim_scan_sequence(py::module_& m) {
  py::class_<ScanSequenceConfig> c(m, "ScanSequenceConfig", "A simulated LiDAR scan sequence (handheld walk or machine drive).");
  c.def(py::init<>())
      .def_readwrite("platform", &ScanSequenceConfig::platform)
      .def_readwrite("walk", &ScanSequenceConfig::walk)
      .def_readwrite("scan_spacing_m", &ScanSequenceConfig::scan_spacing_m)
      .def_readwrite("max_length_m", &ScanSequenceConfig::max_length_m)
      .def_readwrite("machine_speed_mps", &ScanSequenceConfig::machine_speed_mps)
      .def_readwrite("machine_sensor_x_m", &ScanSequenceConfig::machine_sensor_x_m)
      .def_readwrite("machine_sensor_z_m", &ScanSequenceConfig::machine_sensor_z_m)
      .def_readwrite("machine_fov_rad", &ScanSequenceConfig::machine_fov_rad)
      .def_readwrite("machine_lane_offset_m", &ScanSequenceConfig::machine_lane_offset_m)
      .def_readwrite("odometry_translation_noise", &ScanSequenceConfig::odometry_translation_noise)
      .def_readwrite("odometry_yaw_noise_rad_per_m", &ScanSequenceConfig::odometry_yaw_noise_rad_per_m)
      .def_readwrite("odometry_yaw_bias_rad_per_m", &ScanSequenceConfig::odometry_yaw_bias_rad_per_m)
      .def_readwrite("odometry_scale_error", &ScanSequenceConfig::odometry_scale_error)
      .def_readwrite("odometry_roll_pitch_noise_rad", &ScanSequenceConfig::odometry_roll_pitch_noise_rad)
      .def_readwrite("gyro_rate_hz", &ScanSequenceConfig::gyro_rate_hz)
      .def_readwrite("gyro_noise_density_radps_per_sqrt_hz", &ScanSequenceConfig::gyro_noise_density_radps_per_sqrt_hz)
      .def_readwrite("gyro_bias_random_walk_radps_per_sqrt_s", &ScanSequenceConfig::gyro_bias_random_walk_radps_per_sqrt_s)
      .def_readwrite("gyro_initial_bias_radps", &ScanSequenceConfig::gyro_initial_bias_radps)
      .def_readwrite("world_frame", &ScanSequenceConfig::world_frame)
      .def_readwrite("seed", &ScanSequenceConfig::seed);
  bindings::addConfigYaml(c);
  py::class_<ScanSequence>(m, "ScanSequence", "Sensor-frame scans with timestamps, ground truth and odometry.")
      .def_readonly("scans", &ScanSequence::scans)
      .def_readonly("time_s", &ScanSequence::time_s)
      .def_readonly("ground_truth", &ScanSequence::ground_truth)
      .def_readonly("ground_truth_end", &ScanSequence::ground_truth_end)
      .def_readonly("odometry", &ScanSequence::odometry)
      .def_readonly("gyro_time_s", &ScanSequence::gyro_time_s)
      .def_readonly("gyro_rate_radps", &ScanSequence::gyro_rate_radps)
      .def_readonly("sweep_duration_s", &ScanSequence::sweep_duration_s)
      .def_readonly("path_length_m", &ScanSequence::path_length_m)
      .def_readonly("rays_cast", &ScanSequence::rays_cast)
      .def("__len__", [](const ScanSequence& s) { return s.scans.size(); });
  m.def("scan_sequence_path", &scanSequencePath, py::arg("world"), py::arg("config") = ScanSequenceConfig());
  m.def("simulate_scan_sequence", &simulateScanSequence, py::arg("world"), py::arg("config") = ScanSequenceConfig(),
        py::arg("progress") = ProgressCallback(), py::call_guard<py::gil_scoped_release>());
}
