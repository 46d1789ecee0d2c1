// Benchmark of the point cloud -> elevation map conversion (ElevationMapper). Prints JSON.
//
// The synthetic stand is the paper's case: 1419 x 1318 cells at 0.1 m (141.9 m x 131.8 m),
// sloped bumpy ground, trunks (0.2-0.5 m, up to 12 m), bushes and a low crown layer, range
// noise 1.5 cm. More points make the same stand denser (as the paper's Table: one map,
// 10 M / 40-60 M / 100-140 M points).
//
//   bench_mapping [--points N] [--mode file|memory|sim] [--threads T] [--dir DIR] [--config YAML]
//                 [--clutter none|low|medium|high] [--seed S] [--size M]   (mode sim)
//
// mode file (default): a child process writes the cloud to a temporary LAS file in DIR
// (streamed, so the child stays small), then this process times computeFromFile from that
// file and reports its own peak RSS (getrusage, RUSAGE_SELF: the child is not counted). The
// file is removed afterwards. mode memory: the cloud is generated in memory and computeMap
// is timed; peak RSS then includes the cloud (24 bytes per point). mode sim: accuracy on a
// simulated stand (sim::ForestWorld, handheld walk) against its ground truth.
#include <sys/resource.h>
#include <sys/wait.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "sylva/core/logging.hpp"
#include "sylva/io/point_cloud_io.hpp"
#include "sylva/mapping/elevation_mapper.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/handheld_walk.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

constexpr double kSizeX = 141.9, kSizeY = 131.8;
constexpr int kTrees = 450, kBushes = 900;

std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// Uniform [0, 1) number k of point i.
double uni(std::uint64_t i, std::uint64_t k) {
  return static_cast<double>(splitmix(i * 8 + k) >> 11) * (1.0 / 9007199254740992.0);
}

double gauss(std::uint64_t i, std::uint64_t k) {  // Box-Muller
  const double u = std::max(uni(i, k), 1e-12), v = uni(i, k + 1);
  return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * M_PI * v);
}

double terrain(double x, double y) {
  return 0.08 * x + 1.5 * std::sin(x / 17.0) * std::cos(y / 23.0) + 0.05 * std::sin(x * 1.3) * std::sin(y * 1.7);
}

/// Point i of the stand (deterministic).
void standPoint(std::uint64_t i, double* p) {
  const double c = uni(i, 0);
  const double noise = 0.015 * gauss(i, 1);
  if (c < 0.80) {  // ground
    const double x = kSizeX * uni(i, 3), y = kSizeY * uni(i, 4);
    p[0] = x, p[1] = y, p[2] = terrain(x, y) + noise;
  } else if (c < 0.93) {  // trunk bark
    const auto t = static_cast<std::uint64_t>(uni(i, 3) * kTrees);
    const double tx = 2.0 + (kSizeX - 4.0) * uni(t, 100), ty = 2.0 + (kSizeY - 4.0) * uni(t, 101);
    const double r = 0.1 + 0.15 * uni(t, 102), a = 2.0 * M_PI * uni(i, 4), h = 12.0 * uni(i, 5) * uni(i, 6);
    const double x = tx + (r + noise) * std::cos(a), y = ty + (r + noise) * std::sin(a);
    p[0] = x, p[1] = y, p[2] = terrain(tx, ty) + h;
  } else if (c < 0.98) {  // bushes on the ground, 0.3-1.5 m
    const auto b = static_cast<std::uint64_t>(uni(i, 3) * kBushes);
    const double bx = kSizeX * uni(b, 200), by = kSizeY * uni(b, 201);
    const double h = 0.3 + 1.2 * uni(b, 202), r = 0.3 + 0.5 * uni(b, 203);
    const double u = 2 * uni(i, 4) - 1, v = 2 * uni(i, 5) - 1, w = uni(i, 6);
    const double s = std::sqrt(std::max(0.0, 1.0 - u * u - v * v)) > w ? 1.0 : 0.5;
    const double x = bx + r * u * s, y = by + r * v * s;
    p[0] = x, p[1] = y, p[2] = terrain(x, y) + h * w;
  } else {  // crown / branch points around the trees, 4-10 m up
    const auto t = static_cast<std::uint64_t>(uni(i, 3) * kTrees);
    const double tx = 2.0 + (kSizeX - 4.0) * uni(t, 100), ty = 2.0 + (kSizeY - 4.0) * uni(t, 101);
    const double a = 2.0 * M_PI * uni(i, 4), rr = 3.0 * std::sqrt(uni(i, 5));
    const double x = tx + rr * std::cos(a), y = ty + rr * std::sin(a);
    p[0] = x, p[1] = y, p[2] = terrain(tx, ty) + 4.0 + 6.0 * uni(i, 6);
  }
}

void fillChunk(PointCloud& chunk, std::uint64_t first, std::size_t n) {
  chunk.resize(n);
  PointMatrix& m = chunk.xyz();
  tbb::parallel_for(std::size_t{0}, n, std::size_t{65536}, [&](std::size_t b) {
    const std::size_t e = std::min(n, b + 65536);
    double p[3];
    for (std::size_t k = b; k < e; ++k) {
      standPoint(first + k, p);
      const auto row = static_cast<Eigen::Index>(k);
      m(row, 0) = p[0], m(row, 1) = p[1], m(row, 2) = p[2];
    }
  });
}

double cpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double g_cpu_start = 0.0;

double peakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

/// Process CPU seconds at the end of each stage (from the progress callback): with one
/// thread these are the stages' CPU costs, a load-independent figure on a shared machine.
std::vector<std::pair<std::string, double>> g_stage_cpu;

void onProgress(const std::string& stage, double fraction) {
  if (fraction >= 1.0) g_stage_cpu.emplace_back(stage, cpuSeconds());
}

void printJson(const std::string& mode, std::uint64_t points, double write_s, const ElevationReport& r,
               const GridMap& m) {
  std::string stages;
  double prev = g_stage_cpu.empty() ? 0.0 : g_cpu_start;
  for (const auto& [name, t] : g_stage_cpu) {
    char buf[96];
    std::snprintf(buf, sizeof(buf), "%s\"%s\": %.2f", stages.empty() ? "" : ", ", name.c_str(), t - prev);
    stages += buf;
    prev = t;
  }
  std::printf(" \"stage_cpu_s\": {%s},\n", stages.c_str());
  std::printf(
      "{\"mode\": \"%s\", \"points\": %llu, \"cells\": %llu, \"cells_x\": %d, \"cells_y\": %d, \"threads\": %d,\n"
      " \"write_file_s\": %.3f, \"read_s\": %.3f, \"bucket_s\": %.3f, \"filter_s\": %.3f, \"cluster_s\": %.3f,\n"
      " \"repair_s\": %.3f, \"total_s\": %.3f, \"points_after_downsampling\": %llu, \"points_after_filtering\": %llu,\n"
      " \"cells_with_data\": %llu, \"floating_cells\": %llu, \"supported_cells\": %llu, \"repaired_cells\": %llu,\n"
      " \"stem_s\": %.3f, \"stems_fitted\": %llu,\n"
      " \"peak_memory_estimate_mb\": %.1f, \"peak_rss_mb\": %.1f, \"process_cpu_s\": %.2f}\n",
      mode.c_str(), static_cast<unsigned long long>(points), static_cast<unsigned long long>(r.cells), m.cellsX(),
      m.cellsY(), r.threads, write_s, r.read_s, r.bucket_s, r.filter_s, r.cluster_s, r.repair_s, r.total_s,
      static_cast<unsigned long long>(r.points_after_downsampling),
      static_cast<unsigned long long>(r.points_after_filtering), static_cast<unsigned long long>(r.cells_with_data),
      static_cast<unsigned long long>(r.floating_cells), static_cast<unsigned long long>(r.supported_cells),
      static_cast<unsigned long long>(r.repaired_cells), r.stem_s, static_cast<unsigned long long>(r.stems_fitted),
      static_cast<double>(r.peak_memory_bytes) / 1048576.0,
      peakRssMb(), cpuSeconds());
}

/// Accuracy on a simulated stand (sim::ForestWorld + handheld walk) against the ground truth
/// grid: ground cells with ground returns (RMSE, share off by > 0.25 m), ground cells without
/// (e.g. under branches), trunk cells of trees >= 0.2 m DBH (share standing > 0.5 m above the
/// terrain, a proxy of the traversability step test), open ground (share within 0.1 m).
int runSim(const ElevationMapperConfig& base, const std::string& clutter, std::int64_t seed, double size_m) {
  sim::ForestConfig fc;
  fc.applyClutterLevel(clutter);
  fc.size_x_m = size_m;
  fc.size_y_m = size_m;
  fc.seed = seed;
  const sim::ForestWorld world = sim::ForestWorld::generate(fc);
  sim::HandheldWalkConfig wc;
  wc.seed = seed;
  const sim::MappingRun run = sim::simulateHandheldWalk(world, wc);
  ElevationMapperConfig cfg = base;
  cfg.bounds_m = {0.0, 0.0, size_m - 1e-6, size_m - 1e-6};
  ElevationReport rep;
  const GridMap m = ElevationMapper(cfg).computeMap(run.cloud, &rep);
  const GridMap truth = world.groundTruthMap(cfg.resolution_m);
  if (!truth.sameGeometry(m)) {
    std::cerr << "ground truth grid differs from the map grid\n";
    return 1;
  }
  // Ground returns per cell (from the per-point ground-truth class).
  std::vector<int> ground_hits(m.cellCount(), 0);
  for (std::size_t i = 0; i < run.cloud.size(); ++i) {
    if (run.surface_class[i] != static_cast<std::uint8_t>(sim::SurfaceClass::Ground)) continue;
    CellIndex idx;
    if (m.index(run.cloud.point(i).head<2>() + run.cloud.origin().head<2>() - m.geoOrigin().head<2>(), idx))
      ++ground_hits[static_cast<std::size_t>(idx.y()) * static_cast<std::size_t>(m.cellsX()) +
                    static_cast<std::size_t>(idx.x())];
  }
  const Layer& elev = m.get("elevation");
  const Layer& th = truth.get("terrain_height");
  const Layer& sc = truth.get("surface_class");
  const Layer& dbh = truth.get("trunk_diameter");
  const Layer& bush = truth.get("bush");
  const double z0 = m.geoOrigin().z() - truth.geoOrigin().z();
  double se = 0.0, se_bush = 0.0;
  long n = 0, off = 0, unknown = 0, n_bush = 0, off_bush = 0, n_noret = 0, off_noret = 0, unknown_noret = 0;
  long trunk = 0, trunk_high = 0, trunk_nan = 0, open = 0, open_ok = 0, off_tall = 0, off_rep = 0;
  const Layer& rep_l = m.get("ground_repaired");
  for (int iy = 0; iy < m.cellsY(); ++iy)
    for (int ix = 0; ix < m.cellsX(); ++ix) {
      const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(m.cellsX()) + static_cast<std::size_t>(ix);
      const double e = static_cast<double>(elev(iy, ix)) + z0, t = static_cast<double>(th(iy, ix));
      const bool is_ground = sc(iy, ix) == 0.0f;
      if (is_ground && ground_hits[c] > 0) {
        if (std::isnan(e)) {
          ++unknown;
          continue;
        }
        se += (e - t) * (e - t);
        ++n;
        off += std::fabs(e - t) > 0.25;
        off_tall += e - t > 1.0;
        off_rep += std::fabs(e - t) > 0.25 && rep_l(iy, ix) > 0.5f;
        if (bush(iy, ix) > 0.5f) {
          se_bush += (e - t) * (e - t);
          ++n_bush;
          off_bush += std::fabs(e - t) > 0.25;
        }
        if (bush(iy, ix) < 0.5f) {
          ++open;
          open_ok += std::fabs(e - t) <= 0.1;
        }
      } else if (is_ground) {
        if (std::isnan(e)) ++unknown_noret;
        else {
          ++n_noret;
          off_noret += std::fabs(e - t) > 0.25;
        }
      }
      if (!std::isnan(dbh(iy, ix)) && dbh(iy, ix) >= 0.2f && sc(iy, ix) == 1.0f) {
        ++trunk;
        trunk_high += !std::isnan(e) && e - t > 0.5;
        trunk_nan += std::isnan(e);
      }
    }
  auto ratio = [](long a, long b) { return b > 0 ? static_cast<double>(a) / static_cast<double>(b) : 0.0; };
  std::printf(
      "{\"mode\": \"sim\", \"clutter\": \"%s\", \"seed\": %lld, \"size_m\": %.1f, \"points\": %zu,\n"
      " \"ground_cells_with_returns\": %ld, \"ground_rmse_m\": %.4f, \"ground_off_025_share\": %.4f, "
      "\"ground_unknown\": %ld,\n"
      " \"bush_cells\": %ld, \"bush_rmse_m\": %.4f, \"bush_off_025_share\": %.4f,\n"
      " \"ground_cells_without_returns\": %ld, \"their_off_025_share\": %.4f, \"their_unknown\": %ld,\n"
      " \"trunk_cells_dbh_ge_0.2\": %ld, \"trunk_high_share\": %.4f, \"open_ground_cells\": %ld, "
      "\"open_within_0.1_share\": %.4f,\n"
      " \"trunk_unknown\": %ld, \"ground_off_by_more_than_1m\": %ld, \"ground_off_repaired\": %ld,\n"
      " \"floating_cells\": %llu, \"supported_cells\": %llu, \"repaired_cells\": %llu, \"total_s\": %.3f}\n",
      clutter.c_str(), static_cast<long long>(seed), size_m, run.cloud.size(), n, std::sqrt(se / static_cast<double>(std::max(1L, n))),
      ratio(off, n), unknown, n_bush, std::sqrt(se_bush / static_cast<double>(std::max(1L, n_bush))), ratio(off_bush, n_bush), n_noret,
      ratio(off_noret, n_noret), unknown_noret, trunk, ratio(trunk_high, trunk), open, ratio(open_ok, open),
      trunk_nan, off_tall, off_rep, static_cast<unsigned long long>(rep.floating_cells), static_cast<unsigned long long>(rep.supported_cells),
      static_cast<unsigned long long>(rep.repaired_cells), rep.total_s);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::uint64_t points = 10000000;
  std::string mode = "file", dir = "/tmp";
  int threads = 0;
  std::string clutter = "medium", config_path;
  std::int64_t seed = 1;
  double size_m = 40.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--points") points = std::strtoull(argv[i + 1], nullptr, 10);
    else if (a == "--mode") mode = argv[i + 1];
    else if (a == "--threads") threads = std::atoi(argv[i + 1]);
    else if (a == "--dir") dir = argv[i + 1];
    else if (a == "--clutter") clutter = argv[i + 1];
    else if (a == "--seed") seed = std::atoll(argv[i + 1]);
    else if (a == "--size") size_m = std::atof(argv[i + 1]);
    else if (a == "--config") config_path = argv[i + 1];
    else {
      std::cerr << "unknown option " << a << "\n";
      return 2;
    }
  }
  setLogLevel(LogLevel::Warning);
  ElevationMapperConfig cfg;
  if (!config_path.empty()) cfg = loadConfigFile<ElevationMapperConfig>(config_path);
  cfg.num_threads = threads;
  if (mode == "sim") {
    try {
      return runSim(cfg, clutter, seed, size_m);
    } catch (const std::exception& e) {
      std::cerr << "bench_mapping: " << e.what() << "\n";
      return 1;
    }
  }
  cfg.bounds_m = {0.0, 0.0, kSizeX - 1e-6, kSizeY - 1e-6};  // exactly the paper's 1419 x 1318 cells
  const ElevationMapper mapper(cfg);
  const std::size_t chunk_points = std::size_t{1} << 20;
  try {
    if (mode == "memory") {
      PointCloud cloud;
      fillChunk(cloud, 0, static_cast<std::size_t>(points));
      ElevationReport r;
      g_cpu_start = cpuSeconds();
      const GridMap m = mapper.computeMap(cloud, &r, onProgress);
      printJson(mode, points, 0.0, r, m);
      return 0;
    }
    const std::string path = dir + "/sylva_bench_mapping_" + std::to_string(getpid()) + ".las";
    Stopwatch sw;
    const pid_t child = fork();
    if (child == 0) {  // writer process: streams the stand to LAS
      try {
        io::LasWriter w;
        io::WriteOptions wo;
        w.open(path, wo, Eigen::Vector3d::Zero());
        PointCloud chunk;
        for (std::uint64_t first = 0; first < points; first += chunk_points) {
          fillChunk(chunk, first, static_cast<std::size_t>(std::min<std::uint64_t>(chunk_points, points - first)));
          w.write(chunk);
        }
        w.close();
        _exit(0);
      } catch (const std::exception& e) {
        std::cerr << "writer: " << e.what() << "\n";
        _exit(1);
      }
    }
    int status = 0;
    waitpid(child, &status, 0);
    const double write_s = sw.elapsedSeconds();
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      std::remove(path.c_str());
      std::cerr << "writing the temporary LAS file failed\n";
      return 1;
    }
    ElevationReport r;
    GridMap m;
    try {
      g_cpu_start = cpuSeconds();
      m = mapper.computeFromFile(path, &r, onProgress);
    } catch (...) {
      std::remove(path.c_str());
      throw;
    }
    std::remove(path.c_str());
    printJson(mode, points, write_s, r, m);
  } catch (const std::exception& e) {
    std::cerr << "bench_mapping: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
