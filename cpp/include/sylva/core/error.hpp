#pragma once
// Error types of sylva. Expected outcomes (a plan that found no path, a tree that was
// not detected) are result structs with a status; exceptions are for bad input and
// broken invariants only. pybind11 maps InvalidArgument -> ValueError, IoError -> OSError.
#include <cstdint>
#include <stdexcept>
#include <string>

namespace sylva {

/// Base of every error sylva throws.
class Error : public std::runtime_error {
 public:
  /// An error with the given message (what()).
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A parameter, configuration field or input value is out of its domain.
class InvalidArgument : public Error {
 public:
  /// `message` names the parameter or field and says what is wrong with it.
  explicit InvalidArgument(const std::string& message) : Error(message) {}
};

/// A file could not be read or written, or its content is malformed. The message
/// names the file and, where it applies, the byte offset of the problem.
class IoError : public Error {
 public:
  /// The byte offset of an error that is not at a place in the file.
  static constexpr std::int64_t kNoOffset = -1;
  /// An error in `file` at `byte_offset` (what() is "file (byte offset N): what").
  IoError(const std::string& file, std::int64_t byte_offset, const std::string& what);
  /// An error in `file` not tied to a place in it (what() is "file: what").
  IoError(const std::string& file, const std::string& what) : IoError(file, kNoOffset, what) {}

  /// The file the error is about.
  const std::string& file() const noexcept { return file_; }
  /// Byte offset of the problem in the file, or kNoOffset when it does not apply.
  std::int64_t byteOffset() const noexcept { return byte_offset_; }

 private:
  std::string file_;
  std::int64_t byte_offset_;
};

/// Throws InvalidArgument with `message` unless `condition` holds. Used by validate().
inline void require(bool condition, const std::string& message) {
  if (!condition) throw InvalidArgument(message);
}

}  // namespace sylva
