#include "sylva/mission/async_action.hpp"

#include "sylva/core/error.hpp"

namespace sylva::mission {

const char* toString(TaskState state) {
  switch (state) {
    case TaskState::Idle: return "Idle";
    case TaskState::Requested: return "Requested";
    case TaskState::Acknowledged: return "Acknowledged";
    case TaskState::Succeeded: return "Succeeded";
    case TaskState::Failed: return "Failed";
    case TaskState::Cancelled: return "Cancelled";
  }
  return "?";
}

AsyncAction::AsyncAction(std::string name, std::shared_ptr<AsyncTask> task, AsyncActionConfig config)
    : TreeNode(std::move(name)), task_(std::move(task)), config_(config) {
  require(task_ != nullptr, "AsyncAction '" + this->name() + "': task must not be null");
  require(config_.ack_timeout_s > 0.0, "AsyncAction '" + this->name() + "': ack_timeout_s must be > 0");
  require(config_.task_timeout_s >= 0.0, "AsyncAction '" + this->name() + "': task_timeout_s must be >= 0");
}

void AsyncAction::onRestart() {
  requested_ = false;
  acknowledged_ = false;
  state_ = TaskState::Idle;
}

NodeStatus AsyncAction::fail(TickContext& ctx, std::string reason, bool cancel_task) {
  if (cancel_task) task_->cancel(ctx);
  last_failure_ = std::move(reason);
  return NodeStatus::Failure;
}

NodeStatus AsyncAction::onTick(TickContext& ctx) {
  if (!requested_) {
    requested_ = true;
    request_time_s_ = ctx.now_s;
    last_failure_.clear();
    task_->request(ctx);
  }
  state_ = task_->poll(ctx);
  switch (state_) {
    case TaskState::Succeeded:
      return NodeStatus::Success;
    case TaskState::Failed: {
      const std::string why = task_->failureReason();
      return fail(ctx, why.empty() ? "task failed" : why, false);
    }
    case TaskState::Cancelled:
      return fail(ctx, "task was cancelled by its subsystem", false);
    case TaskState::Acknowledged:
      if (!acknowledged_) {
        acknowledged_ = true;
        ack_time_s_ = ctx.now_s;
      }
      if (config_.task_timeout_s > 0.0 && ctx.now_s - ack_time_s_ > config_.task_timeout_s) {
        return fail(ctx, "task did not finish within " + std::to_string(config_.task_timeout_s) + " s", true);
      }
      return NodeStatus::Running;
    case TaskState::Idle:
    case TaskState::Requested:
      if (ctx.now_s - request_time_s_ > config_.ack_timeout_s) {
        return fail(ctx, "request not acknowledged within " + std::to_string(config_.ack_timeout_s) + " s", true);
      }
      return NodeStatus::Running;
  }
  return NodeStatus::Running;
}

void AsyncAction::onHalt(TickContext& ctx) {
  if (requested_) task_->cancel(ctx);
  requested_ = false;
  state_ = TaskState::Cancelled;
}

}  // namespace sylva::mission
