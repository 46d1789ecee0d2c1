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

/// What a config struct's visitFields() calls once per field: the YAML loader sets the
/// value from the key `name`, the dumper writes it. The key is the field's name, units
/// included (`resolution_m`).
class FieldVisitor {
 public:
  virtual ~FieldVisitor() = default;
  virtual void field(const char* name, double& value) = 0;               ///< a real number
  virtual void field(const char* name, float& value) = 0;                ///< a real number (single precision)
  virtual void field(const char* name, int& value) = 0;                  ///< an integer
  virtual void field(const char* name, std::int64_t& value) = 0;         ///< a 64-bit integer (seeds, ids)
  virtual void field(const char* name, std::size_t& value) = 0;          ///< a count
  virtual void field(const char* name, bool& value) = 0;                 ///< true / false
  virtual void field(const char* name, std::string& value) = 0;          ///< a string (names, modes, paths)
  virtual void field(const char* name, std::vector<double>& value) = 0;  ///< a YAML sequence of numbers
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

/// A config struct `C` from YAML text (loadYamlFields, then C::validate()); errors name `source`.
template <class C>
C configFromYaml(const std::string& yaml_text, const std::string& source = "<yaml>") {
  C config;
  loadYamlFields(yaml_text, source, [&config](FieldVisitor& v) { config.visitFields(v); });
  config.validate();
  return config;
}

/// YAML text of every field of a config struct (loads back with configFromYaml).
template <class C>
std::string configToYaml(const C& config) {
  C copy = config;  // visitFields takes a mutable reference for both directions.
  return dumpYamlFields([&copy](FieldVisitor& v) { copy.visitFields(v); });
}

/// A config struct `C` from a YAML file; IoError if it cannot be read, InvalidArgument if invalid.
template <class C>
C loadConfigFile(const std::string& path) {
  return configFromYaml<C>(readTextFile(path), path);
}

/// Writes a config struct to a YAML file; IoError if it cannot be written.
template <class C>
void saveConfigFile(const C& config, const std::string& path) {
  writeTextFile(path, configToYaml(config));
}

}  // namespace sylva
