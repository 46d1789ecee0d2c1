#pragma once
// Decoding of SocketCAN error frames (linux/can/error.h). The layout is reproduced here as
// constants so the decoder is testable everywhere and the virtual bus can produce them.
#include <cstdint>
#include <string>

#include "sylva/hardware/can_bus.hpp"

namespace sylva::hardware {

/// Error classes in the identifier of an error frame (CAN_ERR_* of linux/can/error.h).
enum CanErrorClass : std::uint32_t {
  kCanErrTxTimeout = 0x001u,
  kCanErrLostArbitration = 0x002u,
  kCanErrController = 0x004u,
  kCanErrProtocol = 0x008u,
  kCanErrTransceiver = 0x010u,
  kCanErrNoAck = 0x020u,
  kCanErrBusOff = 0x040u,
  kCanErrBusError = 0x080u,
  kCanErrRestarted = 0x100u,
  kCanErrCounters = 0x200u,  ///< data[6], data[7] hold TX / RX error counters (Linux >= 5.16)
};
/// Controller status bits in data[1] of an error frame (CAN_ERR_CRTL_* of linux/can/error.h).
enum CanErrorControllerBits : std::uint8_t {
  kCanErrCtrlRxOverflow = 0x01u,
  kCanErrCtrlTxOverflow = 0x02u,
  kCanErrCtrlRxWarning = 0x04u,
  kCanErrCtrlTxWarning = 0x08u,
  kCanErrCtrlRxPassive = 0x10u,
  kCanErrCtrlTxPassive = 0x20u,
  kCanErrCtrlActive = 0x40u,
};

/// The content of a SocketCAN error frame.
struct CanErrorInfo {
  std::uint32_t classes = 0;        ///< CanErrorClass bits
  std::uint8_t controller = 0;      ///< CanErrorControllerBits (valid if kCanErrController)
  std::uint8_t protocol_type = 0;   ///< data[2]
  std::uint8_t protocol_location = 0;  ///< data[3]
  std::uint8_t transceiver = 0;     ///< data[4]
  bool has_counters = false;        ///< kCanErrCounters: the counters below are valid
  std::uint8_t tx_error_counter = 0;  ///< transmit error counter, data[6]
  std::uint8_t rx_error_counter = 0;  ///< receive error counter, data[7]
  /// The controller state this error frame implies, or `previous` if it implies none.
  CanBusState impliedState(CanBusState previous) const noexcept;
  /// Human-readable summary ("bus-off", "controller: rx-passive", ...). Allocates.
  std::string describe() const;
};

/// Decodes an error frame; false if `frame` is not an error frame.
bool decodeCanError(const CanFrame& frame, CanErrorInfo& info) noexcept;
/// Builds an error frame (for tests and for fault injection on the virtual bus).
CanFrame makeCanErrorFrame(std::uint32_t classes, std::uint8_t controller = 0, std::uint8_t tx_errors = 0,
                           std::uint8_t rx_errors = 0) noexcept;

}  // namespace sylva::hardware
