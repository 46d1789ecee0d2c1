"""Scenario: a mission interrupted after its first tree is restarted; it resumes from the
mission log and finishes the remaining trees only."""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from mission_setup import stand  # noqa: E402
from sylva import demo_mission as dm  # noqa: E402


def test_restart_resumes_and_finishes_the_remaining_trees(tmp_path):
    world, grid, targets = stand()
    out = str(tmp_path / "m")
    first = dm.run_mission(world, grid, targets, out, stop_after_trees=1, seed=3)
    assert first["status"] == "interrupted"
    done_first = [o["tree_id"] for o in first["outcomes"] if o["status"] != "pending"]
    assert done_first == [targets[0]["id"]]
    lines_before = len(open(first["log_path"]).read().splitlines())

    second = dm.run_mission(world, grid, targets, out, resume=True, seed=3)
    assert second["status"] == "finished"
    # The finished tree is not redone: no task of it in the second run.
    assert not [e for e in second["events"] if e["tree"] == targets[0]["id"] and e["event"] == "started"]
    assert [e for e in second["events"] if e["tree"] == targets[1]["id"] and e["event"] == "started"]
    o = {x["tree_id"]: x for x in second["outcomes"]}
    assert o[targets[1]["id"]]["status"] in ("grabbed", "grabbed_blind", "skipped")
    # One log across both runs, appended.
    lines = open(second["log_path"]).read().splitlines()
    assert len(lines) > lines_before
    assert any("resumed" in json.loads(l).get("detail", "") for l in lines)
