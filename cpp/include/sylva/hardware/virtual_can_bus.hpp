#pragma once
// An in-process CAN bus with any number of nodes, for tests, benchmarks and the simulator
// bridge. Every frame a node sends is delivered to every other node (and to the sender if
// its config asks for it) after an optional latency, with optional seeded loss and bit
// corruption, like a real bus seen through faulty wiring. Receive queues are fixed-size
// rings allocated when the node is created: send() and receive() do not allocate.
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/hardware/can_bus.hpp"

namespace sylva::hardware {

/// Timing and fault injection of the in-process virtual bus.
struct VirtualCanBusConfig {
  double latency_s = 0.0;               ///< delay from send to delivery (a 500 kbit/s frame takes ~0.25 ms)
  double latency_jitter_s = 0.0;        ///< extra uniform random delay in [0, jitter]
  double loss_probability = 0.0;        ///< per delivered frame, seeded
  double corruption_probability = 0.0;  ///< per delivered frame: one payload bit flipped
  std::int64_t seed = 1;                ///< seed of the loss/corruption/jitter generator
  std::size_t queue_capacity = 4096;    ///< frames per node receive queue (a full queue drops)
  bool manual_clock = false;            ///< time only advances with setTime() (deterministic tests)

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

class VirtualCanBus;

/// One node's view of the virtual bus; implements CanBus.
class VirtualCanNode final : public CanBus {
 public:
  ~VirtualCanNode() override;
  CanIoStatus send(const CanFrame& frame) noexcept override;
  CanIoStatus receive(CanFrame& frame, double timeout_s) noexcept override;
  void setFilters(const std::vector<CanFilter>& filters) override;
  void receiveErrorFrames(bool enabled) override;
  CanBusState busState() const noexcept override;
  bool recover() noexcept override;
  CanBusStatistics statistics() const noexcept override;
  double now() const noexcept override;
  const std::string& name() const noexcept override { return name_; }

  /// Fault injection: puts this node's controller into `state` and delivers the matching
  /// error frame to it (BusOff: sending fails until recover()).
  void injectBusState(CanBusState state) noexcept;
  /// Whether recover() may succeed (a permanently broken wire never recovers).
  void setRecoverable(bool recoverable) noexcept;
  /// Frames waiting in the receive queue (including not yet delivered ones).
  std::size_t pending() const noexcept;
  /// Detaches from the bus; receive() then returns Closed.
  void close() noexcept;

 private:
  friend class VirtualCanBus;
  VirtualCanNode(std::shared_ptr<VirtualCanBus> bus, std::string name, bool receive_own);
  struct Slot {
    CanFrame frame;
    double deliver_at_s = 0.0;
  };
  bool enqueue(const CanFrame& frame, double deliver_at_s) noexcept;  // bus lock held by caller

  std::shared_ptr<VirtualCanBus> bus_;
  std::string name_;
  bool receive_own_ = false;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Slot> ring_;
  std::size_t head_ = 0, count_ = 0;
  std::vector<CanFilter> filters_;
  bool error_frames_ = false;
  bool closed_ = false;
  bool recoverable_ = true;
  CanBusState state_ = CanBusState::ErrorActive;
  CanBusStatistics stats_;
};

/// The medium. Create with VirtualCanBus::create(config), then add nodes.
class VirtualCanBus : public std::enable_shared_from_this<VirtualCanBus> {
 public:
  /// A new bus; InvalidArgument for a bad config.
  static std::shared_ptr<VirtualCanBus> create(const VirtualCanBusConfig& config = {});
  /// A new node named `name` (used as the interface name in logs).
  std::shared_ptr<VirtualCanNode> createNode(const std::string& name, bool receive_own = false);
  /// Current bus time: the wall clock, or the manual clock.
  double now() const noexcept;
  /// Sets the manual clock (manual_clock mode only) and wakes waiting receivers.
  void setTime(double time_s) noexcept;
  /// setTime(now() + dt_s), `dt_s` in seconds.
  void advanceTime(double dt_s) noexcept { setTime(now() + dt_s); }
  /// Changes the fault injection at run time (not from inside the bus loop).
  void setFaults(double latency_s, double loss_probability, double corruption_probability) noexcept;
  /// The parameters.
  const VirtualCanBusConfig& config() const noexcept { return config_; }
  /// Frames sent on the bus so far (by any node).
  std::uint64_t framesOnBus() const noexcept;

  /// Use create() (the nodes hold the bus by shared pointer).
  explicit VirtualCanBus(const VirtualCanBusConfig& config);

 private:
  friend class VirtualCanNode;
  void deliver(const VirtualCanNode* sender, const CanFrame& frame) noexcept;
  void detach(const VirtualCanNode* node) noexcept;
  double uniform() noexcept;

  VirtualCanBusConfig config_;
  mutable std::mutex mutex_;  // guards nodes_, rng_, manual time, fault settings
  std::vector<VirtualCanNode*> nodes_;
  std::mt19937_64 rng_;
  double manual_time_s_ = 0.0;
  std::uint64_t frames_on_bus_ = 0;
};

}  // namespace sylva::hardware
