"""Scenario: faults injected in the simulator. The mission recovers (blind grab of a tree
the detector misses, retry after an arm stall, skip or replan on a blocked path) or stops
safely (lost localization), and the log says what happened."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from mission_setup import events_of, stand  # noqa: E402
import numpy as np  # noqa: E402

from sylva import demo_mission as dm  # noqa: E402


def _run(tmp_path, name, faults, targets=None, **kw):
    world, grid, all_targets = stand()
    return dm.run_mission(world, grid, targets or all_targets[:1], str(tmp_path / name), faults=faults, seed=3, **kw)


def test_missed_tree_is_grabbed_blind_and_arm_stall_is_retried(tmp_path):
    world, grid, targets = stand()
    r = dm.run_mission(world, grid, targets, str(tmp_path / "a"), faults=["missed_tree:0", "arm_stall:1"], seed=3)
    assert r["status"] == "finished"
    o = {x["tree_id"]: x for x in r["outcomes"]}
    t1, t2 = targets[0]["id"], targets[1]["id"]
    # Missed by the detector: the paper's blind grab at the map position.
    assert not o[t1]["detected"]
    assert o[t1]["status"] == "grabbed_blind", o[t1]
    assert events_of(r, task="detect_tree", event="failed", tree=t1)
    # The arm stalled on the second tree: the grab failed, the arm retracted, the retry grabbed it.
    assert [f["kind"] for f in r["faults"]] == ["hidden_tree", "arm_stall"]
    assert events_of(r, task="grab_tree", event="failed", tree=t2)
    assert o[t2]["arm_attempts"] >= 2
    assert o[t2]["status"] in ("grabbed", "grabbed_blind"), o[t2]
    # The log on disk says the same.
    log = open(r["log_path"]).read()
    assert "grab_tree" in log and "failed" in log


def test_blocked_path_is_reported_and_the_mission_goes_on(tmp_path):
    r = _run(tmp_path, "b", ["obstacle:0"])
    assert r["status"] == "finished"  # recovered: replanned or skipped, never stuck
    assert r["faults"][0]["kind"] == "obstacle"
    failed = events_of(r, task="follow_path", event="failed")
    o = r["outcomes"][0]
    # The obstacle stopped the machine on its first path: tracking failed and the mission
    # replanned from where the machine stands and drove again (the obstacle pushed it onto
    # cells the map calls occupied: its own footprint is freed, HarvestPlanner::clearFootprint).
    assert failed, [(e["task"], e["event"]) for e in r["events"]]
    assert o["drive_attempts"] >= 2, o
    if o["status"] == "skipped":
        # The map does not hold the obstacle, so the last try may find no path around it.
        assert o["reason"] in ("tracking_failed", "no_plan"), o


def test_lost_localization_stops_the_machine_safely(tmp_path):
    # settle_s: the simulator keeps running 3 s after the stop, so the samples show where the
    # machine comes to rest (the mission itself ends at the stop, still decelerating).
    r = _run(tmp_path, "c", ["localization_dropout:0"], settle_s=3.0)
    assert r["status"] == "failed"
    assert r["localization"]["status"] == "lost"
    stop = events_of(r, task="mission", event="failed")
    assert stop and "machine fault (faults 0x100: localization lost)" in stop[-1]["detail"], stop[-1]
    assert r["outcomes"][0]["status"] == "pending"  # not claimed as grabbed
    # The summary (and the eval) give the pending tree the mission's failure as its reason.
    s = dm.summarize(r, [{"id": r["outcomes"][0]["tree_id"]}])
    assert s["mission_failure"].startswith("machine fault (faults 0x100: localization lost) at t = "), s
    assert s["trees"][0]["reason"] == "mission_failed" and s["trees"][0]["detail"] == s["mission_failure"]
    # The machine stands still after the stop: it moves less than 5 cm over the last second
    # of the true trajectory (samples every 0.2 s) ...
    traj = r["trajectory"]
    assert traj[-1, 0] - traj[-6, 0] >= 0.9
    assert abs(traj[-1, 1] - traj[-6, 1]) + abs(traj[-1, 2] - traj[-6, 2]) < 0.05
    # ... and it had been driving before (the stop is not trivially true).
    stop_t = stop[-1]["t"]
    before = traj[traj[:, 0] < stop_t]
    assert len(before) > 10 and np.hypot(*(before[-1, 1:3] - before[0, 1:3])) > 1.0
