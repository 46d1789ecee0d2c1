#include "sylva/hardware/candump_log.hpp"

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <thread>

#include "sylva/core/error.hpp"

namespace sylva::hardware {

namespace {
constexpr char kHex[] = "0123456789ABCDEF";
constexpr std::uint32_t kCanErrFlag = 0x20000000u;  // CAN_ERR_FLAG of linux/can.h

int hexValue(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

bool fail(std::string* error, const char* what) {
  if (error) *error = what;
  return false;
}
}  // namespace

std::size_t formatCandumpLine(const CanFrame& frame, const char* interface, char* out, std::size_t capacity) noexcept {
  if (!frame.valid() || interface == nullptr) return 0;
  const std::size_t iface_len = std::strlen(interface);
  if (iface_len == 0 || iface_len > 32 || capacity < kCandumpMaxLine) return 0;
  double t = frame.timestamp_s > 0 ? frame.timestamp_s : 0.0;
  auto sec = static_cast<std::uint64_t>(std::floor(t));
  auto usec = static_cast<std::uint64_t>(std::llround((t - std::floor(t)) * 1e6));
  if (usec >= 1000000u) {
    sec += 1;
    usec -= 1000000u;
  }
  char* p = out;
  // "(%010llu.%06llu) " as candump -l writes it, without snprintf's locale machinery.
  char digits[24];
  int nd = 0;
  do {
    digits[nd++] = static_cast<char>('0' + sec % 10);
    sec /= 10;
  } while (sec > 0 && nd < 20);
  *p++ = '(';
  for (int i = nd; i < 10; ++i) *p++ = '0';
  while (nd > 0) *p++ = digits[--nd];
  *p++ = '.';
  for (int i = 5; i >= 0; --i) {
    p[i] = static_cast<char>('0' + usec % 10);
    usec /= 10;
  }
  p += 6;
  *p++ = ')';
  *p++ = ' ';
  std::memcpy(p, interface, iface_len);
  p += iface_len;
  *p++ = ' ';
  std::uint32_t id = frame.id;
  int id_digits = 3;
  if (frame.error) {
    id = (frame.id & kCanExtendedIdMask) | kCanErrFlag;
    id_digits = 8;
  } else if (frame.extended) {
    id_digits = 8;
  }
  for (int i = id_digits - 1; i >= 0; --i) *p++ = kHex[(id >> (4 * i)) & 0xFu];
  *p++ = '#';
  if (frame.fd) {
    *p++ = '#';
    *p++ = kHex[(frame.bitrate_switch ? 1 : 0) | (frame.error_state ? 2 : 0)];
  } else if (frame.remote) {
    *p++ = 'R';
    if (frame.length > 0) *p++ = kHex[frame.length & 0xFu];
    *p++ = '\n';
    return static_cast<std::size_t>(p - out);
  }
  for (std::size_t i = 0; i < frame.length; ++i) {
    *p++ = kHex[frame.data[i] >> 4];
    *p++ = kHex[frame.data[i] & 0xFu];
  }
  *p++ = '\n';
  return static_cast<std::size_t>(p - out);
}

std::string formatCandumpLine(const CanFrame& frame, const std::string& interface) {
  char buf[kCandumpMaxLine];
  const std::size_t n = formatCandumpLine(frame, interface.c_str(), buf, sizeof(buf));
  if (n == 0) throw InvalidArgument("formatCandumpLine: invalid frame or interface name '" + interface + "'");
  return std::string(buf, n - 1);
}

bool parseCandumpLine(const std::string& line_in, CandumpRecord& record, std::string* error) {
  std::string line = line_in;
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r' || line.back() == ' ')) line.pop_back();
  record = CandumpRecord{};
  if (line.size() < 4 || line[0] != '(') return fail(error, "expected '(seconds.microseconds)' at the start");
  const std::size_t close = line.find(')');
  if (close == std::string::npos) return fail(error, "missing ')' after the time stamp");
  const std::string stamp = line.substr(1, close - 1);
  const std::size_t dot = stamp.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 >= stamp.size()) return fail(error, "malformed time stamp");
  for (std::size_t i = 0; i < stamp.size(); ++i)
    if (i != dot && (stamp[i] < '0' || stamp[i] > '9')) return fail(error, "malformed time stamp");
  record.frame.timestamp_s = std::strtod(stamp.c_str(), nullptr);
  std::size_t pos = close + 1;
  if (pos >= line.size() || line[pos] != ' ') return fail(error, "expected ' ' after the time stamp");
  ++pos;
  const std::size_t sp = line.find(' ', pos);
  if (sp == std::string::npos || sp == pos) return fail(error, "expected 'interface frame' after the time stamp");
  record.interface = line.substr(pos, sp - pos);
  std::string rest = line.substr(sp + 1);
  // Newer candump may append a direction marker (" R" / " T"); ignore it.
  const std::size_t sp2 = rest.find(' ');
  if (sp2 != std::string::npos) {
    const std::string tail = rest.substr(sp2 + 1);
    if (tail != "R" && tail != "T") return fail(error, "unexpected text after the frame");
    rest.resize(sp2);
  }
  const std::size_t hash = rest.find('#');
  if (hash == std::string::npos) return fail(error, "missing '#' between identifier and data");
  if (hash != 3 && hash != 8) return fail(error, "identifier must have 3 (standard) or 8 (extended) hex digits");
  std::uint32_t id = 0;
  for (std::size_t i = 0; i < hash; ++i) {
    const int v = hexValue(rest[i]);
    if (v < 0) return fail(error, "identifier is not hexadecimal");
    id = (id << 4) | static_cast<std::uint32_t>(v);
  }
  CanFrame& f = record.frame;
  if (hash == 8) {
    if (id & kCanErrFlag) {
      f.error = true;
      f.extended = true;
      id &= kCanExtendedIdMask;
    } else {
      f.extended = true;
      if (id > kCanExtendedIdMask) return fail(error, "extended identifier above 0x1FFFFFFF");
    }
  } else if (id > kCanStandardIdMask) {
    return fail(error, "standard identifier above 0x7FF");
  }
  f.id = id;
  std::size_t i = hash + 1;
  if (i < rest.size() && rest[i] == '#') {
    f.fd = true;
    if (f.error) return fail(error, "FD error frames do not exist");
    ++i;
    if (i >= rest.size()) return fail(error, "missing FD flags nibble after '##'");
    const int flags = hexValue(rest[i]);
    if (flags < 0) return fail(error, "FD flags are not hexadecimal");
    f.bitrate_switch = (flags & 1) != 0;
    f.error_state = (flags & 2) != 0;
    ++i;
  } else if (i < rest.size() && (rest[i] == 'R' || rest[i] == 'r')) {
    f.remote = true;
    ++i;
    if (i < rest.size()) {
      const int dlc = hexValue(rest[i]);
      if (dlc < 0 || dlc > 8 || i + 1 != rest.size()) return fail(error, "malformed remote frame length");
      f.length = static_cast<std::uint8_t>(dlc);
    }
    return true;
  }
  std::size_t n = 0;
  const std::size_t max = f.fd ? kCanFdMaxLength : kCanMaxLength;
  while (i < rest.size()) {
    if (rest[i] == '.') {
      ++i;
      continue;
    }
    if (rest[i] == '_' && !f.fd) break;  // classic frame with a raw DLC > 8 ("_9".."_F")
    if (i + 1 >= rest.size()) return fail(error, "odd number of hex digits in the data");
    const int hi = hexValue(rest[i]), lo = hexValue(rest[i + 1]);
    if (hi < 0 || lo < 0) return fail(error, "data is not hexadecimal");
    if (n >= max) return fail(error, "too many data bytes");
    f.data[n++] = static_cast<std::uint8_t>(hi * 16 + lo);
    i += 2;
  }
  f.length = static_cast<std::uint8_t>(n);
  if (f.fd && !isValidFdLength(f.length)) return fail(error, "illegal CAN FD length");
  return true;
}

std::vector<CandumpRecord> readCandumpLog(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open the candump log");
  std::vector<CandumpRecord> out;
  std::string line, err;
  std::int64_t offset = 0;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const std::int64_t line_offset = offset;
    offset += static_cast<std::int64_t>(line.size()) + 1;
    bool blank = true;
    for (char c : line) blank = blank && (c == ' ' || c == '\r' || c == '\t');
    if (blank) continue;
    CandumpRecord r;
    if (!parseCandumpLine(line, r, &err))
      throw IoError(path, line_offset, "line " + std::to_string(line_no) + ": " + err + " in '" + line + "'");
    out.push_back(std::move(r));
  }
  return out;
}

void writeCandumpLog(const std::string& path, const std::vector<CandumpRecord>& records) {
  CandumpLogWriter w(path);
  for (std::size_t i = 0; i < records.size(); ++i) {
    if (!w.write(records[i].frame, records[i].interface.c_str()))
      throw IoError(path, "cannot write record " + std::to_string(i) + " (invalid frame or interface name)");
  }
  w.close();
}

CandumpLogWriter::CandumpLogWriter(const std::string& path, const std::string& default_interface)
    : path_(path), interface_(default_interface) {
  require(!interface_.empty() && interface_.size() <= 32, "CandumpLogWriter: interface name must have 1-32 characters");
  file_ = std::fopen(path.c_str(), "wb");
  if (!file_) throw IoError(path, std::string("cannot open for writing: ") + std::strerror(errno));
}

CandumpLogWriter::~CandumpLogWriter() { close(); }

bool CandumpLogWriter::write(const CanFrame& frame, const char* interface) noexcept {
  if (!file_) return false;
  const std::size_t n = formatCandumpLine(frame, interface ? interface : interface_.c_str(), line_, sizeof(line_));
  if (n == 0) return false;
  if (std::fwrite(line_, 1, n, file_) != n) return false;
  ++frames_;
  return true;
}

void CandumpLogWriter::flush() noexcept {
  if (file_) std::fflush(file_);
}

void CandumpLogWriter::close() noexcept {
  if (file_) {
    std::fclose(file_);
    file_ = nullptr;
  }
}

ReplayResult replayCandumpLog(const std::vector<CandumpRecord>& records, CanBus& bus, bool real_time, double speed,
                              const std::string& interface) {
  require(speed > 0.0, "replayCandumpLog: speed must be > 0");
  ReplayResult result;
  const auto start = std::chrono::steady_clock::now();
  double t0 = 0.0;
  bool first = true;
  for (const CandumpRecord& r : records) {
    if (!interface.empty() && r.interface != interface) continue;
    if (r.frame.error) continue;  // error frames are reports of the controller, not traffic
    if (real_time) {
      if (first) t0 = r.frame.timestamp_s;
      const double due = (r.frame.timestamp_s - t0) / speed;
      std::this_thread::sleep_until(start + std::chrono::nanoseconds(static_cast<std::int64_t>(due * 1e9)));
    }
    first = false;
    if (bus.send(r.frame) == CanIoStatus::Ok) ++result.frames_sent; else ++result.frames_failed;
  }
  return result;
}

}  // namespace sylva::hardware
