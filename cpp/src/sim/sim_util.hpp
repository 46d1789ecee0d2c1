#pragma once
// Internal helpers of the sim module: a seeded RNG with portable distributions (the
// std:: distributions differ between standard libraries, which would break "same seed,
// same world" across platforms) and a minimal JSON writer.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "scene_index.hpp"
#include "sylva/core/config.hpp"

namespace sylva::sim {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(splitmix64(seed ^ 0xA5A5A5A5DEADBEEFull)) {}
  std::uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ull;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in (0, 1).
  double uniform() { return hashUniform(next()); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal() {
    const double u1 = uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  /// Exact Poisson sample: sum of Knuth samples of mean <= 16 (cheap for the means here).
  std::uint64_t poisson(double mean) {
    std::uint64_t total = 0;
    while (mean > 0.0) {
      const double part = std::min(mean, 16.0);
      mean -= part;
      const double limit = std::exp(-part);
      double p = uniform();
      while (p > limit) {
        ++total;
        p *= uniform();
      }
    }
    return total;
  }

 private:
  std::uint64_t state_;
};

inline std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

inline std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

template <class V>
std::string jsonVec(const V& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + jsonNumber(v[i]);
  return s + "]";
}

/// Writes a config's fields (visitFields) as a JSON object.
class JsonFieldWriter : public FieldVisitor {
 public:
  std::string text() const { return "{" + body_ + "}"; }
  void field(const char* name, double& v) override { add(name, jsonNumber(v)); }
  void field(const char* name, float& v) override { add(name, jsonNumber(static_cast<double>(v))); }
  void field(const char* name, int& v) override { add(name, std::to_string(v)); }
  void field(const char* name, std::int64_t& v) override { add(name, std::to_string(v)); }
  void field(const char* name, std::size_t& v) override { add(name, std::to_string(v)); }
  void field(const char* name, bool& v) override { add(name, v ? "true" : "false"); }
  void field(const char* name, std::string& v) override { add(name, jsonString(v)); }
  void field(const char* name, std::vector<double>& v) override {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + jsonNumber(v[i]);
    add(name, s + "]");
  }
  void section(const char* name, const std::function<void(FieldVisitor&)>& visit) override {
    JsonFieldWriter inner;
    visit(inner);
    add(name, inner.text());
  }

 private:
  void add(const char* name, const std::string& value) {
    if (!body_.empty()) body_ += ", ";
    body_ += jsonString(name) + ": " + value;
  }
  std::string body_;
};

}  // namespace sylva::sim
