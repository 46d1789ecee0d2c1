// The scans directory: LAS scans + pose CSVs (docs/map_building.md).
#include "sylva/localization/scan_directory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::localization {

namespace fs = std::filesystem;

namespace {

const char* const kPoseHeader = "index,time_s,x,y,z,qx,qy,qz,qw";
const char* const kGyroHeader = "time_s,wx,wy,wz";

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

}  // namespace

namespace {

/// One data row of a numeric CSV, with where it is (for error messages).
struct CsvRow {
  std::vector<double> values;
  int line = 0;
  std::int64_t offset = 0;
};

/// The data rows of a CSV whose header is `header` (spaces ignored) and whose every cell is
/// a finite number; `kind` names the file in errors ("pose CSV"). IoError naming the file and
/// line otherwise. '#' lines and blank lines are skipped.
std::vector<CsvRow> readNumericCsv(const std::string& path, const char* header, const std::string& kind) {
  std::ifstream in(path);
  if (!in) throw IoError(path, "cannot open " + kind);
  const std::size_t columns = static_cast<std::size_t>(std::count(header, header + std::strlen(header), ',')) + 1;
  std::vector<CsvRow> out;
  std::string line;
  std::int64_t offset = 0;
  int line_no = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::int64_t line_offset = offset;
    offset += static_cast<std::int64_t>(line.size()) + 1;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    if (!header_seen) {
      std::string h = t;
      h.erase(std::remove(h.begin(), h.end(), ' '), h.end());
      if (h != header)
        throw IoError(path, line_offset, "line " + std::to_string(line_no) + ": expected the header '" + header + "'");
      header_seen = true;
      continue;
    }
    std::vector<std::string> cells;
    std::stringstream ss(t);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(trim(cell));
    const std::string where = "line " + std::to_string(line_no) + ": ";
    if (cells.size() != columns)
      throw IoError(path, line_offset, where + "expected " + std::to_string(columns) + " columns (" + header + "), got " +
                                           std::to_string(cells.size()));
    CsvRow row;
    row.line = line_no;
    row.offset = line_offset;
    row.values.resize(columns);
    for (std::size_t c = 0; c < columns; ++c) {
      char* end = nullptr;
      row.values[c] = std::strtod(cells[c].c_str(), &end);
      if (cells[c].empty() || end == nullptr || *end != '\0' || !std::isfinite(row.values[c]))
        throw IoError(path, line_offset, where + "column " + std::to_string(c + 1) + " is not a finite number: '" + cells[c] + "'");
    }
    out.push_back(std::move(row));
  }
  if (!header_seen) throw IoError(path, "empty " + kind + " (no header '" + std::string(header) + "')");
  return out;
}

}  // namespace

std::vector<StampedPose> readPoseCsv(const std::string& path) {
  std::vector<StampedPose> out;
  std::map<std::size_t, int> seen;
  for (const CsvRow& row : readNumericCsv(path, kPoseHeader, "pose CSV")) {
    const std::vector<double>& v = row.values;
    const std::string where = "line " + std::to_string(row.line) + ": ";
    if (v[0] < 0.0 || v[0] != std::floor(v[0]) || v[0] > 1e12)
      throw IoError(path, row.offset, where + "index must be a non-negative integer");
    const Eigen::Quaterniond q(v[8], v[5], v[6], v[7]);
    if (q.norm() < 1e-6) throw IoError(path, row.offset, where + "the quaternion is zero");
    StampedPose p;
    p.index = static_cast<std::size_t>(v[0]);
    p.time_s = v[1];
    p.pose = Pose3(Eigen::Vector3d(v[2], v[3], v[4]), q);
    if (seen.count(p.index))
      throw IoError(path, row.offset, where + "index " + std::to_string(p.index) + " repeats line " + std::to_string(seen[p.index]));
    seen[p.index] = row.line;
    out.push_back(p);
  }
  return out;
}

GyroStream readGyroCsv(const std::string& path) {
  const std::vector<CsvRow> rows = readNumericCsv(path, kGyroHeader, "gyro CSV");
  Eigen::VectorXd t(static_cast<Eigen::Index>(rows.size()));
  Eigen::MatrixX3d w(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    t[r] = rows[i].values[0];
    w.row(r) << rows[i].values[1], rows[i].values[2], rows[i].values[3];
  }
  try {
    return GyroStream(std::move(t), std::move(w), path);
  } catch (const InvalidArgument& e) {
    // Sample i is data row i; name its line. The stream's message starts with its name (the
    // path, which may itself hold "sample N"), so the sample is read after it.
    const std::string msg = e.what();
    const std::string prefix = "GyroStream '" + path + "': ";
    const std::string rest = msg.rfind(prefix, 0) == 0 ? msg.substr(prefix.size()) : msg;
    const std::regex sample_re("^sample ([0-9]+)");
    std::smatch m;
    if (std::regex_search(rest, m, sample_re)) {
      const std::size_t i = static_cast<std::size_t>(std::stoull(m[1].str()));
      if (i < rows.size()) throw IoError(path, rows[i].offset, "line " + std::to_string(rows[i].line) + ": " + msg);
    }
    throw IoError(path, msg);
  }
}

void writeGyroCsv(const std::string& path, const GyroStream& gyro) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw IoError(path, "cannot create gyro CSV");
  out << kGyroHeader << '\n';
  char buf[256];
  for (Eigen::Index i = 0; i < gyro.times().size(); ++i) {
    std::snprintf(buf, sizeof(buf), "%.17g,%.17g,%.17g,%.17g\n", gyro.times()[i], gyro.rates()(i, 0), gyro.rates()(i, 1),
                  gyro.rates()(i, 2));
    out << buf;
  }
  out.flush();
  if (!out) throw IoError(path, "write failed");
}

void writePoseCsv(const std::string& path, const std::vector<StampedPose>& poses) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw IoError(path, "cannot create pose CSV");
  out << kPoseHeader << '\n';
  char buf[512];
  for (const StampedPose& p : poses) {
    const Eigen::Quaterniond& q = p.pose.rotation;
    std::snprintf(buf, sizeof(buf), "%zu,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", p.index, p.time_s,
                  p.pose.translation.x(), p.pose.translation.y(), p.pose.translation.z(), q.x(), q.y(), q.z(), q.w());
    out << buf;
  }
  out.flush();
  if (!out) throw IoError(path, "write failed");
}

std::string scanFileName(std::size_t index) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "scan_%06zu.las", index);
  return buf;
}

ScanDirectory ScanDirectory::open(const std::string& directory) {
  std::error_code ec;
  if (!fs::is_directory(directory, ec)) throw IoError(directory, "not a directory (expected a scans directory)");
  ScanDirectory d;
  d.directory_ = directory;
  const std::regex name_re("scan_([0-9]+)\\.la[sz]", std::regex::icase);  // LAS or LAZ
  std::vector<std::pair<std::size_t, std::string>> found;
  for (const auto& entry : fs::directory_iterator(directory)) {
    if (!entry.is_regular_file()) continue;
    std::smatch m;
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, m, name_re)) found.emplace_back(static_cast<std::size_t>(std::stoull(m[1].str())), name);
  }
  std::sort(found.begin(), found.end());
  for (const auto& f : found) {
    d.indices_.push_back(f.first);
    d.files_.push_back(f.second);
  }
  if (d.indices_.empty()) throw IoError(directory, "no scan_NNNNNN.las (or .laz) files in the scans directory");
  for (std::size_t i = 1; i < d.indices_.size(); ++i)
    if (d.indices_[i] == d.indices_[i - 1])
      throw IoError(directory, "two scan files with index " + std::to_string(d.indices_[i]));
  const auto load = [&](const char* file, std::vector<StampedPose>& poses, std::map<std::size_t, std::size_t>& rows) {
    const fs::path p = fs::path(directory) / file;
    if (!fs::exists(p)) return;
    poses = readPoseCsv(p.string());
    for (std::size_t r = 0; r < poses.size(); ++r) {
      if (!std::binary_search(d.indices_.begin(), d.indices_.end(), poses[r].index))
        throw IoError(p.string(), "row " + std::to_string(r + 1) + ": index " + std::to_string(poses[r].index) +
                                      " has no scan file " + scanFileName(poses[r].index));
      rows[poses[r].index] = r;
    }
  };
  load("trajectory.csv", d.trajectory_, d.trajectory_row_);
  load("odometry.csv", d.odometry_, d.odometry_row_);
  const fs::path gyro = fs::path(directory) / "gyro.csv";
  if (fs::exists(gyro)) d.gyro_ = readGyroCsv(gyro.string());
  return d;
}

std::string ScanDirectory::scanPath(std::size_t i) const {
  require(i < indices_.size(), "ScanDirectory.scanPath: scan " + std::to_string(i) + " out of range (" +
                                   std::to_string(indices_.size()) + " scans)");
  return (fs::path(directory_) / files_[i]).string();
}

PointCloud ScanDirectory::readScan(std::size_t i) const {
  io::ReadOptions opt;
  opt.recentre = false;  // sensor-frame coordinates are small; keep them as stored
  return io::readPointCloud(scanPath(i), opt);
}

bool ScanDirectory::trajectoryPose(std::size_t index, StampedPose& out) const {
  const auto it = trajectory_row_.find(index);
  if (it == trajectory_row_.end()) return false;
  out = trajectory_[it->second];
  return true;
}

bool ScanDirectory::odometryPose(std::size_t index, StampedPose& out) const {
  const auto it = odometry_row_.find(index);
  if (it == odometry_row_.end()) return false;
  out = odometry_[it->second];
  return true;
}

void writeScanDirectory(const std::string& directory, const std::vector<PointCloud>& scans,
                        const std::vector<double>& time_s, const std::vector<Pose3>& trajectory,
                        const std::vector<Pose3>& odometry, const GyroStream& gyro) {
  require(!scans.empty(), "writeScanDirectory: no scans");
  require(time_s.size() == scans.size(), "writeScanDirectory: time_s needs one entry per scan (" +
                                             std::to_string(scans.size()) + "), got " + std::to_string(time_s.size()));
  require(trajectory.empty() || trajectory.size() == scans.size(),
          "writeScanDirectory: trajectory must be empty or hold one pose per scan");
  require(odometry.empty() || odometry.size() == scans.size(),
          "writeScanDirectory: odometry must be empty or hold one pose per scan");
  for (std::size_t i = 0; i < scans.size(); ++i) {
    require(!scans[i].empty(), "writeScanDirectory: scan " + std::to_string(i) + " is empty");
    require(scans[i].hasTimestamp(), "writeScanDirectory: scan " + std::to_string(i) + " has no per-point timestamps");
    scans[i].validate(("scan " + std::to_string(i)).c_str());
  }
  std::error_code ec;
  fs::create_directories(directory, ec);
  if (ec) throw IoError(directory, "cannot create the scans directory: " + ec.message());
  // Remove an older sequence's files so the directory holds exactly this one.
  const std::regex name_re("scan_([0-9]+)\\.las", std::regex::icase);
  for (const auto& entry : fs::directory_iterator(directory)) {
    if (entry.is_regular_file() && std::regex_match(entry.path().filename().string(), name_re)) fs::remove(entry.path(), ec);
  }
  for (const char* f : {"trajectory.csv", "odometry.csv", "gyro.csv"}) fs::remove(fs::path(directory) / f, ec);
  io::WriteOptions wo;
  wo.format = io::CloudFormat::Las;
  wo.las_point_format = 6;  // LAS 1.4, with gps_time
  wo.las_generating_software = "sylva scan directory";
  for (std::size_t i = 0; i < scans.size(); ++i)
    io::writePointCloud((fs::path(directory) / scanFileName(i)).string(), scans[i], wo);
  const auto rows = [&](const std::vector<Pose3>& poses) {
    std::vector<StampedPose> r(poses.size());
    for (std::size_t i = 0; i < poses.size(); ++i) r[i] = {i, time_s[i], poses[i]};
    return r;
  };
  if (!trajectory.empty()) writePoseCsv((fs::path(directory) / "trajectory.csv").string(), rows(trajectory));
  if (!odometry.empty()) writePoseCsv((fs::path(directory) / "odometry.csv").string(), rows(odometry));
  if (!gyro.empty()) writeGyroCsv((fs::path(directory) / "gyro.csv").string(), gyro);
}

}  // namespace sylva::localization
