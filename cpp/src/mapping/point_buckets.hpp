#pragma once
// Points of a cloud collected chunk by chunk as cell id + compact coordinates, then
// counting-sorted by cell (internal to ElevationMapper).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "elevation_detail.hpp"
#include "sylva/core/point_cloud.hpp"

namespace sylva::mapping::detail {

constexpr std::uint32_t kOutside = std::numeric_limits<std::uint32_t>::max();

/// Collects points (cell id + compact coordinates) chunk by chunk, then counting-sorts them.
class PointAccumulator {
 public:
  explicit PointAccumulator(const Frame& frame) : f_(frame) {}

  void reserve(std::size_t n) {
    cell_.reserve(n);
    pts_.reserve(n);
  }

  /// Appends the points of xyz + shift (shift: from the chunk's frame to the map frame).
  void add(const PointMatrix& xyz, const Eigen::Vector3d& shift) {
    const std::size_t n = static_cast<std::size_t>(xyz.rows());
    const std::size_t off = cell_.size();
    cell_.resize(off + n);
    pts_.resize(off + n);
    const double inv = 1.0 / f_.res;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 65536), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const Eigen::Index row = static_cast<Eigen::Index>(i);
        const double x = xyz(row, 0) + shift.x() - f_.origin_x;
        const double y = xyz(row, 1) + shift.y() - f_.origin_y;
        const double z = xyz(row, 2) + shift.z() - f_.z_ref;
        const double fx = std::floor(x * inv) - static_cast<double>(f_.lattice_x);
        const double fy = std::floor(y * inv) - static_cast<double>(f_.lattice_y);
        std::uint32_t id = kOutside;
        if (fx >= 0.0 && fy >= 0.0 && fx < f_.nx && fy < f_.ny && std::isfinite(z)) {
          id = static_cast<std::uint32_t>(fy) * static_cast<std::uint32_t>(f_.nx) + static_cast<std::uint32_t>(fx);
        }
        cell_[off + i] = id;
        pts_[off + i] = CompactPoint{static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)};
      }
    });
  }

  std::size_t size() const { return cell_.size(); }
  std::size_t bytes() const { return cell_.capacity() * sizeof(std::uint32_t) + pts_.capacity() * sizeof(CompactPoint); }

  /// Counting sort by cell, stable (a cell's points keep their input order). Two passes for
  /// cache locality: points are first scattered to tiles of kTile x kTile cells (a few thousand
  /// destinations, in parallel over blocks of points with one histogram per block), then each
  /// tile, small enough for the cache, is scattered to its cells (in parallel over tiles).
  /// Cells of a tile are contiguous in the result. Independent of the number of blocks.
  CellBuckets bucket(int blocks_hint, std::uint64_t& in_bounds, std::size_t& peak_bytes) {
    constexpr int kTile = 32;
    const std::size_t cells = f_.cells();
    const std::size_t n = cell_.size();
    const int tx = (f_.nx + kTile - 1) / kTile, ty = (f_.ny + kTile - 1) / kTile;
    const std::size_t tiles = static_cast<std::size_t>(tx) * static_cast<std::size_t>(ty);
    const auto nx = static_cast<std::uint32_t>(f_.nx);
    auto tileOf = [&](std::uint32_t c) {
      return static_cast<std::size_t>((c / nx) / kTile) * static_cast<std::size_t>(tx) + (c % nx) / kTile;
    };
    const std::size_t blocks = std::max<std::size_t>(
        1, std::min<std::size_t>(4 * static_cast<std::size_t>(std::max(1, blocks_hint)), n / 200000 + 1));
    auto blockBegin = [&](std::size_t k) { return n * k / blocks; };

    // Pass 1: to tiles.
    std::vector<std::vector<std::uint64_t>> hist(blocks);
    tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t k) {
      std::vector<std::uint64_t>& h = hist[k];
      h.assign(tiles, 0);
      for (std::size_t i = blockBegin(k); i < blockBegin(k + 1); ++i)
        if (cell_[i] != kOutside) ++h[tileOf(cell_[i])];
    });
    std::vector<std::uint64_t> tile_start(tiles + 1, 0);
    std::uint64_t pos = 0;
    for (std::size_t t = 0; t < tiles; ++t) {
      tile_start[t] = pos;
      for (std::size_t k = 0; k < blocks; ++k) {
        const std::uint64_t cnt = hist[k][t];
        hist[k][t] = pos;  // block k's write position in tile t
        pos += cnt;
      }
    }
    tile_start[tiles] = pos;
    in_bounds = pos;
    PodVector<std::uint32_t> cell2(pos);
    PodVector<CompactPoint> pts2(pos);
    tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t k) {
      std::vector<std::uint64_t>& h = hist[k];
      for (std::size_t i = blockBegin(k); i < blockBegin(k + 1); ++i) {
        const std::uint32_t c = cell_[i];
        if (c == kOutside) continue;
        const std::uint64_t w = h[tileOf(c)]++;
        cell2[w] = c;
        pts2[w] = pts_[i];
      }
    });
    peak_bytes = bytes() + pos * (sizeof(std::uint32_t) + sizeof(CompactPoint));
    PodVector<std::uint32_t>().swap(cell_);

    // Pass 2: within each tile, to cells, into the input buffer (already paged in; pos <= n).
    CellBuckets out;
    out.start.assign(cells + 1, 0);
    out.count.assign(cells, 0);
    out.points.swap(pts_);
    out.points.resize(pos);
    peak_bytes = std::max(peak_bytes, pos * (sizeof(std::uint32_t) + 2 * sizeof(CompactPoint)) +
                                          cells * (sizeof(std::uint64_t) + sizeof(std::uint32_t)));
    tbb::parallel_for(std::size_t{0}, tiles, [&](std::size_t t) {
      const int x0 = static_cast<int>(t % static_cast<std::size_t>(tx)) * kTile;
      const int y0 = static_cast<int>(t / static_cast<std::size_t>(tx)) * kTile;
      const int x1 = std::min(f_.nx, x0 + kTile), y1 = std::min(f_.ny, y0 + kTile);
      const std::uint64_t b0 = tile_start[t], b1 = tile_start[t + 1];
      for (std::uint64_t i = b0; i < b1; ++i) ++out.count[cell2[i]];
      std::uint64_t p = b0;
      for (int iy = y0; iy < y1; ++iy)
        for (int ix = x0; ix < x1; ++ix) {
          const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(f_.nx) + static_cast<std::size_t>(ix);
          out.start[c] = p;
          p += out.count[c];
          out.count[c] = 0;  // reused as the fill position below
        }
      for (std::uint64_t i = b0; i < b1; ++i) {
        const std::uint32_t c = cell2[i];
        out.points[out.start[c] + out.count[c]++] = pts2[i];
      }
    });
    out.start[cells] = pos;  // unused sentinel (cells are tile-major, not in id order)
    return out;
  }

 private:
  Frame f_;
  PodVector<std::uint32_t> cell_;
  PodVector<CompactPoint> pts_;
};

}  // namespace sylva::mapping::detail
