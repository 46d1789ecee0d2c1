#include "sylva/hardware/virtual_can_bus.hpp"

#include <chrono>

#include "sylva/core/error.hpp"
#include "sylva/hardware/can_error.hpp"

namespace sylva::hardware {

namespace {
double wallClockS() noexcept {
  using namespace std::chrono;
  return static_cast<double>(duration_cast<nanoseconds>(system_clock::now().time_since_epoch()).count()) * 1e-9;
}
}  // namespace

void VirtualCanBusConfig::visitFields(FieldVisitor& v) {
  v.field("latency_s", latency_s);
  v.field("latency_jitter_s", latency_jitter_s);
  v.field("loss_probability", loss_probability);
  v.field("corruption_probability", corruption_probability);
  v.field("seed", seed);
  v.field("queue_capacity", queue_capacity);
  v.field("manual_clock", manual_clock);
}

void VirtualCanBusConfig::validate() const {
  require(latency_s >= 0.0, "VirtualCanBusConfig.latency_s must be >= 0");
  require(latency_jitter_s >= 0.0, "VirtualCanBusConfig.latency_jitter_s must be >= 0");
  require(loss_probability >= 0.0 && loss_probability <= 1.0, "VirtualCanBusConfig.loss_probability must be in [0, 1]");
  require(corruption_probability >= 0.0 && corruption_probability <= 1.0,
          "VirtualCanBusConfig.corruption_probability must be in [0, 1]");
  require(queue_capacity >= 1 && queue_capacity <= (1u << 20), "VirtualCanBusConfig.queue_capacity must be in [1, 2^20]");
}

// ---------------------------------------------------------------- bus

VirtualCanBus::VirtualCanBus(const VirtualCanBusConfig& config)
    : config_(config), rng_(static_cast<std::uint64_t>(config.seed)) {
  config_.validate();
}

std::shared_ptr<VirtualCanBus> VirtualCanBus::create(const VirtualCanBusConfig& config) {
  return std::make_shared<VirtualCanBus>(config);
}

std::shared_ptr<VirtualCanNode> VirtualCanBus::createNode(const std::string& name, bool receive_own) {
  require(!name.empty(), "VirtualCanBus::createNode: the node name must not be empty");
  std::shared_ptr<VirtualCanNode> node(new VirtualCanNode(shared_from_this(), name, receive_own));
  std::lock_guard<std::mutex> lock(mutex_);
  nodes_.push_back(node.get());
  return node;
}

double VirtualCanBus::now() const noexcept {
  if (!config_.manual_clock) return wallClockS();
  std::lock_guard<std::mutex> lock(mutex_);
  return manual_time_s_;
}

void VirtualCanBus::setTime(double time_s) noexcept {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    manual_time_s_ = time_s;
    for (VirtualCanNode* n : nodes_) {
      std::lock_guard<std::mutex> node_lock(n->mutex_);
      n->cv_.notify_all();
    }
  }
}

void VirtualCanBus::setFaults(double latency_s, double loss_probability, double corruption_probability) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  config_.latency_s = latency_s < 0 ? 0 : latency_s;
  config_.loss_probability = loss_probability;
  config_.corruption_probability = corruption_probability;
}

std::uint64_t VirtualCanBus::framesOnBus() const noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  return frames_on_bus_;
}

double VirtualCanBus::uniform() noexcept {
  // 53 random bits -> [0, 1); std::uniform_real_distribution is not specified bit-exactly
  // across standard libraries, this is (reproducible runs for a seed).
  return static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
}

void VirtualCanBus::deliver(const VirtualCanNode* sender, const CanFrame& frame) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  const double t = config_.manual_clock ? manual_time_s_ : wallClockS();
  ++frames_on_bus_;
  for (VirtualCanNode* n : nodes_) {
    if (n == sender && !n->receive_own_) continue;
    // Random draws are made for every receiver in a fixed order so a seed reproduces a run.
    const double loss = uniform(), corrupt = uniform(), jitter = uniform();
    const std::uint64_t bit_draw = rng_();
    if (loss < config_.loss_probability) {
      std::lock_guard<std::mutex> node_lock(n->mutex_);
      ++n->stats_.frames_dropped;
      continue;
    }
    CanFrame copy = frame;
    if (corrupt < config_.corruption_probability && copy.length > 0 && !copy.remote) {
      const std::uint64_t bit = bit_draw % (static_cast<std::uint64_t>(copy.length) * 8u);
      copy.data[bit / 8] = static_cast<std::uint8_t>(copy.data[bit / 8] ^ (1u << (bit % 8)));
    }
    const double at = t + config_.latency_s + jitter * config_.latency_jitter_s;
    copy.timestamp_s = at;
    n->enqueue(copy, at);
  }
}

void VirtualCanBus::detach(const VirtualCanNode* node) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (nodes_[i] == node) {
      nodes_.erase(nodes_.begin() + static_cast<std::ptrdiff_t>(i));
      break;
    }
  }
}

// ---------------------------------------------------------------- node

VirtualCanNode::VirtualCanNode(std::shared_ptr<VirtualCanBus> bus, std::string name, bool receive_own)
    : bus_(std::move(bus)), name_(std::move(name)), receive_own_(receive_own), ring_(bus_->config_.queue_capacity) {}

VirtualCanNode::~VirtualCanNode() { close(); }

void VirtualCanNode::close() noexcept {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (closed_) return;
    closed_ = true;
    cv_.notify_all();
  }
  bus_->detach(this);
}

bool VirtualCanNode::enqueue(const CanFrame& frame, double deliver_at_s) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return false;
  if (state_ == CanBusState::BusOff && !frame.error) return false;  // a bus-off controller hears nothing
  if (frame.error) {
    if (!error_frames_) return true;
  } else if (!filters_.empty()) {
    bool pass = false;
    for (const CanFilter& f : filters_) pass = pass || f.matches(frame);
    if (!pass) return true;
  }
  if (count_ == ring_.size()) {
    ++stats_.frames_dropped;  // like a full socket receive buffer
    return false;
  }
  Slot& s = ring_[(head_ + count_) % ring_.size()];
  s.frame = frame;
  s.deliver_at_s = deliver_at_s;
  ++count_;
  cv_.notify_all();
  return true;
}

CanIoStatus VirtualCanNode::send(const CanFrame& frame) noexcept {
  if (!frame.valid() || frame.error) return CanIoStatus::InvalidFrame;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (closed_) return CanIoStatus::Closed;
    if (state_ == CanBusState::BusOff) return CanIoStatus::BusOff;
    ++stats_.frames_sent;
  }
  bus_->deliver(this, frame);
  return CanIoStatus::Ok;
}

CanIoStatus VirtualCanNode::receive(CanFrame& frame, double timeout_s) noexcept {
  using clock = std::chrono::steady_clock;
  const bool forever = timeout_s < 0;
  const auto deadline = clock::now() + std::chrono::nanoseconds(static_cast<std::int64_t>((forever ? 0 : timeout_s) * 1e9));
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    if (closed_) return CanIoStatus::Closed;
    if (count_ > 0) {
      Slot& s = ring_[head_];
      // bus_->now() takes the bus lock: never hold the node lock while calling it.
      lock.unlock();
      const double t = bus_->now();
      lock.lock();
      if (count_ > 0 && ring_[head_].deliver_at_s <= t + 1e-12) {
        frame = s.frame;
        head_ = (head_ + 1) % ring_.size();
        --count_;
        if (frame.error) ++stats_.error_frames; else ++stats_.frames_received;
        return CanIoStatus::Ok;
      }
    }
    const auto now = clock::now();
    if (!forever && now >= deadline) return CanIoStatus::Timeout;
    // Wake when the head becomes due (wall clock), on a new frame, or at the deadline.
    auto wake = forever ? now + std::chrono::milliseconds(50) : deadline;
    if (count_ > 0 && !bus_->config_.manual_clock) {
      const double wait_s = ring_[head_].deliver_at_s - wallClockS();
      const auto due = now + std::chrono::nanoseconds(static_cast<std::int64_t>((wait_s > 0 ? wait_s : 0) * 1e9));
      if (due < wake) wake = due;
    }
    cv_.wait_until(lock, wake);
  }
}

void VirtualCanNode::setFilters(const std::vector<CanFilter>& filters) {
  std::lock_guard<std::mutex> lock(mutex_);
  filters_ = filters;
}

void VirtualCanNode::receiveErrorFrames(bool enabled) {
  std::lock_guard<std::mutex> lock(mutex_);
  error_frames_ = enabled;
}

CanBusState VirtualCanNode::busState() const noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  return state_;
}

bool VirtualCanNode::recover() noexcept {
  CanFrame restarted = makeCanErrorFrame(kCanErrRestarted);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (state_ != CanBusState::BusOff) return true;
    if (!recoverable_) return false;
    state_ = CanBusState::ErrorActive;
  }
  restarted.timestamp_s = bus_->now();
  enqueue(restarted, restarted.timestamp_s);
  return true;
}

void VirtualCanNode::injectBusState(CanBusState state) noexcept {
  CanFrame f;
  switch (state) {
    case CanBusState::BusOff: f = makeCanErrorFrame(kCanErrBusOff, 0, 255, 0); break;
    case CanBusState::ErrorPassive: f = makeCanErrorFrame(kCanErrController, kCanErrCtrlTxPassive, 128, 0); break;
    case CanBusState::ErrorWarning: f = makeCanErrorFrame(kCanErrController, kCanErrCtrlTxWarning, 96, 0); break;
    case CanBusState::ErrorActive: f = makeCanErrorFrame(kCanErrController, kCanErrCtrlActive, 0, 0); break;
  }
  f.timestamp_s = bus_->now();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    state_ = state;
    stats_.tx_error_counter = f.data[6];
    stats_.rx_error_counter = f.data[7];
  }
  enqueue(f, f.timestamp_s);
}

void VirtualCanNode::setRecoverable(bool recoverable) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  recoverable_ = recoverable;
}

std::size_t VirtualCanNode::pending() const noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  return count_;
}

CanBusStatistics VirtualCanNode::statistics() const noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

double VirtualCanNode::now() const noexcept { return bus_->now(); }

}  // namespace sylva::hardware
