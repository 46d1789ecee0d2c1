#pragma once
// The native map file of sylva (".sylvamap"): every layer of a GridMap, bit-exact (NaN
// payloads included), with its geometry, geo origin and CRS. Little-endian throughout:
//
//   offset  size  field
//   0       8     magic "SYLVAMAP"
//   8       4     u32 format version (kMapFileVersion = 1)
//   12      4     u32 reserved, 0
//   16      8     f64 resolution_m (> 0)
//   24      16    f64 min corner x, y (map frame, m)
//   40      8     i32 cells_x, i32 cells_y (> 0)
//   48      24    f64 geo origin x, y, z
//   72      4     u32 CRS WKT length L, then L bytes of WKT (UTF-8, may be 0)
//   ..      4     u32 layer count N (<= 4096)
//   per layer:    u32 name length (1..1024), name bytes (unique names),
//                 cells_y * cells_x f32 values, row-major, row 0 = smallest y
//   end-4   4     u32 CRC-32 (IEEE 802.3, as zlib's crc32) of every byte before it
//
// loadMap validates every field and the checksum and throws IoError(path, byte offset,
// what) on a truncated, corrupt or foreign file; there must be no bytes after the CRC.
#include <cstdint>
#include <string>

#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

/// Version of the .sylvamap format written by saveMap (loadMap refuses other versions).
inline constexpr std::uint32_t kMapFileVersion = 1;

/// Writes `map` (every layer, geometry, geo origin, CRS) to `path` in the format above.
/// Throws IoError if the file cannot be written.
void saveMap(const GridMap& map, const std::string& path);
/// Reads a map written by saveMap; IoError naming the file and what is wrong on a missing,
/// truncated, corrupt or foreign file.
GridMap loadMap(const std::string& path);

/// The same format in memory (used by saveMap/loadMap; `source` names the buffer in errors).
std::string serializeMap(const GridMap& map);
/// Inverse of serializeMap; IoError naming `source` on bad bytes.
GridMap deserializeMap(const std::string& bytes, const std::string& source = "<memory>");

}  // namespace sylva::mapping
