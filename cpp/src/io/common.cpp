// Shared pieces of sylva::io: format names and detection, the reader base, the in-memory
// reader, the read-all path with the empty-cloud rule. No PCL here.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>

#include "io_detail.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::io {

const char* formatName(CloudFormat format) {
  switch (format) {
    case CloudFormat::Las: return "las";
    case CloudFormat::Laz: return "laz";
    case CloudFormat::Pcd: return "pcd";
    case CloudFormat::Ply: return "ply";
    case CloudFormat::Xyz: return "xyz";
    case CloudFormat::Csv: return "csv";
    case CloudFormat::Unknown: break;
  }
  return "unknown";
}

CloudFormat formatFromExtension(const std::string& path) {
  const auto dot = path.find_last_of('.');
  const auto slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return CloudFormat::Unknown;
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == "las") return CloudFormat::Las;
  if (ext == "laz") return CloudFormat::Laz;
  if (ext == "pcd") return CloudFormat::Pcd;
  if (ext == "ply") return CloudFormat::Ply;
  if (ext == "xyz" || ext == "txt" || ext == "pts") return CloudFormat::Xyz;
  if (ext == "csv") return CloudFormat::Csv;
  return CloudFormat::Unknown;
}

namespace {

bool startsWith(const std::string& s, std::size_t pos, const char* prefix) {
  const std::size_t n = std::strlen(prefix);
  return s.size() >= pos + n && s.compare(pos, n, prefix) == 0;
}

CloudFormat detectFromContent(const std::string& head) {
  // LASzip marks a compressed file by bit 7 (bit 6 in early versions) of the point format.
  if (startsWith(head, 0, "LASF")) {
    return head.size() > 104 && (static_cast<unsigned char>(head[104]) & 0xC0) != 0 ? CloudFormat::Laz : CloudFormat::Las;
  }
  if (startsWith(head, 0, "ply\n") || startsWith(head, 0, "ply\r\n")) return CloudFormat::Ply;
  // PCD: '#' comment lines, then VERSION/FIELDS/... header keys (PCD v0.7 spec).
  std::size_t pos = 0;
  while (pos < head.size()) {
    if (head[pos] == '#') {
      if (startsWith(head, pos, "# .PCD")) return CloudFormat::Pcd;
    } else {
      if (startsWith(head, pos, "VERSION") || startsWith(head, pos, "FIELDS")) return CloudFormat::Pcd;
      break;
    }
    const auto nl = head.find('\n', pos);
    if (nl == std::string::npos) break;
    pos = nl + 1;
  }
  // Text: no NUL and no other control bytes except whitespace.
  if (head.empty()) return CloudFormat::Unknown;
  for (char ch : head) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == 0 || (c < 32 && c != '\n' && c != '\r' && c != '\t' && c != '\f' && c != '\v')) return CloudFormat::Unknown;
  }
  // The first line that is neither blank nor a comment decides between CSV and whitespace.
  pos = 0;
  while (pos < head.size()) {
    auto nl = head.find('\n', pos);
    if (nl == std::string::npos) nl = head.size();
    const std::string line = head.substr(pos, nl - pos);
    const auto first = line.find_first_not_of(" \t\r");
    if (first != std::string::npos && line[first] != '#' && !startsWith(line, first, "//")) {
      return line.find(',') != std::string::npos ? CloudFormat::Csv : CloudFormat::Xyz;
    }
    pos = nl + 1;
  }
  return CloudFormat::Unknown;
}

}  // namespace

CloudFormat detectFormat(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open file for reading");
  std::string head(4096, '\0');
  in.read(&head[0], static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  const CloudFormat by_content = detectFromContent(head);
  return by_content != CloudFormat::Unknown ? by_content : formatFromExtension(path);
}

PointCloudReader::~PointCloudReader() = default;

void WriteOptions::validate() const {
  require(las_point_format >= -1 && las_point_format <= 10, "WriteOptions.las_point_format must be -1 (auto) or 0-10");
  require(las_scale.allFinite() && (las_scale.array() > 0.0).all(), "WriteOptions.las_scale must be finite and > 0");
  require(laz_chunk_size > 0, "WriteOptions.laz_chunk_size must be > 0");
}

namespace detail {

ReaderBase::ReaderBase(const std::string& path, CloudFormat format, const ReadOptions& options) : options_(options) {
  options_.validate();
  info_.format = format;
  report_.path = path;
  report_.format = format;
}

void ReaderBase::warn(const std::string& message) { report_.warnings.push_back(report_.path + ": " + message); }

void ReaderBase::readAll(PointCloud& out) {
  out = PointCloud();
  out.setOrigin(info_.origin);
  PointCloud chunk;
  while (readChunk(chunk, options_.chunk_points) > 0) out.append(chunk);
}

BoxFilterReader::BoxFilterReader(std::unique_ptr<ReaderBase> inner)
    : ReaderBase(inner->report().path, inner->info().format, inner->options()), inner_(std::move(inner)) {
  info_ = inner_->info();
}

const ReadReport& BoxFilterReader::report() const {
  own_report_ = inner_->report();
  own_report_.points_read = points_kept_;
  own_report_.points_outside_box = points_outside_;
  return own_report_;
}

std::size_t BoxFilterReader::readChunk(PointCloud& out, std::size_t max_points) {
  const Eigen::AlignedBox2d& box = options_.xy_box;
  PointCloud chunk;
  while (inner_->readChunk(chunk, max_points) > 0) {
    std::vector<bool> keep(chunk.size());
    std::size_t kept = 0;
    for (std::size_t i = 0; i < chunk.size(); ++i) {
      keep[i] = box.contains(chunk.point(i).head<2>() + chunk.origin().head<2>());
      if (keep[i]) ++kept;
    }
    points_outside_ += chunk.size() - kept;
    if (kept == 0) continue;
    out = chunk.select(keep);
    points_kept_ += kept;
    return kept;
  }
  out = PointCloud();
  out.setOrigin(info_.origin);
  return 0;
}

MemoryReader::MemoryReader(const std::string& path, CloudFormat format, const ReadOptions& options, PointCloud cloud)
    : ReaderBase(path, format, options), cloud_(std::move(cloud)) {
  info_.origin = cloud_.origin();
}

std::size_t MemoryReader::readChunk(PointCloud& out, std::size_t max_points) {
  const std::size_t n = std::min(max_points, cloud_.size() - next_);
  std::vector<std::size_t> idx(n);
  for (std::size_t i = 0; i < n; ++i) idx[i] = next_ + i;
  out = cloud_.select(idx);
  next_ += n;
  report_.points_read += n;
  return n;
}

void MemoryReader::readAll(PointCloud& out) {
  if (next_ == 0) {
    out = std::move(cloud_);
    next_ = out.size();
    report_.points_read += out.size();
    cloud_ = PointCloud();
    return;
  }
  ReaderBase::readAll(out);
}

PointCloud readAllChecked(ReaderBase& reader, ReadReport* report) {
  PointCloud cloud;
  reader.readAll(cloud);
  const ReadReport& r = reader.report();
  for (const auto& w : r.warnings) logWarning(w);
  if (report) *report = r;
  if (cloud.empty()) {
    if (r.points_dropped_nonfinite > 0) {
      throw IoError(r.path, "empty cloud: all " + std::to_string(r.points_dropped_nonfinite) +
                                " points have non-finite coordinates");
    }
    if (r.points_outside_box > 0 || !reader.options().xy_box.isEmpty()) {
      const auto& b = reader.options().xy_box;
      throw IoError(r.path, "empty cloud: no point lies inside the xy box [" + std::to_string(b.min().x()) + ", " +
                                std::to_string(b.min().y()) + "] - [" + std::to_string(b.max().x()) + ", " +
                                std::to_string(b.max().y()) + "] (" + std::to_string(r.points_outside_box) +
                                " points outside it)");
    }
    throw IoError(r.path, "empty cloud (the file holds no points)");
  }
  return cloud;
}

void checkWritable(const PointCloud& cloud, const std::string& path) {
  if (cloud.empty()) throw InvalidArgument("writePointCloud " + path + ": empty cloud");
  cloud.validate(("writePointCloud " + path).c_str());
}

std::uint64_t fileSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw IoError(path, "cannot open file for reading");
  const auto end = in.tellg();
  if (end < 0) throw IoError(path, "cannot determine the file size");
  return static_cast<std::uint64_t>(end);
}

Eigen::Vector3d floorOrigin(const Eigen::Vector3d& p) {
  return Eigen::Vector3d(std::floor(p.x()), std::floor(p.y()), std::floor(p.z()));
}

}  // namespace detail
}  // namespace sylva::io
