#pragma once
// The CAN bus interface. Implementations: SocketCanBus (Linux raw CAN sockets) and the
// nodes of a VirtualCanBus (in process, for tests and the simulator bridge). send() and
// receive() never throw and never allocate: they are called from the control loop.
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/hardware/can_frame.hpp"

namespace sylva::hardware {

/// A receive filter with SocketCAN semantics: a frame passes when
/// (frame_id & mask) == (id & mask) and, if `extended_only`/`standard_only` is set, its
/// identifier kind matches. `invert` passes the frames that do not match.
struct CanFilter {
  std::uint32_t id = 0;        ///< identifier bits to compare
  std::uint32_t mask = 0;      ///< which identifier bits count (0 = every frame passes)
  bool match_id_kind = false;  ///< also require frame.extended == extended
  bool extended = false;       ///< the identifier kind required when match_id_kind is set
  bool invert = false;         ///< pass the frames that do not match instead

  /// Whether `frame` passes this filter.
  bool matches(const CanFrame& frame) const noexcept;
  /// The filter that passes exactly identifier `id` of the given kind.
  static CanFilter exact(std::uint32_t id, bool extended = false) noexcept {
    return CanFilter{id, extended ? kCanExtendedIdMask : kCanStandardIdMask, true, extended, false};
  }
};

/// Fault confinement state of the CAN controller (ISO 11898-1).
enum class CanBusState : std::uint8_t {
  ErrorActive = 0,   ///< normal operation
  ErrorWarning = 1,  ///< an error counter reached 96
  ErrorPassive = 2,  ///< an error counter reached 128: the node sends passive error flags
  BusOff = 3,        ///< the transmit error counter passed 255: the node is off the bus
};
/// The state as a lower-case name ("error-active", "bus-off", ...).
const char* toString(CanBusState state) noexcept;

/// Result of a send/receive call.
enum class CanIoStatus : std::uint8_t {
  Ok = 0,          ///< sent / received
  Timeout = 1,     ///< nothing received within the timeout / transmit queue full
  BusOff = 2,      ///< controller is bus-off: nothing is sent
  Closed = 3,      ///< the bus or node was closed
  InvalidFrame = 4,  ///< the frame's id, length or flags are inconsistent (CanFrame::valid)
  Error = 5,       ///< an OS error (errno in the log)
};
/// The status as a lower-case name ("ok", "timeout", "bus-off", ...).
const char* toString(CanIoStatus status) noexcept;

/// Counters of a bus or node since it was opened.
struct CanBusStatistics {
  std::uint64_t frames_sent = 0;        ///< data frames sent
  std::uint64_t frames_received = 0;    ///< data frames received (after the filters)
  std::uint64_t error_frames = 0;       ///< error frames received (SocketCAN) / injected
  std::uint64_t frames_dropped = 0;     ///< receive queue overflow or injected loss
  std::uint8_t tx_error_counter = 0;    ///< from the last error frame carrying counters
  std::uint8_t rx_error_counter = 0;    ///< from the last error frame carrying counters
};

/// A CAN interface: SocketCanBus (Linux SocketCAN) or a node of a VirtualCanBus. The bus
/// loop's calls (send, receive, busState, statistics, now) never throw.
class CanBus {
 public:
  virtual ~CanBus() = default;
  /// Queues one frame for transmission. Frames with an invalid id/length are refused.
  virtual CanIoStatus send(const CanFrame& frame) noexcept = 0;
  /// Waits up to `timeout_s` (0 = poll, < 0 = forever) for a data frame that passes the
  /// filters. Error frames update busState() and are returned only if
  /// receiveErrorFrames(true) was set.
  virtual CanIoStatus receive(CanFrame& frame, double timeout_s) noexcept = 0;
  /// Replaces the receive filters (empty = receive everything). Not for the bus loop.
  virtual void setFilters(const std::vector<CanFilter>& filters) = 0;
  /// Also return error frames from receive() (their content: can_error.hpp).
  virtual void receiveErrorFrames(bool enabled) = 0;
  /// The controller's fault confinement state (from the error frames seen).
  virtual CanBusState busState() const noexcept = 0;
  /// Tries to leave bus-off (controller restart). True if the bus is usable afterwards.
  virtual bool recover() noexcept = 0;
  /// Counters since the bus was opened.
  virtual CanBusStatistics statistics() const noexcept = 0;
  /// The clock of the receive timestamps (seconds; the wall clock for SocketCAN).
  virtual double now() const noexcept = 0;
  /// Interface name used in logs ("vcan0", "virtual0", ...).
  virtual const std::string& name() const noexcept = 0;
};

}  // namespace sylva::hardware
