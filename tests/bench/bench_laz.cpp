// LAZ decode and encode speed of sylva's own LASzip codec on the real LAZ files
// (../shared/data/real/laz): per file, the best of `repeats` runs of decoding every point
// record with 1 and with 2 threads, and of encoding the records again with 1 thread (and 2).
// Wall and CPU seconds are both reported: on a shared machine wall time alone misleads.
// Prints JSON. Usage: bench_laz [repeats] [laz dir]. tests/bench/bench_laz.py runs this next to
// laz-perf in the same run and prints the ratios.
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <string>
#include <vector>

#include "../../cpp/src/io/las_point_reader.hpp"
#include "../../cpp/src/io/las_record_sink.hpp"
#include "sylva/io/point_cloud_io.hpp"

using namespace sylva;

namespace {

double cpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Timing {
  double wall = 1e30, cpu = 1e30;
};

template <class F>
Timing best(int repeats, F&& f) {
  Timing t;
  for (int r = 0; r < repeats; ++r) {
    const auto w0 = std::chrono::steady_clock::now();
    const double c0 = cpuSeconds();
    f();
    const double c = cpuSeconds() - c0;
    const double w = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    if (w < t.wall) t.wall = w;
    if (c < t.cpu) t.cpu = c;
  }
  return t;
}

std::vector<std::uint8_t> decodeAll(const std::string& path, std::size_t threads, io::detail::LasHeader* header) {
  io::ReadOptions o;
  o.threads = threads;
  auto base = io::detail::openLas(path, o);
  auto* reader = dynamic_cast<io::detail::LasPointReader*>(base.get());
  std::vector<std::uint8_t> records(static_cast<std::size_t>(reader->remaining()) * reader->header().record_length);
  reader->readRecords(static_cast<std::size_t>(reader->remaining()), records.data());
  if (header) *header = reader->header();
  return records;
}

void encodeAll(const std::vector<std::uint8_t>& records, const io::detail::LasHeader& h, const std::string& out) {
  io::detail::SinkLayout layout;
  layout.header = h.raw;
  layout.point_format = h.point_format;
  layout.record_length = h.record_length;
  layout.compress = true;
  io::detail::LasRecordSink sink;
  sink.open(out, std::move(layout));
  sink.write(records.data(), records.size() / h.record_length);
  sink.close();
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::stoi(argv[1]) : 3;
  const std::string dir = argc > 2 ? argv[2] : std::string(SYLVA_REAL_DATA_DIR) + "/laz";
  const std::string tmp = (std::filesystem::temp_directory_path() / "sylva_bench_laz.laz").string();
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() == ".laz") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  std::printf("{\"repeats\": %d, \"files\": [", repeats);
  for (std::size_t i = 0; i < files.size(); ++i) {
    const std::string& path = files[i];
    io::detail::LasHeader h;
    const auto records = decodeAll(path, 1, &h);  // warms the page cache too
    const std::uint64_t points = h.count;
    const Timing d1 = best(repeats, [&] { decodeAll(path, 1, nullptr); });
    const Timing d2 = best(repeats, [&] { decodeAll(path, 2, nullptr); });
    Timing e1, e2;
    {
      tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      e1 = best(repeats, [&] { encodeAll(records, h, tmp); });
    }
    {
      tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
      e2 = best(repeats, [&] { encodeAll(records, h, tmp); });
    }
    const bool same = decodeAll(tmp, 0, nullptr) == records;
    const auto bytes = std::filesystem::file_size(path);
    const auto sylva_bytes = std::filesystem::file_size(tmp);
    const double p = static_cast<double>(points);
    std::printf(
        "%s\n  {\"file\": \"%s\", \"points\": %llu, \"point_format\": %d, \"laz_bytes\": %llu, "
        "\"sylva_laz_bytes\": %llu, \"reencoded_records_identical\": %s, "
        "\"decode_1_thread\": {\"wall_s\": %.4f, \"cpu_s\": %.4f, \"points_per_s\": %.0f}, "
        "\"decode_2_threads\": {\"wall_s\": %.4f, \"cpu_s\": %.4f, \"points_per_s\": %.0f}, "
        "\"encode_1_thread\": {\"wall_s\": %.4f, \"cpu_s\": %.4f, \"points_per_s\": %.0f}, "
        "\"encode_2_threads\": {\"wall_s\": %.4f, \"cpu_s\": %.4f, \"points_per_s\": %.0f}}",
        i ? "," : "", std::filesystem::path(path).filename().c_str(), static_cast<unsigned long long>(points),
        h.point_format, static_cast<unsigned long long>(bytes), static_cast<unsigned long long>(sylva_bytes),
        same ? "true" : "false", d1.wall, d1.cpu, p / d1.wall, d2.wall, d2.cpu, p / d2.wall, e1.wall, e1.cpu,
        p / e1.wall, e2.wall, e2.cpu, p / e2.wall);
  }
  std::printf("\n]}\n");
  std::filesystem::remove(tmp);
  return 0;
}
