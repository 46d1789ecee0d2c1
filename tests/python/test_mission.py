"""Behavior trees with Python leaves, async tasks, mission logs and tree lists."""
import pytest

from sylva import mission
from sylva.mission import NodeStatus, TaskState

TREE = """
tree:
  type: Sequence
  name: grab
  children:
    - {type: Ready}
    - type: Retry
      attempts: 3
      child: {type: Plan, name: plan}
    - {type: Drive, name: drive, task_timeout_s: 50}
"""


class DriveTask:
    """Acknowledges at once and finishes 2 s after the request."""

    def __init__(self):
        self.t0 = None
        self.cancelled = False

    def request(self, now_s):
        self.t0 = now_s

    def poll(self, now_s):
        if self.t0 is None:
            return TaskState.IDLE
        return TaskState.SUCCEEDED if now_s - self.t0 >= 2.0 else TaskState.ACKNOWLEDGED

    def cancel(self, now_s):
        self.cancelled = True

    def failure_reason(self):
        return ""


def make_factory(plan_results):
    factory = mission.NodeFactory()
    factory.register_condition("Ready", lambda name, params: (lambda now: True))
    factory.register_action("Plan", lambda name, params: (lambda now: plan_results.pop(0)))
    factory.register_async("Drive", lambda name, params: DriveTask())
    return factory


def test_python_tree_runs_with_retry_and_async_task():
    plans = [NodeStatus.FAILURE, NodeStatus.SUCCESS]
    tree = make_factory(plans).build_tree(TREE, "test.yaml")
    events = []
    tree.set_observer(lambda name, typ, a, b, t: events.append((name, b, t)))
    t, status = 0.0, NodeStatus.RUNNING
    while status == NodeStatus.RUNNING and t < 20:
        status = tree.tick(t)
        t += 0.5
    assert status == NodeStatus.SUCCESS
    assert ("plan", NodeStatus.FAILURE, 0.0) in events
    assert ("drive", NodeStatus.SUCCESS, 2.5) in events  # requested at 0.5 s, takes 2 s
    assert tree.node_status("drive") == NodeStatus.SUCCESS


def test_async_task_without_methods_is_rejected():
    factory = mission.NodeFactory()
    factory.register_async("Bad", lambda name, params: object())
    with pytest.raises(ValueError, match="needs a method 'request"):
        factory.build_tree("tree: {type: Bad}\n")


def test_unknown_leaf_type_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown node type 'Fly'"):
        mission.NodeFactory().build_tree("tree: {type: Fly}\n", "m.yaml")


def test_mission_log_and_tree_list_round_trip(tmp_path):
    log = mission.MissionLog(str(tmp_path / "log.jsonl"))
    e = mission.MissionEvent()
    e.tree, e.task, e.event, e.time_s = "t1", "grab", mission.EVENT_TREE_GRABBED, 12.0
    log.record(e)
    events = mission.MissionLog.read(str(tmp_path / "log.jsonl"))
    assert mission.progress_from_events(events).finished("t1")
    trees = [mission.TargetTree("a", 1.0, 2.0, 0.3), mission.TargetTree("b", 3.0, 4.0)]
    path = str(tmp_path / "trees.geojson")
    mission.save_tree_list(path, trees)
    back = mission.load_tree_list(path)
    assert [t.id for t in back] == ["a", "b"]
    assert back[0].dbh_m == pytest.approx(0.3)
    rule = mission.TreeSelectionRule()
    rule.min_dbh_m = 0.2
    assert [t.id for t in mission.select_trees(back, rule)] == ["a"]
