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

enum class NodeStatus { Idle, Running, Success, Failure };
const char* toString(NodeStatus status);

class TreeNode;

/// Called on every status change of any node: (node, previous, new, time).
using StatusObserver = std::function<void(const TreeNode&, NodeStatus, NodeStatus, double)>;

struct TickContext {
  double now_s = 0.0;           ///< current (machine) time
  Blackboard* blackboard = nullptr;
  const StatusObserver* observer = nullptr;
};

class TreeNode {
 public:
  explicit TreeNode(std::string name) : name_(std::move(name)) {}
  virtual ~TreeNode() = default;
  TreeNode(const TreeNode&) = delete;
  TreeNode& operator=(const TreeNode&) = delete;

  /// Ticks the node once and records its status. A node that had finished starts anew.
  NodeStatus tick(TickContext& ctx);
  /// Stops a running node (and its running descendants); its status becomes Idle.
  void halt(TickContext& ctx);

  NodeStatus status() const { return status_; }
  const std::string& name() const { return name_; }
  virtual const char* typeName() const = 0;
  const std::vector<std::unique_ptr<TreeNode>>& children() const { return children_; }
  void addChild(std::unique_ptr<TreeNode> child);

 protected:
  virtual NodeStatus onTick(TickContext& ctx) = 0;
  /// Called by halt() while Running; default halts the children.
  virtual void onHalt(TickContext& ctx);
  /// Called when a finished node is ticked again (reset per-run state here).
  virtual void onRestart() {}
  void haltChildren(TickContext& ctx, std::size_t from = 0);
  void setStatus(TickContext& ctx, NodeStatus status);

  std::vector<std::unique_ptr<TreeNode>> children_;

 private:
  std::string name_;
  NodeStatus status_ = NodeStatus::Idle;
};

// ---- control nodes -------------------------------------------------------------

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

class ReactiveSequence : public TreeNode {
 public:
  using TreeNode::TreeNode;
  const char* typeName() const override { return "ReactiveSequence"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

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

class Decorator : public TreeNode {
 public:
  using TreeNode::TreeNode;

 protected:
  TreeNode& child();
};

/// Re-runs a failing child up to `attempts` times in all (the retry starts on the next
/// tick, so time advances between attempts). Reports how many attempts were used.
class Retry : public Decorator {
 public:
  Retry(std::string name, int attempts);
  const char* typeName() const override { return "Retry"; }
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
  Repeat(std::string name, int count) : Decorator(std::move(name)), count_(count) {}
  const char* typeName() const override { return "Repeat"; }
  int completed() const { return done_; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
  void onRestart() override { done_ = 0; }

 private:
  int count_;
  int done_ = 0;
};

class Inverter : public Decorator {
 public:
  using Decorator::Decorator;
  const char* typeName() const override { return "Inverter"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

class ForceSuccess : public Decorator {
 public:
  using Decorator::Decorator;
  const char* typeName() const override { return "ForceSuccess"; }

 protected:
  NodeStatus onTick(TickContext& ctx) override;
};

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
  using Predicate = std::function<bool(TickContext&)>;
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
  using TickFunction = std::function<NodeStatus(TickContext&)>;
  using HaltFunction = std::function<void(TickContext&)>;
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
  explicit BehaviorTree(std::unique_ptr<TreeNode> root);
  NodeStatus tick(double now_s);
  void halt(double now_s);
  NodeStatus status() const { return root_->status(); }
  Blackboard& blackboard() { return blackboard_; }
  const TreeNode& root() const { return *root_; }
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
