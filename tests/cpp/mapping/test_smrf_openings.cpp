// SMRF's openings (cpp/src/mapping/airborne_ground.cpp) against the definition computed
// cell by cell: the separable van Herk / Gil-Werman passes must give exactly the brute-force
// opening, with missing cells, windows wider than the grid and grids of one row or column.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "../../../cpp/src/mapping/elevation_detail.hpp"

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

/// The opening as openSquare documents it, by direct minima and maxima over each square
/// clipped to the grid: erosion with missing cells infinitely high, dilation over the eroded
/// values that exist, missing cells missing again.
std::vector<float> bruteOpening(const std::vector<float>& z, int nx, int ny, int k) {
  auto at = [nx](int x, int y) { return static_cast<std::size_t>(y) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(x); };
  std::vector<float> eroded(z.size()), out(z.size());
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      float m = kInf;
      for (int v = std::max(0, y - k); v <= std::min(ny - 1, y + k); ++v)
        for (int u = std::max(0, x - k); u <= std::min(nx - 1, x + k); ++u)
          m = std::min(m, std::isnan(z[at(u, v)]) ? kInf : z[at(u, v)]);
      eroded[at(x, y)] = m == kInf ? -kInf : m;
    }
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      float m = -kInf;
      for (int v = std::max(0, y - k); v <= std::min(ny - 1, y + k); ++v)
        for (int u = std::max(0, x - k); u <= std::min(nx - 1, x + k); ++u) m = std::max(m, eroded[at(u, v)]);
      out[at(x, y)] = std::isnan(z[at(x, y)]) || m == -kInf ? std::numeric_limits<float>::quiet_NaN() : m;
    }
  return out;
}

}  // namespace

TEST(SmrfOpenings, EqualTheBruteForceOpeningExactly) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> height(-2.0f, 3.0f);
  std::bernoulli_distribution missing(0.2);
  sylva::mapping::detail::SquareScratch scratch;  // shared across sizes, as the openings share it
  std::vector<float> got;
  for (const auto& [nx, ny] : std::vector<std::pair<int, int>>{{23, 17}, {1, 40}, {40, 1}, {64, 9}, {5, 5}}) {
    std::vector<float> z(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny));
    for (float& v : z) v = missing(rng) ? std::numeric_limits<float>::quiet_NaN() : height(rng);
    for (int k : {1, 2, 4, 8, 11, 30}) {
      sylva::mapping::detail::openSquare(z, nx, ny, k, got, scratch);
      const std::vector<float> want = bruteOpening(z, nx, ny, k);
      ASSERT_EQ(got.size(), want.size());
      for (std::size_t c = 0; c < want.size(); ++c) {
        if (std::isnan(want[c])) {
          EXPECT_TRUE(std::isnan(got[c])) << nx << " x " << ny << ", k " << k << ", cell " << c;
        } else {
          EXPECT_EQ(got[c], want[c]) << nx << " x " << ny << ", k " << k << ", cell " << c;
        }
      }
    }
  }
}

// The granulometry smrfGround relies on to open each window straight from the surface, over
// a window of the map: the opening by k of the opening by k - 1 is the opening by k (missing
// cells and the map's edges included), and the opening by k of a box of the map equals the
// opening of the whole map at the cells 2k inside the box (or at the map's own edge).
TEST(SmrfOpenings, AreAGranulometryAndReadTwiceTheirRadius) {
  using sylva::mapping::detail::openSquare;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> height(-2.0f, 3.0f);
  std::bernoulli_distribution missing(0.25);
  const int nx = 41, ny = 29;
  std::vector<float> z(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny));
  for (float& v : z) v = missing(rng) ? std::numeric_limits<float>::quiet_NaN() : height(rng);
  sylva::mapping::detail::SquareScratch scratch;
  std::vector<float> prev = z, next, direct, window, part;
  auto same = [](float a, float b) { return (std::isnan(a) && std::isnan(b)) || a == b; };
  for (int k = 1; k <= 9; ++k) {
    openSquare(prev, nx, ny, k, next, scratch);
    openSquare(z, nx, ny, k, direct, scratch);
    for (std::size_t c = 0; c < z.size(); ++c) ASSERT_TRUE(same(next[c], direct[c])) << "k " << k << ", cell " << c;
    prev.swap(next);
    // A box [x0, x1) x [y0, y1) touching the map's left edge only.
    const int x0 = 0, y0 = 3, x1 = 30, y1 = 27, w = x1 - x0;
    window.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(y1 - y0), 0.0f);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x)
        window[static_cast<std::size_t>(y - y0) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x - x0)] =
            z[static_cast<std::size_t>(y) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(x)];
    openSquare(window, w, y1 - y0, k, part, scratch);
    for (int y = y0 + 2 * k; y < y1 - 2 * k; ++y)
      for (int x = x0; x < x1 - 2 * k; ++x)
        ASSERT_TRUE(same(part[static_cast<std::size_t>(y - y0) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x - x0)],
                         direct[static_cast<std::size_t>(y) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(x)]))
            << "k " << k << ", cell " << x << ", " << y;
  }
}
