#include <gtest/gtest.h>

#include <memory>

#include "sylva/core/error.hpp"
#include "sylva/mission/async_action.hpp"
#include "sylva/mission/tree_loader.hpp"

using namespace sylva;
using namespace sylva::mission;

namespace {

/// A subsystem task driven by time: acknowledges `ack_after_s` after the request and
/// finishes `run_s` after that with `result`.
class TimedTask : public AsyncTask {
 public:
  TimedTask(double ack_after_s, double run_s, TaskState result)
      : ack_after_s_(ack_after_s), run_s_(run_s), result_(result) {}
  void request(TickContext& ctx) override {
    ++requests;
    t0_ = ctx.now_s;
    active_ = true;
  }
  TaskState poll(TickContext& ctx) override {
    if (!active_) return TaskState::Idle;
    const double dt = ctx.now_s - t0_;
    if (dt < ack_after_s_) return TaskState::Requested;
    if (dt < ack_after_s_ + run_s_) return TaskState::Acknowledged;
    return result_;
  }
  void cancel(TickContext&) override {
    ++cancels;
    active_ = false;
  }
  std::string failureReason() const override { return "planner found no path"; }
  int requests = 0;
  int cancels = 0;

 private:
  double ack_after_s_, run_s_;
  TaskState result_;
  double t0_ = 0.0;
  bool active_ = false;
};

}  // namespace

TEST(AsyncAction, HandshakeThenSuccess) {
  auto task = std::make_shared<TimedTask>(0.5, 2.0, TaskState::Succeeded);
  BehaviorTree tree(std::make_unique<AsyncAction>("plan", task));
  EXPECT_EQ(tree.tick(0.0), NodeStatus::Running);
  EXPECT_EQ(tree.tick(0.6), NodeStatus::Running);
  EXPECT_EQ(tree.tick(2.4), NodeStatus::Running);
  EXPECT_EQ(tree.tick(2.6), NodeStatus::Success);
  EXPECT_EQ(task->requests, 1);
}

TEST(AsyncAction, MissingAcknowledgeFailsAndCancels) {
  auto task = std::make_shared<TimedTask>(5.0, 1.0, TaskState::Succeeded);
  auto node = std::make_unique<AsyncAction>("scan", task, AsyncActionConfig{1.0, 0.0});
  AsyncAction* raw = node.get();
  BehaviorTree tree(std::move(node));
  EXPECT_EQ(tree.tick(0.0), NodeStatus::Running);
  EXPECT_EQ(tree.tick(1.5), NodeStatus::Failure);
  EXPECT_EQ(task->cancels, 1);
  EXPECT_NE(raw->lastFailure().find("not acknowledged"), std::string::npos);
}

TEST(AsyncAction, TaskTimeoutAndFailureReason) {
  auto slow = std::make_shared<TimedTask>(0.0, 100.0, TaskState::Succeeded);
  BehaviorTree t1(std::make_unique<AsyncAction>("drive", slow, AsyncActionConfig{1.0, 10.0}));
  EXPECT_EQ(t1.tick(0.0), NodeStatus::Running);
  EXPECT_EQ(t1.tick(5.0), NodeStatus::Running);
  EXPECT_EQ(t1.tick(10.5), NodeStatus::Failure);
  EXPECT_EQ(slow->cancels, 1);

  auto failing = std::make_shared<TimedTask>(0.0, 1.0, TaskState::Failed);
  auto node = std::make_unique<AsyncAction>("plan", failing);
  AsyncAction* raw = node.get();
  BehaviorTree t2(std::move(node));
  t2.tick(0.0);
  EXPECT_EQ(t2.tick(2.0), NodeStatus::Failure);
  EXPECT_EQ(raw->lastFailure(), "planner found no path");
}

TEST(AsyncAction, HaltCancelsTheTask) {
  auto task = std::make_shared<TimedTask>(0.0, 100.0, TaskState::Succeeded);
  BehaviorTree tree(std::make_unique<AsyncAction>("arm", task));
  tree.tick(0.0);
  tree.halt(1.0);
  EXPECT_EQ(task->cancels, 1);
}

namespace {
NodeFactory testFactory(int* built) {
  NodeFactory f;
  f.registerLeaf("Succeed", [built](const std::string& name, const NodeParams& p) {
    ++*built;
    const int ticks = paramInt(p, "ticks", 1, name);
    auto left = std::make_shared<int>(ticks);
    return std::make_unique<Action>(name, [left](TickContext&) {
      return --*left > 0 ? NodeStatus::Running : NodeStatus::Success;
    });
  });
  f.registerLeaf("Fail", [](const std::string& name, const NodeParams&) {
    return std::make_unique<Action>(name, [](TickContext&) { return NodeStatus::Failure; });
  });
  return f;
}
}  // namespace

TEST(TreeLoader, BuildsControlDecoratorsLeavesAndSubtrees) {
  int built = 0;
  const NodeFactory f = testFactory(&built);
  const std::string yaml = R"(
tree:
  type: Sequence
  name: harvest
  children:
    - {type: Succeed, name: next_tree}
    - type: Fallback
      children:
        - {type: Fail, name: plan_fast}
        - type: Retry
          attempts: 2
          child: {type: SubTree, id: approach}
subtrees:
  approach:
    type: Timeout
    timeout_s: 100
    child: {type: Succeed, name: drive, ticks: 3}
)";
  BehaviorTree tree(f.buildFromYaml(yaml, "mission.yaml"));
  EXPECT_EQ(built, 2);
  EXPECT_NE(tree.find("drive"), nullptr);
  NodeStatus s = NodeStatus::Running;
  int ticks = 0;
  while (s == NodeStatus::Running && ticks < 10) s = tree.tick(ticks++);
  EXPECT_EQ(s, NodeStatus::Success);
  EXPECT_EQ(ticks, 3);
}

TEST(TreeLoader, ErrorsNameSourceLineAndProblem) {
  int built = 0;
  const NodeFactory f = testFactory(&built);
  auto expectError = [&f](const std::string& yaml, const std::string& needle) {
    try {
      f.buildFromYaml(yaml, "bad.yaml");
      ADD_FAILURE() << "accepted: " << yaml;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
    }
  };
  expectError("tree:\n  type: Sequense\n  children: [{type: Fail}]\n", "unknown node type 'Sequense'");
  expectError("tree:\n  type: Sequence\n  children: []\n", "non-empty 'children'");
  expectError("tree:\n  type: Retry\n  attempts: two\n  child: {type: Fail}\n", "not an integer");
  expectError("tree:\n  type: Retry\n  attempts: 0\n  child: {type: Fail}\n", "attempts must be >= 1");
  expectError("tree:\n  type: Timeout\n  child: {type: Fail}\n", "needs 'timeout_s'");
  expectError("tree:\n  type: SubTree\n  id: x\n", "no subtree 'x'");
  expectError("tree: {type: SubTree, id: a}\nsubtrees:\n  a: {type: SubTree, id: a}\n", "includes itself");
  expectError("tree: {type: Fail}\nextra: 1\n", "unexpected top-level key 'extra'");
  expectError("tree:\n  type: Sequence\n  childs: [{type: Fail}]\n", "unexpected key 'childs'");
  expectError("nothing: 1\n", "top-level 'tree'");
  expectError("tree: [\n", "not valid YAML");
  expectError("tree:\n  type: Sequence\n  children:\n    - {type: Fail}\n    - {type: Nope}\n", "line 5");
  EXPECT_THROW(NodeFactory().registerLeaf("Sequence", [](const std::string&, const NodeParams&) {
    return std::unique_ptr<TreeNode>();
  }), InvalidArgument);
}
