#include "sylva/mapping/profile_and_map.hpp"

namespace sylva::mapping {

namespace {

MapSetup setupFor(const CloudProfile& profile, const ProfileAndMapRequest& request) {
  MapSetup setup = mapConfigFor(profile, request.setup);
  if (!request.config_yaml.empty()) applyConfigYaml(setup.config, request.config_yaml, request.config_source);
  return setup;
}

}  // namespace

ProfiledMap profileAndMapFile(const std::string& path, const ProfileAndMapRequest& request,
                              const MapCorrections* corrections, const ProgressCallback& progress) {
  ProfiledMap out;
  if (progress) progress("profile", 0.0);
  out.profile = profileCloudFile(path, request.profile);
  if (progress) progress("profile", 1.0);
  out.setup = setupFor(out.profile, request);
  out.result = MapPipeline(out.setup.config).runFromFile(path, corrections, progress);
  out.result.warnings = diagnoseMap(out.result, out.setup.config, &out.profile);
  return out;
}

ProfiledMap profileAndMap(const PointCloud& cloud, const ProfileAndMapRequest& request,
                          const MapCorrections* corrections, const ProgressCallback& progress) {
  ProfiledMap out;
  out.profile = profileCloud(cloud, request.profile);
  out.setup = setupFor(out.profile, request);
  out.result = MapPipeline(out.setup.config).run(cloud, corrections, progress);
  out.result.warnings = diagnoseMap(out.result, out.setup.config, &out.profile);
  return out;
}

}  // namespace sylva::mapping
