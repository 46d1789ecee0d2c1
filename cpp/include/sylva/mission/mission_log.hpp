#pragma once
// The mission log: one JSON object per line (JSON Lines), appended and flushed as the
// mission runs, so that it survives a crash and a restarted mission can resume from it
// without redoing finished trees.
//
//   {"t": 12.5, "tree": "t3", "task": "drive", "event": "failed", "detail": "tracking error 1.4 m",
//    "duration_s": 30.2, "values": {"error_m": 1.4}}
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace sylva::mission {

/// One entry of the mission log: a task of a tree started, finished, failed, ...
struct MissionEvent {
  double time_s = 0.0;       ///< machine time (s)
  std::string tree;          ///< tree id, empty for mission-level events
  std::string task;          ///< e.g. "plan", "drive", "scan", "detect", "grab", "mission"
  std::string event;         ///< "started", "succeeded", "failed", "retry", "skipped", "tree_done", ...
  std::string detail;        ///< human-readable reason or note
  double duration_s = 0.0;   ///< machine time the task took (for finished tasks)
  std::map<std::string, double> values;  ///< figures: errors, distances, compute seconds
};

/// Tree outcome events that mark a tree as finished for resuming.
constexpr const char* kEventTreeGrabbed = "tree_grabbed";
constexpr const char* kEventTreeSkipped = "tree_skipped";  ///< the tree was given up, with the reason in detail

/// The events of a mission in memory and, optionally, appended to a JSON-lines file as
/// they happen (so a crashed mission can resume from it).
class MissionLog {
 public:
  /// Memory-only log.
  MissionLog() = default;
  /// Log that also appends to `path` (created if missing). IoError if it cannot be opened.
  explicit MissionLog(const std::string& path);

  /// Appends the event and writes its line to the file, flushed at once (a crash loses no finished tree).
  void record(const MissionEvent& event);
  /// Every event recorded, in order.
  const std::vector<MissionEvent>& events() const { return events_; }
  /// The file appended to; empty for a memory-only log.
  const std::string& path() const { return path_; }

  /// Reads a log file. A truncated last line (a crash mid-write) is ignored with a
  /// warning; any other malformed line is an IoError naming the line and byte offset.
  static std::vector<MissionEvent> read(const std::string& path);

 private:
  std::string path_;
  std::ofstream out_;
  std::vector<MissionEvent> events_;
};

/// One line of JSON for an event, and back (InvalidArgument on malformed input).
std::string toJsonLine(const MissionEvent& event);
/// The event of one JSON line (toJsonLine's format); InvalidArgument naming what is wrong.
MissionEvent fromJsonLine(const std::string& line);

/// Trees that a log shows as finished (grabbed or skipped), for resuming.
struct MissionProgress {
  std::set<std::string> grabbed;  ///< ids of the trees with a kEventTreeGrabbed event
  std::set<std::string> skipped;  ///< ids of the trees with a kEventTreeSkipped event
  /// Whether the tree was grabbed or skipped.
  bool finished(const std::string& tree) const { return grabbed.count(tree) != 0 || skipped.count(tree) != 0; }
};
/// The finished trees of a log's events.
MissionProgress progressFromEvents(const std::vector<MissionEvent>& events);

}  // namespace sylva::mission
