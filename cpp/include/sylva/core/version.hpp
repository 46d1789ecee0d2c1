#pragma once
#include <string>

namespace sylva {
/// The SDK version, "MAJOR.MINOR.PATCH".
std::string version();
}  // namespace sylva
