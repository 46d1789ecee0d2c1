// Tree detection speed: the stand mode on a synthetic stand of N points (default 26 M, the
// paper's 300 s case), the cloud profile its parameters are chosen from, and the local
// detector on a 6 x 6 m patch. Prints JSON with wall and
// process CPU time (all threads) and the load average (the machine is shared).
//   bench_detection [stand_points] [repeats]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <string>
#include <thread>
#include <random>
#include <vector>

#include "sylva/core/logging.hpp"
#include "sylva/mapping/cloud_profile.hpp"
#include "sylva/perception/stand_detector.hpp"
#include "sylva/perception/stand_setup.hpp"
#include "sylva/perception/tree_detector.hpp"

using namespace sylva;
using namespace sylva::perception;

namespace {
// Stems on a jittered 3.5 m grid (4 in the 6 x 6 m patch), each sampled over 2/3 of its circumference up to 8 m,
// plus ground; the ground spacing is chosen so that the total is about `target` points.
PointCloud makeStand(double size, std::size_t target, unsigned seed, std::size_t& stems) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 0.005);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(target + target / 10);
  const double pi = 3.14159265358979323846;
  stems = 0;
  const double step = 0.02;
  for (double gx = 1.5; gx < size - 0.5; gx += 3.5)
    for (double gy = 1.5; gy < size - 0.5; gy += 3.5) {
      double x = gx + u(rng) - 0.5, y = gy + u(rng) - 0.5, r = 0.08 + 0.15 * u(rng), view = u(rng) * 2 * pi;
      ++stems;
      for (double z = 0; z < 8.0; z += step)
        for (double a = -2.1; a <= 2.1; a += step / r)
          pts.emplace_back(x + (r + n(rng)) * std::cos(view + a), y + (r + n(rng)) * std::sin(view + a),
                           0.02 * x + z);
    }
  const std::size_t ground = target > pts.size() ? target - pts.size() : 1000;
  const double spacing = size / std::sqrt(static_cast<double>(ground));
  for (double x = 0; x < size; x += spacing)
    for (double y = 0; y < size; y += spacing) pts.emplace_back(x, y, 0.02 * x + n(rng));
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return PointCloud(std::move(m));
}
// Process CPU time of all threads (s): wall time alone misleads on a loaded machine.
double cpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::string loadAverage() {
  std::ifstream f("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  f >> a >> b >> c;
  char buf[64];
  std::snprintf(buf, sizeof(buf), "[%.2f, %.2f, %.2f]", a, b, c);
  return buf;
}
}  // namespace

int main(int argc, char** argv) {
  const std::size_t stand_points = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 26000000ull;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 5;
  setLogLevel(LogLevel::Warning);
  // Local patch: 6 x 6 m, the paper's evaluation size.
  std::size_t patch_stems = 0;
  PointCloud patch = makeStand(6.0, 150000, 1, patch_stems);
  TreeDetector det;
  std::vector<double> t, tc;
  std::size_t found = 0;
  const std::string load_before = loadAverage();
  for (int k = 0; k < repeats; ++k) {
    Stopwatch w;
    const double c0 = cpuSeconds();
    found = det.detect(patch).trees.size();
    tc.push_back(cpuSeconds() - c0);
    t.push_back(w.elapsedSeconds());
  }
  std::sort(t.begin(), t.end());
  std::sort(tc.begin(), tc.end());
  // Whole stand: a square of the density of the patch.
  const double size = std::sqrt(static_cast<double>(stand_points) / 150000.0) * 6.0;
  std::size_t stand_stems = 0;
  PointCloud stand = makeStand(size, stand_points, 2, stand_stems);
  Stopwatch w;
  const double c0 = cpuSeconds();
  StandDetectionResult r = StandDetector().detect(stand);
  const double stand_s = w.elapsedSeconds();
  const double stand_cpu_s = cpuSeconds() - c0;
  // What `sylva detect` adds: the cloud profile the parameters are chosen from.
  const double c1 = cpuSeconds();
  const mapping::CloudProfile profile = mapping::profileCloud(stand);
  const StandSetup setup = standDetectorConfigFor(profile);
  const double profile_cpu_s = cpuSeconds() - c1;
  std::printf("{\"bench\": \"detection\", \"patch_points\": %zu, \"patch_stems\": %zu, \"patch_found\": %zu, "
              "\"patch_median_s\": %.4f, \"patch_min_s\": %.4f, \"patch_median_cpu_s\": %.4f, "
              "\"stand_points\": %zu, \"stand_size_m\": %.1f, \"stand_stems\": %zu, "
              "\"stand_found\": %zu, \"stand_tiles\": %d, \"stand_s\": %.3f, \"stand_cpu_s\": %.3f, "
              "\"profile_cpu_s\": %.3f, \"ground_cell_m\": %.1f, "
              "\"hardware_threads\": %u, \"loadavg_before\": %s, \"loadavg_after\": %s}\n",
              patch.size(), patch_stems, found, t[t.size() / 2], t.front(), tc[tc.size() / 2], stand.size(), size,
              stand_stems, r.trees.size(), r.tiles, stand_s, stand_cpu_s, profile_cpu_s, setup.config.detector.ground_cell_m,
              std::thread::hardware_concurrency(), load_before.c_str(), loadAverage().c_str());
  return 0;
}
