#include "sylva/hardware/can_error.hpp"

namespace sylva::hardware {

const char* toString(CanBusState state) noexcept {
  switch (state) {
    case CanBusState::ErrorActive: return "error-active";
    case CanBusState::ErrorWarning: return "error-warning";
    case CanBusState::ErrorPassive: return "error-passive";
    case CanBusState::BusOff: return "bus-off";
  }
  return "unknown";
}

const char* toString(CanIoStatus status) noexcept {
  switch (status) {
    case CanIoStatus::Ok: return "ok";
    case CanIoStatus::Timeout: return "timeout";
    case CanIoStatus::BusOff: return "bus-off";
    case CanIoStatus::Closed: return "closed";
    case CanIoStatus::InvalidFrame: return "invalid frame";
    case CanIoStatus::Error: return "error";
  }
  return "unknown";
}

bool CanFilter::matches(const CanFrame& frame) const noexcept {
  bool m = (frame.id & mask) == (id & mask);
  if (match_id_kind) m = m && frame.extended == extended;
  return invert ? !m : m;
}

bool decodeCanError(const CanFrame& frame, CanErrorInfo& info) noexcept {
  if (!frame.error) return false;
  info = CanErrorInfo{};
  info.classes = frame.id & kCanExtendedIdMask;
  auto byte = [&](std::size_t i) -> std::uint8_t { return i < frame.length ? frame.data[i] : 0; };
  info.controller = byte(1);
  info.protocol_type = byte(2);
  info.protocol_location = byte(3);
  info.transceiver = byte(4);
  info.has_counters = (info.classes & kCanErrCounters) != 0;
  info.tx_error_counter = byte(6);
  info.rx_error_counter = byte(7);
  return true;
}

CanBusState CanErrorInfo::impliedState(CanBusState previous) const noexcept {
  if (classes & kCanErrBusOff) return CanBusState::BusOff;
  if (classes & kCanErrRestarted) return CanBusState::ErrorActive;
  if (classes & kCanErrController) {
    if (controller & (kCanErrCtrlRxPassive | kCanErrCtrlTxPassive)) return CanBusState::ErrorPassive;
    if (controller & (kCanErrCtrlRxWarning | kCanErrCtrlTxWarning)) return CanBusState::ErrorWarning;
    if (controller & kCanErrCtrlActive) return CanBusState::ErrorActive;
  }
  // Counters alone (Linux >= 5.16): ISO 11898-1 thresholds 96 (warning), 128 (passive).
  if (has_counters && previous != CanBusState::BusOff) {
    const unsigned worst = tx_error_counter > rx_error_counter ? tx_error_counter : rx_error_counter;
    if (worst >= 128) return CanBusState::ErrorPassive;
    if (worst >= 96) return CanBusState::ErrorWarning;
  }
  return previous;
}

std::string CanErrorInfo::describe() const {
  static const struct { std::uint32_t bit; const char* name; } kClasses[] = {
      {kCanErrTxTimeout, "tx-timeout"}, {kCanErrLostArbitration, "lost-arbitration"},
      {kCanErrController, "controller"}, {kCanErrProtocol, "protocol-violation"},
      {kCanErrTransceiver, "transceiver"}, {kCanErrNoAck, "no-ack"}, {kCanErrBusOff, "bus-off"},
      {kCanErrBusError, "bus-error"}, {kCanErrRestarted, "restarted"}, {kCanErrCounters, "counters"}};
  static const struct { std::uint8_t bit; const char* name; } kCtrl[] = {
      {kCanErrCtrlRxOverflow, "rx-overflow"}, {kCanErrCtrlTxOverflow, "tx-overflow"},
      {kCanErrCtrlRxWarning, "rx-warning"}, {kCanErrCtrlTxWarning, "tx-warning"},
      {kCanErrCtrlRxPassive, "rx-passive"}, {kCanErrCtrlTxPassive, "tx-passive"},
      {kCanErrCtrlActive, "back-to-active"}};
  std::string out;
  for (const auto& c : kClasses) {
    if (!(classes & c.bit)) continue;
    if (!out.empty()) out += ", ";
    out += c.name;
    if (c.bit == kCanErrController) {
      std::string sub;
      for (const auto& k : kCtrl)
        if (controller & k.bit) sub += (sub.empty() ? "" : "|") + std::string(k.name);
      if (!sub.empty()) out += ": " + sub;
    }
  }
  if (has_counters)
    out += " (tx errors " + std::to_string(tx_error_counter) + ", rx errors " + std::to_string(rx_error_counter) + ")";
  return out.empty() ? "no error" : out;
}

CanFrame makeCanErrorFrame(std::uint32_t classes, std::uint8_t controller, std::uint8_t tx_errors,
                           std::uint8_t rx_errors) noexcept {
  CanFrame f;
  f.error = true;
  f.extended = true;  // SocketCAN error frames carry CAN_EFF-sized class bits
  f.id = classes & kCanExtendedIdMask;
  f.length = 8;
  f.data[1] = controller;
  f.data[6] = tx_errors;
  f.data[7] = rx_errors;
  return f;
}

}  // namespace sylva::hardware
