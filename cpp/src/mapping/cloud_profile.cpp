// Profile of a point cloud: densities, lowest surface, relief, normalised heights and scan
// geometry. The measures and thresholds are explained in cloud_profile.hpp and docs/mapping.md.
#include "sylva/mapping/cloud_profile.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/core/text_format.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::mapping {

std::string toString(SensorGeometry geometry) {
  return geometry == SensorGeometry::Airborne ? "airborne" : "ground";
}

void CloudProfileConfig::validate() const {
  require(max_sample_points >= 1000, "CloudProfileConfig.max_sample_points must be >= 1000 (got " +
                                         std::to_string(max_sample_points) + ")");
  require(file_chunk_points > 0, "CloudProfileConfig.file_chunk_points must be > 0");
}

namespace {

// Thresholds of the profile (each explained in cloud_profile.hpp).
constexpr double kFinestColumnM = 0.25;
constexpr std::size_t kMaxBaseColumns = 4000000;
constexpr double kMinMedianPerColumn = 8.0;
constexpr double kGroundLayerM = 0.3;
constexpr double kNotTerrainM = 0.5;
constexpr double kBandLoM = 1.0, kBandHiM = 3.0;
constexpr double kVoxelM = 0.1;
constexpr int kWallVoxels = 5;
constexpr std::uint64_t kMinBandPoints = 200;
constexpr double kGroundVerticalFraction = 0.1;
constexpr double kAirborneMaxDensity = 100.0;
constexpr double kAirborneMultipleReturns = 0.1;
constexpr double kNormalisedZ = 0.3;
constexpr double kNormalisedShare = 0.8;
constexpr std::size_t kMaxBandSample = 1000000;

double percentile(std::vector<float> v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(std::min<double>(static_cast<double>(v.size() - 1),
                                                             std::floor(q * static_cast<double>(v.size() - 1) + 0.5)));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return static_cast<double>(v[k]);
}

/// Accumulates a cloud chunk by chunk (bounds known in advance), then measures it.
class Profiler {
 public:
  Profiler(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, std::uint64_t expected_points,
           const CloudProfileConfig& cfg)
      : lo_(lo), hi_(hi) {
    const double ex = std::max(hi.x() - lo.x(), 1e-6), ey = std::max(hi.y() - lo.y(), 1e-6);
    g0_ = kFinestColumnM;
    while ((ex / g0_ + 1.0) * (ey / g0_ + 1.0) > static_cast<double>(kMaxBaseColumns)) g0_ *= 2.0;
    nx_ = static_cast<int>(std::floor(ex / g0_)) + 1;
    ny_ = static_cast<int>(std::floor(ey / g0_)) + 1;
    count_.assign(static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_), 0);
    zmin_.assign(count_.size(), std::numeric_limits<float>::infinity());
    stride_ = std::max<std::uint64_t>(1, (expected_points + cfg.max_sample_points - 1) / cfg.max_sample_points);
  }

  void add(const PointCloud& chunk) {
    const PointMatrix& xyz = chunk.xyz();
    const Eigen::Vector3d shift = chunk.origin() - lo_;
    const bool ret = chunk.hasReturnNumber();
    has_returns_ = has_returns_ || ret;
    for (Eigen::Index i = 0; i < xyz.rows(); ++i) {
      const double x = xyz(i, 0) + shift.x(), y = xyz(i, 1) + shift.y(), z = xyz(i, 2) + shift.z();
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) continue;
      const int ix = std::clamp(static_cast<int>(x / g0_), 0, nx_ - 1);
      const int iy = std::clamp(static_cast<int>(y / g0_), 0, ny_ - 1);
      const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix);
      ++count_[c];
      zmin_[c] = std::min(zmin_[c], static_cast<float>(z));
      if (ret && chunk.return_number[static_cast<std::size_t>(i)] > 1) ++multiple_;
      if (seen_ % stride_ == 0) sample_.push_back({static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)});
      ++seen_;
    }
  }

  CloudProfile finish() {
    CloudProfile p;
    p.points = seen_;
    if (seen_ == 0) throw InvalidArgument("profileCloud: the cloud holds no finite points");
    p.min_m = lo_;
    p.max_m = hi_;
    p.has_return_numbers = has_returns_;
    p.multiple_return_fraction = static_cast<double>(multiple_) / static_cast<double>(seen_);

    // Lowest surface: coarsen 2 x 2 until the median occupied column holds >= 8 points.
    double g = g0_;
    int nx = nx_, ny = ny_;
    std::vector<std::uint32_t> count = count_;
    std::vector<float> zmin = zmin_;
    for (;;) {
      std::vector<float> occupied;
      for (std::uint32_t k : count)
        if (k > 0) occupied.push_back(static_cast<float>(k));
      const double median = percentile(occupied, 0.5);
      if (median >= kMinMedianPerColumn || (nx == 1 && ny == 1)) break;
      const int mx = (nx + 1) / 2, my = (ny + 1) / 2;
      std::vector<std::uint32_t> c2(static_cast<std::size_t>(mx) * static_cast<std::size_t>(my), 0);
      std::vector<float> z2(c2.size(), std::numeric_limits<float>::infinity());
      for (int iy = 0; iy < ny; ++iy)
        for (int ix = 0; ix < nx; ++ix) {
          const std::size_t s = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix);
          const std::size_t d = static_cast<std::size_t>(iy / 2) * static_cast<std::size_t>(mx) + static_cast<std::size_t>(ix / 2);
          c2[d] += count[s];
          z2[d] = std::min(z2[d], zmin[s]);
        }
      count.swap(c2);
      zmin.swap(z2);
      nx = mx;
      ny = my;
      g *= 2.0;
    }
    p.column_m = g;
    auto id = [nx](int ix, int iy) { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix); };
    // A column is terrain-like unless its lowest return lies more than a 45 deg rise plus
    // kNotTerrainM above the lowest of its 8 neighbours: such a column holds only crown or
    // stem returns (the ground under it was not seen) and is left out of relief and slope.
    const float rise = static_cast<float>(g * std::sqrt(2.0) + kNotTerrainM);
    std::vector<std::uint8_t> terrain(count.size(), 0);
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const std::size_t c = id(ix, iy);
        if (count[c] == 0) continue;
        float lowest = zmin[c];
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if (jx >= 0 && jy >= 0 && jx < nx && jy < ny && count[id(jx, jy)] > 0) lowest = std::min(lowest, zmin[id(jx, jy)]);
          }
        terrain[c] = zmin[c] <= lowest + rise;
      }
    std::vector<float> z0s, slopes(count.size(), 0.0f), slope_list;
    std::size_t near_zero = 0;
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const std::size_t c = id(ix, iy);
        if (count[c] == 0) continue;
        ++p.columns_occupied;
        const float z0 = zmin[c];
        if (std::fabs(static_cast<double>(z0) + lo_.z()) <= kNormalisedZ) ++near_zero;
        if (!terrain[c]) {
          slopes[c] = 1.0f;  // unknown ground: the widest ground-layer allowance
          continue;
        }
        z0s.push_back(z0);
        float s = 0.0f;
        const int nb[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
        for (const auto& d : nb) {
          const int jx = ix + d[0], jy = iy + d[1];
          if (jx < 0 || jy < 0 || jx >= nx || jy >= ny || !terrain[id(jx, jy)]) continue;
          s = std::max(s, std::fabs(z0 - zmin[id(jx, jy)]) / static_cast<float>(g));
        }
        slopes[c] = std::min(s, 1.0f);
        slope_list.push_back(slopes[c]);
      }
    p.area_m2 = static_cast<double>(p.columns_occupied) * g * g;
    p.points_per_m2 = static_cast<double>(seen_) / p.area_m2;
    p.relief_m = percentile(z0s, 0.98) - percentile(z0s, 0.02);
    p.slope_p50 = percentile(slope_list, 0.5);
    p.slope_p90 = percentile(slope_list, 0.9);
    p.normalised_column_fraction = static_cast<double>(near_zero) / static_cast<double>(p.columns_occupied);
    p.z_normalised = p.columns_occupied >= 4 && p.normalised_column_fraction >= kNormalisedShare;

    // Ground layer and band, on the sample.
    std::uint64_t ground = 0, band = 0;
    std::vector<std::uint64_t> keys;
    std::vector<std::size_t> band_idx;
    for (std::size_t i = 0; i < sample_.size(); ++i) {
      const Pt& q = sample_[i];
      const int ix = std::clamp(static_cast<int>(static_cast<double>(q.x) / g), 0, nx - 1), iy = std::clamp(static_cast<int>(static_cast<double>(q.y) / g), 0, ny - 1);
      const std::size_t c = id(ix, iy);
      const double h = static_cast<double>(q.z) - static_cast<double>(zmin[c]);
      if (h <= kGroundLayerM + static_cast<double>(slopes[c]) * g * std::sqrt(2.0)) ++ground;
      if (h >= kBandLoM && h < kBandHiM) {
        ++band;
        band_idx.push_back(i);
      }
    }
    const std::size_t band_step = std::max<std::size_t>(1, (band_idx.size() + kMaxBandSample - 1) / kMaxBandSample);
    for (std::size_t k = 0; k < band_idx.size(); k += band_step) {
      const Pt& q = sample_[band_idx[k]];
      const int ix = std::clamp(static_cast<int>(static_cast<double>(q.x) / g), 0, nx - 1), iy = std::clamp(static_cast<int>(static_cast<double>(q.y) / g), 0, ny - 1);
      const double h = static_cast<double>(q.z) - static_cast<double>(zmin[id(ix, iy)]);
      const auto vx = static_cast<std::uint64_t>(static_cast<double>(q.x) / kVoxelM) & 0xFFFFFFu;
      const auto vy = static_cast<std::uint64_t>(static_cast<double>(q.y) / kVoxelM) & 0xFFFFFFu;
      const auto vz = static_cast<std::uint64_t>((h - kBandLoM) / kVoxelM) & 0xFFFFu;
      keys.push_back((vy << 40) | (vx << 16) | vz);
    }
    std::sort(keys.begin(), keys.end());
    std::uint64_t wall_points = 0;
    for (std::size_t i = 0; i < keys.size();) {
      const std::uint64_t column = keys[i] >> 16;
      std::size_t j = i;
      int slots = 0;
      std::uint64_t last = ~std::uint64_t{0};
      while (j < keys.size() && (keys[j] >> 16) == column) {
        if (keys[j] != last) ++slots;
        last = keys[j];
        ++j;
      }
      if (slots >= kWallVoxels) wall_points += j - i;
      i = j;
    }
    const double scale = static_cast<double>(seen_) / static_cast<double>(std::max<std::size_t>(1, sample_.size()));
    p.ground_points_per_m2 = static_cast<double>(ground) * scale / p.area_m2;
    p.ground_fraction = static_cast<double>(ground) / static_cast<double>(std::max<std::size_t>(1, sample_.size()));
    p.ground_spacing_m = p.ground_points_per_m2 > 0.0 ? 1.0 / std::sqrt(p.ground_points_per_m2) : 0.0;
    p.band_points = static_cast<std::uint64_t>(std::llround(static_cast<double>(band) * scale));
    p.vertical_fraction = keys.empty() ? 0.0 : static_cast<double>(wall_points) / static_cast<double>(keys.size());

    // Evidence and the geometry decision.
    p.evidence.push_back(format("%.0f points on %.0f m^2 occupied", static_cast<double>(seen_), p.area_m2) +
                        format(" (%.3g m columns): %.3g points/m^2", g, p.points_per_m2));
    p.evidence.push_back(format("ground layer: %.0f %% of the points, %.3g points/m^2 (mean spacing %.2g m)",
                             100.0 * p.ground_fraction, p.ground_points_per_m2, p.ground_spacing_m));
    p.evidence.push_back(format("relief %.3g m; slope of the lowest surface: median %.0f %%, 90th percentile %.0f %%",
                             p.relief_m, 100.0 * p.slope_p50, 100.0 * p.slope_p90));
    p.evidence.push_back(p.z_normalised
                             ? format("z is height above ground: the lowest surface lies within 0.3 m of z = 0 in %.0f %% of the columns",
                                   100.0 * p.normalised_column_fraction)
                             : format("z is not normalised: the lowest surface lies within 0.3 m of z = 0 in %.0f %% of the columns",
                                   100.0 * p.normalised_column_fraction));
    if (p.has_return_numbers)
      p.evidence.push_back(format("%.0f %% of the points are second or later returns", 100.0 * p.multiple_return_fraction));
    if (p.band_points >= kMinBandPoints) {
      p.geometry = p.vertical_fraction >= kGroundVerticalFraction ? SensorGeometry::Ground : SensorGeometry::Airborne;
      p.evidence.push_back(format("%.0f %% of the %.0f returns 1-3 m above the ground lie on vertical surfaces ", 100.0 * p.vertical_fraction,
                               static_cast<double>(p.band_points)) +
                           (p.geometry == SensorGeometry::Ground ? "(trunks seen side-on): a ground-based scanner"
                                                                 : "(a ground-based scanner would see trunks side-on): airborne"));
    } else {
      const bool airborne = p.points_per_m2 < kAirborneMaxDensity ||
                            (p.has_return_numbers && p.multiple_return_fraction >= kAirborneMultipleReturns);
      p.geometry = airborne ? SensorGeometry::Airborne : SensorGeometry::Ground;
      p.evidence.push_back(format("only %.0f returns 1-3 m above the ground (no stems to judge by); ", static_cast<double>(p.band_points)) +
                           (airborne ? format("%.3g points/m^2 or multiple returns: airborne", p.points_per_m2)
                                     : format("%.3g points/m^2 and single returns: ground-based", p.points_per_m2)));
    }
    return p;
  }

 private:
  struct Pt {
    float x, y, z;
  };
  Eigen::Vector3d lo_, hi_;
  double g0_ = kFinestColumnM;
  int nx_ = 1, ny_ = 1;
  std::vector<std::uint32_t> count_;
  std::vector<float> zmin_;
  std::vector<Pt> sample_;
  std::uint64_t stride_ = 1, seen_ = 0, multiple_ = 0;
  bool has_returns_ = false;
};

}  // namespace

CloudProfile profileCloud(const PointCloud& cloud, const CloudProfileConfig& config) {
  config.validate();
  require(!cloud.empty(), "profileCloud: the point cloud is empty");
  cloud.validate("profileCloud input cloud");
  Eigen::Vector3d lo, hi;
  cloud.bounds(lo, hi);
  Profiler profiler(lo + cloud.origin(), hi + cloud.origin(), cloud.size(), config);
  profiler.add(cloud);
  return profiler.finish();
}

CloudProfile profileCloudFile(const std::string& path, const CloudProfileConfig& config) {
  return profileCloudFile(path, config, {}, nullptr);
}

CloudProfile profileCloudFile(const std::string& path, const CloudProfileConfig& config,
                              const ProfiledChunkVisitor& visit, io::CloudInfo* info_out) {
  config.validate();
  io::ReadOptions opts;
  opts.recentre = true;
  opts.read_attributes = true;
  opts.chunk_points = config.file_chunk_points;
  opts.threads = config.read_threads;
  auto reader = io::PointCloudReader::open(path, opts);
  io::CloudInfo info = reader->info();
  PointCloud chunk;
  std::uint64_t expected = info.point_count_known ? info.point_count : 0;
  if (!info.min.allFinite() || !info.max.allFinite() || !info.point_count_known) {
    // XYZ/CSV: bounds and count are unknown before reading; one extra pass finds them.
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    expected = 0;
    while (reader->readChunk(chunk, config.file_chunk_points) > 0) {
      Eigen::Vector3d a, b;
      chunk.bounds(a, b);
      lo = lo.cwiseMin(a + chunk.origin());
      hi = hi.cwiseMax(b + chunk.origin());
      expected += chunk.size();
    }
    reader = io::PointCloudReader::open(path, opts);
    info.min = lo;
    info.max = hi;
  }
  if (expected == 0 || !info.min.allFinite() || !info.max.allFinite())
    throw InvalidArgument("profileCloudFile: " + path + " holds no points");
  Profiler profiler(info.min, info.max, expected, config);
  while (reader->readChunk(chunk, config.file_chunk_points) > 0) {
    profiler.add(chunk);
    if (visit) visit(chunk);
  }
  if (info_out) *info_out = info;
  return profiler.finish();
}

}  // namespace sylva::mapping
