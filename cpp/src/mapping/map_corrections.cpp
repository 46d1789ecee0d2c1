#include "sylva/mapping/map_corrections.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <utility>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/grid_iterators.hpp"

namespace sylva::mapping {

std::string toString(CorrectionMode mode) {
  switch (mode) {
    case CorrectionMode::Traversable: return "traversable";
    case CorrectionMode::NotTraversable: return "not_traversable";
    case CorrectionMode::Unknown: return "unknown";
  }
  return "unknown";
}

CorrectionMode correctionModeFromString(const std::string& name) {
  if (name == "traversable") return CorrectionMode::Traversable;
  if (name == "not_traversable") return CorrectionMode::NotTraversable;
  if (name == "unknown") return CorrectionMode::Unknown;
  throw InvalidArgument("correction mode '" + name + "' is not one of 'traversable', 'not_traversable', 'unknown'");
}

void MapCorrections::add(const Polygon2& polygon_source, CorrectionMode mode, const std::string& note) {
  polygon_source.validate("MapCorrections::add polygon");
  corrections_.push_back({polygon_source, mode, note});
}

std::size_t MapCorrections::apply(GridMap& map, const std::string& layer) const {
  Layer& data = map.get(layer);
  const Eigen::Vector2d shift = map.geoOrigin().head<2>();
  std::size_t writes = 0;
  for (const MapCorrection& c : corrections_) {
    std::vector<Eigen::Vector2d> vertices = c.polygon.vertices();
    for (auto& v : vertices) v -= shift;  // source -> map coordinates
    const float value = c.mode == CorrectionMode::Traversable ? 1.0f
                        : c.mode == CorrectionMode::NotTraversable ? 0.0f
                                                                   : kUnknown;
    for (PolygonIterator it(map, Polygon2(std::move(vertices))); !it.isPastEnd(); ++it) {
      const CellIndex idx = *it;
      data(idx.y(), idx.x()) = value;
      ++writes;
    }
  }
  return writes;
}

// ---------------------------------------------------------------- GeoJSON
namespace {

std::string jsonEscape(const std::string& s) {
  std::string out;
  for (const char ch : s) {
    const auto u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (u < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(u));
      out += buf;
    } else {
      out += ch;
    }
  }
  return out;
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);  // round-trips every double exactly
  return buf;
}

// A small JSON reader, enough for GeoJSON (objects, arrays, strings, numbers, literals).
struct Json {
  enum class Type { Null, Bool, Number, String, Array, Object } type = Type::Null;
  bool boolean = false;
  double num = 0.0;
  std::string str;
  std::vector<Json> items;
  std::vector<std::pair<std::string, Json>> members;
  std::size_t offset = 0;  // where the value starts in the text, for error messages

  const Json* find(const std::string& key) const {
    for (const auto& m : members)
      if (m.first == key) return &m.second;
    return nullptr;
  }
};

class JsonParser {
 public:
  JsonParser(const std::string& text, const std::string& source) : t_(text), source_(source) {}

  Json parseDocument() {
    Json v = parseValue(0);
    skipSpace();
    if (pos_ != t_.size()) fail("unexpected text after the JSON value");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw IoError(source_, static_cast<std::int64_t>(pos_), "malformed JSON: " + what);
  }
  void skipSpace() {
    while (pos_ < t_.size() && (t_[pos_] == ' ' || t_[pos_] == '\n' || t_[pos_] == '\r' || t_[pos_] == '\t')) ++pos_;
  }
  char peek() {
    skipSpace();
    if (pos_ >= t_.size()) fail("unexpected end of input");
    return t_[pos_];
  }
  void expect(char ch) {
    if (peek() != ch) fail(std::string("expected '") + ch + "'");
    ++pos_;
  }
  Json parseValue(int depth) {
    if (depth > 64) fail("nesting deeper than 64 levels");
    Json v;
    const char ch = peek();
    v.offset = pos_;
    if (ch == '{') {
      v.type = Json::Type::Object;
      ++pos_;
      if (peek() == '}') {
        ++pos_;
        return v;
      }
      while (true) {
        if (peek() != '"') fail("expected a string key");
        std::string key = parseString();
        expect(':');
        v.members.emplace_back(std::move(key), parseValue(depth + 1));
        const char sep = peek();
        ++pos_;
        if (sep == '}') break;
        if (sep != ',') fail("expected ',' or '}' in an object");
      }
    } else if (ch == '[') {
      v.type = Json::Type::Array;
      ++pos_;
      if (peek() == ']') {
        ++pos_;
        return v;
      }
      while (true) {
        v.items.push_back(parseValue(depth + 1));
        const char sep = peek();
        ++pos_;
        if (sep == ']') break;
        if (sep != ',') fail("expected ',' or ']' in an array");
      }
    } else if (ch == '"') {
      v.type = Json::Type::String;
      v.str = parseString();
    } else if (literal("true")) {
      v.type = Json::Type::Bool;
      v.boolean = true;
    } else if (literal("false")) {
      v.type = Json::Type::Bool;
    } else if (literal("null")) {
      v.type = Json::Type::Null;
    } else if (ch == '-' || (ch >= '0' && ch <= '9')) {
      v.type = Json::Type::Number;
      const char* begin = t_.c_str() + pos_;
      char* end = nullptr;
      v.num = std::strtod(begin, &end);
      if (end == begin) fail("bad number");
      pos_ += static_cast<std::size_t>(end - begin);
    } else {
      fail(std::string("unexpected character '") + ch + "'");
    }
    return v;
  }
  bool literal(const char* word) {
    const std::string w(word);
    if (t_.compare(pos_, w.size(), w) == 0) {
      pos_ += w.size();
      return true;
    }
    return false;
  }
  std::string parseString() {
    ++pos_;  // opening quote
    std::string out;
    while (true) {
      if (pos_ >= t_.size()) fail("unterminated string");
      const char ch = t_[pos_++];
      if (ch == '"') break;
      if (ch != '\\') {
        out += ch;
        continue;
      }
      if (pos_ >= t_.size()) fail("unterminated escape");
      const char esc = t_[pos_++];
      switch (esc) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          if (pos_ + 4 > t_.size()) fail("short \\u escape");
          const unsigned long cp = std::strtoul(t_.substr(pos_, 4).c_str(), nullptr, 16);
          pos_ += 4;
          // UTF-8 encode (surrogate pairs are kept as two 3-byte sequences; notes only).
          if (cp < 0x80) {
            out += static_cast<char>(cp);
          } else if (cp < 0x800) {
            out += static_cast<char>(0xC0 | (cp >> 6));
            out += static_cast<char>(0x80 | (cp & 0x3F));
          } else {
            out += static_cast<char>(0xE0 | (cp >> 12));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
          }
          break;
        }
        default: fail("bad escape");
      }
    }
    return out;
  }

  const std::string& t_;
  const std::string& source_;
  std::size_t pos_ = 0;
};

[[noreturn]] void badGeoJson(const std::string& source, const Json& at, const std::string& what) {
  throw IoError(source, static_cast<std::int64_t>(at.offset), "GeoJSON: " + what);
}

Polygon2 ringToPolygon(const Json& rings, const std::string& source) {
  if (rings.type != Json::Type::Array || rings.items.empty()) badGeoJson(source, rings, "polygon needs an array of rings");
  if (rings.items.size() > 1) badGeoJson(source, rings, "polygons with holes are not supported");
  const Json& ring = rings.items[0];
  if (ring.type != Json::Type::Array) badGeoJson(source, ring, "a ring must be an array of positions");
  std::vector<Eigen::Vector2d> vertices;
  for (const Json& p : ring.items) {
    if (p.type != Json::Type::Array || p.items.size() < 2 || p.items[0].type != Json::Type::Number ||
        p.items[1].type != Json::Type::Number)
      badGeoJson(source, p, "a position must be [x, y] numbers");
    vertices.emplace_back(p.items[0].num, p.items[1].num);
  }
  if (vertices.size() >= 2 && vertices.front() == vertices.back()) vertices.pop_back();  // closed ring
  return Polygon2(std::move(vertices));
}

void readFeature(const Json& f, const std::string& source, MapCorrections& out) {
  if (f.type != Json::Type::Object) badGeoJson(source, f, "a feature must be an object");
  const Json* props = f.find("properties");
  const Json* mode = props != nullptr ? props->find("mode") : nullptr;
  if (mode == nullptr || mode->type != Json::Type::String)
    badGeoJson(source, f, "feature without a string property 'mode'");
  CorrectionMode m = CorrectionMode::Unknown;
  try {
    m = correctionModeFromString(mode->str);
  } catch (const InvalidArgument& e) {
    badGeoJson(source, *mode, e.what());
  }
  std::string note;
  if (const Json* n = props->find("note"); n != nullptr && n->type == Json::Type::String) note = n->str;
  const Json* geometry = f.find("geometry");
  if (geometry == nullptr || geometry->type != Json::Type::Object) badGeoJson(source, f, "feature without a geometry");
  const Json* type = geometry->find("type");
  const Json* coords = geometry->find("coordinates");
  if (type == nullptr || coords == nullptr || type->type != Json::Type::String)
    badGeoJson(source, *geometry, "geometry needs 'type' and 'coordinates'");
  auto add = [&](const Json& rings) {
    Polygon2 polygon = ringToPolygon(rings, source);
    try {
      out.add(polygon, m, note);
    } catch (const InvalidArgument& e) {
      badGeoJson(source, rings, e.what());
    }
  };
  if (type->str == "Polygon") {
    add(*coords);
  } else if (type->str == "MultiPolygon") {
    if (coords->type != Json::Type::Array) badGeoJson(source, *coords, "MultiPolygon coordinates must be an array");
    for (const Json& part : coords->items) add(part);
  } else {
    badGeoJson(source, *type, "geometry type '" + type->str + "' is not Polygon or MultiPolygon");
  }
}

}  // namespace

std::string MapCorrections::toGeoJson() const {
  std::string s = "{\n\"type\": \"FeatureCollection\",\n\"name\": \"sylva_map_corrections\",\n\"features\": [";
  for (std::size_t i = 0; i < corrections_.size(); ++i) {
    const MapCorrection& c = corrections_[i];
    s += i == 0 ? "\n" : ",\n";
    s += "{\"type\": \"Feature\", \"properties\": {\"mode\": \"" + toString(c.mode) + "\", \"note\": \"" +
         jsonEscape(c.note) + "\"}, \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[";
    const auto& v = c.polygon.vertices();
    for (std::size_t k = 0; k <= v.size(); ++k) {  // GeoJSON rings are closed: repeat the first vertex
      const Eigen::Vector2d& p = v[k % v.size()];
      s += (k == 0 ? "[" : ", [") + number(p.x()) + ", " + number(p.y()) + "]";
    }
    s += "]]}}";
  }
  s += "\n]\n}\n";
  return s;
}

MapCorrections MapCorrections::fromGeoJson(const std::string& text, const std::string& source) {
  const Json doc = JsonParser(text, source).parseDocument();
  MapCorrections out;
  const Json* type = doc.find("type");
  if (doc.type != Json::Type::Object || type == nullptr || type->type != Json::Type::String)
    badGeoJson(source, doc, "top level must be an object with a 'type'");
  if (type->str == "FeatureCollection") {
    const Json* features = doc.find("features");
    if (features == nullptr || features->type != Json::Type::Array)
      badGeoJson(source, doc, "FeatureCollection without a 'features' array");
    for (const Json& f : features->items) readFeature(f, source, out);
  } else if (type->str == "Feature") {
    readFeature(doc, source, out);
  } else {
    badGeoJson(source, *type, "type '" + type->str + "' is not FeatureCollection or Feature");
  }
  return out;
}

void MapCorrections::save(const std::string& path) const { writeTextFile(path, toGeoJson()); }

MapCorrections MapCorrections::load(const std::string& path) { return fromGeoJson(readTextFile(path), path); }

}  // namespace sylva::mapping
