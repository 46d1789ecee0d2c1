#pragma once
// Minimal logging and progress reporting. Libraries never print directly; they call
// these, and the application (CLI, Python) installs a sink.
#include <chrono>
#include <functional>
#include <string>

namespace sylva {

enum class LogLevel { Debug = 0, Info = 1, Warning = 2, Error = 3, Off = 4 };

using LogSink = std::function<void(LogLevel, const std::string&)>;
/// Installs the sink (thread-safe); an empty function restores the default (stderr).
void setLogSink(LogSink sink);
void setLogLevel(LogLevel level);
LogLevel logLevel();
void log(LogLevel level, const std::string& message);
inline void logDebug(const std::string& m) { log(LogLevel::Debug, m); }
inline void logInfo(const std::string& m) { log(LogLevel::Info, m); }
inline void logWarning(const std::string& m) { log(LogLevel::Warning, m); }

/// Progress of a long computation: stage name and fraction done in [0, 1].
using ProgressCallback = std::function<void(const std::string& stage, double fraction)>;

/// Wall-clock stopwatch for reporting timings in result structs (never for control).
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  void reset() { start_ = std::chrono::steady_clock::now(); }
  double elapsedSeconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace sylva
