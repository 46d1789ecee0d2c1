#include "sylva/core/error.hpp"

namespace sylva {
namespace {
std::string formatIoMessage(const std::string& file, std::int64_t offset, const std::string& what) {
  std::string message = file;
  if (offset != IoError::kNoOffset) message += " (byte offset " + std::to_string(offset) + ")";
  return message + ": " + what;
}
}  // namespace

IoError::IoError(const std::string& file, std::int64_t byte_offset, const std::string& what)
    : Error(formatIoMessage(file, byte_offset, what)), file_(file), byte_offset_(byte_offset) {}

}  // namespace sylva
