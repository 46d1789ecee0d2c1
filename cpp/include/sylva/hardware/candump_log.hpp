#pragma once
// Recording and replay in the can-utils `candump -l` log format, which can-utils
// (log2asc, canplayer, ...) and python-can (CanutilsLogReader) read:
//   (1700000000.123456) vcan0 123#DEADBEEF          classic data frame
//   (1700000000.123456) vcan0 12345678#00           extended id (8 hex digits)
//   (1700000000.123456) vcan0 123#R                 remote frame (123#R4: DLC 4)
//   (1700000000.123456) vcan0 123##1DEADBEEF        FD frame, flags nibble (1 = BRS, 2 = ESI)
//   (1700000000.123456) vcan0 20000080#0000000000000000   error frame (CAN_ERR_FLAG in the id)
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "sylva/hardware/can_bus.hpp"

namespace sylva::hardware {

/// One line of a candump log (`candump -L` format: "(time) interface id#data").
struct CandumpRecord {
  CanFrame frame;         ///< frame.timestamp_s holds the log time stamp
  std::string interface;  ///< e.g. "vcan0"
};

/// Longest line formatCandumpLine writes (FD 64 bytes, 29-bit id, interface name <= 32).
constexpr std::size_t kCandumpMaxLine = 220;

/// Writes one log line (with '\n') into `out`; returns its length or 0 if it does not fit
/// or the frame is invalid. Does not allocate.
std::size_t formatCandumpLine(const CanFrame& frame, const char* interface, char* out, std::size_t capacity) noexcept;
/// The log line of `frame` on `interface` (without the '\n'); InvalidArgument for an invalid
/// frame or an interface name too long.
std::string formatCandumpLine(const CanFrame& frame, const std::string& interface);
/// Parses one line. False (with `error` set) if malformed.
bool parseCandumpLine(const std::string& line, CandumpRecord& record, std::string* error = nullptr);
/// Reads a whole log; IoError naming the file and the byte offset of a malformed line.
std::vector<CandumpRecord> readCandumpLog(const std::string& path);
/// Writes a whole log; IoError if the file cannot be written.
void writeCandumpLog(const std::string& path, const std::vector<CandumpRecord>& records);

/// Streams frames to a log file. write() does not allocate (one fixed line buffer, stdio
/// buffering); open failures throw IoError in the constructor.
class CandumpLogWriter {
 public:
  /// Opens (truncates) `path`; frames written without an interface name get `default_interface`.
  explicit CandumpLogWriter(const std::string& path, const std::string& default_interface = "can0");
  ~CandumpLogWriter();
  CandumpLogWriter(const CandumpLogWriter&) = delete;
  CandumpLogWriter& operator=(const CandumpLogWriter&) = delete;
  /// Appends one frame; false if it could not be written (disk full, invalid frame).
  bool write(const CanFrame& frame, const char* interface = nullptr) noexcept;
  /// Flushes the stdio buffer to the file.
  void flush() noexcept;
  /// Flushes and closes the file (also done by the destructor); later writes fail.
  void close() noexcept;
  /// Frames written so far.
  std::uint64_t framesWritten() const noexcept { return frames_; }
  /// The log file.
  const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
  std::string interface_;
  std::FILE* file_ = nullptr;
  std::uint64_t frames_ = 0;
  char line_[kCandumpMaxLine];
};

/// What replayCandumpLog sent.
struct ReplayResult {
  std::size_t frames_sent = 0;    ///< frames the bus accepted
  std::size_t frames_failed = 0;  ///< frames the bus refused (CanBus::send not Ok)
};

/// Sends the records on `bus`. With `real_time` the original spacing is kept (scaled by
/// 1/speed), otherwise frames go out back to back. Only frames of `interface` are sent if
/// it is not empty.
ReplayResult replayCandumpLog(const std::vector<CandumpRecord>& records, CanBus& bus, bool real_time = false,
                              double speed = 1.0, const std::string& interface = "");

}  // namespace sylva::hardware
