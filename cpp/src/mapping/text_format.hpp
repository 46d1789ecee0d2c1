#pragma once
// printf-style formatting into a std::string, for the sentences the mapping module writes
// for people (profile evidence, parameter choices, map warnings). Internal.
#include <cstdarg>
#include <cstdio>
#include <string>

namespace sylva::mapping::detail {

__attribute__((format(printf, 1, 2))) inline std::string format(const char* fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

}  // namespace sylva::mapping::detail
