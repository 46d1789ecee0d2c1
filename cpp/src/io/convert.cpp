// convertPointCloud (see sylva/io/convert.hpp): a record copy between LAS and LAZ, a cloud
// otherwise.
#include "sylva/io/convert.hpp"

#include <filesystem>

#include "io_detail.hpp"
#include "las_point_reader.hpp"
#include "las_record_sink.hpp"
#include "laz_format.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::io {
namespace {

bool isLasFamily(CloudFormat f) { return f == CloudFormat::Las || f == CloudFormat::Laz; }

/// Same file (also through links), so that a conversion never truncates its own input.
bool sameFile(const std::string& a, const std::string& b) {
  std::error_code ec;
  return std::filesystem::exists(b, ec) && std::filesystem::equivalent(a, b, ec);
}

ConvertReport copyRecords(detail::LasPointReader& reader, const std::string& output, CloudFormat out_format,
                          const ConvertOptions& options, const ConvertProgress& progress) {
  const detail::LasHeader& h = reader.header();
  detail::SinkLayout layout;
  layout.header = h.raw;
  layout.point_format = h.point_format;
  layout.record_length = h.record_length;
  layout.compress = out_format == CloudFormat::Laz;
  layout.laz_chunk_size = options.write.laz_chunk_size;
  for (const auto& v : h.vlrs) {
    // The laszip VLR describes the input's compression; the sink writes its own for LAZ.
    if (v.user_id == laz::kVlrUserId && v.record_id == laz::kVlrRecordId) continue;
    layout.vlrs.push_back({v.user_id, v.record_id, v.description, v.payload, {}, 0, 0});
  }
  for (const auto& e : h.evlrs) {
    detail::SinkRecord r{e.user_id, e.record_id, e.description, e.payload, {}, 0, 0};
    if (e.payload.size() != e.payload_length) {
      r.source_path = reader.report().path;
      r.source_offset = e.payload_offset;
      r.source_length = e.payload_length;
    }
    layout.evlrs.push_back(std::move(r));
  }
  ConvertReport report;
  report.record_copy = true;
  const std::uint64_t total = reader.remaining();
  detail::LasRecordSink sink;
  sink.open(output, std::move(layout));
  if (!reader.boxExcludesFile()) {
    std::vector<std::uint8_t> block;
    const std::size_t rl = h.record_length;
    while (reader.remaining() > 0) {
      const auto n = static_cast<std::size_t>(std::min<std::uint64_t>(options.read.chunk_points, reader.remaining()));
      block.resize(n * rl);
      const std::size_t kept = reader.readRecordsInBox(n, block.data());
      sink.write(block.data(), kept);
      report.points_read += n;
      if (progress) progress(report.points_read, total);
    }
  }
  report.points_written = sink.count();
  sink.close();
  return report;
}

ConvertReport convertCloud(const std::string& input, const std::string& output, CloudFormat out_format,
                           const ConvertOptions& options, const ConvertProgress& progress) {
  ConvertReport report;
  auto reader = PointCloudReader::open(input, options.read);
  const CloudInfo& info = reader->info();
  const std::uint64_t total = info.point_count_known ? info.point_count : 0;
  PointCloud chunk;
  // Points looked at so far, including those the xy box left out.
  const auto seen = [&] { return reader->report().points_read + reader->report().points_outside_box; };
  if (isLasFamily(out_format)) {
    // Streamed: one chunk in memory at a time.
    WriteOptions w = options.write;
    w.format = out_format;
    if (w.crs_wkt.empty()) w.crs_wkt = info.crs_wkt;
    LasWriter writer;
    writer.open(output, w, info.origin);
    while (reader->readChunk(chunk, options.read.chunk_points) > 0) {
      writer.write(chunk);
      if (progress) progress(seen(), total);
    }
    report.points_written = writer.pointsWritten();
    writer.close();
  } else {
    // PCD, PLY and text are written whole by their writers.
    PointCloud cloud;
    cloud.setOrigin(info.origin);
    while (reader->readChunk(chunk, options.read.chunk_points) > 0) {
      cloud.append(chunk);
      if (progress) progress(seen(), total);
    }
    if (cloud.empty()) {
      throw IoError(input, options.read.xy_box.isEmpty() ? "empty cloud: nothing to convert"
                                                        : "empty cloud: no point inside the xy box");
    }
    WriteOptions w = options.write;
    w.format = out_format;
    writePointCloud(output, cloud, w);
    report.points_written = cloud.size();
  }
  report.points_read = seen();
  if (progress) progress(report.points_read, total);
  report.warnings = reader->report().warnings;
  return report;
}

}  // namespace

ConvertReport convertPointCloud(const std::string& input, const std::string& output, const ConvertOptions& options,
                                const ConvertProgress& progress) {
  options.validate();
  const CloudFormat out_format = options.format != CloudFormat::Unknown ? options.format : formatFromExtension(output);
  if (out_format == CloudFormat::Unknown) {
    throw InvalidArgument("convert " + output +
                          ": cannot tell the output format from the extension (use .las, .laz, .pcd, .ply, .xyz, "
                          ".csv or give the format)");
  }
  if (sameFile(input, output)) {
    throw InvalidArgument("convert: the output " + output + " is the input file; write to another path");
  }
  const CloudFormat in_format = detectFormat(input);
  ConvertReport report;
  if (isLasFamily(in_format) && isLasFamily(out_format)) {
    auto base = detail::openAny(input, options.read);
    auto* las = dynamic_cast<detail::LasPointReader*>(base.get());
    if (!las) throw std::logic_error("convert: LAS/LAZ input without a record reader");
    report = copyRecords(*las, output, out_format, options, progress);
    report.warnings = las->report().warnings;
  } else {
    report = convertCloud(input, output, out_format, options, progress);
  }
  report.input_format = in_format;
  report.output_format = out_format;
  for (const auto& w : report.warnings) logWarning(w);
  return report;
}

}  // namespace sylva::io
