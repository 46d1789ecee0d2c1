"""A start inside a trunk's drive margin (the machine stopped a little off its approach pose)
is driven out of it by every caller of the library: HarvestPlanner.plan and plan_mission, the
start check, the target selection and `sylva plan` with one and with several trees. The map's
occupancy comes from the mapping module's own traversability (the step halo round a trunk)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sylva import core, machine, mapping, mission, planning

RES = 0.1
START = (10.0, 15.0, 0.0)
BESIDE = (10.5, 15.0 + 1.2 + 0.22 + 0.2, 0.2)  # the footprint's side 0.22 m from its bark
TREES = [(24.0, 15.0, 0.2), (24.0, 8.0, 0.2)]


def stepped_map():
    nx, ny = 400, 300
    cx = (np.arange(nx) + 0.5) * RES
    cy = (np.arange(ny) + 0.5) * RES
    z = np.zeros((ny, nx), dtype=np.float32)
    stems = [BESIDE] + TREES
    for x, y, r in stems:
        z[(cx[None, :] - x) ** 2 + (cy[:, None] - y) ** 2 <= r * r] = 2.0
    grid = mapping.GridMap(np.array([0.0, 0.0]), RES, nx, ny)
    grid.set("elevation", z)
    mapping.Traversability().compute(grid)
    mapping.Occupancy().compute(grid)
    grid.set("stem", np.zeros((ny, nx), dtype=np.float32))
    mapping.mark_stems(grid, np.array([[x, y, 2 * r] for x, y, r in stems]), "stem")
    return grid


def quick():
    cfg = planning.HarvestPlannerConfig()  # the mission's planner (hybrid A*), a shorter budget
    cfg.planner.time_budget_s = 2.0
    return cfg


def min_clearance(planner, shape, path):
    cc = planner.contact_checker
    return min(cc.footprint_clearance(shape.polygon.transformed(core.Pose2(*p[:3])), 3.0) for p in path)


def test_every_library_caller_drives_a_start_out_of_a_trunks_margin():
    grid = stepped_map()
    model = machine.MachineModel.heap_default()
    shape = planning.FootprintShape(model.path_footprint())
    start = core.Pose2(*START)
    planner = planning.HarvestPlanner(grid, quick(), model)
    assert not planner.drive_checker.is_free(shape, start)
    start_clearance = planner.contact_checker.footprint_clearance(shape.polygon.transformed(start), 3.0)
    assert start_clearance > 0.0

    r = planner.plan(start, np.array(TREES[0][:2]))
    assert r.success(), r.message
    assert 0.0 < r.start_escape_m <= quick().planner.start_escape_max_m
    assert r.path_array()[0, :3].tolist() == [start.x, start.y, start.yaw_rad]
    assert min_clearance(planner, shape, r.path_array()) >= start_clearance - 1e-9

    mcfg = mission.HarvestMissionConfig().mission_planner
    mcfg.planner = quick().planner
    mp = planner.plan_mission(start, [np.array(t[:2]) for t in TREES], mcfg)
    assert len(mp.order) == 2, [s.reason for s in mp.skipped]
    assert mp.legs[0].start_escape_m > 0.0
    assert min_clearance(planner, shape, mp.legs[0].path_array()) >= start_clearance - 1e-9

    check = planner.check_start(start)
    assert check["ok"] and check["in_margin"] and check["escape_m"] > 0.0, check
    assert "out of the margin" in check["detail"]

    sel = mission.TargetSelectionConfig()
    sel.count = 2
    sel.time_budget_s = 2.0
    s = mission.select_reachable_targets(planner, start, [{"id": "a", "x": 24.0, "y": 15.0},
                                                          {"id": "b", "x": 24.0, "y": 8.0}], sel)
    assert s["start"]["ok"] and [t["id"] for t in s["selected"]] == ["a", "b"], s["message"]

    cfg = quick()
    cfg.planner.start_escape_max_m = 0.0
    off = planning.HarvestPlanner(grid, cfg, model)
    assert off.plan(start, np.array(TREES[0][:2])).status == planning.PlanStatus.INVALID_START
    assert not off.check_start(start)["ok"]


def test_sylva_plan_drives_out_of_the_margin_with_one_tree_and_with_several(tmp_path):
    path = tmp_path / "stand.sylvamap"
    mapping.save_map(stepped_map(), str(path))
    trees = tmp_path / "trees.csv"
    trees.write_text("id,x,y,dbh_m\n" + "".join("t{},{},{},{}\n".format(k, x, y, 2 * r) for k, (x, y, r) in
                                               enumerate(TREES)))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    common = [sys.executable, "-m", "sylva", "plan", "--map", str(path), "--start", "{},{},{}".format(*START),
              "--time-budget", "2"]
    one = tmp_path / "one.json"
    r = subprocess.run(common + ["--tree", "24,15", "-o", str(one)], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    plan = json.loads(one.read_text())
    assert plan["status"] == "success" and plan["lengths_m"]["start_escape"] > 0.0
    assert plan["start_check"]["ok"] and plan["start_check"]["in_margin"]
    # A map file without its folder's summary: the contact layer's parameters are the defaults, and it says so.
    assert plan["planning_layers"]["traversability_from"].startswith("defaults")
    assert "uses the defaults" in r.stderr
    several = tmp_path / "several.json"
    r = subprocess.run(common + ["--trees", str(trees), "-o", str(several)], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    m = json.loads(several.read_text())
    assert m["status"] == "success" and len(m["legs"]) == 2, m["skipped"]
    assert m["legs"][0]["lengths_m"]["start_escape"] > 0.0


def test_the_contact_layer_erodes_by_the_traversability_the_map_was_made_with(tmp_path):
    from sylva.mapping_job import map_traversability

    cfg = mapping.MapPipelineConfig()
    cfg.traversability.patch_radius_m = 0.2
    folder = tmp_path / "map"
    folder.mkdir()
    mapping.save_map(stepped_map(), str(folder / "map.sylvamap"))
    defaults, said = map_traversability(str(folder))  # no summary: the defaults, and it says so
    assert defaults.patch_radius_m == mapping.TraversabilityConfig().patch_radius_m and said.startswith("defaults")
    (folder / "summary.json").write_text(json.dumps({"parameters": cfg.to_yaml()}))
    made, said = map_traversability(str(folder))
    assert made.patch_radius_m == 0.2 and "summary.json" in said
    assert map_traversability(str(folder / "map.sylvamap"))[1].startswith("defaults")
    (folder / "summary.json").write_text(json.dumps({"parameters": "traversability: {patch_radius_m: -1}\n"}))
    with pytest.raises(ValueError, match="summary.json"):
        map_traversability(str(folder))
