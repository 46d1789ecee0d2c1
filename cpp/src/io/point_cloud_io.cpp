// Entry points of sylva::io: open by detected format, read whole, write by format.
#include "io_detail.hpp"

namespace sylva::io {
namespace detail {

std::unique_ptr<ReaderBase> openAny(const std::string& path, const ReadOptions& options) {
  options.validate();
  const CloudFormat format = detectFormat(path);
  const bool box = !options.xy_box.isEmpty();
  switch (format) {
    case CloudFormat::Las:
    case CloudFormat::Laz: return openLas(path, options);
    case CloudFormat::Xyz:
    case CloudFormat::Csv: {
      auto r = openText(path, options, format);
      return box ? std::make_unique<BoxFilterReader>(std::move(r)) : std::move(r);
    }
    case CloudFormat::Pcd:
    case CloudFormat::Ply: {
      auto r = openPcl(path, options, format);
      return box ? std::make_unique<BoxFilterReader>(std::move(r)) : std::move(r);
    }
    case CloudFormat::Unknown: break;
  }
  throw IoError(path, 0,
                "unrecognised point cloud format (not LAS, LAZ, PCD, PLY or XYZ/CSV text by content or extension)");
}

}  // namespace detail

std::unique_ptr<PointCloudReader> PointCloudReader::open(const std::string& path, const ReadOptions& options) {
  return detail::openAny(path, options);
}

PointCloud readPointCloud(const std::string& path, const ReadOptions& options, ReadReport* report) {
  auto reader = detail::openAny(path, options);
  return detail::readAllChecked(*reader, report);
}

void writePointCloud(const std::string& path, const PointCloud& cloud, const WriteOptions& options) {
  options.validate();
  const CloudFormat format = options.format != CloudFormat::Unknown ? options.format : formatFromExtension(path);
  switch (format) {
    case CloudFormat::Las:
    case CloudFormat::Laz: {
      WriteOptions o = options;
      o.format = format;
      return detail::writeLas(path, cloud, o);
    }
    case CloudFormat::Xyz:
    case CloudFormat::Csv: return detail::writeText(path, cloud, format);
    case CloudFormat::Pcd:
    case CloudFormat::Ply: return detail::writePcl(path, cloud, format);
    case CloudFormat::Unknown: break;
  }
  throw InvalidArgument("writePointCloud " + path +
                        ": cannot tell the format from the extension (use .las, .laz, .pcd, .ply, .xyz, .csv or set "
                        "WriteOptions.format)");
}

}  // namespace sylva::io
