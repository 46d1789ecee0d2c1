#include "sylva/hardware/heap_protocol.hpp"

#include <cstdlib>

namespace sylva::hardware {

namespace {
// Table of the MSB-first CRC-8 with polynomial x^8 + x^4 + x^3 + x^2 + 1 (0x1D).
struct Crc8Table {
  std::uint8_t t[256];
  constexpr Crc8Table() : t() {
    for (int i = 0; i < 256; ++i) {
      std::uint8_t c = static_cast<std::uint8_t>(i);
      for (int k = 0; k < 8; ++k) c = static_cast<std::uint8_t>((c & 0x80) ? ((c << 1) ^ 0x1D) : (c << 1));
      t[i] = c;
    }
  }
};
constexpr Crc8Table kCrc8;

std::size_t checksumByte(const DbcMessage& m, bool& ok) noexcept {
  const DbcSignal* cs = m.signal("Checksum");
  ok = cs && m.signal("Counter") && cs->length == 8 && cs->byte_order == ByteOrder::LittleEndian && cs->start_bit % 8 == 0;
  return ok ? cs->start_bit / 8 : 0;
}
}  // namespace

std::uint8_t crc8SaeJ1850Update(std::uint8_t crc, const std::uint8_t* data, std::size_t length) noexcept {
  for (std::size_t i = 0; i < length; ++i) crc = kCrc8.t[crc ^ data[i]];
  return crc;
}

std::uint8_t crc8SaeJ1850(const std::uint8_t* data, std::size_t length) noexcept {
  return static_cast<std::uint8_t>(crc8SaeJ1850Update(0xFF, data, length) ^ 0xFF);
}

std::uint8_t heapChecksum(const CanFrame& frame, std::size_t checksum_byte) noexcept {
  std::uint8_t id[4] = {static_cast<std::uint8_t>(frame.id & 0xFF), static_cast<std::uint8_t>((frame.id >> 8) & 0xFF),
                        static_cast<std::uint8_t>((frame.id >> 16) & 0xFF), static_cast<std::uint8_t>((frame.id >> 24) & 0xFF)};
  std::uint8_t crc = crc8SaeJ1850Update(0xFF, id, frame.extended ? 4 : 2);
  for (std::size_t i = 0; i < frame.length; ++i)
    if (i != checksum_byte) crc = kCrc8.t[crc ^ frame.data[i]];
  return static_cast<std::uint8_t>(crc ^ 0xFF);
}

bool sealHeapFrame(const DbcMessage& message, CanFrame& frame, std::uint8_t counter) noexcept {
  bool ok = false;
  const std::size_t cb = checksumByte(message, ok);
  if (!ok || cb >= frame.length) return false;
  message.signal("Counter")->insertRaw(frame.data.data(), frame.length, counter & 0xFu);
  frame.data[cb] = heapChecksum(frame, cb);
  return true;
}

bool checkHeapFrame(const DbcMessage& message, const CanFrame& frame) noexcept {
  bool ok = false;
  const std::size_t cb = checksumByte(message, ok);
  return ok && cb < frame.length && frame.data[cb] == heapChecksum(frame, cb);
}

std::string defaultHeapDbcPath() {
  if (const char* env = std::getenv("SYLVA_HEAP_DBC")) return env;
  return SYLVA_HEAP_DBC_PATH;
}

const std::string& heapDbcText() {
  static const std::string text =
#include "heap_dbc_text.inc"
      ;
  return text;
}

DbcDatabase loadHeapDbc() {
  if (const char* env = std::getenv("SYLVA_HEAP_DBC")) return DbcDatabase::load(env);
  return DbcDatabase::parse(heapDbcText(), "heap.dbc (compiled in)");
}

}  // namespace sylva::hardware
