#pragma once
// Internal: binds heap.dbc messages and signals to plain doubles once (at construction), so
// the bus loop encodes and decodes without name look-ups or allocation.
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/hardware/dbc.hpp"
#include "sylva/hardware/heap_protocol.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::hardware::detail {

struct SignalBinding {
  const DbcSignal* signal = nullptr;
  double* value = nullptr;
};

struct MessageBinding {
  const DbcMessage* message = nullptr;
  const DbcSignal* counter = nullptr;
  std::size_t checksum_byte = 7;
  std::vector<SignalBinding> signals;
  double cycle_s = 0.01;
  double timeout_s = 0.05;  ///< receive side: older than this = stale (and the counter re-synchronises)
  // receive side
  bool seen = false;
  std::uint8_t last_counter = 0;
  double last_rx_s = 0.0;
  // transmit side
  std::uint8_t tx_counter = 0;
  double next_tx_s = 0.0;
};

inline MessageBinding bindMessage(const DbcDatabase& db, const char* name,
                                  std::initializer_list<std::pair<const char*, double*>> sigs, double default_cycle_s) {
  const DbcMessage* m = db.messageByName(name);
  if (!m) throw InvalidArgument(std::string("HEAP DBC: message '") + name + "' is missing");
  MessageBinding b;
  b.message = m;
  b.counter = m->signal("Counter");
  const DbcSignal* cs = m->signal("Checksum");
  if (!b.counter || !cs)
    throw InvalidArgument(std::string("HEAP DBC: message '") + name + "' needs the signals Counter and Checksum");
  if (cs->length != 8 || cs->start_bit % 8 != 0 || cs->byte_order != ByteOrder::LittleEndian || m->length > 8)
    throw InvalidArgument(std::string("HEAP DBC: ") + name + ".Checksum must be one whole byte (e.g. 56|8@1+) of a classic frame");
  b.checksum_byte = cs->start_bit / 8;
  for (const auto& p : sigs) {
    const DbcSignal* s = m->signal(p.first);
    if (!s) throw InvalidArgument(std::string("HEAP DBC: signal '") + name + "." + p.first + "' is missing");
    b.signals.push_back(SignalBinding{s, p.second});
  }
  b.cycle_s = m->cycle_time_s > 0 ? m->cycle_time_s : default_cycle_s;
  return b;
}

/// Encodes the bound values into a fresh frame, then counter and checksum. Returns false if a
/// value saturated.
inline bool encodeBound(MessageBinding& b, CanFrame& f) noexcept {
  f = CanFrame{};
  f.id = b.message->id;
  f.extended = b.message->extended;
  f.length = b.message->length;
  bool ok = true;
  for (const auto& s : b.signals) ok = s.signal->encode(f, *s.value) && ok;
  b.counter->insertRaw(f.data.data(), f.length, b.tx_counter & 0xFu);
  b.tx_counter = static_cast<std::uint8_t>((b.tx_counter + 1) & 0xFu);
  f.data[b.checksum_byte] = heapChecksum(f, b.checksum_byte);
  return ok;
}

inline void decodeBound(const MessageBinding& b, const CanFrame& f) noexcept {
  for (const auto& s : b.signals) *s.value = s.signal->decode(f);
}

/// Id -> binding index look-up for standard ids (no hashing, no allocation in the loop).
class IdTable {
 public:
  IdTable() { table_.fill(-1); }
  void add(std::uint32_t id, int index) { table_[id & 0x7FFu] = static_cast<std::int16_t>(index); }
  int find(const CanFrame& f) const noexcept {
    if (f.extended || f.error || f.id > 0x7FFu) return -1;
    return table_[f.id];
  }

 private:
  std::array<std::int16_t, 2048> table_{};
};

/// Counter check result for a 4-bit rolling counter.
enum class CounterCheck { Ok, Jump, Stale };
inline CounterCheck checkCounter(const MessageBinding& b, std::uint8_t counter, unsigned& lost, double now_s) noexcept {
  lost = 0;
  // A counter only relates consecutive frames: after a gap longer than the stale timeout
  // (bus-off, controller restart) the first frame re-synchronises it.
  if (!b.seen || now_s - b.last_rx_s > b.timeout_s) return CounterCheck::Ok;
  const unsigned delta = (counter - b.last_counter) & 0xFu;
  if (delta == 1) return CounterCheck::Ok;
  // 0 = repeated frame; 8..15 = an older frame arriving late (out of order).
  if (delta == 0 || delta >= 8) return CounterCheck::Stale;
  lost = delta - 1;
  return CounterCheck::Jump;
}

constexpr const char* kLegSuffix[4] = {"LF", "RF", "LR", "RR"};

}  // namespace sylva::hardware::detail
