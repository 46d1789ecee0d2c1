#pragma once
// Mapping parameters chosen from the data, and what to tell the user when a map comes out
// empty or mostly unknown. `sylva map`, the Python API and the mission all call these, so a
// cloud is mapped with the same parameters whichever way it comes in.
//
//   CloudProfile profile = profileCloudFile(path);
//   MapSetup setup = mapConfigFor(profile, {"auto", 0.0});    // or {"als", 1.0}
//   // the user's YAML (only the keys it names) goes on top: applyConfigYaml(setup.config, text)
//   MapPipelineResult r = MapPipeline(setup.config).runFromFile(path);
//   for (auto& w : diagnoseMap(r, setup.config, &profile)) ...   // also in r.warnings
//
// The rules, with their physical reasons, are in docs/mapping.md ("Parameters from the data").
#include <string>
#include <vector>

#include "sylva/mapping/cloud_profile.hpp"
#include "sylva/mapping/map_pipeline.hpp"

namespace sylva::mapping {

/// What the user asked of mapConfigFor: the sensor and the cell size.
struct MapSetupRequest {
  /// "auto" (the profile's geometry), "als" (airborne), "mls" or "tls" (ground-based).
  std::string sensor = "auto";
  /// Cell size asked for; 0 = the sensor's default (ground-based 0.1 m, the paper's; airborne
  /// 1 m, the usual cell of a terrain model from ALS at 1-20 points/m^2).
  double resolution_m = 0.0;

  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// The parameters mapConfigFor chose for a cloud, and why.
struct MapSetup {
  MapPipelineConfig config;            ///< the pipeline's parameters for this cloud
  std::string sensor;                  ///< "als", "mls", "tls", or "ground" when guessed as ground-based
  SensorGeometry geometry = SensorGeometry::Ground;  ///< airborne or ground-based, as mapped
  bool sensor_from_profile = true;     ///< false when the request named the sensor
  /// One sentence per parameter set from the data: what, to which value, and why.
  std::vector<std::string> choices;
};

/// Mapping parameters for a cloud with this profile. InvalidArgument for a bad request.
MapSetup mapConfigFor(const CloudProfile& profile, const MapSetupRequest& request = {});

/// Applies YAML text over an existing config: the keys it names replace the chosen values,
/// the others stay (unknown keys are an error naming `source`). Validates the result.
void applyConfigYaml(MapPipelineConfig& config, const std::string& yaml_text, const std::string& source = "<yaml>");

/// Why a map is empty or mostly unknown, and what to do: one sentence per finding (none for
/// a map whose cells with points mostly have an elevation and a known occupancy). `profile`
/// may be null; with it the advice names the cloud's density and sensor.
std::vector<std::string> diagnoseMap(const MapPipelineResult& result, const MapPipelineConfig& config,
                                     const CloudProfile* profile = nullptr);

}  // namespace sylva::mapping
