#pragma once
// Configuration structs and YAML. Every component takes one config struct with in-class
// defaults; the struct lists its fields once in visitFields(FieldVisitor&), and the
// generic loader/dumper here turns that into YAML both ways. yaml-cpp stays private.
//
//   struct MyConfig {
//     double resolution_m = 0.1;  // paper Sec. 5.1
//     void visitFields(FieldVisitor& v) { v.field("resolution_m", resolution_m); }
//     void validate() const { require(resolution_m > 0, "MyConfig.resolution_m must be > 0"); }
//   };
//   MyConfig c = configFromYaml<MyConfig>(text);
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace sylva {

class FieldVisitor {
 public:
  virtual ~FieldVisitor() = default;
  virtual void field(const char* name, double& value) = 0;
  virtual void field(const char* name, float& value) = 0;
  virtual void field(const char* name, int& value) = 0;
  virtual void field(const char* name, std::int64_t& value) = 0;
  virtual void field(const char* name, std::size_t& value) = 0;
  virtual void field(const char* name, bool& value) = 0;
  virtual void field(const char* name, std::string& value) = 0;
  virtual void field(const char* name, std::vector<double>& value) = 0;
  /// A nested config: `visit` lists the nested struct's fields.
  virtual void section(const char* name, const std::function<void(FieldVisitor&)>& visit) = 0;

  /// Nested config struct with its own visitFields.
  template <class C>
  void nested(const char* name, C& config) {
    section(name, [&config](FieldVisitor& v) { config.visitFields(v); });
  }
};

/// Reads YAML text into the fields `visit` lists. Keys not listed are an error (a typo in
/// a config must not be silently ignored); missing keys keep their defaults. Errors
/// are InvalidArgument naming `source`, the key path and the line.
void loadYamlFields(const std::string& yaml_text, const std::string& source,
                    const std::function<void(FieldVisitor&)>& visit);
/// Writes the fields `visit` lists as YAML.
std::string dumpYamlFields(const std::function<void(FieldVisitor&)>& visit);
/// Reads a whole file into a string; IoError if it cannot be read.
std::string readTextFile(const std::string& path);
/// Writes a string to a file; IoError if it cannot be written.
void writeTextFile(const std::string& path, const std::string& text);

template <class C>
C configFromYaml(const std::string& yaml_text, const std::string& source = "<yaml>") {
  C config;
  loadYamlFields(yaml_text, source, [&config](FieldVisitor& v) { config.visitFields(v); });
  config.validate();
  return config;
}

template <class C>
std::string configToYaml(const C& config) {
  C copy = config;  // visitFields takes a mutable reference for both directions.
  return dumpYamlFields([&copy](FieldVisitor& v) { copy.visitFields(v); });
}

template <class C>
C loadConfigFile(const std::string& path) {
  return configFromYaml<C>(readTextFile(path), path);
}

template <class C>
void saveConfigFile(const C& config, const std::string& path) {
  writeTextFile(path, configToYaml(config));
}

}  // namespace sylva
