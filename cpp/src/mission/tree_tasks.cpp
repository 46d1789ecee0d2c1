// The tree bookkeeping of the grab sequence: take the next unfinished tree (step 1), close
// it as grabbed (step 9) or skipped with the last failure's reason.
#include "mission_task.hpp"

namespace sylva::mission {
namespace {

class NextTreeTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    if (!m_.order_ready) m_.computeOrder();
    for (std::size_t idx : m_.order) {
      if (m_.outcomes[idx].done()) continue;
      m_.current = static_cast<int>(idx);
      m_.tree_start_s = m_.now_s;
      m_.resetTreeData();
      TreeOutcome& t = m_.outcomes[idx];
      // A tree taken again after an operator stop keeps its counters but restarts its clock.
      t.detail.clear();
      values_["x_m"] = t.position_m.x();
      values_["y_m"] = t.position_m.y();
      m_.emit(m_.event("tree", "tree_started"));
      return TaskState::Succeeded;
    }
    reason_ = "no tree left";
    return TaskState::Failed;
  }
};

class TreeDoneTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    m_.finishTree(m_.blind ? TreeStatus::GrabbedBlind : TreeStatus::Grabbed, "");
    return TaskState::Succeeded;
  }
};

class SkipTreeTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    if (m_.tree() == nullptr) return TaskState::Succeeded;
    m_.finishTree(TreeStatus::Skipped, m_.failure_reason.empty() ? "failed" : m_.failure_reason);
    return TaskState::Succeeded;
  }
};

}  // namespace

std::shared_ptr<MissionTask> makeTreeTask(HarvestMission::Impl& m, const std::string& type) {
  if (type == "next_tree") return std::make_shared<NextTreeTask>(m, type);
  if (type == "tree_done") return std::make_shared<TreeDoneTask>(m, type);
  if (type == "skip_tree") return std::make_shared<SkipTreeTask>(m, type);
  return nullptr;
}

}  // namespace sylva::mission
