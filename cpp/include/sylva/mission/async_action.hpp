#pragma once
// Asynchronous actions with the request / acknowledge handshake the paper's state
// machine used with its subsystems (Sec. 4): the tree sends a request, the subsystem
// acknowledges that it accepted and started the task, and later reports completion.
// A request that is not acknowledged in time, or a task that runs too long, fails.
#include <memory>
#include <string>

#include "sylva/mission/behavior_tree.hpp"

namespace sylva::mission {

/// The state of a subsystem task in the request / acknowledge handshake.
enum class TaskState {
  Idle,          ///< not requested
  Requested,     ///< requested, not yet acknowledged
  Acknowledged,  ///< accepted and started by the subsystem
  Succeeded,     ///< finished, succeeded
  Failed,        ///< finished, failed (failureReason() says why)
  Cancelled      ///< cancelled by the tree
};
/// "Idle", "Requested", "Acknowledged", "Succeeded", "Failed" or "Cancelled".
const char* toString(TaskState state);

/// A subsystem task (planning, path tracking, scanning, arm motion). None of the
/// methods may block: work happens elsewhere (another thread, the simulator step) or
/// in small increments inside poll().
class AsyncTask {
 public:
  virtual ~AsyncTask() = default;
  /// Asks the subsystem to start the task (the task is then Requested).
  virtual void request(TickContext& ctx) = 0;
  /// The task's state now; called every tick while it is requested or running.
  virtual TaskState poll(TickContext& ctx) = 0;
  /// Stops the task (the tree was halted or a timeout expired).
  virtual void cancel(TickContext& ctx) = 0;
  /// Why the task failed (empty if it did not).
  virtual std::string failureReason() const { return {}; }
};

/// The timeouts of an AsyncAction's handshake (machine time, s).
struct AsyncActionConfig {
  double ack_timeout_s = 1.0;   ///< a subsystem must acknowledge within this (machine) time
  double task_timeout_s = 0.0;  ///< 0: no limit on the task's duration
};

/// A behavior-tree leaf that runs an AsyncTask: Running while the task is requested or
/// runs, Success or Failure when it ends, Failure when a timeout expires.
class AsyncAction : public TreeNode {
 public:
  /// Throws InvalidArgument for a null task, ack_timeout_s <= 0 or task_timeout_s < 0.
  AsyncAction(std::string name, std::shared_ptr<AsyncTask> task, AsyncActionConfig config = {});
  const char* typeName() const override { return "AsyncAction"; }
  /// Why the last run failed: the task's reason, or the handshake timeout.
  const std::string& lastFailure() const { return last_failure_; }
  /// The task's state at the last tick.
  TaskState taskState() const { return state_; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onHalt(TickContext& ctx) override;
  void onRestart() override;

 private:
  NodeStatus fail(TickContext& ctx, std::string reason, bool cancel_task);

  std::shared_ptr<AsyncTask> task_;
  AsyncActionConfig config_;
  bool requested_ = false;
  bool acknowledged_ = false;
  double request_time_s_ = 0.0;
  double ack_time_s_ = 0.0;
  TaskState state_ = TaskState::Idle;
  std::string last_failure_;
};

}  // namespace sylva::mission
