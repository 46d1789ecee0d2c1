// Point-wise LASzip chunks (point formats 0-5): items POINT10, GPSTIME11, RGB12 and BYTE in
// versions 1 (decoding) and 2 (decoding and encoding), sharing one arithmetic-coded stream.
// Written from the format's public description (laz_coder.hpp says why); the prediction and
// context rules of each item are part of the format and follow it exactly.
#include <array>
#include <cstring>

#include "laz_chunk.hpp"
#include "laz_coder.hpp"
#include "laz_item_util.hpp"

namespace sylva::io::laz {
namespace {

// Return-number contexts of POINT10 v2: m (16 contexts) from (number of returns, return
// number), l (8 levels) = how deep the return is. Rows are the number of returns n, columns
// the return number r; invalid combinations get their own contexts.
constexpr std::uint8_t kNumberReturnMap[8][8] = {
    {15, 14, 13, 12, 11, 10, 9, 8}, {14, 0, 1, 3, 6, 10, 10, 9},   {13, 1, 2, 4, 7, 11, 11, 10},
    {12, 3, 4, 5, 8, 12, 12, 11},   {11, 6, 7, 8, 9, 13, 13, 12},  {10, 10, 11, 12, 13, 14, 14, 13},
    {9, 10, 11, 12, 13, 14, 15, 14}, {8, 9, 10, 11, 12, 13, 14, 15}};
constexpr std::uint8_t kNumberReturnLevel[8][8] = {
    {0, 1, 2, 3, 4, 5, 6, 7}, {1, 0, 1, 2, 3, 4, 5, 6}, {2, 1, 0, 1, 2, 3, 4, 5}, {3, 2, 1, 0, 1, 2, 3, 4},
    {4, 3, 2, 1, 0, 1, 2, 3}, {5, 4, 3, 2, 1, 0, 1, 2}, {6, 5, 4, 3, 2, 1, 0, 1}, {7, 6, 5, 4, 3, 2, 1, 0}};

/// One item of a point-wise chunk.
class ItemDecoder {
 public:
  virtual ~ItemDecoder() = default;
  /// Chunk start: `first` is the item's bytes in the raw first record.
  virtual void init(const std::uint8_t* first) = 0;
  virtual void read(Decoder& dec, std::uint8_t* item) = 0;
};

class ItemEncoder {
 public:
  virtual ~ItemEncoder() = default;
  virtual void init(const std::uint8_t* first) = 0;
  virtual void write(Encoder& enc, const std::uint8_t* item) = 0;
};

// ---------------------------------------------------------------------------------------------
// POINT10 version 2: x/y differences predicted by a streaming median per return context, z by
// the last z of the same return level, the other fields coded only when a 6-bit mask says they
// changed.
// ---------------------------------------------------------------------------------------------

/// State and models of POINT10 v2, the same for decoding and encoding (IntCodec is the
/// integer decoder or encoder).
template <class IntCodec, bool kForDecoder>
struct Point10v2Coder {
  std::array<StreamingMedian5, 16> last_x_diff;
  std::array<StreamingMedian5, 16> last_y_diff;
  std::array<std::uint16_t, 16> last_intensity{};
  std::array<std::int32_t, 8> last_height{};
  std::uint8_t last[20] = {};
  SymbolModel changed_values{64, kForDecoder};
  SymbolModel scan_angle[2] = {SymbolModel(256, kForDecoder), SymbolModel(256, kForDecoder)};
  LazyModels bit_byte{256, 256, kForDecoder}, classification{256, 256, kForDecoder}, user_data{256, 256, kForDecoder};
  IntCodec ic_intensity{16, 4}, ic_point_source{16}, ic_dx{32, 2}, ic_dy{32, 22}, ic_z{32, 20};

  void init(const std::uint8_t* first) {
    for (auto& m : last_x_diff) m.reset();
    for (auto& m : last_y_diff) m.reset();
    last_intensity.fill(0);
    last_height.fill(0);
    std::memcpy(last, first, 20);
    last[12] = 0;  // the format starts intensity prediction from zero
    last[13] = 0;
    changed_values.reset();
    scan_angle[0].reset();
    scan_angle[1].reset();
    bit_byte.resetAll();
    classification.resetAll();
    user_data.resetAll();
    ic_intensity.reset();
    ic_point_source.reset();
    ic_dx.reset();
    ic_dy.reset();
    ic_z.reset();
  }
};

class Point10v2Decoder final : public ItemDecoder {
 public:
  void init(const std::uint8_t* first) override { s_.init(first); }

  void read(Decoder& dec, std::uint8_t* item) override {
    std::uint8_t* last = s_.last;
    const std::uint32_t changed = dec.decodeSymbol(s_.changed_values);
    std::uint32_t r, n, m, l;
    if (changed != 0) {
      if (changed & 32) last[14] = static_cast<std::uint8_t>(dec.decodeSymbol(s_.bit_byte.get(last[14])));
      r = last[14] & 7u;
      n = (last[14] >> 3) & 7u;
      m = kNumberReturnMap[n][r];
      l = kNumberReturnLevel[n][r];
      if (changed & 16) {
        const auto v = static_cast<std::uint16_t>(
            s_.ic_intensity.decode(dec, s_.last_intensity[m], m < 3 ? m : 3));
        s_.last_intensity[m] = v;
        store<std::uint16_t>(last + 12, v);
      } else {
        store<std::uint16_t>(last + 12, s_.last_intensity[m]);
      }
      if (changed & 8) last[15] = static_cast<std::uint8_t>(dec.decodeSymbol(s_.classification.get(last[15])));
      if (changed & 4) {
        const std::uint32_t val = dec.decodeSymbol(s_.scan_angle[(last[14] >> 6) & 1u]);
        last[16] = foldByte(static_cast<std::int32_t>(val) + last[16]);
      }
      if (changed & 2) last[17] = static_cast<std::uint8_t>(dec.decodeSymbol(s_.user_data.get(last[17])));
      if (changed & 1) {
        store<std::uint16_t>(last + 18,
                             static_cast<std::uint16_t>(s_.ic_point_source.decode(dec, load<std::uint16_t>(last + 18))));
      }
    } else {
      r = last[14] & 7u;
      n = (last[14] >> 3) & 7u;
      m = kNumberReturnMap[n][r];
      l = kNumberReturnLevel[n][r];
    }
    const std::uint32_t single = n == 1 ? 1u : 0u;
    std::int32_t diff = s_.ic_dx.decode(dec, s_.last_x_diff[m].get(), single);
    store<std::int32_t>(last, wrapAdd(load<std::int32_t>(last), diff));
    s_.last_x_diff[m].add(diff);
    std::uint32_t k = s_.ic_dx.k();
    diff = s_.ic_dy.decode(dec, s_.last_y_diff[m].get(), single + (k < 20 ? zeroBit0(k) : 20));
    store<std::int32_t>(last + 4, wrapAdd(load<std::int32_t>(last + 4), diff));
    s_.last_y_diff[m].add(diff);
    k = (s_.ic_dx.k() + s_.ic_dy.k()) / 2;
    const std::int32_t z = s_.ic_z.decode(dec, s_.last_height[l], single + (k < 18 ? zeroBit0(k) : 18));
    store<std::int32_t>(last + 8, z);
    s_.last_height[l] = z;
    std::memcpy(item, last, 20);
  }

 private:
  Point10v2Coder<IntegerDecoder, true> s_;
};

class Point10v2Encoder final : public ItemEncoder {
 public:
  void init(const std::uint8_t* first) override { s_.init(first); }

  void write(Encoder& enc, const std::uint8_t* item) override {
    std::uint8_t* last = s_.last;
    const std::uint32_t r = item[14] & 7u;
    const std::uint32_t n = (item[14] >> 3) & 7u;
    const std::uint32_t m = kNumberReturnMap[n][r];
    const std::uint32_t l = kNumberReturnLevel[n][r];
    const std::uint16_t intensity = load<std::uint16_t>(item + 12);
    const std::uint16_t psid = load<std::uint16_t>(item + 18);
    const std::uint32_t changed = (std::uint32_t{last[14] != item[14]} << 5) |
                                  (std::uint32_t{s_.last_intensity[m] != intensity} << 4) |
                                  (std::uint32_t{last[15] != item[15]} << 3) |
                                  (std::uint32_t{last[16] != item[16]} << 2) |
                                  (std::uint32_t{last[17] != item[17]} << 1) |
                                  std::uint32_t{load<std::uint16_t>(last + 18) != psid};
    enc.encodeSymbol(s_.changed_values, changed);
    if (changed & 32) enc.encodeSymbol(s_.bit_byte.get(last[14]), item[14]);
    if (changed & 16) {
      s_.ic_intensity.encode(enc, s_.last_intensity[m], intensity, m < 3 ? m : 3);
      s_.last_intensity[m] = intensity;
    }
    if (changed & 8) enc.encodeSymbol(s_.classification.get(last[15]), item[15]);
    if (changed & 4) {
      enc.encodeSymbol(s_.scan_angle[(item[14] >> 6) & 1u], foldByte(std::int32_t{item[16]} - std::int32_t{last[16]}));
    }
    if (changed & 2) enc.encodeSymbol(s_.user_data.get(last[17]), item[17]);
    if (changed & 1) s_.ic_point_source.encode(enc, load<std::uint16_t>(last + 18), psid);
    const std::uint32_t single = n == 1 ? 1u : 0u;
    std::int32_t diff = wrapSub(load<std::int32_t>(item), load<std::int32_t>(last));
    s_.ic_dx.encode(enc, s_.last_x_diff[m].get(), diff, single);
    s_.last_x_diff[m].add(diff);
    std::uint32_t k = s_.ic_dx.k();
    diff = wrapSub(load<std::int32_t>(item + 4), load<std::int32_t>(last + 4));
    s_.ic_dy.encode(enc, s_.last_y_diff[m].get(), diff, single + (k < 20 ? zeroBit0(k) : 20));
    s_.last_y_diff[m].add(diff);
    k = (s_.ic_dx.k() + s_.ic_dy.k()) / 2;
    const std::int32_t z = load<std::int32_t>(item + 8);
    s_.ic_z.encode(enc, s_.last_height[l], z, single + (k < 18 ? zeroBit0(k) : 18));
    s_.last_height[l] = z;
    std::memcpy(last, item, 20);
  }

 private:
  Point10v2Coder<IntegerEncoder, false> s_;
};

// ---------------------------------------------------------------------------------------------
// POINT10 version 1: x/y differences predicted by the median of the last three, z by the last
// z; the other fields coded when a 6-bit mask says they changed.
// ---------------------------------------------------------------------------------------------

inline std::int32_t median3(const std::int32_t* v) {
  if (v[0] < v[1]) {
    if (v[1] < v[2]) return v[1];
    if (v[0] < v[2]) return v[2];
    return v[0];
  }
  if (v[0] < v[2]) return v[0];
  if (v[1] < v[2]) return v[2];
  return v[1];
}

class Point10v1Decoder final : public ItemDecoder {
 public:
  Point10v1Decoder()
      : ic_dx_(32),
        ic_dy_(32, 20),
        ic_z_(32, 20),
        ic_intensity_(16),
        ic_scan_angle_(8, 2),
        ic_point_source_(16),
        changed_values_(64, true),
        bit_byte_(256, 256, true),
        classification_(256, 256, true),
        user_data_(256, 256, true) {}

  void init(const std::uint8_t* first) override {
    std::memset(last_x_diff_, 0, sizeof(last_x_diff_));
    std::memset(last_y_diff_, 0, sizeof(last_y_diff_));
    last_incr_ = 0;
    ic_dx_.reset();
    ic_dy_.reset();
    ic_z_.reset();
    ic_intensity_.reset();
    ic_scan_angle_.reset();
    ic_point_source_.reset();
    changed_values_.reset();
    bit_byte_.resetAll();
    classification_.resetAll();
    user_data_.resetAll();
    std::memcpy(last_, first, 20);
  }

  void read(Decoder& dec, std::uint8_t* item) override {
    const std::int32_t x_diff = ic_dx_.decode(dec, median3(last_x_diff_));
    store<std::int32_t>(last_, wrapAdd(load<std::int32_t>(last_), x_diff));
    std::uint32_t k = ic_dx_.k();
    const std::int32_t y_diff = ic_dy_.decode(dec, median3(last_y_diff_), k < 19 ? k : 19);
    store<std::int32_t>(last_ + 4, wrapAdd(load<std::int32_t>(last_ + 4), y_diff));
    k = (k + ic_dy_.k()) / 2;
    store<std::int32_t>(last_ + 8, ic_z_.decode(dec, load<std::int32_t>(last_ + 8), k < 19 ? k : 19));
    const std::uint32_t changed = dec.decodeSymbol(changed_values_);
    if (changed != 0) {
      if (changed & 32) {
        store<std::uint16_t>(last_ + 12,
                             static_cast<std::uint16_t>(ic_intensity_.decode(dec, load<std::uint16_t>(last_ + 12))));
      }
      if (changed & 16) last_[14] = static_cast<std::uint8_t>(dec.decodeSymbol(bit_byte_.get(last_[14])));
      if (changed & 8) last_[15] = static_cast<std::uint8_t>(dec.decodeSymbol(classification_.get(last_[15])));
      if (changed & 4) last_[16] = static_cast<std::uint8_t>(ic_scan_angle_.decode(dec, last_[16], k < 3 ? 1u : 0u));
      if (changed & 2) last_[17] = static_cast<std::uint8_t>(dec.decodeSymbol(user_data_.get(last_[17])));
      if (changed & 1) {
        store<std::uint16_t>(last_ + 18,
                             static_cast<std::uint16_t>(ic_point_source_.decode(dec, load<std::uint16_t>(last_ + 18))));
      }
    }
    last_x_diff_[last_incr_] = x_diff;
    last_y_diff_[last_incr_] = y_diff;
    if (++last_incr_ > 2) last_incr_ = 0;
    std::memcpy(item, last_, 20);
  }

 private:
  IntegerDecoder ic_dx_, ic_dy_, ic_z_, ic_intensity_, ic_scan_angle_, ic_point_source_;
  SymbolModel changed_values_;
  LazyModels bit_byte_, classification_, user_data_;
  std::int32_t last_x_diff_[3] = {0, 0, 0};
  std::int32_t last_y_diff_[3] = {0, 0, 0};
  int last_incr_ = 0;
  std::uint8_t last_[20] = {};
};

// ---------------------------------------------------------------------------------------------
// GPSTIME11 version 2: the time as a 64-bit integer; differences predicted as a multiple of
// the last difference, with up to four interleaved time sequences.
// ---------------------------------------------------------------------------------------------

constexpr std::uint32_t kGpsV2Unchanged = kGpsMulti - kGpsMultiMinus + 1;  // 511
constexpr std::uint32_t kGpsV2CodeFull = kGpsMulti - kGpsMultiMinus + 2;   // 512
constexpr std::uint32_t kGpsV2Total = kGpsMulti - kGpsMultiMinus + 6;      // 516

struct GpsV2State {
  std::uint32_t last = 0, next = 0;
  std::uint64_t time[4] = {0, 0, 0, 0};
  std::int32_t diff[4] = {0, 0, 0, 0};
  std::int32_t extreme[4] = {0, 0, 0, 0};
  void init(const std::uint8_t* first) {
    *this = GpsV2State();
    time[0] = load<std::uint64_t>(first);
  }
};

/// Models of GPSTIME11 v2 (decoder or encoder).
template <class IntCodec, bool kForDecoder>
struct GpsV2Models {
  SymbolModel multi{kGpsV2Total, kForDecoder}, zero_diff{6, kForDecoder};
  IntCodec ic{32, 9};
  void reset() {
    multi.reset();
    zero_diff.reset();
    ic.reset();
  }
};

class GpsTime11v2Decoder final : public ItemDecoder {
 public:
  void init(const std::uint8_t* first) override {
    s_.init(first);
    m_.reset();
  }

  void read(Decoder& dec, std::uint8_t* item) override {
    for (int round = 0; round <= kMaxSequenceSwitches; ++round) {
      const std::uint32_t last = s_.last;
      if (s_.diff[last] == 0) {
        const std::uint32_t multi = dec.decodeSymbol(m_.zero_diff);
        if (multi == 1) {
          s_.diff[last] = m_.ic.decode(dec, 0, 0);
          s_.time[last] += static_cast<std::uint64_t>(static_cast<std::int64_t>(s_.diff[last]));
          s_.extreme[last] = 0;
        } else if (multi == 2) {
          newSequence(dec);
        } else if (multi > 2) {
          s_.last = (last + multi - 2) & 3u;
          continue;
        }
      } else {
        const std::uint32_t multi = dec.decodeSymbol(m_.multi);
        if (multi == 1) {
          s_.time[last] += static_cast<std::uint64_t>(static_cast<std::int64_t>(m_.ic.decode(dec, s_.diff[last], 1)));
          s_.extreme[last] = 0;
        } else if (multi < kGpsV2Unchanged) {
          std::int32_t d;
          if (multi == 0) {
            d = m_.ic.decode(dec, 0, 7);
            extreme(d);
          } else if (multi < static_cast<std::uint32_t>(kGpsMulti)) {
            d = m_.ic.decode(dec, wrapMul(static_cast<std::int32_t>(multi), s_.diff[last]), multi < 10 ? 2u : 3u);
          } else if (multi == static_cast<std::uint32_t>(kGpsMulti)) {
            d = m_.ic.decode(dec, wrapMul(kGpsMulti, s_.diff[last]), 4);
            extreme(d);
          } else {
            const std::int32_t neg = kGpsMulti - static_cast<std::int32_t>(multi);
            if (neg > kGpsMultiMinus) {
              d = m_.ic.decode(dec, wrapMul(neg, s_.diff[last]), 5);
            } else {
              d = m_.ic.decode(dec, wrapMul(kGpsMultiMinus, s_.diff[last]), 6);
              extreme(d);
            }
          }
          s_.time[last] += static_cast<std::uint64_t>(static_cast<std::int64_t>(d));
        } else if (multi == kGpsV2CodeFull) {
          newSequence(dec);
        } else if (multi > kGpsV2CodeFull) {
          s_.last = (last + multi - kGpsV2CodeFull) & 3u;
          continue;
        }
      }
      store<std::uint64_t>(item, s_.time[s_.last]);
      return;
    }
    throw CorruptChunk("GPS time switches sequence more than " + std::to_string(kMaxSequenceSwitches) +
                       " times for one point (no valid encoder does that)");
  }

 private:
  void extreme(std::int32_t d) {
    const std::uint32_t last = s_.last;
    if (++s_.extreme[last] > 3) {
      s_.diff[last] = d;
      s_.extreme[last] = 0;
    }
  }
  void newSequence(Decoder& dec) {
    s_.next = (s_.next + 1) & 3u;
    const auto high = static_cast<std::uint32_t>(
        m_.ic.decode(dec, static_cast<std::int32_t>(static_cast<std::uint32_t>(s_.time[s_.last] >> 32)), 8));
    s_.time[s_.next] = (std::uint64_t{high} << 32) | dec.readInt();
    s_.last = s_.next;
    s_.diff[s_.last] = 0;
    s_.extreme[s_.last] = 0;
  }

  GpsV2State s_;
  GpsV2Models<IntegerDecoder, true> m_;
};

class GpsTime11v2Encoder final : public ItemEncoder {
 public:
  void init(const std::uint8_t* first) override {
    s_.init(first);
    m_.reset();
  }

  void write(Encoder& enc, const std::uint8_t* item) override {
    const std::uint64_t t = load<std::uint64_t>(item);
    for (;;) {
      const std::uint32_t last = s_.last;
      const auto curr64 = static_cast<std::int64_t>(t - s_.time[last]);
      if (s_.diff[last] == 0) {
        if (t == s_.time[last]) {
          enc.encodeSymbol(m_.zero_diff, 0);
          return;
        }
        if (fits32(curr64)) {
          const auto curr = static_cast<std::int32_t>(curr64);
          enc.encodeSymbol(m_.zero_diff, 1);
          m_.ic.encode(enc, 0, curr, 0);
          s_.diff[last] = curr;
          s_.extreme[last] = 0;
          s_.time[last] = t;
          return;
        }
        const int other = otherSequence(t);
        if (other > 0) {
          enc.encodeSymbol(m_.zero_diff, static_cast<std::uint32_t>(other) + 2);
          s_.last = (last + static_cast<std::uint32_t>(other)) & 3u;
          continue;
        }
        enc.encodeSymbol(m_.zero_diff, 2);
        newSequence(enc, t);
        return;
      }
      if (t == s_.time[last]) {
        enc.encodeSymbol(m_.multi, kGpsV2Unchanged);
        return;
      }
      if (fits32(curr64)) {
        const auto curr = static_cast<std::int32_t>(curr64);
        const std::int32_t multi = gpsMultiplier(curr, s_.diff[last]);
        if (multi == 1) {
          enc.encodeSymbol(m_.multi, 1);
          m_.ic.encode(enc, s_.diff[last], curr, 1);
          s_.extreme[last] = 0;
        } else if (multi > 0) {
          if (multi < kGpsMulti) {
            enc.encodeSymbol(m_.multi, static_cast<std::uint32_t>(multi));
            m_.ic.encode(enc, wrapMul(multi, s_.diff[last]), curr, multi < 10 ? 2u : 3u);
          } else {
            enc.encodeSymbol(m_.multi, static_cast<std::uint32_t>(kGpsMulti));
            m_.ic.encode(enc, wrapMul(kGpsMulti, s_.diff[last]), curr, 4);
            extreme(curr);
          }
        } else if (multi < 0) {
          if (multi > kGpsMultiMinus) {
            enc.encodeSymbol(m_.multi, static_cast<std::uint32_t>(kGpsMulti - multi));
            m_.ic.encode(enc, wrapMul(multi, s_.diff[last]), curr, 5);
          } else {
            enc.encodeSymbol(m_.multi, static_cast<std::uint32_t>(kGpsMulti - kGpsMultiMinus));
            m_.ic.encode(enc, wrapMul(kGpsMultiMinus, s_.diff[last]), curr, 6);
            extreme(curr);
          }
        } else {
          enc.encodeSymbol(m_.multi, 0);
          m_.ic.encode(enc, 0, curr, 7);
          extreme(curr);
        }
        s_.time[last] = t;
        return;
      }
      const int other = otherSequence(t);
      if (other > 0) {
        enc.encodeSymbol(m_.multi, kGpsV2CodeFull + static_cast<std::uint32_t>(other));
        s_.last = (last + static_cast<std::uint32_t>(other)) & 3u;
        continue;
      }
      enc.encodeSymbol(m_.multi, kGpsV2CodeFull);
      newSequence(enc, t);
      return;
    }
  }

 private:
  int otherSequence(std::uint64_t t) const {
    for (std::uint32_t i = 1; i < 4; ++i) {
      if (fits32(static_cast<std::int64_t>(t - s_.time[(s_.last + i) & 3u]))) return static_cast<int>(i);
    }
    return 0;
  }
  void extreme(std::int32_t d) {
    const std::uint32_t last = s_.last;
    if (++s_.extreme[last] > 3) {
      s_.diff[last] = d;
      s_.extreme[last] = 0;
    }
  }
  void newSequence(Encoder& enc, std::uint64_t t) {
    m_.ic.encode(enc, static_cast<std::int32_t>(static_cast<std::uint32_t>(s_.time[s_.last] >> 32)),
               static_cast<std::int32_t>(static_cast<std::uint32_t>(t >> 32)), 8);
    enc.writeInt(static_cast<std::uint32_t>(t));
    s_.next = (s_.next + 1) & 3u;
    s_.last = s_.next;
    s_.diff[s_.last] = 0;
    s_.extreme[s_.last] = 0;
    s_.time[s_.last] = t;
  }

  GpsV2State s_;
  GpsV2Models<IntegerEncoder, false> m_;
};

// ---------------------------------------------------------------------------------------------
// GPSTIME11 version 1: one sequence, multiplier of the last difference.
// ---------------------------------------------------------------------------------------------

constexpr std::uint32_t kGpsV1MultiMax = 512;

class GpsTime11v1Decoder final : public ItemDecoder {
 public:
  GpsTime11v1Decoder() : multi_(kGpsV1MultiMax, true), zero_diff_(3, true), ic_(32, 6) {}

  void init(const std::uint8_t* first) override {
    last_diff_ = 0;
    extreme_ = 0;
    time_ = load<std::uint64_t>(first);
    multi_.reset();
    zero_diff_.reset();
    ic_.reset();
  }

  void read(Decoder& dec, std::uint8_t* item) override {
    if (last_diff_ == 0) {
      const std::uint32_t multi = dec.decodeSymbol(zero_diff_);
      if (multi == 1) {
        last_diff_ = ic_.decode(dec, 0, 0);
        time_ += static_cast<std::uint64_t>(static_cast<std::int64_t>(last_diff_));
      } else if (multi == 2) {
        time_ = dec.readInt64();
      }
    } else {
      const std::uint32_t multi = dec.decodeSymbol(multi_);
      if (multi < kGpsV1MultiMax - 2) {
        std::int32_t d;
        if (multi == 1) {
          d = ic_.decode(dec, last_diff_, 1);
          last_diff_ = d;
          extreme_ = 0;
        } else if (multi == 0) {
          d = ic_.decode(dec, last_diff_ / 4, 2);
          if (++extreme_ > 3) {
            last_diff_ = d;
            extreme_ = 0;
          }
        } else {
          const std::uint32_t context = multi < 10 ? 3u : (multi < 50 ? 4u : 5u);
          d = ic_.decode(dec, wrapMul(static_cast<std::int32_t>(multi), last_diff_), context);
          if (multi == kGpsV1MultiMax - 3 && ++extreme_ > 3) {
            last_diff_ = d;
            extreme_ = 0;
          }
        }
        time_ += static_cast<std::uint64_t>(static_cast<std::int64_t>(d));
      } else if (multi < kGpsV1MultiMax - 1) {
        time_ = dec.readInt64();
      }
    }
    store<std::uint64_t>(item, time_);
  }

 private:
  SymbolModel multi_, zero_diff_;
  IntegerDecoder ic_;
  std::int32_t last_diff_ = 0;
  std::int32_t extreme_ = 0;
  std::uint64_t time_ = 0;
};


// ---------------------------------------------------------------------------------------------
// RGB12: version 2 with the shared RGB rules, version 1 with an integer codec per byte.
// ---------------------------------------------------------------------------------------------

class Rgb12v2Decoder final : public ItemDecoder {
 public:
  void init(const std::uint8_t* first) override {
    models_.reset();
    std::memcpy(last_, first, 6);
  }
  void read(Decoder& dec, std::uint8_t* item) override {
    std::uint16_t rgb[3];
    decodeRgb(dec, models_, last_, rgb);
    std::memcpy(last_, rgb, 6);
    std::memcpy(item, rgb, 6);
  }

 private:
  RgbModels models_{true};
  std::uint16_t last_[3] = {0, 0, 0};
};

class Rgb12v2Encoder final : public ItemEncoder {
 public:
  void init(const std::uint8_t* first) override {
    models_.reset();
    std::memcpy(last_, first, 6);
  }
  void write(Encoder& enc, const std::uint8_t* item) override {
    std::uint16_t rgb[3];
    std::memcpy(rgb, item, 6);
    encodeRgb(enc, models_, last_, rgb);
    std::memcpy(last_, rgb, 6);
  }

 private:
  RgbModels models_{false};
  std::uint16_t last_[3] = {0, 0, 0};
};

class Rgb12v1Decoder final : public ItemDecoder {
 public:
  Rgb12v1Decoder() : byte_used_(64, true), ic_(8, 6) {}
  void init(const std::uint8_t* first) override {
    byte_used_.reset();
    ic_.reset();
    std::memcpy(last_, first, 6);
  }
  void read(Decoder& dec, std::uint8_t* item) override {
    const std::uint32_t sym = dec.decodeSymbol(byte_used_);
    for (std::uint32_t i = 0; i < 6; ++i) {
      if (sym & (1u << i)) last_[i] = static_cast<std::uint8_t>(ic_.decode(dec, last_[i], i));
    }
    std::memcpy(item, last_, 6);
  }

 private:
  SymbolModel byte_used_;
  IntegerDecoder ic_;
  std::uint8_t last_[6] = {};
};

// ---------------------------------------------------------------------------------------------
// BYTE (extra bytes): version 2 codes each byte's change with its own model, version 1 with an
// integer codec context per byte.
// ---------------------------------------------------------------------------------------------

class Bytev2Decoder final : public ItemDecoder {
 public:
  explicit Bytev2Decoder(std::size_t n) : models_(n), last_(n) {
    for (auto& m : models_) m.create(256, true);
  }
  void init(const std::uint8_t* first) override {
    for (auto& m : models_) m.reset();
    std::memcpy(last_.data(), first, last_.size());
  }
  void read(Decoder& dec, std::uint8_t* item) override {
    for (std::size_t i = 0; i < last_.size(); ++i) {
      last_[i] = foldByte(last_[i] + static_cast<std::int32_t>(dec.decodeSymbol(models_[i])));
    }
    std::memcpy(item, last_.data(), last_.size());
  }

 private:
  std::vector<SymbolModel> models_;
  std::vector<std::uint8_t> last_;
};

class Bytev2Encoder final : public ItemEncoder {
 public:
  explicit Bytev2Encoder(std::size_t n) : models_(n), last_(n) {
    for (auto& m : models_) m.create(256, false);
  }
  void init(const std::uint8_t* first) override {
    for (auto& m : models_) m.reset();
    std::memcpy(last_.data(), first, last_.size());
  }
  void write(Encoder& enc, const std::uint8_t* item) override {
    for (std::size_t i = 0; i < last_.size(); ++i) {
      enc.encodeSymbol(models_[i], foldByte(std::int32_t{item[i]} - std::int32_t{last_[i]}));
    }
    std::memcpy(last_.data(), item, last_.size());
  }

 private:
  std::vector<SymbolModel> models_;
  std::vector<std::uint8_t> last_;
};

class Bytev1Decoder final : public ItemDecoder {
 public:
  explicit Bytev1Decoder(std::size_t n) : ic_(8, static_cast<std::uint32_t>(n)), last_(n) {}
  void init(const std::uint8_t* first) override {
    ic_.reset();
    std::memcpy(last_.data(), first, last_.size());
  }
  void read(Decoder& dec, std::uint8_t* item) override {
    for (std::size_t i = 0; i < last_.size(); ++i) {
      last_[i] = static_cast<std::uint8_t>(ic_.decode(dec, last_[i], static_cast<std::uint32_t>(i)));
    }
    std::memcpy(item, last_.data(), last_.size());
  }

 private:
  IntegerDecoder ic_;
  std::vector<std::uint8_t> last_;
};

// ---------------------------------------------------------------------------------------------
// Chunks: the raw first record, then one arithmetic-coded stream with every later point's
// items in record order.
// ---------------------------------------------------------------------------------------------

class PointwiseChunkDecoder final : public ChunkDecoder {
 public:
  explicit PointwiseChunkDecoder(const std::vector<Item>& items) {
    record_length_ = makeItemCodecs(items, items_, offsets_, [](const Item& it) -> std::unique_ptr<ItemDecoder> {
      const bool v1 = it.version == 1;
      switch (it.type) {
        case kPoint10:
          if (v1) return std::make_unique<Point10v1Decoder>();
          return std::make_unique<Point10v2Decoder>();
        case kGpsTime11:
          if (v1) return std::make_unique<GpsTime11v1Decoder>();
          return std::make_unique<GpsTime11v2Decoder>();
        case kRgb12:
          if (v1) return std::make_unique<Rgb12v1Decoder>();
          return std::make_unique<Rgb12v2Decoder>();
        case kByte:
          if (v1) return std::make_unique<Bytev1Decoder>(it.size);
          return std::make_unique<Bytev2Decoder>(it.size);
        default: break;
      }
      throw std::logic_error("point-wise chunk decoder built for an unvalidated item " + itemName(it.type));
    });
  }

  std::size_t recordLength() const override { return record_length_; }

  void decode(const std::uint8_t* data, std::size_t size, std::size_t points, std::uint8_t* out) override {
    if (points == 0) return;
    if (size < record_length_) {
      throw CorruptChunk("the chunk has " + std::to_string(size) + " bytes, fewer than its raw first point (" +
                         std::to_string(record_length_) + ")");
    }
    std::memcpy(out, data, record_length_);
    for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->init(out + offsets_[k]);
    const std::uint8_t* stream = data + record_length_;
    const std::size_t stream_size = size - record_length_;
    dec_.init(stream, stream_size);
    for (std::size_t i = 1; i < points; ++i) {
      std::uint8_t* rec = out + i * record_length_;
      for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->read(dec_, rec + offsets_[k]);
    }
    checkConsumed(dec_, stream, stream_size, "the chunk");
  }

 private:
  std::vector<std::unique_ptr<ItemDecoder>> items_;
  std::vector<std::size_t> offsets_;
  std::size_t record_length_ = 0;
  Decoder dec_;
};

class PointwiseChunkEncoder final : public ChunkEncoder {
 public:
  explicit PointwiseChunkEncoder(const std::vector<Item>& items) {
    record_length_ = makeItemCodecs(items, items_, offsets_, [](const Item& it) -> std::unique_ptr<ItemEncoder> {
      switch (it.type) {
        case kPoint10: return std::make_unique<Point10v2Encoder>();
        case kGpsTime11: return std::make_unique<GpsTime11v2Encoder>();
        case kRgb12: return std::make_unique<Rgb12v2Encoder>();
        case kByte: return std::make_unique<Bytev2Encoder>(it.size);
        default: break;
      }
      throw std::logic_error("no point-wise encoder for item " + itemName(it.type));
    });
  }

  std::size_t recordLength() const override { return record_length_; }

  void encode(const std::uint8_t* records, std::size_t points, std::vector<std::uint8_t>& out) override {
    if (points == 0) return;
    out.insert(out.end(), records, records + record_length_);
    for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->init(records + offsets_[k]);
    stream_.clear();
    enc_.init(&stream_);
    for (std::size_t i = 1; i < points; ++i) {
      const std::uint8_t* rec = records + i * record_length_;
      for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->write(enc_, rec + offsets_[k]);
    }
    enc_.done();
    out.insert(out.end(), stream_.begin(), stream_.end());
  }

 private:
  std::vector<std::unique_ptr<ItemEncoder>> items_;
  std::vector<std::size_t> offsets_;
  std::size_t record_length_ = 0;
  std::vector<std::uint8_t> stream_;
  Encoder enc_;
};

}  // namespace

std::unique_ptr<ChunkDecoder> makePointwiseDecoder(const std::vector<Item>& items) {
  return std::make_unique<PointwiseChunkDecoder>(items);
}
std::unique_ptr<ChunkEncoder> makePointwiseEncoder(const std::vector<Item>& items) {
  return std::make_unique<PointwiseChunkEncoder>(items);
}

}  // namespace sylva::io::laz
