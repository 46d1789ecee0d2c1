// Euclidean clusters of 2D points on a hash grid with union-find (planar_clusters.hpp).
#include "planar_clusters.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

namespace sylva::perception::detail {

namespace {

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(static_cast<std::size_t>(n)) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int i) {
    while (parent[static_cast<std::size_t>(i)] != i) {
      parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
      i = parent[static_cast<std::size_t>(i)];
    }
    return i;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
  }
};

}  // namespace

std::vector<std::vector<int>> planarClusters(const std::vector<Eigen::Vector2d>& points, double tolerance_m,
                                             int min_size) {
  std::vector<std::vector<int>> out;
  const int n = static_cast<int>(points.size());
  if (n == 0 || !(tolerance_m > 0)) return out;
  Eigen::Vector2d mn = points.front();
  for (const auto& p : points) mn = mn.cwiseMin(p);
  // Cells of the tolerance: a point's neighbours within it lie in its cell or the 8 around.
  const double inv = 1.0 / tolerance_m;
  auto cellOf = [&](const Eigen::Vector2d& p) {
    const auto ix = static_cast<std::int64_t>(std::floor((p.x() - mn.x()) * inv));
    const auto iy = static_cast<std::int64_t>(std::floor((p.y() - mn.y()) * inv));
    return std::pair<std::int64_t, std::int64_t>(ix, iy);
  };
  std::vector<std::pair<std::int64_t, int>> keyed(static_cast<std::size_t>(n));
  constexpr std::int64_t kStride = std::int64_t{1} << 31;
  for (int i = 0; i < n; ++i) {
    const auto c = cellOf(points[static_cast<std::size_t>(i)]);
    keyed[static_cast<std::size_t>(i)] = {c.second * kStride + c.first, i};
  }
  std::sort(keyed.begin(), keyed.end());
  // Start of each cell's run in `keyed`, found by binary search on the sorted keys.
  auto run = [&](std::int64_t key) {
    auto lo = std::lower_bound(keyed.begin(), keyed.end(), std::pair<std::int64_t, int>(key, -1));
    auto hi = lo;
    while (hi != keyed.end() && hi->first == key) ++hi;
    return std::make_pair(lo, hi);
  };
  const double tol2 = tolerance_m * tolerance_m;
  UnionFind uf(n);
  for (auto it = keyed.begin(); it != keyed.end();) {
    const std::int64_t key = it->first;
    auto end = it;
    while (end != keyed.end() && end->first == key) ++end;
    // Pairs within the cell, then with the neighbour cells after it in key order (each pair once).
    for (auto a = it; a != end; ++a)
      for (auto b = a + 1; b != end; ++b)
        if ((points[static_cast<std::size_t>(a->second)] - points[static_cast<std::size_t>(b->second)]).squaredNorm() <= tol2)
          uf.unite(a->second, b->second);
    for (const std::int64_t nb : {key + 1, key + kStride - 1, key + kStride, key + kStride + 1}) {
      const auto r = run(nb);
      if (r.first == r.second) continue;
      for (auto a = it; a != end; ++a)
        for (auto b = r.first; b != r.second; ++b)
          if ((points[static_cast<std::size_t>(a->second)] - points[static_cast<std::size_t>(b->second)]).squaredNorm() <=
              tol2)
            uf.unite(a->second, b->second);
    }
    it = end;
  }
  // Roots are the smallest index of their cluster (unite keeps the smaller): clusters come out
  // ordered by it when collected in index order.
  std::vector<int> slot(static_cast<std::size_t>(n), -1);
  for (int i = 0; i < n; ++i) {
    const int r = uf.find(i);
    if (slot[static_cast<std::size_t>(r)] < 0) {
      slot[static_cast<std::size_t>(r)] = static_cast<int>(out.size());
      out.emplace_back();
    }
    out[static_cast<std::size_t>(slot[static_cast<std::size_t>(r)])].push_back(i);
  }
  out.erase(std::remove_if(out.begin(), out.end(),
                           [&](const std::vector<int>& c) { return static_cast<int>(c.size()) < min_size; }),
            out.end());
  return out;
}

}  // namespace sylva::perception::detail
