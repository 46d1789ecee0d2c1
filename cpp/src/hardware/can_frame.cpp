#include "sylva/hardware/can_frame.hpp"

#include <algorithm>

namespace sylva::hardware {

bool isValidFdLength(std::uint8_t length) noexcept {
  if (length <= 8) return true;
  switch (length) {
    case 12: case 16: case 20: case 24: case 32: case 48: case 64: return true;
    default: return false;
  }
}

std::uint8_t lengthToDlc(std::uint8_t length) noexcept {
  if (length <= 8) return length;
  if (length <= 12) return 9;
  if (length <= 16) return 10;
  if (length <= 20) return 11;
  if (length <= 24) return 12;
  if (length <= 32) return 13;
  if (length <= 48) return 14;
  return 15;
}

std::uint8_t dlcToLength(std::uint8_t dlc, bool fd) noexcept {
  static constexpr std::uint8_t kFd[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  if (dlc > 15) dlc = 15;
  if (!fd) return dlc > 8 ? 8 : dlc;
  return kFd[dlc];
}

bool CanFrame::valid() const noexcept {
  if (error) return length <= kCanMaxLength && !fd && id <= kCanExtendedIdMask;
  if (id > (extended ? kCanExtendedIdMask : kCanStandardIdMask)) return false;
  if (fd) return !remote && isValidFdLength(length);
  if (bitrate_switch || error_state) return false;
  return length <= kCanMaxLength;
}

bool CanFrame::sameContent(const CanFrame& o) const noexcept {
  if (id != o.id || extended != o.extended || fd != o.fd || remote != o.remote || error != o.error ||
      length != o.length || bitrate_switch != o.bitrate_switch || error_state != o.error_state)
    return false;
  if (remote) return true;
  return std::equal(data.begin(), data.begin() + length, o.data.begin());
}

CanFrame makeCanFrame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes, bool extended) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.length = static_cast<std::uint8_t>(std::min<std::size_t>(bytes.size(), kCanMaxLength));
  std::copy_n(bytes.begin(), f.length, f.data.begin());
  return f;
}

}  // namespace sylva::hardware
