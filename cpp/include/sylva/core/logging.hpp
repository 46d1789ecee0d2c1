#pragma once
// Minimal logging and progress reporting. Libraries never print directly; they call
// these, and the application (CLI, Python) installs a sink.
#include <chrono>
#include <functional>
#include <string>

namespace sylva {

/// Severity of a log message; messages below the current logLevel() are dropped.
enum class LogLevel {
  Debug = 0,    ///< details for diagnosing a run
  Info = 1,     ///< progress and results
  Warning = 2,  ///< something the user should know (a fallback taken, input partly unusable)
  Error = 3,    ///< a failure
  Off = 4,      ///< as a level: nothing is logged
};

/// Receives every message at or above the log level.
using LogSink = std::function<void(LogLevel, const std::string&)>;
/// Installs the sink (thread-safe); an empty function restores the default (stderr).
void setLogSink(LogSink sink);
/// Messages below `level` are dropped (default Warning).
void setLogLevel(LogLevel level);
/// The current log level.
LogLevel logLevel();
/// Sends `message` to the sink if `level` is at or above the log level.
void log(LogLevel level, const std::string& message);
inline void logDebug(const std::string& m) { log(LogLevel::Debug, m); }      ///< log(LogLevel::Debug, m)
inline void logInfo(const std::string& m) { log(LogLevel::Info, m); }        ///< log(LogLevel::Info, m)
inline void logWarning(const std::string& m) { log(LogLevel::Warning, m); }  ///< log(LogLevel::Warning, m)

/// Progress of a long computation: stage name and fraction done in [0, 1].
using ProgressCallback = std::function<void(const std::string& stage, double fraction)>;

/// Wall-clock stopwatch for reporting timings in result structs (never for control).
class Stopwatch {
 public:
  /// Starts measuring now.
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  /// Restarts the measurement from now.
  void reset() { start_ = std::chrono::steady_clock::now(); }
  /// Wall time (s) since construction or the last reset().
  double elapsedSeconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace sylva
