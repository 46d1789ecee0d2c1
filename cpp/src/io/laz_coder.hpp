#pragma once
// The entropy coder of LASzip, written here from the format's public description because
// Debian 12 ships no LASzip library (DESIGN.md). LASzip uses Amir Said's "FastAC" range
// coder: 32-bit interval arithmetic, adaptive bit and multi-symbol models whose statistics
// are refreshed periodically, and an "integer compressor" that codes a corrector (value minus
// prediction) as its bit length k (an adaptive symbol) plus the k low bits. Every constant and
// update rule below is part of the file format: an encoder and a decoder only agree if both
// follow them to the bit, so nothing here is tunable.
//
// Robustness: a decoder reads from a bounded byte range. Reading past its end yields zeros and
// is counted (overrun()), so a corrupt or truncated chunk can never read outside its buffer,
// and the caller turns a non-zero overrun into an IoError. All interval arithmetic is unsigned
// (no signed overflow on hostile input) and every table lookup is bounded by construction.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

namespace sylva::io::laz {

// Interval limits of the coder (FastAC): the length is renormalised (shifted by bytes) when it
// falls below 2^24; bit models keep probabilities in 13 bits, symbol models in 15 bits.
constexpr std::uint32_t kMinLength = 0x01000000u;
constexpr std::uint32_t kMaxLength = 0xFFFFFFFFu;
constexpr std::uint32_t kBitLengthShift = 13;
constexpr std::uint32_t kBitMaxCount = 1u << kBitLengthShift;
constexpr std::uint32_t kSymbolLengthShift = 15;
constexpr std::uint32_t kSymbolMaxCount = 1u << kSymbolLengthShift;

// The coder calls sit in every item's per-point loop; inlining them there is worth ~20 % of
// the decoding time.
#define SYLVA_LAZ_INLINE inline __attribute__((always_inline))

/// Adaptive binary model (probability of a 0, refreshed after a growing number of bits).
struct BitModel {
  std::uint32_t bit_0_count = 1;
  std::uint32_t bit_count = 2;
  std::uint32_t bit_0_prob = 1u << (kBitLengthShift - 1);
  std::uint32_t update_cycle = 4;
  std::uint32_t bits_until_update = 4;

  void reset() { *this = BitModel(); }
  void update() {
    bit_count += update_cycle;
    if (bit_count > kBitMaxCount) {
      bit_count = (bit_count + 1) >> 1;
      bit_0_count = (bit_0_count + 1) >> 1;
      if (bit_0_count == bit_count) ++bit_count;
    }
    const std::uint32_t scale = 0x80000000u / bit_count;
    bit_0_prob = (bit_0_count * scale) >> (31 - kBitLengthShift);
    update_cycle = (5 * update_cycle) >> 2;
    if (update_cycle > 64) update_cycle = 64;
    bits_until_update = update_cycle;
  }
};

/// Adaptive model over `symbols` (2..2048) symbols: cumulative distribution, counts and, for
/// decoders of more than 16 symbols, a lookup table that narrows the symbol search. The three
/// arrays share one allocation (the decoder touches them for every symbol). Movable, not
/// copyable (the pointers point into the model's own storage).
class SymbolModel {
 public:
  SymbolModel() = default;
  SymbolModel(std::uint32_t symbols, bool for_decoder) { create(symbols, for_decoder); }
  SymbolModel(const SymbolModel&) = delete;
  SymbolModel& operator=(const SymbolModel&) = delete;
  SymbolModel(SymbolModel&&) noexcept = default;
  SymbolModel& operator=(SymbolModel&&) noexcept = default;

  void create(std::uint32_t symbols, bool for_decoder) {
    symbols_ = symbols;
    last_symbol_ = symbols - 1;
    if (for_decoder && symbols > 16) {
      // The table only narrows the search for the symbol (the symbol found is the same for any
      // table size), so its size is the decoder's choice: LASzip's has about a quarter as many
      // entries as symbols; one entry per symbol (rounded up to a power of two) leaves fewer
      // search steps and decodes about 9 % faster (point formats 1 and 3, CPU seconds).
      std::uint32_t table_bits = 3;
      while (symbols > (1u << table_bits)) ++table_bits;
      table_size_ = 1u << table_bits;
      table_shift_ = kSymbolLengthShift - table_bits;
    } else {
      table_size_ = 0;
      table_shift_ = 0;
    }
    // Four table entries beyond table_size_: a corrupt stream can put the code value at the
    // very top of the interval, one slot past what valid data reaches.
    storage_.assign(2 * std::size_t{symbols} + (table_size_ ? table_size_ + 4 : 0), 0);
    distribution_ = storage_.data();
    count_ = distribution_ + symbols;
    decoder_table_ = table_size_ ? count_ + symbols : nullptr;
    reset();
  }

  bool created() const { return symbols_ != 0; }
  std::uint32_t symbols() const { return symbols_; }

  /// Back to the uniform distribution (the state at the start of every chunk).
  void reset() {
    total_count_ = 0;
    update_cycle_ = symbols_;
    for (std::uint32_t k = 0; k < symbols_; ++k) count_[k] = 1;
    update();
    update_cycle_ = (symbols_ + 6) >> 1;
    symbols_until_update_ = update_cycle_;
  }

  __attribute__((noinline)) void update() {
    total_count_ += update_cycle_;
    if (total_count_ > kSymbolMaxCount) {
      total_count_ = 0;
      for (std::uint32_t k = 0; k < symbols_; ++k) {
        count_[k] = (count_[k] + 1) >> 1;
        total_count_ += count_[k];
      }
    }
    const std::uint32_t scale = 0x80000000u / total_count_;
    std::uint32_t sum = 0;
    if (table_size_ == 0) {
      for (std::uint32_t k = 0; k < symbols_; ++k) {
        distribution_[k] = (scale * sum) >> (31 - kSymbolLengthShift);
        sum += count_[k];
      }
    } else {
      std::uint32_t s = 0;
      for (std::uint32_t k = 0; k < symbols_; ++k) {
        distribution_[k] = (scale * sum) >> (31 - kSymbolLengthShift);
        sum += count_[k];
        const std::uint32_t w = distribution_[k] >> table_shift_;
        while (s < w) decoder_table_[++s] = k - 1;
      }
      decoder_table_[0] = 0;
      while (s <= table_size_) decoder_table_[++s] = symbols_ - 1;
      decoder_table_[table_size_ + 2] = symbols_ - 1;
      decoder_table_[table_size_ + 3] = symbols_ - 1;
    }
    update_cycle_ = (5 * update_cycle_) >> 2;
    const std::uint32_t max_cycle = (symbols_ + 6) << 3;
    if (update_cycle_ > max_cycle) update_cycle_ = max_cycle;
    symbols_until_update_ = update_cycle_;
  }

  SYLVA_LAZ_INLINE void counted(std::uint32_t sym) {
    ++count_[sym];
    if (__builtin_expect(--symbols_until_update_ == 0, 0)) update();
  }

  std::vector<std::uint32_t> storage_;
  std::uint32_t* distribution_ = nullptr;
  std::uint32_t* count_ = nullptr;
  std::uint32_t* decoder_table_ = nullptr;
  std::uint32_t symbols_ = 0;
  std::uint32_t last_symbol_ = 0;
  std::uint32_t table_size_ = 0;
  std::uint32_t table_shift_ = 0;
  std::uint32_t total_count_ = 0;
  std::uint32_t update_cycle_ = 0;
  std::uint32_t symbols_until_update_ = 0;
};

/// Range decoder over a bounded byte range.
class Decoder {
 public:
  /// Starts decoding at `data` (reads the first 4 bytes). `size` may be 0 (then all zeros).
  void init(const std::uint8_t* data, std::size_t size) {
    p_ = data;
    end_ = data + size;
    overrun_ = 0;
    length_ = kMaxLength;
    value_ = (std::uint32_t{byte()} << 24);
    value_ |= (std::uint32_t{byte()} << 16);
    value_ |= (std::uint32_t{byte()} << 8);
    value_ |= std::uint32_t{byte()};
  }

  /// Bytes consumed from the range (including those the coder read ahead).
  std::size_t consumed(const std::uint8_t* begin) const { return static_cast<std::size_t>(p_ - begin) + overrun_; }
  /// Bytes requested beyond the end of the range (0 for a valid stream).
  std::size_t overrun() const { return overrun_; }

  SYLVA_LAZ_INLINE std::uint32_t decodeBit(BitModel& m) {
    const std::uint32_t x = m.bit_0_prob * (length_ >> kBitLengthShift);
    std::uint32_t sym;
    if (value_ < x) {
      sym = 0;
      length_ = x;
      ++m.bit_0_count;
    } else {
      sym = 1;
      value_ -= x;
      length_ -= x;
    }
    if (length_ < kMinLength) renormalize();
    if (--m.bits_until_update == 0) m.update();
    return sym;
  }

  SYLVA_LAZ_INLINE std::uint32_t decodeSymbol(SymbolModel& m) {
    std::uint32_t sym, x, y = length_;
    if (m.table_size_ != 0) {
      length_ >>= kSymbolLengthShift;
      const std::uint32_t dv = value_ / length_;
      std::uint32_t t = dv >> m.table_shift_;
      if (t > m.table_size_ + 1) t = m.table_size_ + 1;  // only reachable on corrupt input
      sym = m.decoder_table_[t];
      std::uint32_t n = m.decoder_table_[t + 1] + 1;
      while (n > sym + 1) {
        const std::uint32_t k = (sym + n) >> 1;
        if (m.distribution_[k] > dv) {
          n = k;
        } else {
          sym = k;
        }
      }
      x = m.distribution_[sym] * length_;
      if (sym != m.last_symbol_) y = m.distribution_[sym + 1] * length_;
    } else {
      x = sym = 0;
      length_ >>= kSymbolLengthShift;
      std::uint32_t n = m.symbols_;
      std::uint32_t k = n >> 1;
      do {
        const std::uint32_t z = length_ * m.distribution_[k];
        if (z > value_) {
          n = k;
          y = z;
        } else {
          sym = k;
          x = z;
        }
      } while ((k = (sym + n) >> 1) != sym);
    }
    value_ -= x;
    length_ = y - x;
    if (length_ < kMinLength) renormalize();
    m.counted(sym);
    return sym;
  }

  /// `bits` (1..32) raw bits; more than 19 are read as a short and the rest.
  SYLVA_LAZ_INLINE std::uint32_t readBits(std::uint32_t bits) {
    if (bits > 19) {
      const std::uint32_t low = readShort();
      const std::uint32_t high = readFewBits(bits - 16) << 16;
      return high | low;
    }
    return readFewBits(bits);
  }

  /// 1..19 raw bits.
  SYLVA_LAZ_INLINE std::uint32_t readFewBits(std::uint32_t bits) {
    length_ >>= bits;
    const std::uint32_t sym = value_ / length_;
    value_ -= length_ * sym;
    if (length_ < kMinLength) renormalize();
    return sym;
  }

  SYLVA_LAZ_INLINE std::uint32_t readShort() {
    length_ >>= 16;
    const std::uint32_t sym = value_ / length_;
    value_ -= length_ * sym;
    if (length_ < kMinLength) renormalize();
    return sym & 0xFFFFu;  // a corrupt stream can put value at the interval's very top
  }

  std::uint32_t readInt() {
    const std::uint32_t low = readShort();
    const std::uint32_t high = readShort();
    return (high << 16) | low;
  }

  std::uint64_t readInt64() {
    const std::uint64_t low = readInt();
    const std::uint64_t high = readInt();
    return (high << 32) | low;
  }

 private:
  std::uint8_t byte() {
    if (p_ < end_) return *p_++;
    ++overrun_;
    return 0;
  }
  void renormalize() {
    do {
      value_ = (value_ << 8) | byte();
      length_ <<= 8;
    } while (length_ < kMinLength);
  }

  const std::uint8_t* p_ = nullptr;
  const std::uint8_t* end_ = nullptr;
  std::size_t overrun_ = 0;
  std::uint32_t value_ = 0;
  std::uint32_t length_ = kMaxLength;
};

/// Range encoder appending to a byte vector (a whole chunk or layer is kept in memory, so a
/// carry can always propagate back into already produced bytes).
class Encoder {
 public:
  void init(std::vector<std::uint8_t>* out) {
    out_ = out;
    base_ = 0;
    length_ = kMaxLength;
  }

  SYLVA_LAZ_INLINE void encodeBit(BitModel& m, std::uint32_t sym) {
    const std::uint32_t x = m.bit_0_prob * (length_ >> kBitLengthShift);
    if (sym == 0) {
      length_ = x;
      ++m.bit_0_count;
    } else {
      const std::uint32_t init_base = base_;
      base_ += x;
      length_ -= x;
      if (init_base > base_) propagateCarry();
    }
    if (length_ < kMinLength) renormalize();
    if (--m.bits_until_update == 0) m.update();
  }

  SYLVA_LAZ_INLINE void encodeSymbol(SymbolModel& m, std::uint32_t sym) {
    std::uint32_t x;
    const std::uint32_t init_base = base_;
    if (sym == m.last_symbol_) {
      x = m.distribution_[sym] * (length_ >> kSymbolLengthShift);
      base_ += x;
      length_ -= x;
    } else {
      length_ >>= kSymbolLengthShift;
      x = m.distribution_[sym] * length_;
      base_ += x;
      length_ = m.distribution_[sym + 1] * length_ - x;
    }
    if (init_base > base_) propagateCarry();
    if (length_ < kMinLength) renormalize();
    m.counted(sym);
  }

  void writeBits(std::uint32_t bits, std::uint32_t sym) {
    if (bits > 19) {
      writeShort(sym & 0xFFFFu);
      sym >>= 16;
      bits -= 16;
    }
    const std::uint32_t init_base = base_;
    length_ >>= bits;
    base_ += sym * length_;
    if (init_base > base_) propagateCarry();
    if (length_ < kMinLength) renormalize();
  }

  void writeShort(std::uint32_t sym) {
    const std::uint32_t init_base = base_;
    length_ >>= 16;
    base_ += sym * length_;
    if (init_base > base_) propagateCarry();
    if (length_ < kMinLength) renormalize();
  }

  void writeInt(std::uint32_t sym) {
    writeShort(sym & 0xFFFFu);
    writeShort(sym >> 16);
  }

  /// Flushes the interval; the 2 or 3 trailing zero bytes keep the decoder's 4-byte look-ahead
  /// inside the stream, so a decoder consumes exactly the bytes written.
  void done() {
    const std::uint32_t init_base = base_;
    bool another_byte = true;
    if (length_ > 2 * kMinLength) {
      base_ += kMinLength;
      length_ = kMinLength >> 1;
    } else {
      base_ += kMinLength >> 1;
      length_ = kMinLength >> 9;
      another_byte = false;
    }
    if (init_base > base_) propagateCarry();
    renormalize();
    out_->push_back(0);
    out_->push_back(0);
    if (another_byte) out_->push_back(0);
  }

 private:
  void propagateCarry() {
    std::size_t i = out_->size();
    while (i > 0) {
      --i;
      if ((*out_)[i] == 0xFF) {
        (*out_)[i] = 0;
      } else {
        ++(*out_)[i];
        return;
      }
    }
  }
  void renormalize() {
    do {
      out_->push_back(static_cast<std::uint8_t>(base_ >> 24));
      base_ <<= 8;
      length_ <<= 8;
    } while (length_ < kMinLength);
  }

  std::vector<std::uint8_t>* out_ = nullptr;
  std::uint32_t base_ = 0;
  std::uint32_t length_ = kMaxLength;
};

/// Shape of an integer compressor: `bits` of the values (32 = full range), `contexts` symbol
/// models for k, corrector models coded in one step up to `bits_high` bits.
class IntegerCodecShape {
 public:
  IntegerCodecShape(std::uint32_t bits, std::uint32_t contexts, std::uint32_t bits_high = 8, std::uint32_t range = 0)
      : contexts_(contexts), bits_high_(bits_high) {
    if (range != 0) {
      corr_bits_ = 0;
      corr_range_ = range;
      while (range != 0) {
        range >>= 1;
        ++corr_bits_;
      }
      if (corr_range_ == (1u << (corr_bits_ - 1))) --corr_bits_;
      corr_min_ = -static_cast<std::int32_t>(corr_range_ / 2);
    } else if (bits != 0 && bits < 32) {
      corr_bits_ = bits;
      corr_range_ = 1u << bits;
      corr_min_ = -static_cast<std::int32_t>(corr_range_ / 2);
    } else {
      corr_bits_ = 32;
      corr_range_ = 0;
      corr_min_ = INT32_MIN;
    }
    corr_max_ = static_cast<std::int32_t>(static_cast<std::uint32_t>(corr_min_) + corr_range_ - 1u);
  }

 protected:
  void createModels(bool for_decoder) {
    k_models_.resize(contexts_);
    for (auto& m : k_models_) m.create(corr_bits_ + 1, for_decoder);
    corrector_models_.resize(corr_bits_ + 1);
    for (std::uint32_t i = 1; i <= corr_bits_; ++i) {
      corrector_models_[i].create(i <= bits_high_ ? (1u << i) : (1u << bits_high_), for_decoder);
    }
    corrector_bit_.reset();
  }

 public:
  /// Models back to their initial state (start of a chunk).
  void reset() {
    for (auto& m : k_models_) m.reset();
    for (std::uint32_t i = 1; i <= corr_bits_; ++i) corrector_models_[i].reset();
    corrector_bit_.reset();
    k_ = 0;
  }
  /// Bit length of the last corrector, used by the item codecs as a context.
  std::uint32_t k() const { return k_; }

 protected:
  std::uint32_t contexts_;
  std::uint32_t bits_high_;
  std::uint32_t corr_bits_ = 32;
  std::uint32_t corr_range_ = 0;
  std::int32_t corr_min_ = INT32_MIN;
  std::int32_t corr_max_ = INT32_MAX;
  std::uint32_t k_ = 0;
  std::vector<SymbolModel> k_models_;
  std::vector<SymbolModel> corrector_models_;
  BitModel corrector_bit_;
};

class IntegerDecoder : public IntegerCodecShape {
 public:
  IntegerDecoder(std::uint32_t bits, std::uint32_t contexts = 1, std::uint32_t bits_high = 8, std::uint32_t range = 0)
      : IntegerCodecShape(bits, contexts, bits_high, range) {
    createModels(true);
  }

  /// pred + corrector, wrapped into the value range (mod 2^32 for 32 bits).
  SYLVA_LAZ_INLINE std::int32_t decode(Decoder& dec, std::int32_t pred, std::uint32_t context = 0) {
    std::uint32_t real = static_cast<std::uint32_t>(pred) + static_cast<std::uint32_t>(readCorrector(dec, context));
    if (corr_range_ != 0) {
      if (static_cast<std::int32_t>(real) < 0) {
        real += corr_range_;
      } else if (real >= corr_range_) {
        real -= corr_range_;
      }
    }
    return static_cast<std::int32_t>(real);
  }

 private:
  SYLVA_LAZ_INLINE std::int32_t readCorrector(Decoder& dec, std::uint32_t context) {
    k_ = dec.decodeSymbol(k_models_[context]);
    if (k_ == 0) return static_cast<std::int32_t>(dec.decodeBit(corrector_bit_));
    if (k_ >= 32) return corr_min_;
    std::uint32_t c;
    if (k_ <= bits_high_) {
      c = dec.decodeSymbol(corrector_models_[k_]);
    } else {
      const std::uint32_t k1 = k_ - bits_high_;
      c = dec.decodeSymbol(corrector_models_[k_]);
      const std::uint32_t c1 = dec.readBits(k1);
      c = (c << k1) | c1;
    }
    // c in [0, 2^k): the upper half are the positive correctors 2^(k-1)+1 .. 2^k, the lower
    // half the negative ones -(2^k-1) .. -2^(k-1).
    if (c >= (1u << (k_ - 1))) return static_cast<std::int32_t>(c + 1u);
    return static_cast<std::int32_t>(c - ((1u << k_) - 1u));
  }
};

class IntegerEncoder : public IntegerCodecShape {
 public:
  IntegerEncoder(std::uint32_t bits, std::uint32_t contexts = 1, std::uint32_t bits_high = 8, std::uint32_t range = 0)
      : IntegerCodecShape(bits, contexts, bits_high, range) {
    createModels(false);
  }

  void encode(Encoder& enc, std::int32_t pred, std::int32_t real, std::uint32_t context = 0) {
    std::int32_t corr = static_cast<std::int32_t>(static_cast<std::uint32_t>(real) - static_cast<std::uint32_t>(pred));
    if (corr < corr_min_) {
      corr = static_cast<std::int32_t>(static_cast<std::uint32_t>(corr) + corr_range_);
    } else if (corr > corr_max_) {
      corr = static_cast<std::int32_t>(static_cast<std::uint32_t>(corr) - corr_range_);
    }
    writeCorrector(enc, corr, context);
  }

 private:
  void writeCorrector(Encoder& enc, std::int32_t c, std::uint32_t context) {
    // k: the smallest interval [-(2^k-1), 2^k] holding c.
    std::uint32_t c1 = c <= 0 ? 0u - static_cast<std::uint32_t>(c) : static_cast<std::uint32_t>(c) - 1u;
    k_ = 0;
    while (c1 != 0) {
      c1 >>= 1;
      ++k_;
    }
    enc.encodeSymbol(k_models_[context], k_);
    if (k_ == 0) {
      enc.encodeBit(corrector_bit_, static_cast<std::uint32_t>(c));
      return;
    }
    if (k_ >= 32) return;
    std::uint32_t u = c < 0 ? static_cast<std::uint32_t>(c) + ((1u << k_) - 1u) : static_cast<std::uint32_t>(c) - 1u;
    if (k_ <= bits_high_) {
      enc.encodeSymbol(corrector_models_[k_], u);
    } else {
      const std::uint32_t k1 = k_ - bits_high_;
      const std::uint32_t low = u & ((1u << k1) - 1u);
      u >>= k1;
      enc.encodeSymbol(corrector_models_[k_], u);
      enc.writeBits(k1, low);
    }
  }
};

/// Running median of the last five values, updated in O(1) ("streaming median" of LASzip):
/// the prediction of the next x/y difference.
struct StreamingMedian5 {
  std::int32_t v[5] = {0, 0, 0, 0, 0};
  bool high = true;

  void reset() { *this = StreamingMedian5(); }
  std::int32_t get() const { return v[2]; }
  void add(std::int32_t x) {
    if (high) {
      if (x < v[2]) {
        v[4] = v[3];
        v[3] = v[2];
        if (x < v[0]) {
          v[2] = v[1];
          v[1] = v[0];
          v[0] = x;
        } else if (x < v[1]) {
          v[2] = v[1];
          v[1] = x;
        } else {
          v[2] = x;
        }
      } else {
        if (x < v[3]) {
          v[4] = v[3];
          v[3] = x;
        } else {
          v[4] = x;
        }
        high = false;
      }
    } else {
      if (v[2] < x) {
        v[0] = v[1];
        v[1] = v[2];
        if (v[4] < x) {
          v[2] = v[3];
          v[3] = v[4];
          v[4] = x;
        } else if (v[3] < x) {
          v[2] = v[3];
          v[3] = x;
        } else {
          v[2] = x;
        }
      } else {
        if (v[1] < x) {
          v[0] = v[1];
          v[1] = x;
        } else {
          v[0] = x;
        }
        high = true;
      }
    }
  }
};

/// Byte helpers with LASzip's wrap-around ("fold") and saturation rules.
inline std::uint8_t foldByte(std::int32_t n) { return static_cast<std::uint8_t>(n & 0xFF); }
inline std::int32_t clampByte(std::int32_t n) { return n <= 0 ? 0 : (n >= 255 ? 255 : n); }

template <class T>
inline T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <class T>
inline void store(std::uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

}  // namespace sylva::io::laz
