"""Scenario (CI): the main job in a reduced form. ``sylva demo`` on a 30 x 30 m alley stand
with 2 trees: maps, detections, the mission on the MuJoCo machine, the report."""
import json
import os
import subprocess
import sys


def test_reduced_demo_grabs_the_trees_and_writes_the_report(tmp_path):
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "sylva", "demo", "-o", str(out), "--trees", "2", "--size", "30",
           "--resolution", "0.2", "--clutter", "low", "--seed", "3"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    # Progress is printed as it goes.
    for stage in ("1/5", "2/5", "3/5", "4/5", "5/5", "follow_path", "grab_tree"):
        assert stage in p.stderr, stage
    s = json.loads((out / "summary.json").read_text())
    assert s["mission_status"] == "finished"
    assert s["trees_selected"] == 2
    assert s["trees_grabbed"] >= 1, s["trees"]
    assert s["trees_grabbed"] + s["trees_skipped"] == 2
    for t in s["trees"]:
        assert t["machine_time_s"] > 10.0  # drive + scan + arm takes machine time
        assert 0.0 < t["compute_time_s"] < t["machine_time_s"]
        # The machine's step (MuJoCo physics, estimator) and the LiDAR ray casting are timed
        # apart from the mission's computing; the scan task reads scans, so both are > 0.
        assert t["machine_step_time_s"] > 0.0 and t["sensor_time_s"] > 0.0, t
        assert t["compute_by_task_s"].get("grab_tree", 0.0) > 0.0, t
        if t["status"] in ("grabbed", "grabbed_blind"):
            # Measured: the gripper point (the simulator's true base pose and joint readings)
            # to the TRUE stem axis of the target tree at the gripper's height, when the
            # gripper closed. The target is 0.1 m; this stand gives about 0.043 m
            # (seed 3, ArmPlanner + ArmController); the arm controller settles within 0.05 m
            # of its goal, the rest is the detection and the state estimate.
            assert t["true_axis_error_m"] is not None and t["true_axis_error_m"] < 0.1, t
            # And the mission's own figure (to its grasp target, from the pose estimate).
            assert t["grasp_error_m"] is not None and t["grasp_error_m"] < 0.1, t
    assert s["mapping"]["accuracy"]["ground_rmse_m"] < 0.2
    # The trees were detected on sylva detect's path: its parameter choices and diagnosis.
    assert s["detection"]["trees"] > 10 and s["detection"]["warnings"] == [], s["detection"]
    assert any(c.startswith("ground") for c in s["detection"]["choices"]), s["detection"]
    # Mission log: JSON lines with every task.
    lines = (out / "mission_log.jsonl").read_text().splitlines()
    tasks = {json.loads(l)["task"] for l in lines}
    assert {"plan_approach", "follow_path", "scan_tree", "grab_tree"} <= tasks
    # Every plan is in the log with its path (the report draws them).
    planned = [json.loads(l) for l in lines if json.loads(l)["event"] == "path_planned"]
    assert planned and all(";" in e["detail"] and e["values"]["length_m"] > 0.0 for e in planned)
    # Report: HTML referencing pictures that exist (self-contained folder).
    html = (out / "report.html").read_text()
    for png in ("maps_overview.png", "detections.png", "paths.png", "arm.png", "timeline.png"):
        assert png in html and (out / png).stat().st_size > 10000, png
    for f in ("elevation.tif", "occupancy.png", "map.sylvamap", "map_summary.json", "mapping_cloud.las"):
        assert (out / f).exists(), f


def test_bad_options_fail_with_a_clear_message(tmp_path):
    p = subprocess.run([sys.executable, "-m", "sylva", "demo", "-o", str(tmp_path), "--trees", "0"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "--trees" in p.stderr


def test_a_stand_without_a_valid_start_reports_why_with_summary_and_report(tmp_path):
    # A uniform stand at 0.3 trees/m^2 leaves no spot for a 6.2 x 2.4 m machine to stand on
    # and drive out of: the demo says so, and still writes its summary and report.
    out = tmp_path / "dense"
    p = subprocess.run([sys.executable, "-m", "sylva", "demo", "-o", str(out), "--scenario", "uniform", "--density", "0.3",
                        "--size", "20", "--resolution", "0.2", "--clutter", "low", "--seed", "2"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 3, p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["mission_status"] == "not_started"
    assert "no valid start pose" in s["not_started_reason"], s["not_started_reason"]
    assert s["start"]["check"]["reason"] in ("in_collision", "boxed_in"), s["start"]
    assert "no valid start pose" in (out / "report.html").read_text()
