#pragma once
// Real-time helpers for the bus loop. On a loaded machine the 100 Hz loop keeps its period
// only with a real-time scheduling class (SCHED_FIFO) and locked memory; both need
// CAP_SYS_NICE / CAP_IPC_LOCK (or root) and report false otherwise (the loop still runs).
namespace sylva::hardware {

/// Puts the calling thread into SCHED_FIFO with `priority` (1..99). False if not permitted.
bool setThreadRealtimePriority(int priority) noexcept;
/// mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the loop. False if not permitted.
bool lockProcessMemory() noexcept;

}  // namespace sylva::hardware
