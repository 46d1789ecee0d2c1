#include "sylva/core/config.hpp"

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "sylva/core/error.hpp"

namespace sylva {
namespace {

std::string where(const std::string& source, const std::string& path, const YAML::Node& node) {
  std::string s = source + ": '" + path + "'";
  const YAML::Mark mark = node.Mark();
  if (mark.line >= 0) s += " (line " + std::to_string(mark.line + 1) + ")";
  return s;
}

class YamlReader final : public FieldVisitor {
 public:
  YamlReader(YAML::Node node, std::string source, std::string prefix)
      : node_(std::move(node)), source_(std::move(source)), prefix_(std::move(prefix)) {}

  void field(const char* name, double& value) override { read(name, value); }
  void field(const char* name, float& value) override { read(name, value); }
  void field(const char* name, int& value) override { read(name, value); }
  void field(const char* name, std::int64_t& value) override { read(name, value); }
  void field(const char* name, std::size_t& value) override {
    std::int64_t v = static_cast<std::int64_t>(value);
    read(name, v);
    if (v < 0) throw InvalidArgument(where(source_, prefix_ + name, node_[name]) + " must not be negative");
    value = static_cast<std::size_t>(v);
  }
  void field(const char* name, bool& value) override { read(name, value); }
  void field(const char* name, std::string& value) override { read(name, value); }
  void field(const char* name, std::vector<double>& value) override { read(name, value); }
  void section(const char* name, const std::function<void(FieldVisitor&)>& visit) override {
    seen_.insert(name);
    const YAML::Node sub = node_[name];
    if (!sub) return;
    if (!sub.IsMap()) throw InvalidArgument(where(source_, prefix_ + name, sub) + " must be a mapping");
    YamlReader reader(sub, source_, prefix_ + name + ".");
    visit(reader);
    reader.checkUnknownKeys();
  }

  void checkUnknownKeys() const {
    for (const auto& kv : node_) {
      const std::string key = kv.first.as<std::string>();
      if (seen_.count(key) == 0) {
        throw InvalidArgument(where(source_, prefix_ + key, kv.first) + " is not a known configuration key");
      }
    }
  }

 private:
  template <class T>
  void read(const char* name, T& value) {
    seen_.insert(name);
    const YAML::Node sub = node_[name];
    if (!sub) return;
    try {
      value = sub.as<T>();
    } catch (const YAML::Exception&) {
      throw InvalidArgument(where(source_, prefix_ + name, sub) + " has a value of the wrong type");
    }
  }

  YAML::Node node_;
  std::string source_;
  std::string prefix_;
  std::set<std::string> seen_;
};

class YamlWriter final : public FieldVisitor {
 public:
  explicit YamlWriter(YAML::Emitter& out) : out_(out) {}
  void field(const char* name, double& value) override { write(name, value); }
  void field(const char* name, float& value) override { write(name, value); }
  void field(const char* name, int& value) override { write(name, value); }
  void field(const char* name, std::int64_t& value) override { write(name, value); }
  void field(const char* name, std::size_t& value) override { write(name, static_cast<std::uint64_t>(value)); }
  void field(const char* name, bool& value) override { write(name, value); }
  void field(const char* name, std::string& value) override { write(name, value); }
  void field(const char* name, std::vector<double>& value) override {
    out_ << YAML::Key << name << YAML::Value << YAML::Flow << value;
  }
  void section(const char* name, const std::function<void(FieldVisitor&)>& visit) override {
    out_ << YAML::Key << name << YAML::Value << YAML::BeginMap;
    visit(*this);
    out_ << YAML::EndMap;
  }

 private:
  template <class T>
  void write(const char* name, const T& value) {
    out_ << YAML::Key << name << YAML::Value << value;
  }
  YAML::Emitter& out_;
};

}  // namespace

void loadYamlFields(const std::string& yaml_text, const std::string& source,
                    const std::function<void(FieldVisitor&)>& visit) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw InvalidArgument(source + ": not valid YAML: " + e.what());
  }
  if (!root || root.IsNull()) return;  // an empty document keeps every default
  if (!root.IsMap()) throw InvalidArgument(source + ": the configuration must be a YAML mapping");
  YamlReader reader(root, source, "");
  visit(reader);
  reader.checkUnknownKeys();
}

std::string dumpYamlFields(const std::function<void(FieldVisitor&)>& visit) {
  YAML::Emitter out;
  out.SetDoublePrecision(std::numeric_limits<double>::max_digits10);
  out.SetFloatPrecision(std::numeric_limits<float>::max_digits10);
  out << YAML::BeginMap;
  YamlWriter writer(out);
  visit(writer);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

std::string readTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open file for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw IoError(path, "read failed");
  return ss.str();
}

void writeTextFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw IoError(path, "cannot open file for writing");
  out << text;
  if (!out) throw IoError(path, "write failed");
}

}  // namespace sylva
