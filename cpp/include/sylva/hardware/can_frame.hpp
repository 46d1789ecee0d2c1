#pragma once
// A CAN frame (classic CAN 2.0 and CAN FD) as a fixed-size value: no allocation, so the
// bus loop can copy frames freely. Identifiers and flags follow linux/can.h semantics but
// the struct is independent of it (the virtual bus and the logs work on any platform).
#include <array>
#include <cstdint>

namespace sylva::hardware {

constexpr std::uint32_t kCanStandardIdMask = 0x7FFu;      ///< 11-bit identifier
constexpr std::uint32_t kCanExtendedIdMask = 0x1FFFFFFFu;  ///< 29-bit identifier
constexpr std::uint8_t kCanMaxLength = 8;                 ///< classic CAN payload
constexpr std::uint8_t kCanFdMaxLength = 64;              ///< CAN FD payload

/// A classic CAN or CAN FD frame (data, remote or error frame).
struct CanFrame {
  std::uint32_t id = 0;          ///< 11- or 29-bit identifier (without flags)
  bool extended = false;         ///< 29-bit identifier
  bool fd = false;               ///< CAN FD frame
  bool bitrate_switch = false;   ///< FD: data phase at the higher bit rate (BRS)
  bool error_state = false;      ///< FD: transmitter is error passive (ESI)
  bool remote = false;           ///< remote transmission request (classic only)
  bool error = false;            ///< error frame (SocketCAN CAN_ERR_FLAG); see can_error.hpp
  std::uint8_t length = 0;       ///< payload bytes: 0..8 classic, FD one of 0..8,12,16,20,24,32,48,64
  std::array<std::uint8_t, kCanFdMaxLength> data{};  ///< payload; bytes from `length` on are 0
  double timestamp_s = 0.0;      ///< receive time in the bus's clock (CanBus::now()); 0 if unknown

  /// Whether the id, length and flags are consistent (e.g. an FD length on an FD frame only).
  bool valid() const noexcept;
  /// Equality of id, flags and payload (timestamps are ignored).
  bool sameContent(const CanFrame& other) const noexcept;
};

/// Whether `length` is a legal FD payload length (0..8, 12, 16, 20, 24, 32, 48, 64).
bool isValidFdLength(std::uint8_t length) noexcept;
/// Data length code of a payload length (FD lengths map to DLC 9..15).
std::uint8_t lengthToDlc(std::uint8_t length) noexcept;
/// Payload length of a data length code (DLC > 8 on classic CAN means 8 bytes).
std::uint8_t dlcToLength(std::uint8_t dlc, bool fd) noexcept;

/// Builds a classic data frame from up to 8 bytes (helper for tests and tools).
CanFrame makeCanFrame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes, bool extended = false);

}  // namespace sylva::hardware
