#pragma once
// Stand-detection parameters chosen from the data, and what to tell the user when a stand
// detection finds nothing or very little. `sylva detect`, the Python API and the mission's
// stand detection call these, with the same cloud profile `sylva map` uses
// (sylva::mapping::profileCloud), so a cloud is read the same way by both.
//
//   mapping::CloudProfile profile = mapping::profileCloudFile(path);
//   StandSetup setup = standDetectorConfigFor(profile, {"auto"});   // or {"tls"}
//   StandDetectionResult r = StandDetector(setup.config).detectFile(path);
//   for (auto& w : diagnoseStandDetection(r, setup, &profile)) ...
//
// What depends on the data and why (docs/detection.md, "Parameters from the data"):
//  * the ground: z already height above ground -> the plane z = 0 (a ground grid would take
//    the lowest returns of a cloud without ground points, stem bases and shrubs, for ground);
//    otherwise a ground grid whose cells hold about a dozen ground returns;
//  * the sensor is recorded (airborne scans rarely sample trunks: the diagnosis says so).
// The stem search itself needs no density parameter: it runs at several slab thicknesses
// and each stem is fitted with slices as thick as its own point density requires.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/mapping/cloud_profile.hpp"
#include "sylva/perception/stand_detector.hpp"

namespace sylva::perception {

/// What the caller asks of the parameter choice.
struct StandSetupRequest {
  /// "auto" (the profile's geometry), "als" (airborne), "mls" or "tls" (ground-based).
  std::string sensor = "auto";
  /// Throws InvalidArgument for an unknown sensor.
  void validate() const;
};

/// The parameters chosen for a cloud and why.
struct StandSetup {
  StandDetectorConfig config;  ///< the chosen configuration
  std::string sensor;  ///< "als", "mls", "tls", or "ground" when guessed as ground-based
  mapping::SensorGeometry geometry = mapping::SensorGeometry::Ground;  ///< airborne or ground-based, as used
  bool sensor_from_profile = true;  ///< false when the request named the sensor
  /// One sentence per parameter set from the data: what, to which value, and why.
  std::vector<std::string> choices;
};

/// Stand-detection parameters for a cloud with this profile, over `base` (the defaults, or a
/// user's config whose ground the data then set). InvalidArgument for a bad request.
StandSetup standDetectorConfigFor(const mapping::CloudProfile& profile, const StandSetupRequest& request = {},
                                  const StandDetectorConfig& base = {});

/// Applies YAML text over an existing config: the keys it names replace the chosen values,
/// the others stay (unknown keys are an error naming `source`). Validates the result.
void applyConfigYaml(StandDetectorConfig& config, const std::string& yaml_text, const std::string& source = "<yaml>");

/// Why a stand detection found nothing or very little (fewer than `few_trees_per_ha` trees
/// per hectare of the profile's occupied area; forests hold hundreds to thousands), and
/// what to do: one sentence per finding, none for a plausible result.
std::vector<std::string> diagnoseStandDetection(const StandDetectionResult& result, const StandSetup& setup,
                                                const mapping::CloudProfile& profile, double few_trees_per_ha = 30.0);

/// What profileAndDetect / profileAndDetectFile need besides the cloud.
struct StandDetectionRequest {
  StandSetupRequest setup;  ///< the sensor asked for
  /// YAML of StandDetectorConfig keys that override the parameters chosen from the data.
  std::string config_yaml;
  std::string config_source = "<yaml>";  ///< named in errors about config_yaml
  /// profileAndDetectFile decodes a compressed file (LAZ) of at most this many points once:
  /// the profile's pass keeps its coordinates (24 bytes per point, 480 MB at the default, as
  /// sylva map) for the detection, which needs the profile's parameters before it starts.
  /// Larger ones, and uncompressed files (read again at little cost), are read twice.
  std::uint64_t single_pass_max_points = 20'000'000;
  /// About this many points of the cloud, every k-th in file order, kept by the profile's
  /// pass for a picture of the stand (sylva detect's PNG); 0: none.
  std::size_t picture_max_points = 0;
};

/// A stand detection made with parameters from the data: the profile, what was chosen and
/// why, the result, and the diagnosis when it found nothing or very little.
struct ProfiledStandDetection {
  mapping::CloudProfile profile;  ///< the cloud's profile (sylva::mapping::profileCloud)
  StandSetup setup;               ///< the parameters chosen from it (the request's YAML applied)
  StandDetectionResult result;    ///< the trees
  std::vector<std::string> warnings;  ///< diagnoseStandDetection's sentences; empty for a plausible result
  /// Every k-th point of the file (k = max(1, points / picture_max_points)), in source
  /// coordinates (stored + origin), when the request asked for a picture; empty otherwise.
  PointMatrix picture_xyz = PointMatrix(0, 3);
  /// Passes over the file: 1 when the profile's pass kept the points, else 1 + result.strips
  /// (0 for an in-memory cloud).
  int file_passes = 0;
};

/// profileCloud -> standDetectorConfigFor -> the request's YAML on top -> StandDetector::detect
/// -> diagnoseStandDetection, in one call (the CLI, the Python API and the mission's stand
/// detection use this). InvalidArgument as those functions.
ProfiledStandDetection profileAndDetect(const PointCloud& cloud, const StandDetectionRequest& request = {},
                                        const ProgressCallback& progress = {});
/// The same on a file: streamed for the profile, then read again for the detection unless
/// it is a LAZ of at most request.single_pass_max_points points (then decoded once). IoError
/// for a bad file.
ProfiledStandDetection profileAndDetectFile(const std::string& path, const StandDetectionRequest& request = {},
                                            const ProgressCallback& progress = {});

}  // namespace sylva::perception
