#pragma once
// CPU-time clocks (POSIX). A planner's time budget in the paper is CPU time (Algorithm 2:
// "while t_cpu < T_max"): on a shared machine wall time also counts the time the thread
// waited for a core, so a wall budget gives fewer iterations the higher the load.
#include <pthread.h>
#include <time.h>

namespace sylva {

namespace detail {
inline double clockSeconds(clockid_t clock) {
  timespec ts{};
  if (clock_gettime(clock, &ts) != 0) return 0.0;
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace detail

/// CPU time consumed so far by the calling thread [s].
inline double threadCpuSeconds() { return detail::clockSeconds(CLOCK_THREAD_CPUTIME_ID); }
/// CPU time consumed so far by all threads of the process [s].
inline double processCpuSeconds() { return detail::clockSeconds(CLOCK_PROCESS_CPUTIME_ID); }

/// Stopwatch on the CPU time of the thread that created it. It stays bound to that thread:
/// reading it from another thread (e.g. a termination-condition checker) still gives the
/// creating thread's CPU time, through its clock id.
class ThreadCpuStopwatch {
 public:
  ThreadCpuStopwatch() {
    if (pthread_getcpuclockid(pthread_self(), &clock_) != 0) clock_ = CLOCK_THREAD_CPUTIME_ID;
    reset();
  }
  /// Restarts the measurement from now.
  void reset() { start_ = detail::clockSeconds(clock_); }
  /// CPU time (s) of the creating thread since construction or the last reset().
  double elapsedSeconds() const { return detail::clockSeconds(clock_) - start_; }

 private:
  clockid_t clock_ = CLOCK_THREAD_CPUTIME_ID;
  double start_ = 0.0;
};

}  // namespace sylva
