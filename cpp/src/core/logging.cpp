#include "sylva/core/logging.hpp"

#include <atomic>
#include <iostream>
#include <mutex>

namespace sylva {
namespace {
std::mutex& sinkMutex() {
  static std::mutex m;
  return m;
}
LogSink& sinkRef() {
  static LogSink sink;
  return sink;
}
std::atomic<int>& levelRef() {
  static std::atomic<int> level{static_cast<int>(LogLevel::Warning)};
  return level;
}
const char* levelName(LogLevel level) {
  switch (level) {
    case LogLevel::Debug: return "debug";
    case LogLevel::Info: return "info";
    case LogLevel::Warning: return "warning";
    case LogLevel::Error: return "error";
    case LogLevel::Off: return "off";
  }
  return "?";
}
}  // namespace

void setLogSink(LogSink sink) {
  std::lock_guard<std::mutex> lock(sinkMutex());
  sinkRef() = std::move(sink);
}

void setLogLevel(LogLevel level) { levelRef() = static_cast<int>(level); }
LogLevel logLevel() { return static_cast<LogLevel>(levelRef().load()); }

void log(LogLevel level, const std::string& message) {
  if (static_cast<int>(level) < levelRef().load() || level == LogLevel::Off) return;
  std::lock_guard<std::mutex> lock(sinkMutex());
  if (sinkRef()) {
    sinkRef()(level, message);
  } else {
    std::cerr << "[sylva " << levelName(level) << "] " << message << '\n';
  }
}

}  // namespace sylva
