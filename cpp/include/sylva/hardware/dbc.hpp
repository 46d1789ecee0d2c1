#pragma once
// A reader and codec for DBC files (the de-facto CAN database format; no DBC library is
// packaged in Debian 12). Supported: VERSION, NS_, BS_, BU_, BO_, SG_ (Intel @1 and
// Motorola @0 byte order, signed/unsigned, scale/offset, min/max, unit, receivers, simple
// multiplexing "M" / "m<k>"), VAL_, VAL_TABLE_, CM_, BA_DEF_, BA_DEF_DEF_, BA_ (GenMsgCycleTime
// and GenSigStartValue are interpreted), BO_TX_BU_, SIG_GROUP_, EV_ (skipped). Unknown keywords,
// float signals (SIG_VALTYPE_) and extended multiplexing (SG_MUL_VAL_) are errors naming the line.
//
// Bit numbering (the part every DBC tool gets wrong once): bits are numbered byte*8 + k with
// k = 0 the least significant bit of the byte. Intel (@1) signals give their least
// significant bit as start bit and grow to higher bit numbers across bytes. Motorola (@0)
// signals give their MOST significant bit as start bit and grow toward the next byte's
// bit 7 after bit 0 of a byte ("sawtooth"), so 16-bit Motorola signal with start bit 7
// occupies byte 0 (high byte) and byte 1 (low byte).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "sylva/hardware/can_frame.hpp"

namespace sylva::hardware {

/// Byte order of a signal, as DBC writes it (@1 Intel, @0 Motorola).
enum class ByteOrder : std::uint8_t {
  LittleEndian = 1,  ///< Intel (@1)
  BigEndian = 0,     ///< Motorola (@0)
};
/// A signal's part in multiplexing.
enum class MuxRole : std::uint8_t {
  None = 0,         ///< always present
  Multiplexor = 1,  ///< selects which multiplexed signals a frame carries (M)
  Multiplexed = 2,  ///< present when the multiplexor has mux_value (m<value>)
};

/// One signal of a DBC message (SG_ line and its attributes, comments and value table).
struct DbcSignal {
  std::string name;             ///< signal name
  std::uint32_t start_bit = 0;  ///< as written in the DBC (see the bit numbering above)
  std::uint32_t length = 1;     ///< bits, 1..64
  ByteOrder byte_order = ByteOrder::LittleEndian;  ///< @1 / @0
  bool is_signed = false;       ///< two's complement raw value (-) or unsigned (+)
  double factor = 1.0;          ///< physical = raw * factor + offset
  double offset = 0.0;          ///< physical = raw * factor + offset
  double minimum = 0.0;  ///< physical range from the DBC ([0|0] = not given)
  double maximum = 0.0;  ///< see minimum
  std::string unit;             ///< physical unit as written ("m/s", "rad")
  std::vector<std::string> receivers;  ///< receiving nodes
  MuxRole mux = MuxRole::None;  ///< part in multiplexing
  std::int64_t mux_value = -1;  ///< for Multiplexed signals: the multiplexor value selecting it
  std::map<std::int64_t, std::string> values;  ///< VAL_ table: raw value -> label
  std::string comment;          ///< CM_ SG_ text
  double start_value = 0.0;  ///< GenSigStartValue (raw) if given

  // The codec. No allocation, no exceptions: used in the bus loop.
  /// Raw bits of the signal from a payload of `length` bytes (0 if it does not fit).
  std::uint64_t extractRaw(const std::uint8_t* data, std::size_t length) const noexcept;
  /// Writes the raw bits (other bits unchanged).
  void insertRaw(std::uint8_t* data, std::size_t length, std::uint64_t raw) const noexcept;
  /// Raw integer value with the sign applied.
  std::int64_t rawValue(const std::uint8_t* data, std::size_t length) const noexcept;
  /// Physical value = raw * factor + offset.
  double decode(const std::uint8_t* data, std::size_t length) const noexcept;
  /// decode() of a frame's payload.
  double decode(const CanFrame& frame) const noexcept { return decode(frame.data.data(), frame.length); }
  /// Encodes a physical value (rounded to the nearest raw step). Returns false if the value
  /// was outside the raw range and saturated, or is NaN (then raw 0 / offset is written).
  bool encode(std::uint8_t* data, std::size_t length, double physical) const noexcept;
  /// encode() into a frame's payload.
  bool encode(CanFrame& frame, double physical) const noexcept { return encode(frame.data.data(), frame.length, physical); }
  /// Smallest physical value the raw field can carry.
  double rawMinimumPhysical() const noexcept;
  /// Largest physical value the raw field can carry.
  double rawMaximumPhysical() const noexcept;
  /// Whether all bits lie inside a payload of `length_bytes`.
  bool fits(std::size_t length_bytes) const noexcept;
};

/// One message of a DBC database (BO_ line, its signals, comment and attributes).
struct DbcMessage {
  std::uint32_t id = 0;  ///< without the extended flag
  bool extended = false;  ///< 29-bit identifier
  std::string name;       ///< message name
  std::uint8_t length = 8;  ///< payload bytes
  std::string transmitter;  ///< sending node
  std::vector<DbcSignal> signals;  ///< in DBC order
  std::string comment;    ///< CM_ BO_ text
  double cycle_time_s = 0.0;  ///< GenMsgCycleTime (ms in the file); 0 = not periodic / not given
  std::map<std::string, std::string> attributes;  ///< all BA_ values of this message, as text

  /// The signal called `name`, or nullptr.
  const DbcSignal* signal(const std::string& name) const noexcept;
  /// The multiplexor signal, or nullptr if the message is not multiplexed.
  const DbcSignal* multiplexor() const noexcept;
};

/// One decoded signal value.
struct DecodedSignal {
  std::string name;     ///< signal name
  double value = 0.0;   ///< physical value (in `unit`)
  std::int64_t raw = 0; ///< raw value, sign applied
  std::string unit;     ///< physical unit
  std::string label;  ///< VAL_ label of the raw value, if any
};

/// A frame decoded with its DBC message.
struct DecodedMessage {
  const DbcMessage* message = nullptr;  ///< the message definition (owned by the database)
  std::vector<DecodedSignal> signals;  ///< in DBC order; multiplexed ones only if selected
  /// The decoded signal called `name`, or nullptr.
  const DecodedSignal* find(const std::string& name) const noexcept;
};

/// A DBC file: messages, signals, value tables, comments and attributes. Immutable after
/// loading; its message and signal lookups do not allocate.
class DbcDatabase {
 public:
  /// Reads a DBC file; IoError naming the file, byte offset and line of a problem.
  static DbcDatabase load(const std::string& path);
  /// Parses DBC text; InvalidArgument "source:line: what" on a problem.
  static DbcDatabase parse(const std::string& text, const std::string& source = "<dbc>");

  /// Every message, in file order.
  const std::vector<DbcMessage>& messages() const noexcept { return messages_; }
  /// The nodes of the BU_ line.
  const std::vector<std::string>& nodes() const noexcept { return nodes_; }
  /// The VERSION string.
  const std::string& version() const noexcept { return version_; }
  /// The message with identifier `id` of the given kind, or nullptr.
  const DbcMessage* message(std::uint32_t id, bool extended = false) const noexcept;
  /// The message called `name`, or nullptr.
  const DbcMessage* messageByName(const std::string& name) const noexcept;
  /// The message by name; InvalidArgument if there is none.
  const DbcMessage& requireMessage(const std::string& name) const;

  /// Decodes a frame; InvalidArgument if the id is unknown or the frame is shorter than the message.
  DecodedMessage decode(const CanFrame& frame) const;
  /// Builds a frame from physical values; signals not given take their start value.
  /// InvalidArgument for unknown message/signal names, or a multiplexed signal that the
  /// given multiplexor value does not select.
  CanFrame encode(const std::string& message_name, const std::map<std::string, double>& values) const;

 private:
  std::vector<DbcMessage> messages_;
  std::vector<std::string> nodes_;
  std::string version_;
};

}  // namespace sylva::hardware
