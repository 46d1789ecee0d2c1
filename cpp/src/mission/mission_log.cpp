#include "sylva/mission/mission_log.hpp"

#include <nlohmann/json.hpp>

#include <sstream>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::mission {

using nlohmann::json;

std::string toJsonLine(const MissionEvent& e) {
  json j;
  j["t"] = e.time_s;
  j["tree"] = e.tree;
  j["task"] = e.task;
  j["event"] = e.event;
  if (!e.detail.empty()) j["detail"] = e.detail;
  if (e.duration_s != 0.0) j["duration_s"] = e.duration_s;
  if (!e.values.empty()) j["values"] = e.values;
  return j.dump();
}

MissionEvent fromJsonLine(const std::string& line) {
  json j;
  try {
    j = json::parse(line);
  } catch (const json::exception& ex) {
    throw InvalidArgument(std::string("not a JSON object: ") + ex.what());
  }
  if (!j.is_object()) throw InvalidArgument("not a JSON object");
  MissionEvent e;
  try {
    e.time_s = j.at("t").get<double>();
    e.tree = j.value("tree", std::string());
    e.task = j.at("task").get<std::string>();
    e.event = j.at("event").get<std::string>();
    e.detail = j.value("detail", std::string());
    e.duration_s = j.value("duration_s", 0.0);
    if (j.contains("values")) e.values = j.at("values").get<std::map<std::string, double>>();
  } catch (const json::exception& ex) {
    throw InvalidArgument(std::string("missing or mistyped field: ") + ex.what());
  }
  return e;
}

MissionLog::MissionLog(const std::string& path) : path_(path), out_(path, std::ios::app) {
  if (!out_) throw IoError(path, "cannot open the mission log for appending");
}

void MissionLog::record(const MissionEvent& event) {
  events_.push_back(event);
  if (out_.is_open()) {
    out_ << toJsonLine(event) << '\n';
    out_.flush();  // a crash must not lose finished trees
  }
}

std::vector<MissionEvent> MissionLog::read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open the mission log");
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  std::vector<MissionEvent> events;
  std::size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    const std::size_t end = text.find('\n', pos);
    const bool last_unterminated = end == std::string::npos;
    const std::string line = text.substr(pos, last_unterminated ? std::string::npos : end - pos);
    ++line_no;
    if (!line.empty()) {
      try {
        events.push_back(fromJsonLine(line));
      } catch (const InvalidArgument& e) {
        if (last_unterminated) {
          logWarning(path + ": ignoring a truncated last line " + std::to_string(line_no) + " (" + e.what() + ")");
        } else {
          throw IoError(path, static_cast<std::int64_t>(pos), "line " + std::to_string(line_no) + ": " + e.what());
        }
      }
    }
    if (last_unterminated) break;
    pos = end + 1;
  }
  return events;
}

MissionProgress progressFromEvents(const std::vector<MissionEvent>& events) {
  MissionProgress p;
  for (const auto& e : events) {
    if (e.tree.empty()) continue;
    if (e.event == kEventTreeGrabbed) p.grabbed.insert(e.tree);
    if (e.event == kEventTreeSkipped) p.skipped.insert(e.tree);
  }
  return p;
}

}  // namespace sylva::mission
