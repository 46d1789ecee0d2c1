#pragma once
// Blackboard: the typed key-value store that behavior-tree nodes share (the next tree,
// the planned path, the detected trunk, ...).
#include <any>
#include <map>
#include <string>
#include <typeinfo>
#include <vector>

#include "sylva/core/error.hpp"

namespace sylva::mission {

/// A map from names to values of any type, shared by the nodes of one behavior tree.
class Blackboard {
 public:
  /// Stores `value` under `key`, replacing what was there (of any type).
  template <class T>
  void set(const std::string& key, T value) {
    values_[key] = std::move(value);
  }
  /// Whether `key` has a value.
  bool has(const std::string& key) const { return values_.count(key) != 0; }
  /// Removes `key` (nothing if it has no value).
  void erase(const std::string& key) { values_.erase(key); }
  /// Removes every value.
  void clear() { values_.clear(); }

  /// The value of `key`; InvalidArgument if it is missing or of another type.
  template <class T>
  const T& get(const std::string& key) const {
    auto it = values_.find(key);
    if (it == values_.end()) throw InvalidArgument("Blackboard: no entry '" + key + "'");
    const T* value = std::any_cast<T>(&it->second);
    if (value == nullptr) {
      throw InvalidArgument("Blackboard: entry '" + key + "' holds " + it->second.type().name() + ", not " +
                            typeid(T).name());
    }
    return *value;
  }
  /// The value of `key`, or `fallback` if it is missing or of another type.
  template <class T>
  T getOr(const std::string& key, T fallback) const {
    auto it = values_.find(key);
    if (it == values_.end()) return fallback;
    const T* value = std::any_cast<T>(&it->second);
    return value != nullptr ? *value : fallback;
  }
  /// The keys with a value, sorted.
  std::vector<std::string> keys() const {
    std::vector<std::string> k;
    for (const auto& kv : values_) k.push_back(kv.first);
    return k;
  }

 private:
  std::map<std::string, std::any> values_;
};

}  // namespace sylva::mission
