// The unseen inside of stems not decided by a circle fit (docs/mapping_elevation.md, step 9).
#include <utility>
#include <vector>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

/// Fills the unseen inside of stems: a cell without data, or one left floating (a few bark
/// returns only), with >= 3 of its 8 neighbours on a stem's bark chain (>= 5 for a cell with
/// data) takes their mean chain height. Three rounds (each double-buffered, so order-independent) close stems up to ~0.6 m
/// thick. Stems then are solid obstacles although a scanner sees only their bark.
void fillColumnHoles(const Frame& f, const std::vector<CellResult>& cells, std::vector<float>& elevation,
                     std::vector<std::uint8_t>& state, const std::vector<std::uint8_t>& decided, ElevationReport& rep) {
  const int nx = f.nx, ny = f.ny;
  std::vector<std::uint8_t> stem(cells.size(), 0);
  std::vector<float> stem_z(cells.size(), kNaN);
  for (std::size_t c = 0; c < cells.size(); ++c) {
    // Only chains that stand on the ground are a stem's bark: a floating chain is the
    // overhang of a leaning stem, and a sparse-ground cell saw the terrain under its chain.
    // Counting them filled the ground beside a leaning stem with the stem's height.
    stem[c] = cells[c].stem && (state[c] == kKept || state[c] == kSupported || state[c] == kHoleFilled);
    stem_z[c] = cells[c].stem_z;
  }
  for (int round = 0; round < 3; ++round) {
    std::vector<std::pair<std::size_t, float>> fills;
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix);
        // Cells with data are candidates only when nearly enclosed (>= 5 stem neighbours): the
        // corner of a stem's inside holds a few bark returns, a ground cell beside it <= 3.
        const bool weak = state[c] == kEmpty || state[c] == kFloating;
        // A sparse-ground cell saw the ground under it: no stem stands there.
        if (state[c] == kSparse) continue;
        if (!decided.empty() && decided[c]) continue;  // a stem fit decided this cell
        if (!weak && (state[c] != kKept || cells[c].stem)) continue;
        int k = 0;
        double sum = 0.0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if ((dx == 0 && dy == 0) || jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
            const std::size_t o = static_cast<std::size_t>(jy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(jx);
            if (stem[o]) {
              ++k;
              sum += static_cast<double>(stem_z[o]);
            }
          }
        if (k >= (weak ? 3 : 5)) fills.emplace_back(c, static_cast<float>(sum / k));
      }
    if (fills.empty()) break;
    for (const auto& [c, v] : fills) {
      if (state[c] == kFloating) --rep.repaired_cells;
      elevation[c] = v;
      state[c] = kHoleFilled;
      stem[c] = 1;
      stem_z[c] = v;
    }
  }
}

}  // namespace sylva::mapping::detail
