#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/mission/behavior_tree.hpp"

using namespace sylva;
using namespace sylva::mission;

namespace {

/// A leaf that plays back a script of statuses, one per tick, and counts halts.
struct Script {
  std::vector<NodeStatus> statuses;
  std::size_t next = 0;
  int ticks = 0;
  int halts = 0;
};

std::unique_ptr<TreeNode> scripted(const std::string& name, std::shared_ptr<Script> s) {
  return std::make_unique<Action>(
      name,
      [s](TickContext&) {
        ++s->ticks;
        const NodeStatus st = s->statuses[std::min(s->next, s->statuses.size() - 1)];
        ++s->next;
        return st;
      },
      [s](TickContext&) { ++s->halts; });
}

std::shared_ptr<Script> script(std::vector<NodeStatus> st) {
  auto s = std::make_shared<Script>();
  s->statuses = std::move(st);
  return s;
}

constexpr NodeStatus R = NodeStatus::Running;
constexpr NodeStatus S = NodeStatus::Success;
constexpr NodeStatus F = NodeStatus::Failure;

}  // namespace

TEST(Sequence, ResumesAtRunningChildWithoutRetickingEarlierOnes) {
  auto a = script({S});
  auto b = script({R, R, S});
  auto seq = std::make_unique<Sequence>("seq");
  seq->addChild(scripted("a", a));
  seq->addChild(scripted("b", b));
  BehaviorTree tree(std::move(seq));
  EXPECT_EQ(tree.tick(0), R);
  EXPECT_EQ(tree.tick(1), R);
  EXPECT_EQ(tree.tick(2), S);
  EXPECT_EQ(a->ticks, 1);
  EXPECT_EQ(b->ticks, 3);
}

TEST(Sequence, FailureStopsAndRestartsFromFirstChild) {
  auto a = script({S});
  auto b = script({F, S});
  auto seq = std::make_unique<Sequence>("seq");
  seq->addChild(scripted("a", a));
  seq->addChild(scripted("b", b));
  BehaviorTree tree(std::move(seq));
  EXPECT_EQ(tree.tick(0), F);
  EXPECT_EQ(tree.tick(1), S);
  EXPECT_EQ(a->ticks, 2);
}

TEST(ReactiveSequence, ConditionFailureHaltsRunningAction) {
  bool ok = true;
  auto action = script({R});
  auto seq = std::make_unique<ReactiveSequence>("guarded");
  seq->addChild(std::make_unique<Condition>("ok", [&ok](TickContext&) { return ok; }));
  seq->addChild(scripted("drive", action));
  BehaviorTree tree(std::move(seq));
  EXPECT_EQ(tree.tick(0), R);
  EXPECT_EQ(tree.tick(1), R);
  ok = false;
  EXPECT_EQ(tree.tick(2), F);
  EXPECT_EQ(action->halts, 1);
  EXPECT_EQ(action->ticks, 2);
}

TEST(Fallback, TriesNextChildOnFailure) {
  auto a = script({F});
  auto b = script({R, S});
  auto fb = std::make_unique<Fallback>("fb");
  fb->addChild(scripted("a", a));
  fb->addChild(scripted("b", b));
  BehaviorTree tree(std::move(fb));
  EXPECT_EQ(tree.tick(0), R);
  EXPECT_EQ(tree.tick(1), S);
  EXPECT_EQ(a->ticks, 1);  // not re-ticked while b runs
}

TEST(ReactiveFallback, HigherPriorityChildPreemptsRunningOne) {
  bool stop = false;
  auto work = script({R});
  auto fb = std::make_unique<ReactiveFallback>("fb");
  fb->addChild(std::make_unique<Condition>("stop", [&stop](TickContext&) { return stop; }));
  fb->addChild(scripted("work", work));
  BehaviorTree tree(std::move(fb));
  EXPECT_EQ(tree.tick(0), R);
  stop = true;
  EXPECT_EQ(tree.tick(1), S);
  EXPECT_EQ(work->halts, 1);
}

TEST(Retry, RetriesOnNextTicksThenGivesUp) {
  auto a = script({F, F, F, F});
  auto retry = std::make_unique<Retry>("retry", 3);
  retry->addChild(scripted("a", a));
  BehaviorTree tree(std::move(retry));
  EXPECT_EQ(tree.tick(0), R);
  EXPECT_EQ(tree.tick(1), R);
  EXPECT_EQ(tree.tick(2), F);
  EXPECT_EQ(a->ticks, 3);
  auto b = script({F, S});
  auto retry2 = std::make_unique<Retry>("retry2", 3);
  retry2->addChild(scripted("b", b));
  BehaviorTree tree2(std::move(retry2));
  EXPECT_EQ(tree2.tick(0), R);
  EXPECT_EQ(tree2.tick(1), S);
  EXPECT_THROW(Retry("bad", 0), InvalidArgument);
}

TEST(Timeout, UsesTickTimeAndHaltsChild) {
  auto a = script({R});
  auto to = std::make_unique<Timeout>("to", 5.0);
  to->addChild(scripted("a", a));
  BehaviorTree tree(std::move(to));
  EXPECT_EQ(tree.tick(100.0), R);
  EXPECT_EQ(tree.tick(104.9), R);
  EXPECT_EQ(tree.tick(105.0), F);
  EXPECT_EQ(a->halts, 1);
  // A new run starts a new timer.
  EXPECT_EQ(tree.tick(200.0), R);
}

TEST(Repeat, CountedAndUntilFailure) {
  auto a = script({S, S, S});
  auto rep = std::make_unique<Repeat>("rep", 3);
  rep->addChild(scripted("a", a));
  BehaviorTree tree(std::move(rep));
  EXPECT_EQ(tree.tick(0), R);
  EXPECT_EQ(tree.tick(1), R);
  EXPECT_EQ(tree.tick(2), S);
  auto b = script({S, S, F});
  auto loop = std::make_unique<Repeat>("loop", -1);
  loop->addChild(scripted("b", b));
  BehaviorTree tree2(std::move(loop));
  EXPECT_EQ(tree2.tick(0), R);
  EXPECT_EQ(tree2.tick(1), R);
  EXPECT_EQ(tree2.tick(2), S);
}

TEST(Parallel, ThresholdAndEarlyFailure) {
  auto a = script({R, S});
  auto b = script({R, R, S});
  auto par = std::make_unique<Parallel>("par", 2);
  par->addChild(scripted("a", a));
  par->addChild(scripted("b", b));
  BehaviorTree tree(std::move(par));
  EXPECT_EQ(tree.tick(0), R);
  EXPECT_EQ(tree.tick(1), R);
  EXPECT_EQ(tree.tick(2), S);
  EXPECT_EQ(a->ticks, 2);  // finished children are not re-ticked
  auto c = script({F});
  auto d = script({R});
  auto par2 = std::make_unique<Parallel>("par2", 2);
  par2->addChild(scripted("c", c));
  par2->addChild(scripted("d", d));
  BehaviorTree tree2(std::move(par2));
  EXPECT_EQ(tree2.tick(0), F);
  EXPECT_EQ(d->halts, 1);
}

TEST(Decorators, InverterAndForce) {
  auto inv = std::make_unique<Inverter>("inv");
  inv->addChild(scripted("a", script({S})));
  EXPECT_EQ(BehaviorTree(std::move(inv)).tick(0), F);
  auto fs = std::make_unique<ForceSuccess>("fs");
  fs->addChild(scripted("a", script({F})));
  EXPECT_EQ(BehaviorTree(std::move(fs)).tick(0), S);
  auto ff = std::make_unique<ForceFailure>("ff");
  ff->addChild(scripted("a", script({S})));
  EXPECT_EQ(BehaviorTree(std::move(ff)).tick(0), F);
  auto empty = std::make_unique<Inverter>("empty");
  EXPECT_THROW(BehaviorTree(std::move(empty)).tick(0), InvalidArgument);
}

TEST(BehaviorTree, ObserverSeesEveryTransitionWithTime) {
  auto seq = std::make_unique<Sequence>("root");
  seq->addChild(scripted("a", script({R, S})));
  BehaviorTree tree(std::move(seq));
  std::vector<std::string> events;
  tree.setObserver([&events](const TreeNode& n, NodeStatus from, NodeStatus to, double t) {
    events.push_back(n.name() + ":" + toString(from) + "->" + toString(to) + "@" + std::to_string(static_cast<int>(t)));
  });
  tree.tick(1);
  tree.tick(2);
  ASSERT_EQ(events.size(), 4u);
  EXPECT_EQ(events[0], "a:Idle->Running@1");
  EXPECT_EQ(events[1], "root:Idle->Running@1");
  EXPECT_EQ(events[2], "a:Running->Success@2");
  EXPECT_EQ(events[3], "root:Running->Success@2");
  EXPECT_NE(tree.describe().find("Sequence 'root' [Success]"), std::string::npos);
  EXPECT_NE(tree.find("a"), nullptr);
  EXPECT_EQ(tree.find("zzz"), nullptr);
}

TEST(BehaviorTree, HaltStopsRunningLeaves) {
  auto a = script({R});
  auto seq = std::make_unique<Sequence>("root");
  seq->addChild(scripted("a", a));
  BehaviorTree tree(std::move(seq));
  tree.tick(0);
  tree.halt(1);
  EXPECT_EQ(a->halts, 1);
  EXPECT_EQ(tree.status(), NodeStatus::Idle);
}

TEST(Blackboard, TypedAccess) {
  Blackboard bb;
  bb.set("n", 3);
  bb.set<std::string>("s", "x");
  EXPECT_EQ(bb.get<int>("n"), 3);
  EXPECT_THROW(bb.get<double>("n"), InvalidArgument);
  EXPECT_THROW(bb.get<int>("missing"), InvalidArgument);
  EXPECT_EQ(bb.getOr<int>("missing", 7), 7);
  EXPECT_TRUE(bb.has("s"));
}
