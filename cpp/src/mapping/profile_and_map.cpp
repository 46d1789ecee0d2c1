#include "sylva/mapping/profile_and_map.hpp"

#include <algorithm>
#include <utility>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::mapping {

namespace {

MapSetup setupFor(const CloudProfile& profile, const ProfileAndMapRequest& request) {
  MapSetup setup = mapConfigFor(profile, request.setup);
  if (!request.config_yaml.empty()) applyConfigYaml(setup.config, request.config_yaml, request.config_source);
  return setup;
}

/// The request's profile config, its read_threads the elevation.num_threads its YAML names
/// (the map's config is chosen after the profile; the threads are the user's, not the data's).
CloudProfileConfig profileConfigFor(const ProfileAndMapRequest& request) {
  CloudProfileConfig profile = request.profile;
  if (request.config_yaml.empty()) return profile;
  MapPipelineConfig asked;
  asked.elevation.num_threads = static_cast<int>(profile.read_threads);
  loadYamlFields(request.config_yaml, request.config_source, [&asked](FieldVisitor& v) { asked.visitFields(v); });
  profile.read_threads = static_cast<std::size_t>(std::max(0, asked.elevation.num_threads));
  return profile;
}

}  // namespace

ProfiledMap profileAndMapFile(const std::string& path, const ProfileAndMapRequest& request,
                              const MapCorrections* corrections, const ProgressCallback& progress) {
  ProfiledMap out;
  if (progress) progress("profile", 0.0);
  const CloudProfileConfig profile_config = profileConfigFor(request);
  io::ReadOptions header_options;
  header_options.threads = profile_config.read_threads;
  const io::CloudInfo header = io::PointCloudReader::open(path, header_options)->info();
  const bool single_pass = header.format == io::CloudFormat::Laz && header.point_count_known &&
                           header.point_count <= request.single_pass_max_points;
  if (!single_pass) {
    out.profile = profileCloudFile(path, profile_config);
    if (progress) progress("profile", 1.0);
    out.setup = setupFor(out.profile, request);
    out.result = MapPipeline(out.setup.config).runFromFile(path, corrections, progress);
  } else {
    // The parameters depend on the profile, so the map can only start once the whole file is
    // profiled: keep the coordinates rather than decode the file a second time.
    std::vector<PointCloud> kept;
    io::CloudInfo info;
    out.profile = profileCloudFile(path, profile_config, [&](PointCloud& chunk) {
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
