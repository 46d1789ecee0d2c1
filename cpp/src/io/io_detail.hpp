#pragma once
// Internals of sylva::io shared by the reader/writer sources. Kept free of PCL so that the
// LAS and XYZ code builds alone (the AddressSanitizer test target compiles only those).
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "sylva/io/point_cloud_io.hpp"

namespace sylva::io::detail {

/// Common state of every reader; readAll() decodes straight into one allocation where it can.
class ReaderBase : public PointCloudReader {
 public:
  ReaderBase(const std::string& path, CloudFormat format, const ReadOptions& options);
  const CloudInfo& info() const override { return info_; }
  const ReadReport& report() const override { return report_; }
  /// Reads every remaining point into out (out's origin = info().origin).
  virtual void readAll(PointCloud& out);
  const ReadOptions& options() const override { return options_; }

 protected:
  void warn(const std::string& message);
  ReadOptions options_;
  CloudInfo info_;
  ReadReport report_;
};

/// Applies ReadOptions::xy_box to a reader that cannot filter itself (PCD, PLY, XYZ/CSV; the
/// LAS/LAZ readers filter records before decoding them).
class BoxFilterReader final : public ReaderBase {
 public:
  explicit BoxFilterReader(std::unique_ptr<ReaderBase> inner);
  const ReadReport& report() const override;
  std::size_t readChunk(PointCloud& out, std::size_t max_points) override;

 private:
  std::unique_ptr<ReaderBase> inner_;
  mutable ReadReport own_report_;
  std::uint64_t points_kept_ = 0;
  std::uint64_t points_outside_ = 0;
};

/// Serves an already loaded cloud in chunks (PCD/PLY through PCL).
class MemoryReader final : public ReaderBase {
 public:
  MemoryReader(const std::string& path, CloudFormat format, const ReadOptions& options, PointCloud cloud);
  std::size_t readChunk(PointCloud& out, std::size_t max_points) override;
  void readAll(PointCloud& out) override;
  ReadReport& mutableReport() { return report_; }
  CloudInfo& mutableInfo() { return info_; }

 private:
  PointCloud cloud_;
  std::size_t next_ = 0;
};

std::unique_ptr<ReaderBase> openLas(const std::string& path, const ReadOptions& options);
std::unique_ptr<ReaderBase> openText(const std::string& path, const ReadOptions& options, CloudFormat format);
/// PCD/PLY through PCL (pcl_io.cpp).
std::unique_ptr<ReaderBase> openPcl(const std::string& path, const ReadOptions& options, CloudFormat format);
/// Opens by detected format (PCL readers included unless built without them).
std::unique_ptr<ReaderBase> openAny(const std::string& path, const ReadOptions& options);
/// Reads everything, applies the empty-cloud rule, logs warnings, fills *report.
PointCloud readAllChecked(ReaderBase& reader, ReadReport* report);

void writeLas(const std::string& path, const PointCloud& cloud, const WriteOptions& options);
void writeText(const std::string& path, const PointCloud& cloud, CloudFormat format);
void writePcl(const std::string& path, const PointCloud& cloud, CloudFormat format);

/// Checks the cloud a writer gets: not empty, attributes of the right length, finite.
void checkWritable(const PointCloud& cloud, const std::string& path);

/// RAII FILE* with 64-bit offsets.
struct File {
  std::FILE* f = nullptr;
  File() = default;
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  ~File() {
    if (f) std::fclose(f);
  }
};
/// A little-endian value at p (LAS is little-endian; checked for the host in las_point_reader.cpp).
template <class T>
T readLe(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

/// A byte buffer that grows without zero-filling (records are overwritten before they are
/// read; clearing hundreds of MB first would cost as much as a fast decode). Contents are not
/// kept across growth.
class ByteBuffer {
 public:
  std::uint8_t* resize(std::size_t n) {
    if (n > capacity_) {
      data_.reset(new std::uint8_t[n]);
      capacity_ = n;
    }
    size_ = n;
    return data_.get();
  }
  std::uint8_t* data() { return data_.get(); }
  const std::uint8_t* data() const { return data_.get(); }
  std::size_t size() const { return size_; }

 private:
  std::unique_ptr<std::uint8_t[]> data_;
  std::size_t capacity_ = 0;
  std::size_t size_ = 0;
};

/// Size of a file in bytes; IoError if it cannot be opened.
std::uint64_t fileSize(const std::string& path);

/// Standard record sizes of LAS point formats 0-10 (LAS 1.4 R15 Table 7 ff.).
extern const int kLasRecordSize[11];

/// Floors each component to whole metres (a stable, readable origin).
Eigen::Vector3d floorOrigin(const Eigen::Vector3d& p);

}  // namespace sylva::io::detail
