#pragma once
// A small behavior-tree engine (no behavior-tree library is packaged in Debian 12).
//
// Semantics follow the common definitions (Colledanchise & Ogren; BehaviorTree.CPP):
// a tick returns Running, Success or Failure. Control nodes: Sequence and Fallback
// remember the running child and resume there; their Reactive variants re-tick from
// the first child every tick and halt a running later child when an earlier one
// changes the outcome. Decorators: Retry, Timeout, Repeat, Inverter, ForceSuccess,
// ForceFailure. Time comes from the tick context (machine time in the simulator),
// never from the wall clock, so missions replay deterministically.
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sylva/mission/blackboard.hpp"

namespace sylva::mission {

/// The status of a node after a tick (Idle: not ticked since it was created or halted).
enum class NodeStatus {
  Idle,     ///< not started, or halted
  Running,  ///< the work goes on: tick again
  Success,  ///< finished, succeeded
  Failure   ///< finished, failed
};
/// "Idle", "Running", "Success" or "Failure".
const char* toString(NodeStatus status);

class TreeNode;

/// Called on every status change of any node: (node, previous, new, time).
using StatusObserver = std::function<void(const TreeNode&, NodeStatus, NodeStatus, double)>;

/// What a tick passes down the tree: the time, the shared blackboard and the observer.
struct TickContext {
  double now_s = 0.0;                     ///< current (machine) time (s)
  Blackboard* blackboard = nullptr;       ///< the tree's blackboard (the nodes' shared data)
  const StatusObserver* observer = nullptr;  ///< called on every status change, or null
};

/// A node of a behavior tree: a name, a status and its children. Subclasses implement onTick().
class TreeNode {
 public:
  /// A node named `name` (shown in describe(), the log and the observer's events).
  explicit TreeNode(std::string name) : name_(std::move(name)) {}
  virtual ~TreeNode() = default;
  TreeNode(const TreeNode&) = delete;
  TreeNode& operator=(const TreeNode&) = delete;

  /// Ticks the node once and records its status. A node that had finished starts anew.
  NodeStatus tick(TickContext& ctx);
  /// Stops a running node (and its running descendants); its status becomes Idle.
  void halt(TickContext& ctx);

  /// The status of the last tick (Idle before the first and after halt()).
  NodeStatus status() const { return status_; }
  /// The node's name.
  const std::string& name() const { return name_; }
  /// The node's kind, e.g. "Sequence" or "Retry".
  virtual const char* typeName() const = 0;
  /// The children, in tick order.
  const std::vector<std::unique_ptr<TreeNode>>& children() const { return children_; }
  /// Appends a child (ticked after the others). Throws InvalidArgument for a null child.
  void addChild(std::unique_ptr<TreeNode> child);

 protected:
  /// The node's own tick: Running, Success or Failure (Idle is an error).
  virtual NodeStatus onTick(TickContext& ctx) = 0;
  /// Called by halt() while Running; default halts the children.
  virtual void onHalt(TickContext& ctx);
  /// Called when a finished node is ticked again (reset per-run state here).
  virtual void onRestart() {}
  /// Halts the running children from index `from` on.
  void haltChildren(TickContext& ctx, std::size_t from = 0);
  /// Records a new status and tells the observer when it changed.
  void setStatus(TickContext& ctx, NodeStatus status);

  std::vector<std::unique_ptr<TreeNode>> children_;  ///< owned, in tick order

 private:
  std::string name_;
  NodeStatus status_ = NodeStatus::Idle;
};

// ---- control nodes -------------------------------------------------------------

/// Ticks its children in order until one fails (Failure) or all succeed (Success);
/// resumes at the running child on the next tick.
class Sequence : public TreeNode {
 public:
  using TreeNode::TreeNode;
  const char* typeName() const override { return "Sequence"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onHalt(TickContext& ctx) override;
  void onRestart() override { current_ = 0; }

 private:
  std::size_t current_ = 0;
};

/// A Sequence that re-ticks from the first child every tick and halts a running later
/// child when an earlier one fails.
class ReactiveSequence : public TreeNode {
 public:
  using TreeNode::TreeNode;
  const char* typeName() const override { return "ReactiveSequence"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

/// Ticks its children in order until one succeeds (Success) or all fail (Failure);
/// resumes at the running child on the next tick.
class Fallback : public TreeNode {
 public:
  using TreeNode::TreeNode;
  const char* typeName() const override { return "Fallback"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onHalt(TickContext& ctx) override;
  void onRestart() override { current_ = 0; }

 private:
  std::size_t current_ = 0;
};

/// A Fallback that re-ticks from the first child every tick and halts a running later
/// child when an earlier one succeeds.
class ReactiveFallback : public TreeNode {
 public:
  using TreeNode::TreeNode;
  const char* typeName() const override { return "ReactiveFallback"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

/// Ticks every child each tick; Success once `success_threshold` children succeeded,
/// Failure once success can no longer be reached. Finished children are not re-ticked.
class Parallel : public TreeNode {
 public:
  /// Needs `success_threshold` successes, 1 to the number of children (checked at each
  /// tick: InvalidArgument otherwise).
  Parallel(std::string name, int success_threshold) : TreeNode(std::move(name)), threshold_(success_threshold) {}
  const char* typeName() const override { return "Parallel"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onRestart() override { done_.clear(); }

 private:
  int threshold_;
  std::vector<NodeStatus> done_;
};

// ---- decorators (exactly one child) -------------------------------------------------

/// A node with exactly one child that changes its outcome.
class Decorator : public TreeNode {
 public:
  using TreeNode::TreeNode;

 protected:
  /// The one child; throws InvalidArgument unless there is exactly one.
  TreeNode& child();
};

/// Re-runs a failing child up to `attempts` times in all (the retry starts on the next
/// tick, so time advances between attempts). Reports how many attempts were used.
class Retry : public Decorator {
 public:
  /// Throws InvalidArgument unless attempts >= 1.
  Retry(std::string name, int attempts);
  const char* typeName() const override { return "Retry"; }
  /// Attempts started in the current (or last) run.
  int attemptsUsed() const { return attempt_; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onRestart() override { attempt_ = 0; }

 private:
  int attempts_;
  int attempt_ = 0;
};

/// Fails (and halts the child) when the child runs longer than `timeout_s` of tick time.
class Timeout : public Decorator {
 public:
  /// Throws InvalidArgument unless timeout_s > 0 (s of tick time).
  Timeout(std::string name, double timeout_s);
  const char* typeName() const override { return "Timeout"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onRestart() override { started_ = false; }

 private:
  double timeout_s_;
  double start_s_ = 0.0;
  bool started_ = false;
};

/// Runs the child `count` times (count < 0: until it fails, then Success) — the loop
/// "for every tree". A failing child makes a counted Repeat fail.
class Repeat : public Decorator {
 public:
  /// `count` runs of the child; a negative count repeats until the child fails.
  Repeat(std::string name, int count) : Decorator(std::move(name)), count_(count) {}
  const char* typeName() const override { return "Repeat"; }
  /// Successful runs of the child so far in this run.
  int completed() const { return done_; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onRestart() override { done_ = 0; }

 private:
  int count_;
  int done_ = 0;
};

/// Success when the child fails, Failure when it succeeds (Running passes through).
class Inverter : public Decorator {
 public:
  using Decorator::Decorator;
  const char* typeName() const override { return "Inverter"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

/// Success when the child finishes, whatever its outcome (Running passes through).
class ForceSuccess : public Decorator {
 public:
  using Decorator::Decorator;
  const char* typeName() const override { return "ForceSuccess"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

/// Failure when the child finishes, whatever its outcome (Running passes through).
class ForceFailure : public Decorator {
 public:
  using Decorator::Decorator;
  const char* typeName() const override { return "ForceFailure"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

// ---- leaves -------------------------------------------------------------------

/// A synchronous check: Success when the predicate holds, Failure otherwise.
class Condition : public TreeNode {
 public:
  /// The check, called on the ticking thread.
  using Predicate = std::function<bool(TickContext&)>;
  /// Throws InvalidArgument for an empty predicate.
  Condition(std::string name, Predicate predicate);
  const char* typeName() const override { return "Condition"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;

 private:
  Predicate predicate_;
};

/// An action given as a function returning the status (Running for multi-tick work);
/// `on_halt` is called if the action is halted while running.
class Action : public TreeNode {
 public:
  /// The action's work per tick: Running, Success or Failure.
  using TickFunction = std::function<NodeStatus(TickContext&)>;
  /// Called when the running action is halted (cancel the work here).
  using HaltFunction = std::function<void(TickContext&)>;
  /// Throws InvalidArgument for an empty tick function; on_halt may be empty.
  Action(std::string name, TickFunction tick, HaltFunction on_halt = {});
  const char* typeName() const override { return "Action"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onHalt(TickContext& ctx) override;

 private:
  TickFunction tick_;
  HaltFunction halt_;
};

/// The whole tree: root, blackboard, observer.
class BehaviorTree {
 public:
  /// Throws InvalidArgument for a null root.
  explicit BehaviorTree(std::unique_ptr<TreeNode> root);
  /// Ticks the root once at time `now_s` (machine time, s) and returns its status.
  NodeStatus tick(double now_s);
  /// Halts the running nodes at time `now_s` (s); the root becomes Idle.
  void halt(double now_s);
  /// The root's status.
  NodeStatus status() const { return root_->status(); }
  /// The blackboard every node of the tree shares.
  Blackboard& blackboard() { return blackboard_; }
  /// The root node.
  const TreeNode& root() const { return *root_; }
  /// Sets the function called on every status change (replaces the previous one).
  void setObserver(StatusObserver observer) { observer_ = std::move(observer); }
  /// Indented listing of the nodes with their statuses (for logs and debugging).
  std::string describe() const;
  /// The first node (depth-first) with this name, or nullptr.
  const TreeNode* find(const std::string& name) const;

 private:
  std::unique_ptr<TreeNode> root_;
  Blackboard blackboard_;
  StatusObserver observer_;
};

}  // namespace sylva::mission
