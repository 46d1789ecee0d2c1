#pragma once
/// @file
/// printf-style formatting into a std::string, for the sentences the library writes for
/// people (a cloud profile's evidence, the parameters chosen from the data and why, warnings).
#include <cstdarg>
#include <cstddef>
#include <cstdio>
#include <string>

namespace sylva {

/// `fmt` with its arguments as std::vsnprintf formats them (the compiler checks them against
/// `fmt`), the whole text however long.
__attribute__((format(printf, 1, 2))) inline std::string format(const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  va_list again;
  va_copy(again, args);
  char buf[256];
  const int n = std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  std::string out;
  if (n < 0) {
    va_end(again);
    return out;
  }
  if (static_cast<std::size_t>(n) < sizeof buf) {
    va_end(again);
    return std::string(buf, static_cast<std::size_t>(n));
  }
  out.resize(static_cast<std::size_t>(n) + 1);
  std::vsnprintf(out.data(), out.size(), fmt, again);
  va_end(again);
  out.resize(static_cast<std::size_t>(n));
  return out;
}

}  // namespace sylva
