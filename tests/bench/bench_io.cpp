// Read speed of the LAS reader: writes a synthetic LAS 1.2 format-1 file (default 10 M points)
// to a temp directory, then times readPointCloud (whole file) and chunked streaming.
// Prints JSON. Usage: bench_io [points] [dir]
#include <chrono>
#include <ctime>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "sylva/io/point_cloud_io.hpp"

using namespace sylva;

// CPU seconds of all threads: on a shared, loaded machine wall time alone misleads.
static double cpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

int main(int argc, char** argv) {
  const std::size_t n = argc > 1 ? std::stoul(argv[1]) : 10'000'000;
  const std::string dir = argc > 2 ? argv[2] : std::filesystem::temp_directory_path().string();
  const std::string path = dir + "/sylva_bench_io_" + std::to_string(n) + ".las";
  {
    io::LasWriter writer;
    io::WriteOptions wo;
    writer.open(path, wo, Eigen::Vector3d(612000.0, 5234000.0, 300.0));
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(0.0, 500.0);
    const std::size_t block = 1 << 20;
    for (std::size_t done = 0; done < n; done += block) {
      const std::size_t m = std::min(block, n - done);
      PointCloud c;
      c.xyz().resize(static_cast<Eigen::Index>(m), 3);
      c.intensity.resize(m);
      c.classification.resize(m);
      c.return_number.resize(m, 1);
      c.timestamp.resize(m);
      for (std::size_t i = 0; i < m; ++i) {
        c.xyz().row(static_cast<Eigen::Index>(i)) << u(rng), u(rng), 0.1 * u(rng);
        c.intensity[i] = static_cast<float>(i % 4096);
        c.classification[i] = static_cast<std::uint8_t>(i % 8);
        c.timestamp[i] = static_cast<double>(done + i) * 1e-5;
      }
      c.setOrigin(Eigen::Vector3d(612000.0, 5234000.0, 300.0));
      writer.write(c);
    }
    writer.close();
  }
  const auto bytes = std::filesystem::file_size(path);
  // Warm the page cache once (the figure is decode speed, not disk speed).
  io::readPointCloud(path);
  using clock = std::chrono::steady_clock;
  double best_whole = 1e9, best_stream = 1e9, cpu_whole = 1e9, cpu_stream = 1e9;
  for (int rep = 0; rep < 3; ++rep) {
    auto t0 = clock::now();
    double c0 = cpuSeconds();
    const PointCloud c = io::readPointCloud(path);
    best_whole = std::min(best_whole, std::chrono::duration<double>(clock::now() - t0).count());
    cpu_whole = std::min(cpu_whole, cpuSeconds() - c0);
    if (c.size() != n) return 1;
    t0 = clock::now();
    c0 = cpuSeconds();
    auto reader = io::PointCloudReader::open(path);
    PointCloud chunk;
    std::size_t total = 0;
    while (std::size_t k = reader->readChunk(chunk, 1 << 20)) total += k;
    best_stream = std::min(best_stream, std::chrono::duration<double>(clock::now() - t0).count());
    cpu_stream = std::min(cpu_stream, cpuSeconds() - c0);
    if (total != n) return 1;
  }
  std::printf(
      "{\"benchmark\": \"io.las_read\", \"points\": %zu, \"file_bytes\": %ju, \"point_format\": 1,\n"
      " \"read_whole_s\": %.4f, \"read_whole_points_per_s\": %.4g,\n"
      " \"stream_1Mi_chunks_s\": %.4f, \"stream_points_per_s\": %.4g,\n"
      " \"read_whole_cpu_s\": %.4f, \"stream_cpu_s\": %.4f}\n",
      n, static_cast<std::uintmax_t>(bytes), best_whole, static_cast<double>(n) / best_whole, best_stream,
      static_cast<double>(n) / best_stream, cpu_whole, cpu_stream);
  std::filesystem::remove(path);
  return 0;
}
