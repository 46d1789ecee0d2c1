#pragma once
// The HEAP CAN protocol of sylva (config/can/heap.dbc, docs/can_protocol.md): every message
// carries a 4-bit rolling counter ("Counter") and an 8-bit checksum ("Checksum"). The
// checksum is CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF, not reflected; check
// value 0x4B for "123456789") over the identifier as 2 bytes little endian (4 bytes for a
// 29-bit id) followed by every payload byte except the checksum byte, in order.
#include <cstddef>
#include <cstdint>
#include <string>

#include "sylva/hardware/can_frame.hpp"
#include "sylva/hardware/dbc.hpp"

namespace sylva::hardware {

/// CRC-8/SAE-J1850 over `length` bytes, continuing from `crc` (pass 0xFF to start; the
/// final xor with 0xFF is applied by crc8SaeJ1850Final).
std::uint8_t crc8SaeJ1850Update(std::uint8_t crc, const std::uint8_t* data, std::size_t length) noexcept;
/// One-shot CRC-8/SAE-J1850 (init 0xFF, xorout 0xFF).
std::uint8_t crc8SaeJ1850(const std::uint8_t* data, std::size_t length) noexcept;

/// The protocol checksum of `frame` when its checksum byte is byte `checksum_byte`.
std::uint8_t heapChecksum(const CanFrame& frame, std::size_t checksum_byte) noexcept;
/// Writes `counter` (mod 16) and the checksum into a frame of `message`. False if the
/// message has no byte-aligned 8-bit "Checksum" or no "Counter" signal.
bool sealHeapFrame(const DbcMessage& message, CanFrame& frame, std::uint8_t counter) noexcept;
/// Whether the frame's checksum matches.
bool checkHeapFrame(const DbcMessage& message, const CanFrame& frame) noexcept;

/// The text of config/can/heap.dbc, compiled into the library.
const std::string& heapDbcText();
/// Path of config/can/heap.dbc in the source tree the library was built from, or
/// $SYLVA_HEAP_DBC when set. An installed SDK need not have that file: loadHeapDbc() does
/// not read it.
std::string defaultHeapDbcPath();
/// The HEAP protocol database: the file $SYLVA_HEAP_DBC when set, else heapDbcText().
/// IoError / InvalidArgument for a missing or malformed $SYLVA_HEAP_DBC file.
DbcDatabase loadHeapDbc();

}  // namespace sylva::hardware
