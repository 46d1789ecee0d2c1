"""Scenario (CI): the mission on a stand sylva::sim did not make, run as a user runs it:
``sylva sim standgen`` writes a stand (the demo's 40 m, standgen's own density, terrain, forms
and scan), ``sylva demo --stand`` maps its cloud.las as ``sylva map`` does, detects its trees
as ``sylva detect`` does, simulates the world of its stems.csv / ground_truth.json /
terrain.asc, starts where the library's start search puts it and grabs the trees the library's
selection chose, scored against the true axes of stems.csv. Reduced as
``sylva eval mission --stand-model standgen --quick`` (2 trees, 0.2 m maps). A stand whose
cloud is too sparse to map ends with the reason, never a traceback."""
import json
import math
import os
import subprocess
import sys

import pytest

from sylva.evaluation import mission as mission_eval


def _sylva(*args):
    return subprocess.run([sys.executable, "-m", "sylva", *args], capture_output=True, text=True, timeout=1200)


@pytest.fixture(scope="module")
def stand(tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("standgen") / "stand")
    q = mission_eval.QUICK_STANDGEN
    size = "{0},{0}".format(q["size_m"])
    r = _sylva("sim", "standgen", "-o", folder, "--seed", "1", "--size", size)
    assert r.returncode == 0, r.stderr
    return folder


def _axis_error(row, origin, point):
    """Horizontal distance of `point` (map frame) to the stems.csv row's axis curve at its
    height (standgen's form through the base and the breast-height centre, its lean there)."""
    from sylva import standgen_world

    t, q = standgen_world.stem_axis_coefficients(row)
    h = point[2] + origin[2] - row["base_z"]
    x = row["base_x"] - origin[0] + t[0] * h + q[0] * h * h
    y = row["base_y"] - origin[1] + t[1] * h + q[1] * h * h
    return math.hypot(point[0] - x, point[1] - y)


def test_the_demo_grabs_standgen_trees_on_their_true_axes(stand, tmp_path):
    from sylva import standgen_world

    q = mission_eval.QUICK_STANDGEN
    out = str(tmp_path / "demo")
    r = _sylva("demo", "--stand", stand, "-o", out, "--trees", str(q["trees"]), "--resolution", str(q["resolution_m"]),
               "--quiet")
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode == 0, r.stderr
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    assert s["stand"]["model"] == "sylva.standgen"
    origin = s["stand"]["frame_origin"]
    assert origin[0] > 2.5e6 and origin[1] > 1.1e6  # the map's frame: the cloud's projected origin off
    assert s["mission_status"] == "finished", s.get("mission_failure")
    assert s["trees_selected"] == q["trees"], s["selection"]["message"]
    assert s["trees_grabbed"] == q["trees"], [(t["id"], t["status"], t["detail"]) for t in s["trees"]]
    assert s["detection"]["trees"] > 50
    rows = standgen_world.read_stems(os.path.join(stand, "stems.csv"))
    for t in s["trees"]:
        assert t["true_axis_error_m"] < 0.1, t
        assert 0 <= t["true_tree_id"] < len(rows)
    # The start was the library's search, inside the stand and on its map.
    assert s["start"]["found"] and all(0.0 < v < q["size_m"] for v in s["start"]["pose"][:2])
    assert s["localization"]["source"] == "scan_to_map_icp" and s["localization"]["status"] == "ok", s["localization"]


def test_the_score_is_the_distance_to_the_stems_csv_axis(stand):
    """The world's stem axis (what true_axis_error measures against) is stems.csv's curve."""
    import numpy as np

    from sylva import demo_mission as dm
    from sylva import standgen_world

    origin = np.array([2600000.0, 1200000.0, 490.0])
    world, rows = standgen_world.load_world(stand, origin)
    for k in (0, len(rows) // 2, len(rows) - 1):
        tree = world.trees[k]
        for h in (1.0, 1.7, 2.6):
            on_axis = np.array([0.0, 0.0, rows[k]["base_z"] - origin[2] + h])
            t, q = standgen_world.stem_axis_coefficients(rows[k])
            on_axis[:2] = np.array([rows[k]["base_x"], rows[k]["base_y"]]) - origin[:2] + t * h + q * h * h
            if rows[k]["form"] == "low_fork":
                continue
            g = on_axis + np.array([0.05, 0.0, 0.0])
            assert dm.true_axis_error(world, tree.id, g) == pytest.approx(0.05, abs=0.005)
            assert _axis_error(rows[k], origin, g) == pytest.approx(0.05, abs=1e-9)


def test_a_stand_too_sparse_to_map_ends_with_the_reason(tmp_path):
    folder = str(tmp_path / "sparse")
    r = _sylva("sim", "standgen", "-o", folder, "--seed", "2", "--size", "20,20", "--points-per-m2", "1")
    assert r.returncode == 0, r.stderr
    out = str(tmp_path / "demo")
    r = _sylva("demo", "--stand", folder, "-o", out, "--quiet")
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode == 3, r.stderr
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    assert s["mission_status"] == "not_started"
    assert s["not_started_reason"].startswith("the map is unusable"), s["not_started_reason"]
    assert os.path.isfile(os.path.join(out, "report.html"))


def test_a_folder_that_is_not_a_stand_is_named(tmp_path):
    r = _sylva("demo", "--stand", str(tmp_path), "-o", str(tmp_path / "out"), "--quiet")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "no cloud.las" in r.stderr


def test_a_start_on_a_trunk_the_map_missed_ends_with_the_reason_summary_report_and_log(stand, tmp_path):
    """The map's start search calls a start free that a trunk the map missed blocks in the
    world: the stand's stems.csv gets one stem more, at the start the demo finds, which its
    cloud.las (the map) never saw. The demo writes its summary, report and log with the start,
    what blocks it and what to do, never a traceback. The run maps with --config (a 0.2 m
    traversability patch): the mission's planning layers take the map's parameters."""
    import csv
    import shutil

    import numpy as np

    from sylva import demo_mission as dm
    from sylva import mapping

    q = mission_eval.QUICK_STANDGEN
    config = tmp_path / "small_patch.yaml"
    config.write_text("traversability:\n  patch_radius_m: 0.2\n")
    assert mapping.TraversabilityConfig().patch_radius_m == pytest.approx(0.3)
    prepared = dm.prepare_stand(stand, q["resolution_m"], str(config))
    detections = prepared.detect()
    grid = prepared.grid
    trav = prepared.profiled.setup.config.traversability
    mission_config = dm.mission_config(traversability=trav)
    found, targets, _ = dm.choose_start_and_select(prepared.world, grid, detections, count=q["trees"],
                                                   planner=dm.harvest_planner(grid, mission_config))
    assert found["found"] and targets
    x, y = found["pose"].x, found["pose"].y
    folder = str(tmp_path / "stand")
    shutil.copytree(stand, folder)
    with open(os.path.join(folder, "stems.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    origin = prepared.origin
    ground = float(grid.at_position("elevation", np.array([x, y]))) + origin[2]
    added = dict(rows[0], base_x=x + origin[0], base_y=y + origin[1], base_z=ground, x=x + origin[0],
                 y=y + origin[1], z=ground + 1.3, lean_deg=0.0, dbh_m=0.3, form="single")
    with open(os.path.join(folder, "stems.csv"), "a", newline="") as f:
        csv.DictWriter(f, fieldnames=list(rows[0].keys())).writerow(added)

    out = str(tmp_path / "demo")
    r = _sylva("demo", "--stand", folder, "-o", out, "--trees", str(q["trees"]), "--resolution", str(q["resolution_m"]),
               "--config", str(config), "--quiet")
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode == 3, r.stderr
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    assert s["mission_status"] == "not_started"
    why = s["not_started_reason"]
    assert "cannot stand at the start" in why and "is blocked" in why and "trunk" in why, why
    assert "{:.2f}, {:.2f}".format(x, y) in why, why  # the start
    assert "map the stand" in why, why  # what to do
    assert s["start"]["pose"][:2] == pytest.approx([x, y])
    # --config's traversability reached the planning layers the start search and the mission use.
    planned_with = mapping.TraversabilityConfig.from_yaml(s["planning_layers"]["traversability"])
    assert planned_with.patch_radius_m == pytest.approx(0.2)
    assert s["trees_selected"] == len(targets) == s["trees_pending"]
    assert all(t["status"] == "pending" and t["reason"] == "mission_not_started" for t in s["trees"]), s["trees"]
    assert os.path.isfile(os.path.join(out, "report.html"))
    with open(os.path.join(out, "mission_log.jsonl")) as f:
        log = [json.loads(line) for line in f]
    assert [(e["task"], e["event"]) for e in log] == [("mission", "not_started")] and log[0]["detail"] == why
    # sylva eval mission's cell on that world and map: the seed says why and counts its
    # selected trees as not grabbed, its log says why (it used to end as an "error" row).
    import time

    from sylva import standgen_world

    world, _ = standgen_world.load_world(folder, origin)
    row = {"seed": 1, "layout": "standgen", "density": mission_eval.STANDGEN_DENSITY, "selected": 0, "grabbed": 0,
           "trees": []}
    row = mission_eval._selection_and_mission(row, world, grid, trav, detections, 1, q["trees"],
                                              str(tmp_path / "eval"), "mission", (0.0, 0.0, 0.0), None,
                                              time.monotonic())
    assert row["status"] == "start_refused" and row["why"].startswith("the simulated machine cannot stand"), row
    fig = mission_eval.figures([row])
    assert fig["seeds_without_mission"] == [1] and fig["trees_selected"] == len(targets) and fig["trees_grabbed"] == 0
    assert fig["not_grabbed"]["pending: mission_not_started"] == len(targets), fig["not_grabbed"]
    with open(os.path.join(str(tmp_path / "eval"), "mission", "mission_log.jsonl")) as f:
        assert json.loads(f.readline())["event"] == "not_started"
