#include "sylva/mission/tree_list.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"

namespace sylva::mission {
namespace {

using nlohmann::json;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\"");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\"");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream ss(line);
  while (std::getline(ss, cell, ',')) out.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

double parseNumber(const std::string& text, const std::string& path, int line, const std::string& column) {
  if (text.empty() || lower(text) == "nan") return std::numeric_limits<double>::quiet_NaN();
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used != text.size()) throw std::invalid_argument(text);
    return v;
  } catch (const std::exception&) {
    throw IoError(path, "line " + std::to_string(line) + ": column '" + column + "' value '" + text +
                            "' is not a number");
  }
}

// The class column of `sylva detect`'s tree list (and the stand model's truth): tree or snag.
bool parseSnag(const std::string& text, const std::string& path, const std::string& where) {
  const std::string c = lower(text);
  if (c == "tree") return false;
  if (c == "snag") return true;
  throw IoError(path, where + ": value '" + text + "' is neither 'tree' nor 'snag'");
}

const char* className(const TargetTree& t) { return t.snag ? "snag" : "tree"; }

std::vector<TargetTree> loadCsv(const std::string& path, const std::string& text) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::map<std::string, std::size_t> col;
  std::vector<TargetTree> trees;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty() || trim(line)[0] == '#') continue;
    const auto cells = splitCsv(line);
    if (col.empty()) {
      for (std::size_t i = 0; i < cells.size(); ++i) col[lower(cells[i])] = i;
      if (!col.count("x") || !col.count("y")) {
        throw IoError(path, "line " + std::to_string(line_no) + ": the header must name columns 'x' and 'y'");
      }
      continue;
    }
    auto cell = [&](const std::string& name) -> std::string {
      auto it = col.find(name);
      if (it == col.end()) return {};
      if (it->second >= cells.size()) {
        throw IoError(path, "line " + std::to_string(line_no) + ": missing column '" + name + "'");
      }
      return cells[it->second];
    };
    TargetTree t;
    t.id = cell("id");
    if (t.id.empty()) t.id = "t" + std::to_string(trees.size());
    t.position_m = {parseNumber(cell("x"), path, line_no, "x"), parseNumber(cell("y"), path, line_no, "y")};
    if (!t.position_m.allFinite()) throw IoError(path, "line " + std::to_string(line_no) + ": x and y must be finite");
    t.dbh_m = parseNumber(col.count("dbh_m") ? cell("dbh_m") : cell("dbh"), path, line_no, "dbh_m");
    t.height_m = parseNumber(col.count("height_m") ? cell("height_m") : cell("height"), path, line_no, "height_m");
    if (col.count("class")) t.snag = parseSnag(cell("class"), path, "line " + std::to_string(line_no) + ": column 'class'");
    trees.push_back(t);
  }
  if (col.empty()) throw IoError(path, "empty tree list (no header line)");
  return trees;
}

std::vector<TargetTree> loadGeoJson(const std::string& path, const std::string& text) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw IoError(path, static_cast<std::int64_t>(e.byte), std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object() || j.value("type", "") != "FeatureCollection" || !j.contains("features") ||
      !j["features"].is_array()) {
    throw IoError(path, "a tree list in GeoJSON must be a FeatureCollection with a 'features' array");
  }
  std::vector<TargetTree> trees;
  std::size_t k = 0;
  for (const auto& f : j["features"]) {
    const std::string where = "feature " + std::to_string(k++);
    try {
      const auto& g = f.at("geometry");
      if (g.at("type").get<std::string>() != "Point") throw IoError(path, where + ": geometry must be a Point");
      const auto& c = g.at("coordinates");
      TargetTree t;
      t.position_m = {c.at(0).get<double>(), c.at(1).get<double>()};
      const json props = f.value("properties", json::object());
      if (props.contains("id")) t.id = props["id"].is_string() ? props["id"].get<std::string>() : props["id"].dump();
      if (t.id.empty()) t.id = "t" + std::to_string(trees.size());
      if (props.contains("dbh_m") && props["dbh_m"].is_number()) t.dbh_m = props["dbh_m"].get<double>();
      if (props.contains("height_m") && props["height_m"].is_number()) t.height_m = props["height_m"].get<double>();
      if (props.contains("class")) {
        const std::string where_class = where + ": property 'class'";
        if (!props["class"].is_string()) throw IoError(path, where_class + " must be the string 'tree' or 'snag'");
        t.snag = parseSnag(props["class"].get<std::string>(), path, where_class);
      }
      trees.push_back(t);
    } catch (const json::exception& e) {
      throw IoError(path, where + ": " + e.what());
    }
  }
  return trees;
}

}  // namespace

std::vector<TargetTree> loadTreeList(const std::string& path) {
  const std::string text = readTextFile(path);
  const auto first = text.find_first_not_of(" \t\r\n");
  std::vector<TargetTree> trees = (first != std::string::npos && text[first] == '{') ? loadGeoJson(path, text)
                                                                                      : loadCsv(path, text);
  std::set<std::string> ids;
  for (const auto& t : trees) {
    if (!ids.insert(t.id).second) throw IoError(path, "duplicate tree id '" + t.id + "'");
  }
  return trees;
}

void saveTreeList(const std::string& path, const std::vector<TargetTree>& trees) {
  const std::string ext = lower(path.substr(path.find_last_of('.') == std::string::npos ? path.size()
                                                                                          : path.find_last_of('.')));
  std::ostringstream out;
  out.precision(12);
  if (ext == ".geojson" || ext == ".json") {
    json fc = {{"type", "FeatureCollection"}, {"features", json::array()}};
    for (const auto& t : trees) {
      json props = {{"id", t.id}, {"class", className(t)}};
      if (std::isfinite(t.dbh_m)) props["dbh_m"] = t.dbh_m;
      if (std::isfinite(t.height_m)) props["height_m"] = t.height_m;
      fc["features"].push_back({{"type", "Feature"},
                                {"geometry", {{"type", "Point"}, {"coordinates", {t.position_m.x(), t.position_m.y()}}}},
                                {"properties", props}});
    }
    out << fc.dump(2) << '\n';
  } else if (ext == ".csv") {
    out << "id,x,y,dbh_m,height_m,class\n";
    for (const auto& t : trees) {
      out << t.id << ',' << t.position_m.x() << ',' << t.position_m.y() << ',' << t.dbh_m << ',' << t.height_m << ','
          << className(t) << '\n';
    }
  } else {
    throw InvalidArgument("saveTreeList: '" + path + "' must end in .csv, .geojson or .json");
  }
  writeTextFile(path, out.str());
}

namespace {
double distanceToPolyline(const Eigen::Vector2d& p, const std::vector<Eigen::Vector2d>& line) {
  if (line.size() == 1) return (p - line[0]).norm();
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < line.size(); ++i) {
    const Eigen::Vector2d ab = line[i + 1] - line[i];
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0 ? std::clamp((p - line[i]).dot(ab) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (line[i] + t * ab - p).norm());
  }
  return best;
}
}  // namespace

std::vector<TargetTree> selectTrees(const std::vector<TargetTree>& inventory, const TreeSelectionRule& rule) {
  require(rule.min_dbh_m <= rule.max_dbh_m, "TreeSelectionRule: min_dbh_m must be <= max_dbh_m");
  require(rule.corridor_half_width_m >= 0.0, "TreeSelectionRule: corridor_half_width_m must be >= 0");
  std::vector<TargetTree> out;
  for (const auto& t : inventory) {
    if (out.size() >= rule.max_trees) break;
    const bool dbh_known = std::isfinite(t.dbh_m);
    const bool dbh_rule = rule.min_dbh_m > 0.0 || std::isfinite(rule.max_dbh_m);
    if (dbh_rule && (!dbh_known || t.dbh_m < rule.min_dbh_m || t.dbh_m > rule.max_dbh_m)) continue;
    if (!rule.corridor.empty() && distanceToPolyline(t.position_m, rule.corridor) > rule.corridor_half_width_m) continue;
    out.push_back(t);
  }
  return out;
}

}  // namespace sylva::mission
