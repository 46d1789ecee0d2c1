#include "sylva/hardware/realtime.hpp"

#if defined(__linux__)
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#endif

namespace sylva::hardware {

bool setThreadRealtimePriority(int priority) noexcept {
#if defined(__linux__)
  if (priority < 1 || priority > 99) return false;
  sched_param p{};
  p.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
#else
  (void)priority;
  return false;
#endif
}

bool lockProcessMemory() noexcept {
#if defined(__linux__)
  return mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
#else
  return false;
#endif
}

}  // namespace sylva::hardware
