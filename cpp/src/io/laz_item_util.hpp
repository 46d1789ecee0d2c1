#pragma once
// Pieces shared by the point-wise (v1/v2) and layered (v3) item codecs of LASzip: lazily
// created models, wrap-around integer arithmetic, the RGB prediction rules (identical in
// RGB12 v2 and the RGB layer of RGB14/RGBNIR14 v3) and the GPS-time multiplier.
#include <cstdint>
#include <string>
#include <vector>

#include "laz_chunk.hpp"
#include "laz_coder.hpp"

namespace sylva::io::laz {

inline std::uint32_t zeroBit0(std::uint32_t n) { return n & 0xFFFFFFFEu; }
// The format's integer arithmetic wraps modulo 2^32 (the reference relies on two's complement).
inline std::int32_t wrapAdd(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) + static_cast<std::uint32_t>(b));
}
inline std::int32_t wrapSub(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) - static_cast<std::uint32_t>(b));
}
inline std::int32_t wrapMul(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) * static_cast<std::uint32_t>(b));
}
inline bool fits32(std::int64_t d) { return d == static_cast<std::int64_t>(static_cast<std::int32_t>(d)); }

/// The multiplier a GPS-time encoder predicts with: round(curr / last) in float, saturated to
/// a range that still selects the same codes (the reference converts an out-of-range float to
/// int, which is undefined in C++).
inline std::int32_t gpsMultiplier(std::int32_t curr, std::int32_t last) {
  const float f = static_cast<float>(curr) / static_cast<float>(last);
  if (!(f < 1000.0f)) return 1000;
  if (!(f > -1000.0f)) return -1000;
  return f >= 0 ? static_cast<std::int32_t>(f + 0.5f) : static_cast<std::int32_t>(f - 0.5f);
}

// Constants of the GPS-time codecs (multipliers up to 500, down to -10).
constexpr std::int32_t kGpsMulti = 500;
constexpr std::int32_t kGpsMultiMinus = -10;
// More sequence switches for one point than a valid encoder writes (it writes at most one).
constexpr int kMaxSequenceSwitches = 4;

/// A valid stream is decoded to its last byte and not beyond (the encoder pads its output to
/// the decoder's look-ahead). Anything else means the bytes are corrupt or belong to another
/// layout, so the points decoded from them must not be used.
inline void checkConsumed(const Decoder& dec, const std::uint8_t* begin, std::size_t size, const std::string& what) {
  if (dec.overrun() > 0) {
    throw CorruptChunk("the arithmetic decoder of " + what + " ran " + std::to_string(dec.overrun()) +
                       " bytes past its " + std::to_string(size) + " bytes");
  }
  const std::size_t used = dec.consumed(begin);
  if (used != size) {
    throw CorruptChunk(what + " holds " + std::to_string(size) + " bytes but its points decode from the first " +
                       std::to_string(used));
  }
}

/// Models indexed by a small value, created on first use. The reference creates them lazily
/// and resets those that exist at every chunk start, which equals creating them anew.
class LazyModels {
 public:
  LazyModels(std::size_t n, std::uint32_t symbols, bool for_decoder)
      : models_(n), symbols_(symbols), for_decoder_(for_decoder) {}
  SymbolModel& get(std::size_t i) {
    SymbolModel& m = models_[i];
    if (!m.created()) {
      m.create(symbols_, for_decoder_);
      used_.push_back(i);
    }
    return m;
  }
  void resetAll() {
    for (auto i : used_) models_[i].reset();
  }

 private:
  std::vector<SymbolModel> models_;
  std::vector<std::size_t> used_;
  std::uint32_t symbols_;
  bool for_decoder_;
};

/// Models of the RGB rules: which of the six colour bytes changed, and one per byte.
struct RgbModels {
  SymbolModel byte_used;
  SymbolModel diff[6];
  explicit RgbModels(bool for_decoder) : byte_used(128, for_decoder) {
    for (auto& m : diff) m.create(256, for_decoder);
  }
  void reset() {
    byte_used.reset();
    for (auto& m : diff) m.reset();
  }
};

/// Decodes red, green, blue (16 bits each) predicted from `last`.
inline void decodeRgb(Decoder& dec, RgbModels& m, const std::uint16_t* last, std::uint16_t* out) {
  const std::uint32_t sym = dec.decodeSymbol(m.byte_used);
  std::uint32_t r, g, b;
  if (sym & 1u) {
    r = foldByte(static_cast<std::int32_t>(dec.decodeSymbol(m.diff[0])) + (last[0] & 0xFF));
  } else {
    r = last[0] & 0xFFu;
  }
  if (sym & 2u) {
    r |= std::uint32_t{foldByte(static_cast<std::int32_t>(dec.decodeSymbol(m.diff[1])) + (last[0] >> 8))} << 8;
  } else {
    r |= last[0] & 0xFF00u;
  }
  if (sym & 64u) {
    std::int32_t diff = static_cast<std::int32_t>(r & 0xFFu) - (last[0] & 0xFF);
    if (sym & 4u) {
      g = foldByte(static_cast<std::int32_t>(dec.decodeSymbol(m.diff[2])) + clampByte(diff + (last[1] & 0xFF)));
    } else {
      g = last[1] & 0xFFu;
    }
    if (sym & 16u) {
      diff = (diff + (static_cast<std::int32_t>(g & 0xFFu) - (last[1] & 0xFF))) / 2;
      b = foldByte(static_cast<std::int32_t>(dec.decodeSymbol(m.diff[4])) + clampByte(diff + (last[2] & 0xFF)));
    } else {
      b = last[2] & 0xFFu;
    }
    diff = static_cast<std::int32_t>(r >> 8) - (last[0] >> 8);
    if (sym & 8u) {
      g |= std::uint32_t{foldByte(static_cast<std::int32_t>(dec.decodeSymbol(m.diff[3])) +
                                  clampByte(diff + (last[1] >> 8)))}
           << 8;
    } else {
      g |= last[1] & 0xFF00u;
    }
    if (sym & 32u) {
      diff = (diff + (static_cast<std::int32_t>(g >> 8) - (last[1] >> 8))) / 2;
      b |= std::uint32_t{foldByte(static_cast<std::int32_t>(dec.decodeSymbol(m.diff[5])) +
                                  clampByte(diff + (last[2] >> 8)))}
           << 8;
    } else {
      b |= last[2] & 0xFF00u;
    }
  } else {
    g = r;
    b = r;
  }
  out[0] = static_cast<std::uint16_t>(r);
  out[1] = static_cast<std::uint16_t>(g);
  out[2] = static_cast<std::uint16_t>(b);
}

/// Encodes `rgb` against `last`; returns whether any byte changed.
inline bool encodeRgb(Encoder& enc, RgbModels& m, const std::uint16_t* last, const std::uint16_t* rgb) {
  std::uint32_t sym = std::uint32_t{(last[0] & 0x00FF) != (rgb[0] & 0x00FF)};
  sym |= std::uint32_t{(last[0] & 0xFF00) != (rgb[0] & 0xFF00)} << 1;
  sym |= std::uint32_t{(last[1] & 0x00FF) != (rgb[1] & 0x00FF)} << 2;
  sym |= std::uint32_t{(last[1] & 0xFF00) != (rgb[1] & 0xFF00)} << 3;
  sym |= std::uint32_t{(last[2] & 0x00FF) != (rgb[2] & 0x00FF)} << 4;
  sym |= std::uint32_t{(last[2] & 0xFF00) != (rgb[2] & 0xFF00)} << 5;
  sym |= std::uint32_t{(rgb[0] & 0x00FF) != (rgb[1] & 0x00FF) || (rgb[0] & 0x00FF) != (rgb[2] & 0x00FF) ||
                       (rgb[0] & 0xFF00) != (rgb[1] & 0xFF00) || (rgb[0] & 0xFF00) != (rgb[2] & 0xFF00)}
         << 6;
  enc.encodeSymbol(m.byte_used, sym);
  std::int32_t diff_l = 0, diff_h = 0;
  if (sym & 1u) {
    diff_l = (rgb[0] & 0xFF) - (last[0] & 0xFF);
    enc.encodeSymbol(m.diff[0], foldByte(diff_l));
  }
  if (sym & 2u) {
    diff_h = (rgb[0] >> 8) - (last[0] >> 8);
    enc.encodeSymbol(m.diff[1], foldByte(diff_h));
  }
  if (sym & 64u) {
    if (sym & 4u) {
      enc.encodeSymbol(m.diff[2], foldByte((rgb[1] & 0xFF) - clampByte(diff_l + (last[1] & 0xFF))));
    }
    if (sym & 16u) {
      diff_l = (diff_l + (rgb[1] & 0xFF) - (last[1] & 0xFF)) / 2;
      enc.encodeSymbol(m.diff[4], foldByte((rgb[2] & 0xFF) - clampByte(diff_l + (last[2] & 0xFF))));
    }
    if (sym & 8u) {
      enc.encodeSymbol(m.diff[3], foldByte((rgb[1] >> 8) - clampByte(diff_h + (last[1] >> 8))));
    }
    if (sym & 32u) {
      diff_h = (diff_h + (rgb[1] >> 8) - (last[1] >> 8)) / 2;
      enc.encodeSymbol(m.diff[5], foldByte((rgb[2] >> 8) - clampByte(diff_h + (last[2] >> 8))));
    }
  }
  return sym != 0;
}

}  // namespace sylva::io::laz
