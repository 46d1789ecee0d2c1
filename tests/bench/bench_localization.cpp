// Benchmark of the online localization path (IcpLocalizer::update: deskew, crop, voxel
// filter, point-to-plane ICP with a fixed iteration cap) on ONE core. Prints JSON.
//
//   bench_localization [--scans N] [--fov full|rear] [--seed S] [--verbose 1]
//
// --verbose 1 prints one line per scan to stderr (error, its vertical part, attitude
// error, statuses and the ICP health figures) for diagnosing a bad scan.
//
// A 40 x 40 m stand is mapped by a simulated handheld walk; the machine drives along the
// alley with an Ouster OS-1 64 (64 x 1024, 10 Hz): --fov full keeps the whole revolution
// (~65,000 points per scan, the budget case of the > 20 Hz target), --fov rear the ~180 deg the machine's
// cabin leaves visible. Map building and scan simulation use every core; the timed loop
// runs under tbb::global_control(max_allowed_parallelism = 1).
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "sylva/localization/icp_localizer.hpp"
#include "sylva/localization/voxel_map.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/handheld_walk.hpp"
#include "sylva/sim/scan_sequence.hpp"

using namespace sylva;
using namespace sylva::localization;

int main(int argc, char** argv) {
  int scans = 40;
  std::string fov = "full";
  std::int64_t seed = 3;
  bool verbose = false;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--scans")) scans = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--fov")) fov = argv[i + 1];
    else if (!std::strcmp(argv[i], "--seed")) seed = std::atoll(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--verbose")) verbose = std::atoi(argv[i + 1]) != 0;
    else {
      std::fprintf(stderr, "unknown option %s\n", argv[i]);
      return 2;
    }
  }
  sim::ForestConfig fc;
  fc.size_x_m = 40;
  fc.size_y_m = 40;
  fc.seed = seed;
  const sim::ForestWorld world = sim::ForestWorld::generate(fc);
  sim::HandheldWalkConfig walk;
  walk.keyframe_spacing_m = 3.0;
  walk.voxel_size_m = 0.1;
  const auto t_map = std::chrono::steady_clock::now();
  const sim::MappingRun run = sim::simulateHandheldWalk(world, walk);
  auto map = std::make_shared<const VoxelMap>(VoxelMap::build(run.cloud));
  const double map_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_map).count();

  sim::ScanSequenceConfig sc;
  sc.platform = "machine";
  sc.scan_spacing_m = 0.8;
  sc.max_length_m = 0.8 * scans;
  sc.machine_fov_rad = fov == "full" ? 2.0 * M_PI : M_PI;
  sc.seed = seed;
  const sim::ScanSequence d = sim::simulateScanSequence(world, sc);

  std::vector<double> ms, err;
  double raw_points = 0.0, used_points = 0.0;
  int ok = 0;
  {
    tbb::global_control one_core(tbb::global_control::max_allowed_parallelism, 1);
    IcpLocalizer loc(map);
    loc.initialize(d.ground_truth[0], d.time_s[0], d.odometry[0]);
    for (std::size_t i = 1; i < d.scans.size(); ++i) {
      const LocalizationResult r = loc.update(d.scans[i], d.time_s[i], d.odometry[i]);
      ms.push_back(r.time_ms);
      err.push_back((r.pose.translation - d.ground_truth[i].translation).norm());
      raw_points += static_cast<double>(d.scans[i].size());
      used_points += r.scan_points_used;
      ok += r.ok() ? 1 : 0;
      if (verbose) {
        const Pose3& t = d.ground_truth[i];
        std::fprintf(stderr,
                     "scan %zu: %s/%s err %.3f m (dz %+.3f) att %.2f deg, pred err %.3f m, inliers %.3f rmse %.3f "
                     "t-info %.3f %.3f %.3f r-info %.2f, jump %.3f m, %d it, last step %.4f m, %d pts%s, %.1f ms\n",
                     i, localizationStatusName(r.status), icpStatusName(r.icp.status), err.back(),
                     r.pose.translation.z() - t.translation.z(), rotationAngle(r.pose, t) * 180.0 / M_PI,
                     (r.prediction.translation - t.translation).norm(), r.icp.inlier_ratio, r.icp.rmse_m,
                     r.icp.translation_eigenvalues(0), r.icp.translation_eigenvalues(1),
                     r.icp.translation_eigenvalues(2), r.icp.rotation_eigenvalues(0), r.icp.jump_m,
                     r.icp.iterations, r.icp.last_step_m, r.scan_points_used, r.sweep_estimated ? " (sweep estimated)" : "",
                     r.time_ms);
      }
    }
  }
  const auto n = static_cast<double>(ms.size());
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  double sum = 0.0, esum = 0.0;
  for (double v : ms) sum += v;
  for (double v : err) esum += v;
  std::printf(
      "{\"fov\": \"%s\", \"scans\": %zu, \"raw_points_per_scan\": %.0f, \"points_used_per_scan\": %.0f, "
      "\"map_voxels\": %zu, \"map_build_s\": %.2f, \"time_ms_mean\": %.2f, \"time_ms_p95\": %.2f, "
      "\"time_ms_max\": %.2f, \"rate_hz_mean\": %.1f, \"ok\": %d, \"error_m_mean\": %.4f, \"error_m_max\": %.4f, "
      "\"threads\": 1}\n",
      fov.c_str(), ms.size(), raw_points / n, used_points / n, map->size(), map_s, sum / n,
      sorted[static_cast<std::size_t>(0.95 * (n - 1))], sorted.back(), 1000.0 * n / sum, ok, esum / n,
      *std::max_element(err.begin(), err.end()));
  return 0;
}
