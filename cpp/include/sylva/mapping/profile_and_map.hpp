#pragma once
// The mapping step with parameters from the data, in one call: profile the cloud, choose the
// parameters (mapConfigFor), put the user's YAML over them, run the pipeline and diagnose an
// empty or mostly unknown result. `sylva map`, the Python API and the mission use this.
#include <cstdint>
#include <string>

#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/mapping/cloud_profile.hpp"
#include "sylva/mapping/map_corrections.hpp"
#include "sylva/mapping/map_pipeline.hpp"
#include "sylva/mapping/map_setup.hpp"

namespace sylva::mapping {

/// What profileAndMap / profileAndMapFile are asked for.
struct ProfileAndMapRequest {
  MapSetupRequest setup;       ///< sensor and resolution asked for ("auto", 0 = from the data)
  std::string config_yaml;     ///< YAML put over the chosen parameters (keys it names win); may be empty
  std::string config_source = "<yaml>";  ///< named in YAML errors (a file name)
  /// How the cloud is profiled. Its read_threads is taken from config_yaml's
  /// elevation.num_threads when the YAML names it, so that the profile's pass, which runs
  /// before the map's config is chosen, decodes the file on the threads the map runs on.
  CloudProfileConfig profile;
  /// profileAndMapFile decodes a compressed file (LAZ) of at most this many points once: the
  /// profile's pass keeps its coordinates (24 bytes per point, 480 MB at the default) for the
  /// map. Larger ones, and uncompressed files (read again at little cost), are streamed twice.
  std::uint64_t single_pass_max_points = 20'000'000;
};

/// A map made with the parameters chosen from its cloud, the profile and the choices.
struct ProfiledMap {
  CloudProfile profile;        ///< what the cloud looked like
  MapSetup setup;              ///< setup.config is the config the map was made with (YAML applied)
  MapPipelineResult result;    ///< result.warnings: diagnoseMap with the profile
};

/// Profiles the file at `path`, chooses the parameters, applies request.config_yaml and maps it
/// with `corrections` (may be null). IoError / InvalidArgument as profileCloudFile,
/// mapConfigFor and MapPipeline::runFromFile.
ProfiledMap profileAndMapFile(const std::string& path, const ProfileAndMapRequest& request = {},
                              const MapCorrections* corrections = nullptr, const ProgressCallback& progress = {});
/// The same for an in-memory cloud; InvalidArgument as profileCloud, mapConfigFor and
/// MapPipeline::run.
ProfiledMap profileAndMap(const PointCloud& cloud, const ProfileAndMapRequest& request = {},
                          const MapCorrections* corrections = nullptr, const ProgressCallback& progress = {});

}  // namespace sylva::mapping
