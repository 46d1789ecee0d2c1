#pragma once
// CanBus on a Linux SocketCAN interface (can0, vcan0, ...) through a raw CAN socket
// (linux/can.h, linux/can/raw.h): classic and FD frames, kernel receive filters, error
// frames (linux/can/error.h) that drive the bus state (error-warning, error-passive,
// bus-off and restart), kernel receive time stamps (SO_TIMESTAMPNS, wall clock) and
// non-blocking I/O with timeouts (ppoll). send()/receive() do not allocate or throw.
//
// Linux only. On other systems, or a kernel without AF_CAN, the constructor throws IoError.
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/hardware/can_bus.hpp"

namespace sylva::hardware {

/// How to open a SocketCAN interface.
struct SocketCanBusConfig {
  std::string interface = "can0";     ///< network interface name ("can0", "vcan0")
  bool fd_frames = true;              ///< accept and send CAN FD frames (needs an FD-capable interface, MTU 72)
  bool receive_own_messages = false;  ///< also receive the frames this socket sends
  bool loopback = true;               ///< other sockets on this host see our frames (needed by candump)
  double send_timeout_s = 0.002;      ///< wait this long for room in a full transmit queue
  int receive_buffer_bytes = 0;       ///< SO_RCVBUF (0 = kernel default)

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// CanBus over a Linux SocketCAN raw socket (classic and FD frames, error frames, kernel
/// filters); receive time stamps from the kernel.
class SocketCanBus final : public CanBus {
 public:
  /// Opens and binds the socket; IoError naming the interface if that fails.
  explicit SocketCanBus(const SocketCanBusConfig& config);
  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  CanIoStatus send(const CanFrame& frame) noexcept override;
  CanIoStatus receive(CanFrame& frame, double timeout_s) noexcept override;
  /// Installs kernel filters (CAN_RAW_FILTER); IoError if the kernel refuses them.
  void setFilters(const std::vector<CanFilter>& filters) override;
  void receiveErrorFrames(bool enabled) override;
  CanBusState busState() const noexcept override { return state_.load(); }
  /// Asks the driver to restart the controller (rtnetlink IFLA_CAN_RESTART; needs
  /// CAP_NET_ADMIN and a real CAN device). Also true if the bus is not bus-off.
  bool recover() noexcept override;
  CanBusStatistics statistics() const noexcept override;
  double now() const noexcept override;
  const std::string& name() const noexcept override { return config_.interface; }

  /// errno of the last failed system call (0 if none).
  int lastErrorNumber() const noexcept { return last_errno_.load(); }
  /// Whether this kernel has SocketCAN (a raw CAN socket can be created).
  static bool available() noexcept;

 private:
  SocketCanBusConfig config_;
  int fd_ = -1;
  int ifindex_ = 0;
  std::atomic<CanBusState> state_{CanBusState::ErrorActive};
  std::atomic<bool> return_errors_{false};
  std::atomic<int> last_errno_{0};
  std::atomic<std::uint64_t> sent_{0}, received_{0}, error_frames_{0}, dropped_{0};
  std::atomic<std::uint8_t> tx_errors_{0}, rx_errors_{0};
};

}  // namespace sylva::hardware
