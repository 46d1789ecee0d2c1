#include "sylva/mission/behavior_tree.hpp"

#include <sstream>

#include "sylva/core/error.hpp"

namespace sylva::mission {

const char* toString(NodeStatus status) {
  switch (status) {
    case NodeStatus::Idle: return "Idle";
    case NodeStatus::Running: return "Running";
    case NodeStatus::Success: return "Success";
    case NodeStatus::Failure: return "Failure";
  }
  return "?";
}

// ---- TreeNode -------------------------------------------------------------------

NodeStatus TreeNode::tick(TickContext& ctx) {
  if (status_ != NodeStatus::Running) onRestart();
  const NodeStatus result = onTick(ctx);
  if (result == NodeStatus::Idle) {
    throw Error("behavior tree node '" + name_ + "' (" + typeName() + ") returned Idle from a tick");
  }
  setStatus(ctx, result);
  return result;
}

void TreeNode::halt(TickContext& ctx) {
  if (status_ != NodeStatus::Running) return;
  onHalt(ctx);
  setStatus(ctx, NodeStatus::Idle);
}

void TreeNode::addChild(std::unique_ptr<TreeNode> child) {
  require(child != nullptr, "behavior tree node '" + name_ + "': child must not be null");
  children_.push_back(std::move(child));
}

void TreeNode::onHalt(TickContext& ctx) { haltChildren(ctx); }

void TreeNode::haltChildren(TickContext& ctx, std::size_t from) {
  for (std::size_t i = from; i < children_.size(); ++i) children_[i]->halt(ctx);
}

void TreeNode::setStatus(TickContext& ctx, NodeStatus status) {
  if (status == status_) return;
  const NodeStatus previous = status_;
  status_ = status;
  if (ctx.observer != nullptr && *ctx.observer) (*ctx.observer)(*this, previous, status, ctx.now_s);
}

// ---- control nodes -----------------------------------------------------------------

NodeStatus Sequence::onTick(TickContext& ctx) {
  while (current_ < children_.size()) {
    const NodeStatus s = children_[current_]->tick(ctx);
    if (s == NodeStatus::Running) return s;
    if (s == NodeStatus::Failure) {
      current_ = 0;
      return s;
    }
    ++current_;
  }
  current_ = 0;
  return NodeStatus::Success;
}

void Sequence::onHalt(TickContext& ctx) {
  haltChildren(ctx);
  current_ = 0;
}

NodeStatus ReactiveSequence::onTick(TickContext& ctx) {
  for (std::size_t i = 0; i < children_.size(); ++i) {
    const NodeStatus s = children_[i]->tick(ctx);
    if (s == NodeStatus::Running) {
      haltChildren(ctx, i + 1);
      return s;
    }
    if (s == NodeStatus::Failure) {
      haltChildren(ctx, i + 1);
      return s;
    }
  }
  return NodeStatus::Success;
}

NodeStatus Fallback::onTick(TickContext& ctx) {
  while (current_ < children_.size()) {
    const NodeStatus s = children_[current_]->tick(ctx);
    if (s == NodeStatus::Running) return s;
    if (s == NodeStatus::Success) {
      current_ = 0;
      return s;
    }
    ++current_;
  }
  current_ = 0;
  return NodeStatus::Failure;
}

void Fallback::onHalt(TickContext& ctx) {
  haltChildren(ctx);
  current_ = 0;
}

NodeStatus ReactiveFallback::onTick(TickContext& ctx) {
  for (std::size_t i = 0; i < children_.size(); ++i) {
    const NodeStatus s = children_[i]->tick(ctx);
    if (s == NodeStatus::Running || s == NodeStatus::Success) {
      haltChildren(ctx, i + 1);
      return s;
    }
  }
  return NodeStatus::Failure;
}

NodeStatus Parallel::onTick(TickContext& ctx) {
  const int n = static_cast<int>(children_.size());
  require(threshold_ >= 1 && threshold_ <= n, "Parallel '" + name() + "': success_threshold " +
                                                  std::to_string(threshold_) + " must be in [1, " +
                                                  std::to_string(n) + "]");
  if (done_.size() != children_.size()) done_.assign(children_.size(), NodeStatus::Idle);
  int successes = 0;
  int failures = 0;
  for (std::size_t i = 0; i < children_.size(); ++i) {
    if (done_[i] != NodeStatus::Success && done_[i] != NodeStatus::Failure) done_[i] = children_[i]->tick(ctx);
    successes += done_[i] == NodeStatus::Success ? 1 : 0;
    failures += done_[i] == NodeStatus::Failure ? 1 : 0;
  }
  if (successes >= threshold_) {
    haltChildren(ctx);
    return NodeStatus::Success;
  }
  if (failures > n - threshold_) {
    haltChildren(ctx);
    return NodeStatus::Failure;
  }
  return NodeStatus::Running;
}

// ---- decorators -------------------------------------------------------------------

TreeNode& Decorator::child() {
  if (children_.size() != 1) {
    throw InvalidArgument(std::string(typeName()) + " '" + name() + "' needs exactly one child, has " +
                          std::to_string(children_.size()));
  }
  return *children_.front();
}

Retry::Retry(std::string name, int attempts) : Decorator(std::move(name)), attempts_(attempts) {
  require(attempts >= 1, "Retry '" + this->name() + "': attempts must be >= 1, got " + std::to_string(attempts));
}

NodeStatus Retry::onTick(TickContext& ctx) {
  const NodeStatus s = child().tick(ctx);
  if (s != NodeStatus::Failure) return s;
  ++attempt_;
  // The next attempt starts on the next tick, so time passes between attempts.
  return attempt_ >= attempts_ ? NodeStatus::Failure : NodeStatus::Running;
}

Timeout::Timeout(std::string name, double timeout_s) : Decorator(std::move(name)), timeout_s_(timeout_s) {
  require(timeout_s > 0.0, "Timeout '" + this->name() + "': timeout_s must be > 0");
}

NodeStatus Timeout::onTick(TickContext& ctx) {
  if (!started_) {
    started_ = true;
    start_s_ = ctx.now_s;
  }
  const NodeStatus s = child().tick(ctx);
  if (s == NodeStatus::Running && ctx.now_s - start_s_ >= timeout_s_) {
    child().halt(ctx);
    return NodeStatus::Failure;
  }
  return s;
}

NodeStatus Repeat::onTick(TickContext& ctx) {
  const NodeStatus s = child().tick(ctx);
  if (s == NodeStatus::Running) return s;
  if (s == NodeStatus::Failure) return count_ < 0 ? NodeStatus::Success : NodeStatus::Failure;
  ++done_;
  if (count_ >= 0 && done_ >= count_) return NodeStatus::Success;
  return NodeStatus::Running;  // the next repetition starts on the next tick
}

NodeStatus Inverter::onTick(TickContext& ctx) {
  const NodeStatus s = child().tick(ctx);
  if (s == NodeStatus::Success) return NodeStatus::Failure;
  if (s == NodeStatus::Failure) return NodeStatus::Success;
  return s;
}

NodeStatus ForceSuccess::onTick(TickContext& ctx) {
  const NodeStatus s = child().tick(ctx);
  return s == NodeStatus::Running ? s : NodeStatus::Success;
}

NodeStatus ForceFailure::onTick(TickContext& ctx) {
  const NodeStatus s = child().tick(ctx);
  return s == NodeStatus::Running ? s : NodeStatus::Failure;
}

// ---- leaves ----------------------------------------------------------------------

Condition::Condition(std::string name, Predicate predicate)
    : TreeNode(std::move(name)), predicate_(std::move(predicate)) {
  require(static_cast<bool>(predicate_), "Condition '" + this->name() + "': predicate must be set");
}

NodeStatus Condition::onTick(TickContext& ctx) {
  return predicate_(ctx) ? NodeStatus::Success : NodeStatus::Failure;
}

Action::Action(std::string name, TickFunction tick, HaltFunction on_halt)
    : TreeNode(std::move(name)), tick_(std::move(tick)), halt_(std::move(on_halt)) {
  require(static_cast<bool>(tick_), "Action '" + this->name() + "': tick function must be set");
}

NodeStatus Action::onTick(TickContext& ctx) { return tick_(ctx); }

void Action::onHalt(TickContext& ctx) {
  if (halt_) halt_(ctx);
}

// ---- BehaviorTree ------------------------------------------------------------------

BehaviorTree::BehaviorTree(std::unique_ptr<TreeNode> root) : root_(std::move(root)) {
  require(root_ != nullptr, "BehaviorTree: root must not be null");
}

NodeStatus BehaviorTree::tick(double now_s) {
  TickContext ctx{now_s, &blackboard_, &observer_};
  return root_->tick(ctx);
}

void BehaviorTree::halt(double now_s) {
  TickContext ctx{now_s, &blackboard_, &observer_};
  root_->halt(ctx);
}

namespace {
void describeNode(const TreeNode& node, int depth, std::ostringstream& out) {
  out << std::string(static_cast<std::size_t>(2 * depth), ' ') << node.typeName() << " '" << node.name() << "' ["
      << toString(node.status()) << "]\n";
  for (const auto& c : node.children()) describeNode(*c, depth + 1, out);
}
const TreeNode* findNode(const TreeNode& node, const std::string& name) {
  if (node.name() == name) return &node;
  for (const auto& c : node.children()) {
    if (const TreeNode* found = findNode(*c, name)) return found;
  }
  return nullptr;
}
}  // namespace

std::string BehaviorTree::describe() const {
  std::ostringstream out;
  describeNode(*root_, 0, out);
  return out.str();
}

const TreeNode* BehaviorTree::find(const std::string& name) const { return findNode(*root_, name); }

}  // namespace sylva::mission
