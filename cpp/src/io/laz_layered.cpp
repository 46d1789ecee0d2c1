// Layered LASzip chunks (LAS 1.4 point formats 6-10): items POINT14, RGB14, RGBNIR14 and
// BYTE14, version 3. Each field group is its own arithmetic-coded layer, so a layer that never
// changes in a chunk costs nothing; the statistics are kept per scanner channel (4 contexts,
// created when a channel first appears in the chunk). Written from the format's public
// description (laz_coder.hpp says why).
#include <array>
#include <cstring>
#include <memory>

#include "laz_chunk.hpp"
#include "laz_coder.hpp"
#include "laz_item_util.hpp"

namespace sylva::io::laz {
namespace {

// Return contexts of POINT14 (rows: number of returns n, columns: return number r): m, one
// of 6 (single/first/last/intermediate-like groups), and l = min(|n - r|, 7).
constexpr std::uint8_t kReturnMap6[16][16] = {
    {0, 1, 2, 3, 4, 5, 3, 4, 4, 5, 5, 5, 5, 5, 5, 5}, {1, 0, 1, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3},
    {2, 1, 2, 4, 4, 4, 4, 4, 4, 4, 4, 3, 3, 3, 3, 3}, {3, 3, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4}, {5, 3, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {3, 3, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4}, {4, 3, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4}, {5, 3, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4},
    {5, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 4, 4, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4, 4}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5}};

inline std::uint32_t returnLevel8(std::uint32_t n, std::uint32_t r) {
  const std::uint32_t d = n > r ? n - r : r - n;
  return d < 7 ? d : 7;
}

constexpr std::uint32_t kGpsV3CodeFull = kGpsMulti - kGpsMultiMinus + 1;  // 511
constexpr std::uint32_t kGpsV3Total = kGpsMulti - kGpsMultiMinus + 5;     // 515

/// The 30 bytes of a format 6-10 core record, unpacked.
struct Point14 {
  std::int32_t x = 0, y = 0, z = 0;
  std::uint16_t intensity = 0;
  std::uint32_t ret = 0, nret = 0;          // 4 bits each (byte 14)
  std::uint32_t class_flags = 0, channel = 0, scan_dir = 0, edge = 0;  // byte 15
  std::uint8_t classification = 0, user_data = 0;
  std::int16_t scan_angle = 0;
  std::uint16_t psid = 0;
  std::uint64_t gps = 0;
  bool gps_change = false;  // whether this point's GPS time differed from its predecessor's

  void unpack(const std::uint8_t* p) {
    x = load<std::int32_t>(p);
    y = load<std::int32_t>(p + 4);
    z = load<std::int32_t>(p + 8);
    intensity = load<std::uint16_t>(p + 12);
    ret = p[14] & 15u;
    nret = p[14] >> 4;
    class_flags = p[15] & 15u;
    channel = (p[15] >> 4) & 3u;
    scan_dir = (p[15] >> 6) & 1u;
    edge = p[15] >> 7;
    classification = p[16];
    user_data = p[17];
    scan_angle = load<std::int16_t>(p + 18);
    psid = load<std::uint16_t>(p + 20);
    gps = load<std::uint64_t>(p + 22);
  }
  void pack(std::uint8_t* p) const {
    store(p, x);
    store(p + 4, y);
    store(p + 8, z);
    store(p + 12, intensity);
    p[14] = static_cast<std::uint8_t>(ret | (nret << 4));
    p[15] = static_cast<std::uint8_t>(class_flags | (channel << 4) | (scan_dir << 6) | (edge << 7));
    p[16] = classification;
    p[17] = user_data;
    store(p + 18, scan_angle);
    store(p + 20, psid);
    store(p + 22, gps);
  }
  std::uint32_t flags() const { return (edge << 5) | (scan_dir << 4) | class_flags; }
};

/// One layer of a chunk: its bytes and its decoder (or encoder output).
struct LayerIn {
  const std::uint8_t* data = nullptr;
  std::uint32_t size = 0;
  Decoder dec;
  bool present() const { return size != 0; }
  void start() {
    if (size != 0) dec.init(data, size);
  }
  void check(const char* name) const {
    if (size != 0) checkConsumed(dec, data, size, std::string("the ") + name + " layer");
  }
};

struct LayerOut {
  std::vector<std::uint8_t> bytes;
  Encoder enc;
  bool changed = false;
  void start() {
    bytes.clear();
    enc.init(&bytes);
    changed = false;
  }
};

/// Reads the layer-size table of a chunk and hands out consecutive byte ranges.
class LayerTable {
 public:
  LayerTable(const std::uint8_t* data, std::size_t size, std::size_t pos) : data_(data), size_(size), pos_(pos) {}
  std::uint32_t nextSize() {
    if (pos_ + 4 > size_) throw CorruptChunk("the chunk ends inside its table of layer sizes");
    const auto s = load<std::uint32_t>(data_ + pos_);
    pos_ += 4;
    sizes_.push_back(s);
    return s;
  }
  /// After all sizes: where the layer bytes begin; checks they fit the chunk.
  void startLayers() {
    std::uint64_t total = 0;
    for (auto s : sizes_) total += s;
    if (total != size_ - pos_) {
      throw CorruptChunk("the layer sizes add up to " + std::to_string(total) + " bytes, but the chunk has " +
                         std::to_string(size_ - pos_) + " bytes of layers");
    }
    next_ = 0;
  }
  void assign(LayerIn& layer) {
    layer.size = sizes_[next_++];
    layer.data = data_ + pos_;
    pos_ += layer.size;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_;
  std::vector<std::uint32_t> sizes_;
  std::size_t next_ = 0;
};

/// A layered item: reads its layer sizes, takes its byte ranges, decodes per point with the
/// scanner-channel context set by POINT14.
class LayeredItemDecoder {
 public:
  virtual ~LayeredItemDecoder() = default;
  virtual void readSizes(LayerTable& table) = 0;
  virtual void assign(LayerTable& table) = 0;
  virtual void init(const std::uint8_t* first, std::uint32_t& context) = 0;
  virtual void read(std::uint8_t* item, std::uint32_t& context) = 0;
  virtual void check() const = 0;
};

class LayeredItemEncoder {
 public:
  virtual ~LayeredItemEncoder() = default;
  virtual void init(const std::uint8_t* first, std::uint32_t& context) = 0;
  virtual void write(const std::uint8_t* item, std::uint32_t& context) = 0;
  virtual void writeSizes(std::vector<std::uint8_t>& out) = 0;
  virtual void writeLayers(std::vector<std::uint8_t>& out) = 0;
};

inline void putU32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  std::uint8_t b[4];
  store(b, v);
  out.insert(out.end(), b, b + 4);
}

// ---------------------------------------------------------------------------------------------
// POINT14 v3
// ---------------------------------------------------------------------------------------------

enum Point14Layer { kXY = 0, kZ, kClass, kFlags, kIntensity, kScanAngle, kUserData, kPointSource, kGpsTime, kLayers };
const char* const kPoint14LayerNames[kLayers] = {"returns/xy", "z",         "classification", "flags", "intensity",
                                                 "scan angle", "user data", "point source",   "GPS time"};

/// Statistics and predictions of one scanner channel.
template <class IntCodec, bool kForDecoder>
struct Point14Context {
  bool unused = true;
  Point14 last;
  std::array<SymbolModel, 8> changed_values;
  SymbolModel scanner_channel{3, kForDecoder};
  LazyModels number_of_returns{16, 16, kForDecoder};
  LazyModels return_number{16, 16, kForDecoder};
  SymbolModel return_number_gps_same{13, kForDecoder};
  IntCodec ic_dx{32, 2}, ic_dy{32, 22}, ic_z{32, 20};
  LazyModels classification{64, 256, kForDecoder};
  LazyModels flags{64, 64, kForDecoder};
  LazyModels user_data{64, 256, kForDecoder};
  IntCodec ic_intensity{16, 4}, ic_scan_angle{16, 2}, ic_point_source{16};
  SymbolModel gps_multi{kGpsV3Total, kForDecoder}, gps_0diff{5, kForDecoder};
  IntCodec ic_gps{32, 9};
  std::array<StreamingMedian5, 12> median_x, median_y;
  std::array<std::int32_t, 8> last_z{};
  std::array<std::uint16_t, 8> last_intensity{};
  std::uint32_t gps_last = 0, gps_next = 0;
  std::uint64_t gps_time[4] = {0, 0, 0, 0};
  std::int32_t gps_diff[4] = {0, 0, 0, 0};
  std::int32_t gps_extreme[4] = {0, 0, 0, 0};

  Point14Context() {
    for (auto& m : changed_values) m.create(128, kForDecoder);
  }

  /// Starts the context from `item` (the first point, or the last point of the channel that
  /// was current when this one appeared).
  void start(const Point14& item) {
    for (auto& m : changed_values) m.reset();
    scanner_channel.reset();
    number_of_returns.resetAll();
    return_number.resetAll();
    return_number_gps_same.reset();
    ic_dx.reset();
    ic_dy.reset();
    ic_z.reset();
    classification.resetAll();
    flags.resetAll();
    user_data.resetAll();
    ic_intensity.reset();
    ic_scan_angle.reset();
    ic_point_source.reset();
    gps_multi.reset();
    gps_0diff.reset();
    ic_gps.reset();
    for (auto& m : median_x) m.reset();
    for (auto& m : median_y) m.reset();
    last_z.fill(item.z);
    last_intensity.fill(item.intensity);
    gps_last = gps_next = 0;
    gps_time[0] = item.gps;
    gps_time[1] = gps_time[2] = gps_time[3] = 0;
    for (int i = 0; i < 4; ++i) gps_diff[i] = gps_extreme[i] = 0;
    last = item;
    last.gps_change = false;
    unused = false;
  }

  void extreme(std::int32_t d) {
    if (++gps_extreme[gps_last] > 3) {
      gps_diff[gps_last] = d;
      gps_extreme[gps_last] = 0;
    }
  }
};

class Point14Decoder final : public LayeredItemDecoder {
  using Context = Point14Context<IntegerDecoder, true>;

 public:
  void readSizes(LayerTable& table) override {
    for (auto& l : layers_) l.size = table.nextSize();
  }
  void assign(LayerTable& table) override {
    for (auto& l : layers_) table.assign(l);
  }

  void init(const std::uint8_t* first, std::uint32_t& context) override {
    for (auto& l : layers_) l.start();
    for (auto& c : contexts_) {
      if (c) c->unused = true;
    }
    Point14 p;
    p.unpack(first);
    current_ = p.channel;
    context = current_;
    contextFor(current_).start(p);
  }

  void read(std::uint8_t* item, std::uint32_t& context) override {
    Context* c = contexts_[current_].get();
    Decoder& xy = layers_[kXY].dec;
    std::uint32_t lpr = (c->last.ret == 1 ? 1u : 0u) + (c->last.ret >= c->last.nret ? 2u : 0u);
    if (c->last.gps_change) lpr += 4;
    const std::uint32_t changed = xy.decodeSymbol(c->changed_values[lpr]);
    if (changed & (1u << 6)) {
      const std::uint32_t diff = xy.decodeSymbol(c->scanner_channel);
      const std::uint32_t channel = (current_ + diff + 1) & 3u;
      Context& next = contextFor(channel);
      if (next.unused) next.start(c->last);
      current_ = channel;
      context = current_;
      c = &next;
      c->last.channel = channel;
    }
    Point14& last = c->last;
    const bool point_source_change = (changed & (1u << 5)) != 0;
    const bool gps_change = (changed & (1u << 4)) != 0;
    const bool scan_angle_change = (changed & (1u << 3)) != 0;
    const std::uint32_t gps_bit = gps_change ? 1u : 0u;
    const std::uint32_t last_n = last.nret;
    const std::uint32_t last_r = last.ret;
    std::uint32_t n = last_n;
    if (changed & (1u << 2)) {
      n = xy.decodeSymbol(c->number_of_returns.get(last_n));
      last.nret = n;
    }
    std::uint32_t r;
    switch (changed & 3u) {
      case 0: r = last_r; break;
      case 1: r = (last_r + 1) & 15u; break;
      case 2: r = (last_r + 15) & 15u; break;
      default:
        if (gps_change) {
          r = xy.decodeSymbol(c->return_number.get(last_r));
        } else {
          r = (last_r + xy.decodeSymbol(c->return_number_gps_same) + 2) & 15u;
        }
        break;
    }
    last.ret = r;
    const std::uint32_t m = kReturnMap6[n][r];
    const std::uint32_t l = returnLevel8(n, r);
    const std::uint32_t cpr = (r == 1 ? 1u : 0u) + (r >= n ? 2u : 0u);
    const std::uint32_t single = n == 1 ? 1u : 0u;
    const std::uint32_t mi = (m << 1) | gps_bit;
    std::int32_t diff = c->ic_dx.decode(xy, c->median_x[mi].get(), single);
    last.x = wrapAdd(last.x, diff);
    c->median_x[mi].add(diff);
    std::uint32_t k = c->ic_dx.k();
    diff = c->ic_dy.decode(xy, c->median_y[mi].get(), single + (k < 20 ? zeroBit0(k) : 20));
    last.y = wrapAdd(last.y, diff);
    c->median_y[mi].add(diff);
    if (layers_[kZ].present()) {
      k = (c->ic_dx.k() + c->ic_dy.k()) / 2;
      last.z = c->ic_z.decode(layers_[kZ].dec, c->last_z[l], single + (k < 18 ? zeroBit0(k) : 18));
      c->last_z[l] = last.z;
    }
    if (layers_[kClass].present()) {
      const std::uint32_t ccc = ((last.classification & 0x1Fu) << 1) + (cpr == 3 ? 1u : 0u);
      last.classification = static_cast<std::uint8_t>(layers_[kClass].dec.decodeSymbol(c->classification.get(ccc)));
    }
    if (layers_[kFlags].present()) {
      const std::uint32_t f = layers_[kFlags].dec.decodeSymbol(c->flags.get(last.flags()));
      last.edge = (f >> 5) & 1u;
      last.scan_dir = (f >> 4) & 1u;
      last.class_flags = f & 15u;
    }
    if (layers_[kIntensity].present()) {
      const std::uint32_t ii = (cpr << 1) | gps_bit;
      last.intensity = static_cast<std::uint16_t>(
          c->ic_intensity.decode(layers_[kIntensity].dec, c->last_intensity[ii], cpr));
      c->last_intensity[ii] = last.intensity;
    }
    if (layers_[kScanAngle].present() && scan_angle_change) {
      last.scan_angle = static_cast<std::int16_t>(static_cast<std::uint16_t>(
          c->ic_scan_angle.decode(layers_[kScanAngle].dec, last.scan_angle, gps_bit)));
    }
    if (layers_[kUserData].present()) {
      last.user_data =
          static_cast<std::uint8_t>(layers_[kUserData].dec.decodeSymbol(c->user_data.get(last.user_data / 4u)));
    }
    if (layers_[kPointSource].present() && point_source_change) {
      last.psid = static_cast<std::uint16_t>(c->ic_point_source.decode(layers_[kPointSource].dec, last.psid));
    }
    if (layers_[kGpsTime].present() && gps_change) {
      readGpsTime(*c, layers_[kGpsTime].dec);
      last.gps = c->gps_time[c->gps_last];
    }
    last.pack(item);
    last.gps_change = gps_change;
  }

  void check() const override {
    for (std::size_t i = 0; i < kLayers; ++i) layers_[i].check(kPoint14LayerNames[i]);
  }

 private:
  Context& contextFor(std::uint32_t channel) {
    auto& c = contexts_[channel];
    if (!c) c = std::make_unique<Context>();
    return *c;
  }

  static void readGpsTime(Context& c, Decoder& dec) {
    for (int round = 0; round <= kMaxSequenceSwitches; ++round) {
      const std::uint32_t last = c.gps_last;
      if (c.gps_diff[last] == 0) {
        const std::uint32_t multi = dec.decodeSymbol(c.gps_0diff);
        if (multi == 0) {
          c.gps_diff[last] = c.ic_gps.decode(dec, 0, 0);
          c.gps_time[last] += static_cast<std::uint64_t>(static_cast<std::int64_t>(c.gps_diff[last]));
          c.gps_extreme[last] = 0;
        } else if (multi == 1) {
          newSequence(c, dec);
        } else {
          c.gps_last = (last + multi - 1) & 3u;
          continue;
        }
        return;
      }
      const std::uint32_t multi = dec.decodeSymbol(c.gps_multi);
      if (multi == 1) {
        c.gps_time[last] += static_cast<std::uint64_t>(static_cast<std::int64_t>(c.ic_gps.decode(dec, c.gps_diff[last], 1)));
        c.gps_extreme[last] = 0;
      } else if (multi < kGpsV3CodeFull) {
        std::int32_t d;
        if (multi == 0) {
          d = c.ic_gps.decode(dec, 0, 7);
          c.extreme(d);
        } else if (multi < static_cast<std::uint32_t>(kGpsMulti)) {
          d = c.ic_gps.decode(dec, wrapMul(static_cast<std::int32_t>(multi), c.gps_diff[last]), multi < 10 ? 2u : 3u);
        } else if (multi == static_cast<std::uint32_t>(kGpsMulti)) {
          d = c.ic_gps.decode(dec, wrapMul(kGpsMulti, c.gps_diff[last]), 4);
          c.extreme(d);
        } else {
          const std::int32_t neg = kGpsMulti - static_cast<std::int32_t>(multi);
          if (neg > kGpsMultiMinus) {
            d = c.ic_gps.decode(dec, wrapMul(neg, c.gps_diff[last]), 5);
          } else {
            d = c.ic_gps.decode(dec, wrapMul(kGpsMultiMinus, c.gps_diff[last]), 6);
            c.extreme(d);
          }
        }
        c.gps_time[last] += static_cast<std::uint64_t>(static_cast<std::int64_t>(d));
      } else if (multi == kGpsV3CodeFull) {
        newSequence(c, dec);
      } else {
        c.gps_last = (last + multi - kGpsV3CodeFull) & 3u;
        continue;
      }
      return;
    }
    throw CorruptChunk("GPS time switches sequence more than " + std::to_string(kMaxSequenceSwitches) +
                       " times for one point (no valid encoder does that)");
  }

  static void newSequence(Context& c, Decoder& dec) {
    c.gps_next = (c.gps_next + 1) & 3u;
    const auto high = static_cast<std::uint32_t>(
        c.ic_gps.decode(dec, static_cast<std::int32_t>(static_cast<std::uint32_t>(c.gps_time[c.gps_last] >> 32)), 8));
    c.gps_time[c.gps_next] = (std::uint64_t{high} << 32) | dec.readInt();
    c.gps_last = c.gps_next;
    c.gps_diff[c.gps_last] = 0;
    c.gps_extreme[c.gps_last] = 0;
  }

  std::array<LayerIn, kLayers> layers_;
  std::array<std::unique_ptr<Context>, 4> contexts_;
  std::uint32_t current_ = 0;
};

class Point14Encoder final : public LayeredItemEncoder {
  using Context = Point14Context<IntegerEncoder, false>;

 public:
  void init(const std::uint8_t* first, std::uint32_t& context) override {
    for (auto& l : layers_) l.start();
    for (auto& c : contexts_) {
      if (c) c->unused = true;
    }
    Point14 p;
    p.unpack(first);
    current_ = p.channel;
    context = current_;
    contextFor(current_).start(p);
  }

  void write(const std::uint8_t* item_bytes, std::uint32_t& context) override {
    Point14 item;
    item.unpack(item_bytes);
    Context* c = contexts_[current_].get();
    std::uint32_t lpr = (c->last.ret == 1 ? 1u : 0u) + (c->last.ret >= c->last.nret ? 2u : 0u);
    if (c->last.gps_change) lpr += 4;
    const std::uint32_t channel = item.channel;
    // Changes are judged against the last point of the item's own channel when that channel
    // already has a context, else against the current channel's last point (the new context
    // starts from it).
    const Point14* last = &c->last;
    if (channel != current_ && contexts_[channel] && !contexts_[channel]->unused) last = &contexts_[channel]->last;
    const bool point_source_change = item.psid != last->psid;
    const bool gps_change = item.gps != last->gps;  // bitwise: the decoder restores the exact bits
    const bool scan_angle_change = item.scan_angle != last->scan_angle;
    const std::uint32_t last_n = last->nret;
    const std::uint32_t last_r = last->ret;
    const std::uint32_t n = item.nret;
    const std::uint32_t r = item.ret;
    std::uint32_t changed = (std::uint32_t{channel != current_} << 6) | (std::uint32_t{point_source_change} << 5) |
                            (std::uint32_t{gps_change} << 4) | (std::uint32_t{scan_angle_change} << 3) |
                            (std::uint32_t{n != last_n} << 2);
    if (r != last_r) {
      if (r == ((last_r + 1) & 15u)) {
        changed |= 1;
      } else if (r == ((last_r + 15) & 15u)) {
        changed |= 2;
      } else {
        changed |= 3;
      }
    }
    Encoder& xy = layers_[kXY].enc;
    xy.encodeSymbol(c->changed_values[lpr], changed);
    if (changed & (1u << 6)) {
      xy.encodeSymbol(c->scanner_channel, ((channel + 4 - current_) & 3u) - 1u);
      Context& next = contextFor(channel);
      if (next.unused) next.start(c->last);
      current_ = channel;
      context = current_;
      c = &next;
    }
    Point14& lp = c->last;
    if (changed & (1u << 2)) xy.encodeSymbol(c->number_of_returns.get(last_n), n);
    if ((changed & 3u) == 3) {
      if (gps_change) {
        xy.encodeSymbol(c->return_number.get(last_r), r);
      } else {
        xy.encodeSymbol(c->return_number_gps_same, ((r + 16 - last_r) & 15u) - 2u);
      }
    }
    const std::uint32_t gps_bit = gps_change ? 1u : 0u;
    const std::uint32_t m = kReturnMap6[n][r];
    const std::uint32_t l = returnLevel8(n, r);
    const std::uint32_t cpr = (r == 1 ? 1u : 0u) + (r >= n ? 2u : 0u);
    const std::uint32_t single = n == 1 ? 1u : 0u;
    const std::uint32_t mi = (m << 1) | gps_bit;
    std::int32_t diff = wrapSub(item.x, lp.x);
    c->ic_dx.encode(xy, c->median_x[mi].get(), diff, single);
    c->median_x[mi].add(diff);
    std::uint32_t k = c->ic_dx.k();
    diff = wrapSub(item.y, lp.y);
    c->ic_dy.encode(xy, c->median_y[mi].get(), diff, single + (k < 20 ? zeroBit0(k) : 20));
    c->median_y[mi].add(diff);
    k = (c->ic_dx.k() + c->ic_dy.k()) / 2;
    c->ic_z.encode(layers_[kZ].enc, c->last_z[l], item.z, single + (k < 18 ? zeroBit0(k) : 18));
    c->last_z[l] = item.z;
    if (item.classification != lp.classification) layers_[kClass].changed = true;
    const std::uint32_t ccc = ((lp.classification & 0x1Fu) << 1) + (cpr == 3 ? 1u : 0u);
    layers_[kClass].enc.encodeSymbol(c->classification.get(ccc), item.classification);
    if (item.flags() != lp.flags()) layers_[kFlags].changed = true;
    layers_[kFlags].enc.encodeSymbol(c->flags.get(lp.flags()), item.flags());
    if (item.intensity != lp.intensity) layers_[kIntensity].changed = true;
    const std::uint32_t ii = (cpr << 1) | gps_bit;
    c->ic_intensity.encode(layers_[kIntensity].enc, c->last_intensity[ii], item.intensity, cpr);
    c->last_intensity[ii] = item.intensity;
    if (scan_angle_change) {
      layers_[kScanAngle].changed = true;
      c->ic_scan_angle.encode(layers_[kScanAngle].enc, lp.scan_angle, item.scan_angle, gps_bit);
    }
    if (item.user_data != lp.user_data) layers_[kUserData].changed = true;
    layers_[kUserData].enc.encodeSymbol(c->user_data.get(lp.user_data / 4u), item.user_data);
    if (point_source_change) {
      layers_[kPointSource].changed = true;
      c->ic_point_source.encode(layers_[kPointSource].enc, lp.psid, item.psid);
    }
    if (gps_change) {
      layers_[kGpsTime].changed = true;
      writeGpsTime(*c, layers_[kGpsTime].enc, item.gps);
    }
    lp = item;
    lp.gps_change = gps_change;
  }

  void writeSizes(std::vector<std::uint8_t>& out) override {
    // x/y and z are always stored (as the reference encoder does); the others only if they
    // changed somewhere in the chunk.
    layers_[kXY].changed = layers_[kZ].changed = true;
    for (auto& l : layers_) {
      if (l.changed) {
        l.enc.done();
      } else {
        l.bytes.clear();
      }
      putU32(out, static_cast<std::uint32_t>(l.bytes.size()));
    }
  }
  void writeLayers(std::vector<std::uint8_t>& out) override {
    for (auto& l : layers_) out.insert(out.end(), l.bytes.begin(), l.bytes.end());
  }

 private:
  Context& contextFor(std::uint32_t channel) {
    auto& c = contexts_[channel];
    if (!c) c = std::make_unique<Context>();
    return *c;
  }

  static int otherSequence(const Context& c, std::uint64_t t) {
    for (std::uint32_t i = 1; i < 4; ++i) {
      if (fits32(static_cast<std::int64_t>(t - c.gps_time[(c.gps_last + i) & 3u]))) return static_cast<int>(i);
    }
    return 0;
  }

  static void writeGpsTime(Context& c, Encoder& enc, std::uint64_t t) {
    for (;;) {
      const std::uint32_t last = c.gps_last;
      const auto curr64 = static_cast<std::int64_t>(t - c.gps_time[last]);
      if (c.gps_diff[last] == 0) {
        if (fits32(curr64)) {
          const auto curr = static_cast<std::int32_t>(curr64);
          enc.encodeSymbol(c.gps_0diff, 0);
          c.ic_gps.encode(enc, 0, curr, 0);
          c.gps_diff[last] = curr;
          c.gps_extreme[last] = 0;
          c.gps_time[last] = t;
          return;
        }
        const int other = otherSequence(c, t);
        if (other > 0) {
          enc.encodeSymbol(c.gps_0diff, static_cast<std::uint32_t>(other) + 1);
          c.gps_last = (last + static_cast<std::uint32_t>(other)) & 3u;
          continue;
        }
        enc.encodeSymbol(c.gps_0diff, 1);
        newSequence(c, enc, t);
        return;
      }
      if (fits32(curr64)) {
        const auto curr = static_cast<std::int32_t>(curr64);
        const std::int32_t multi = gpsMultiplier(curr, c.gps_diff[last]);
        if (multi == 1) {
          enc.encodeSymbol(c.gps_multi, 1);
          c.ic_gps.encode(enc, c.gps_diff[last], curr, 1);
          c.gps_extreme[last] = 0;
        } else if (multi > 0) {
          if (multi < kGpsMulti) {
            enc.encodeSymbol(c.gps_multi, static_cast<std::uint32_t>(multi));
            c.ic_gps.encode(enc, wrapMul(multi, c.gps_diff[last]), curr, multi < 10 ? 2u : 3u);
          } else {
            enc.encodeSymbol(c.gps_multi, static_cast<std::uint32_t>(kGpsMulti));
            c.ic_gps.encode(enc, wrapMul(kGpsMulti, c.gps_diff[last]), curr, 4);
            c.extreme(curr);
          }
        } else if (multi < 0) {
          if (multi > kGpsMultiMinus) {
            enc.encodeSymbol(c.gps_multi, static_cast<std::uint32_t>(kGpsMulti - multi));
            c.ic_gps.encode(enc, wrapMul(multi, c.gps_diff[last]), curr, 5);
          } else {
            enc.encodeSymbol(c.gps_multi, static_cast<std::uint32_t>(kGpsMulti - kGpsMultiMinus));
            c.ic_gps.encode(enc, wrapMul(kGpsMultiMinus, c.gps_diff[last]), curr, 6);
            c.extreme(curr);
          }
        } else {
          enc.encodeSymbol(c.gps_multi, 0);
          c.ic_gps.encode(enc, 0, curr, 7);
          c.extreme(curr);
        }
        c.gps_time[last] = t;
        return;
      }
      const int other = otherSequence(c, t);
      if (other > 0) {
        enc.encodeSymbol(c.gps_multi, kGpsV3CodeFull + static_cast<std::uint32_t>(other));
        c.gps_last = (last + static_cast<std::uint32_t>(other)) & 3u;
        continue;
      }
      enc.encodeSymbol(c.gps_multi, kGpsV3CodeFull);
      newSequence(c, enc, t);
      return;
    }
  }

  static void newSequence(Context& c, Encoder& enc, std::uint64_t t) {
    c.ic_gps.encode(enc, static_cast<std::int32_t>(static_cast<std::uint32_t>(c.gps_time[c.gps_last] >> 32)),
                    static_cast<std::int32_t>(static_cast<std::uint32_t>(t >> 32)), 8);
    enc.writeInt(static_cast<std::uint32_t>(t));
    c.gps_next = (c.gps_next + 1) & 3u;
    c.gps_last = c.gps_next;
    c.gps_diff[c.gps_last] = 0;
    c.gps_extreme[c.gps_last] = 0;
    c.gps_time[c.gps_last] = t;
  }

  std::array<LayerOut, kLayers> layers_;
  std::array<std::unique_ptr<Context>, 4> contexts_;
  std::uint32_t current_ = 0;
};

// ---------------------------------------------------------------------------------------------
// RGB14 / RGBNIR14 / BYTE14 v3: per-channel contexts that follow POINT14's; a context that
// appears mid-chunk starts from the last value of the channel that was current.
// ---------------------------------------------------------------------------------------------

/// Per-channel state of the items after POINT14: `Ctx` has start(const uint8_t*) and holds
/// `last` bytes of the item.
template <class Ctx>
class ChannelContexts {
 public:
  template <class... Args>
  explicit ChannelContexts(Args... args) {
    for (auto& c : contexts_) c = std::make_unique<Ctx>(args...);
  }
  void begin(const std::uint8_t* first, std::uint32_t context) {
    for (auto& c : contexts_) c->unused = true;
    current_ = context & 3u;
    contexts_[current_]->start(first);
  }
  /// For this point (channel `context`, as POINT14 decided): the context whose models code it
  /// and the one whose last value predicts it. They differ at a switch to a channel already
  /// seen in the chunk: the format (LASzip v3, and every decoder since) then predicts from,
  /// and updates, the last value of the channel switched away from.
  struct Followed {
    Ctx& models;
    Ctx& last;
  };
  Followed follow(std::uint32_t context) {
    context &= 3u;
    Ctx* last = contexts_[current_].get();
    if (context != current_) {
      current_ = context;
      if (contexts_[current_]->unused) {
        contexts_[current_]->start(last->lastBytes());
        last = contexts_[current_].get();
      }
    }
    return {*contexts_[current_], *last};
  }

 private:
  std::array<std::unique_ptr<Ctx>, 4> contexts_;
  std::uint32_t current_ = 0;
};

template <bool kForDecoder>
struct RgbContext {
  bool unused = true;
  RgbModels rgb{kForDecoder};
  std::uint16_t last[3] = {0, 0, 0};
  void start(const std::uint8_t* item) {
    rgb.reset();
    std::memcpy(last, item, 6);
    unused = false;
  }
  const std::uint8_t* lastBytes() const { return reinterpret_cast<const std::uint8_t*>(last); }
};

template <bool kForDecoder>
struct RgbNirContext {
  bool unused = true;
  RgbModels rgb{kForDecoder};
  SymbolModel nir_used{4, kForDecoder};
  SymbolModel nir_diff[2] = {SymbolModel(256, kForDecoder), SymbolModel(256, kForDecoder)};
  std::uint16_t last[4] = {0, 0, 0, 0};
  void start(const std::uint8_t* item) {
    rgb.reset();
    nir_used.reset();
    nir_diff[0].reset();
    nir_diff[1].reset();
    std::memcpy(last, item, 8);
    unused = false;
  }
  const std::uint8_t* lastBytes() const { return reinterpret_cast<const std::uint8_t*>(last); }
};

template <bool kForDecoder>
struct BytesContext {
  bool unused = true;
  std::vector<SymbolModel> models;
  std::vector<std::uint8_t> last;
  explicit BytesContext(std::size_t n) : models(n), last(n) {
    for (auto& m : models) m.create(256, kForDecoder);
  }
  void start(const std::uint8_t* item) {
    for (auto& m : models) m.reset();
    std::memcpy(last.data(), item, last.size());
    unused = false;
  }
  const std::uint8_t* lastBytes() const { return last.data(); }
};

class Rgb14Decoder final : public LayeredItemDecoder {
 public:
  void readSizes(LayerTable& table) override { layer_.size = table.nextSize(); }
  void assign(LayerTable& table) override { table.assign(layer_); }
  void init(const std::uint8_t* first, std::uint32_t& context) override {
    layer_.start();
    contexts_.begin(first, context);
  }
  void read(std::uint8_t* item, std::uint32_t& context) override {
    auto f = contexts_.follow(context);
    if (layer_.present()) decodeRgb(layer_.dec, f.models.rgb, f.last.last, f.last.last);
    std::memcpy(item, f.last.last, 6);
  }
  void check() const override { layer_.check("RGB"); }

 private:
  LayerIn layer_;
  ChannelContexts<RgbContext<true>> contexts_;
};

class Rgb14Encoder final : public LayeredItemEncoder {
 public:
  void init(const std::uint8_t* first, std::uint32_t& context) override {
    layer_.start();
    contexts_.begin(first, context);
  }
  void write(const std::uint8_t* item, std::uint32_t& context) override {
    auto f = contexts_.follow(context);
    std::uint16_t rgb[3];
    std::memcpy(rgb, item, 6);
    if (encodeRgb(layer_.enc, f.models.rgb, f.last.last, rgb)) layer_.changed = true;
    std::memcpy(f.last.last, rgb, 6);
  }
  void writeSizes(std::vector<std::uint8_t>& out) override {
    if (layer_.changed) {
      layer_.enc.done();
    } else {
      layer_.bytes.clear();
    }
    putU32(out, static_cast<std::uint32_t>(layer_.bytes.size()));
  }
  void writeLayers(std::vector<std::uint8_t>& out) override {
    out.insert(out.end(), layer_.bytes.begin(), layer_.bytes.end());
  }

 private:
  LayerOut layer_;
  ChannelContexts<RgbContext<false>> contexts_;
};

class RgbNir14Decoder final : public LayeredItemDecoder {
 public:
  void readSizes(LayerTable& table) override {
    rgb_.size = table.nextSize();
    nir_.size = table.nextSize();
  }
  void assign(LayerTable& table) override {
    table.assign(rgb_);
    table.assign(nir_);
  }
  void init(const std::uint8_t* first, std::uint32_t& context) override {
    rgb_.start();
    nir_.start();
    contexts_.begin(first, context);
  }
  void read(std::uint8_t* item, std::uint32_t& context) override {
    auto f = contexts_.follow(context);
    std::uint16_t* last = f.last.last;
    if (rgb_.present()) decodeRgb(rgb_.dec, f.models.rgb, last, last);
    if (nir_.present()) {
      Decoder& dec = nir_.dec;
      const std::uint32_t sym = dec.decodeSymbol(f.models.nir_used);
      std::uint32_t v;
      if (sym & 1u) {
        v = foldByte(static_cast<std::int32_t>(dec.decodeSymbol(f.models.nir_diff[0])) + (last[3] & 0xFF));
      } else {
        v = last[3] & 0xFFu;
      }
      if (sym & 2u) {
        v |= std::uint32_t{foldByte(static_cast<std::int32_t>(dec.decodeSymbol(f.models.nir_diff[1])) + (last[3] >> 8))}
             << 8;
      } else {
        v |= last[3] & 0xFF00u;
      }
      last[3] = static_cast<std::uint16_t>(v);
    }
    std::memcpy(item, last, 8);
  }
  void check() const override {
    rgb_.check("RGB");
    nir_.check("NIR");
  }

 private:
  LayerIn rgb_, nir_;
  ChannelContexts<RgbNirContext<true>> contexts_;
};

class RgbNir14Encoder final : public LayeredItemEncoder {
 public:
  void init(const std::uint8_t* first, std::uint32_t& context) override {
    rgb_.start();
    nir_.start();
    contexts_.begin(first, context);
  }
  void write(const std::uint8_t* item, std::uint32_t& context) override {
    auto f = contexts_.follow(context);
    std::uint16_t* last = f.last.last;
    std::uint16_t v[4];
    std::memcpy(v, item, 8);
    if (encodeRgb(rgb_.enc, f.models.rgb, last, v)) rgb_.changed = true;
    const std::uint32_t sym = std::uint32_t{(last[3] & 0x00FF) != (v[3] & 0x00FF)} |
                              (std::uint32_t{(last[3] & 0xFF00) != (v[3] & 0xFF00)} << 1);
    nir_.enc.encodeSymbol(f.models.nir_used, sym);
    if (sym & 1u) nir_.enc.encodeSymbol(f.models.nir_diff[0], foldByte((v[3] & 0xFF) - (last[3] & 0xFF)));
    if (sym & 2u) nir_.enc.encodeSymbol(f.models.nir_diff[1], foldByte((v[3] >> 8) - (last[3] >> 8)));
    if (sym != 0) nir_.changed = true;
    std::memcpy(last, v, 8);
  }
  void writeSizes(std::vector<std::uint8_t>& out) override {
    for (LayerOut* l : {&rgb_, &nir_}) {
      if (l->changed) {
        l->enc.done();
      } else {
        l->bytes.clear();
      }
      putU32(out, static_cast<std::uint32_t>(l->bytes.size()));
    }
  }
  void writeLayers(std::vector<std::uint8_t>& out) override {
    out.insert(out.end(), rgb_.bytes.begin(), rgb_.bytes.end());
    out.insert(out.end(), nir_.bytes.begin(), nir_.bytes.end());
  }

 private:
  LayerOut rgb_, nir_;
  ChannelContexts<RgbNirContext<false>> contexts_;
};

class Byte14Decoder final : public LayeredItemDecoder {
 public:
  explicit Byte14Decoder(std::size_t n) : layers_(n), contexts_(n) {}
  void readSizes(LayerTable& table) override {
    for (auto& l : layers_) l.size = table.nextSize();
  }
  void assign(LayerTable& table) override {
    for (auto& l : layers_) table.assign(l);
  }
  void init(const std::uint8_t* first, std::uint32_t& context) override {
    for (auto& l : layers_) l.start();
    contexts_.begin(first, context);
  }
  void read(std::uint8_t* item, std::uint32_t& context) override {
    auto f = contexts_.follow(context);
    std::vector<std::uint8_t>& last = f.last.last;
    for (std::size_t i = 0; i < layers_.size(); ++i) {
      if (layers_[i].present()) {
        last[i] = foldByte(last[i] + static_cast<std::int32_t>(layers_[i].dec.decodeSymbol(f.models.models[i])));
      }
    }
    std::memcpy(item, last.data(), last.size());
  }
  void check() const override {
    for (std::size_t i = 0; i < layers_.size(); ++i) layers_[i].check(("extra byte " + std::to_string(i)).c_str());
  }

 private:
  std::vector<LayerIn> layers_;
  ChannelContexts<BytesContext<true>> contexts_;
};

class Byte14Encoder final : public LayeredItemEncoder {
 public:
  explicit Byte14Encoder(std::size_t n) : layers_(n), contexts_(n) {}
  void init(const std::uint8_t* first, std::uint32_t& context) override {
    for (auto& l : layers_) l.start();
    contexts_.begin(first, context);
  }
  void write(const std::uint8_t* item, std::uint32_t& context) override {
    auto f = contexts_.follow(context);
    std::vector<std::uint8_t>& last = f.last.last;
    for (std::size_t i = 0; i < layers_.size(); ++i) {
      if (item[i] != last[i]) layers_[i].changed = true;
      layers_[i].enc.encodeSymbol(f.models.models[i], foldByte(std::int32_t{item[i]} - std::int32_t{last[i]}));
      last[i] = item[i];
    }
  }
  void writeSizes(std::vector<std::uint8_t>& out) override {
    for (auto& l : layers_) {
      if (l.changed) {
        l.enc.done();
      } else {
        l.bytes.clear();
      }
      putU32(out, static_cast<std::uint32_t>(l.bytes.size()));
    }
  }
  void writeLayers(std::vector<std::uint8_t>& out) override {
    for (auto& l : layers_) out.insert(out.end(), l.bytes.begin(), l.bytes.end());
  }

 private:
  std::vector<LayerOut> layers_;
  ChannelContexts<BytesContext<false>> contexts_;
};

// ---------------------------------------------------------------------------------------------
// Chunks: raw first record, u32 point count, u32 size per layer, the layers.
//
// kContextOnlyAtSwitch: the scanner channel that POINT14 hands to the items after it is the
// new channel at a point where the channel changes and 0 at every other point (the chunk's
// first point hands its own channel). That is how LASzip 3 wrote the format and how every
// decoder reads it, so a chunk with several channels only decodes if the encoder does the
// same.
// ---------------------------------------------------------------------------------------------

class LayeredChunkDecoder final : public ChunkDecoder {
 public:
  explicit LayeredChunkDecoder(const std::vector<Item>& items) {
    record_length_ = makeItemCodecs(items, items_, offsets_, [](const Item& it) -> std::unique_ptr<LayeredItemDecoder> {
      switch (it.type) {
        case kPoint14: return std::make_unique<Point14Decoder>();
        case kRgb14: return std::make_unique<Rgb14Decoder>();
        case kRgbNir14: return std::make_unique<RgbNir14Decoder>();
        case kByte14: return std::make_unique<Byte14Decoder>(it.size);
        default: break;
      }
      throw std::logic_error("layered chunk decoder built for an unvalidated item " + itemName(it.type));
    });
  }

  std::size_t recordLength() const override { return record_length_; }

  void decode(const std::uint8_t* data, std::size_t size, std::size_t points, std::uint8_t* out) override {
    if (points == 0) return;
    if (size < record_length_ + 4) {
      throw CorruptChunk("the chunk has " + std::to_string(size) + " bytes, fewer than its raw first point (" +
                         std::to_string(record_length_) + ") and point count");
    }
    std::memcpy(out, data, record_length_);
    const auto count = load<std::uint32_t>(data + record_length_);
    if (count != points) {
      throw CorruptChunk("the chunk says it holds " + std::to_string(count) + " points, the chunk table " +
                         std::to_string(points));
    }
    LayerTable table(data, size, record_length_ + 4);
    for (auto& it : items_) it->readSizes(table);
    table.startLayers();
    for (auto& it : items_) it->assign(table);
    std::uint32_t context = 0;
    for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->init(out + offsets_[k], context);
    for (std::size_t i = 1; i < points; ++i) {
      std::uint8_t* rec = out + i * record_length_;
      context = 0;  // see kContextOnlyAtSwitch
      for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->read(rec + offsets_[k], context);
    }
    for (auto& it : items_) it->check();
  }

 private:
  std::vector<std::unique_ptr<LayeredItemDecoder>> items_;
  std::vector<std::size_t> offsets_;
  std::size_t record_length_ = 0;
};

class LayeredChunkEncoder final : public ChunkEncoder {
 public:
  explicit LayeredChunkEncoder(const std::vector<Item>& items) {
    record_length_ = makeItemCodecs(items, items_, offsets_, [](const Item& it) -> std::unique_ptr<LayeredItemEncoder> {
      switch (it.type) {
        case kPoint14: return std::make_unique<Point14Encoder>();
        case kRgb14: return std::make_unique<Rgb14Encoder>();
        case kRgbNir14: return std::make_unique<RgbNir14Encoder>();
        case kByte14: return std::make_unique<Byte14Encoder>(it.size);
        default: break;
      }
      throw std::logic_error("no layered encoder for item " + itemName(it.type));
    });
  }

  std::size_t recordLength() const override { return record_length_; }

  void encode(const std::uint8_t* records, std::size_t points, std::vector<std::uint8_t>& out) override {
    if (points == 0) return;
    out.insert(out.end(), records, records + record_length_);
    std::uint32_t context = 0;
    for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->init(records + offsets_[k], context);
    for (std::size_t i = 1; i < points; ++i) {
      const std::uint8_t* rec = records + i * record_length_;
      context = 0;  // see kContextOnlyAtSwitch
      for (std::size_t k = 0; k < items_.size(); ++k) items_[k]->write(rec + offsets_[k], context);
    }
    putU32(out, static_cast<std::uint32_t>(points));
    for (auto& it : items_) it->writeSizes(out);
    for (auto& it : items_) it->writeLayers(out);
  }

 private:
  std::vector<std::unique_ptr<LayeredItemEncoder>> items_;
  std::vector<std::size_t> offsets_;
  std::size_t record_length_ = 0;
};

}  // namespace

std::unique_ptr<ChunkDecoder> makeLayeredDecoder(const std::vector<Item>& items) {
  return std::make_unique<LayeredChunkDecoder>(items);
}
std::unique_ptr<ChunkEncoder> makeLayeredEncoder(const std::vector<Item>& items) {
  return std::make_unique<LayeredChunkEncoder>(items);
}

}  // namespace sylva::io::laz
