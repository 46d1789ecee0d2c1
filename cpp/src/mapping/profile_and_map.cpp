#include "sylva/mapping/profile_and_map.hpp"

#include <utility>
#include <vector>

#include "sylva/io/point_cloud_io.hpp"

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
  const io::CloudInfo header = io::PointCloudReader::open(path)->info();
  const bool single_pass = header.format == io::CloudFormat::Laz && header.point_count_known &&
                           header.point_count <= request.single_pass_max_points;
  if (!single_pass) {
    out.profile = profileCloudFile(path, request.profile);
    if (progress) progress("profile", 1.0);
    out.setup = setupFor(out.profile, request);
    out.result = MapPipeline(out.setup.config).runFromFile(path, corrections, progress);
  } else {
    // The parameters depend on the profile, so the map can only start once the whole file is
    // profiled: keep the coordinates rather than decode the file a second time.
    std::vector<PointCloud> kept;
    io::CloudInfo info;
    out.profile = profileCloudFile(path, request.profile, [&](PointCloud& chunk) {
      PointCloud xyz(chunk.xyz());
      xyz.setOrigin(chunk.origin());
      kept.push_back(std::move(xyz));
    }, &info);
    if (progress) progress("profile", 1.0);
    out.setup = setupFor(out.profile, request);
    std::size_t next = 0;
    out.result = MapPipeline(out.setup.config).runFromChunks(info, [&](PointCloud& c) -> std::size_t {
      if (next == kept.size()) return 0;
      c = std::move(kept[next++]);
      return c.size();
    }, corrections, progress);
  }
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
