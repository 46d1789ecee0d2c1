"""The Python API the CLI, the evaluations and the operator console plan and select with:
sylva.planning.HarvestPlanner (start checks, plans), sylva.mission.select_reachable_targets
and sylva.mission.find_start_and_targets (the start search)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sylva import core, mapping, mission, planning


def _stand():
    """30 x 20 m at 0.2 m: an open lane along y = 10, trunks beside it, one inside a closed
    ring of trunks (unreachable)."""
    g = mapping.GridMap.from_bounds([0.0, 0.0], [30.0, 20.0], 0.2)
    yy, xx = np.mgrid[0:g.cells_y, 0:g.cells_x]
    px, py = (xx + 0.5) * 0.2, (yy + 0.5) * 0.2
    trunks = [(12.0, 13.5, 0.2), (20.0, 6.5, 0.25), (24.5, 15.5, 0.2)]
    trunks += [(24.5 + 3.8 * np.cos(a), 15.5 + 3.8 * np.sin(a), 0.25) for a in np.linspace(0, 2 * np.pi, 30, False)]
    stem = np.zeros(px.shape, np.float32)
    for x, y, r in trunks:
        stem[np.hypot(px - x, py - y) <= r] = 1.0
    g.set("occupancy", stem.copy())
    g.set("stem", stem)
    g.set("elevation", np.zeros(px.shape, np.float32))
    return g


def _quick():
    cfg = planning.HarvestPlannerConfig()
    cfg.planner.planner = "hybrid_astar"
    cfg.planner.time_budget_s = 2.0
    return cfg


def test_harvest_planner_checks_starts_and_plans_like_the_mission():
    g = _stand()
    hp = planning.HarvestPlanner(g, _quick())
    assert hp.has_reach_layer and hp.trunk_count == 33
    ok = hp.check_start(core.Pose2(4.0, 10.0, 0.0))
    assert ok["ok"] and ok["reason"] == ""
    bad = hp.check_start(core.Pose2(12.0, 13.5, 0.0))
    assert not bad["ok"] and bad["reason"] == "in_collision" and "drive_occupancy" in bad["detail"]
    found = hp.find_start(core.Pose2(12.0, 13.5, 0.0))
    assert found["found"] and found["distance_m"] > 0.0 and hp.check_start(found["pose"])["ok"]
    plan = hp.plan(core.Pose2(4.0, 10.0, 0.0), [12.0, 13.5])
    assert plan.success(), plan.message
    assert 3.0 <= np.hypot(plan.approach_pose.x - 12.0, plan.approach_pose.y - 13.5) <= 8.0
    # The mission's own config gives the same planning problem.
    mc = mission.HarvestMissionConfig()
    assert mc.harvest_planner().planner.occupancy.layer == "drive_occupancy"
    assert mc.harvest_planner().reach_occupancy.layer == "arm_occupancy"


def test_select_reachable_targets_takes_the_operators_order_and_says_what_fell_short():
    g = _stand()
    cfg = mission.TargetSelectionConfig()
    cfg.count = 3
    cfg.time_budget_s = 2.0
    cands = [{"id": "ringed", "x": 24.5, "y": 15.5, "dbh_m": 0.4},
             mission.TargetTree("a", 12.0, 13.5, 0.4),
             {"x": 13.0, "y": 13.5, "dbh_m": 0.3},  # 1 m from "a": too close
             {"id": "b", "x": 20.0, "y": 6.5}]
    s = mission.select_reachable_targets(g, core.Pose2(4.0, 10.0, 0.0), cands, cfg, _quick())
    assert [t["id"] for t in s["selected"]] == ["a", "b"]
    verdicts = [c["verdict"] for c in s["candidates"]]
    assert verdicts == ["unreachable", "selected", "too_close", "selected"]
    assert s["candidates"][2]["id"] == "t3"  # a dict without an id gets one
    assert not s["complete"] and s["requested"] == 3 and s["start"]["ok"]
    assert s["message"].startswith("2 of 3 trees selected") and "1 unreachable" in s["message"]
    assert s["candidates"][1]["approach_pose"] is not None and s["candidates"][1]["path_length_m"] > 0.0
    # A HarvestPlanner may be passed instead of the map (the console keeps one per map).
    again = mission.select_reachable_targets(planning.HarvestPlanner(g, _quick()), core.Pose2(4.0, 10.0, 0.0), cands, cfg)
    assert [t["id"] for t in again["selected"]] == ["a", "b"]
    # Bad input is named.
    with pytest.raises(ValueError, match="needs 'x' and 'y'"):
        mission.select_reachable_targets(g, core.Pose2(4.0, 10.0, 0.0), [{"x": 1.0}], cfg)
    cfg.planner = "dijkstra"
    with pytest.raises(ValueError, match="planner"):
        mission.select_reachable_targets(g, core.Pose2(4.0, 10.0, 0.0), cands, cfg)


def test_an_invalid_start_selects_nothing_and_says_why():
    g = _stand()
    cfg = mission.TargetSelectionConfig()
    s = mission.select_reachable_targets(g, core.Pose2(12.0, 13.5, 0.0), [{"x": 20.0, "y": 6.5}], cfg, _quick())
    assert s["selected"] == [] and not s["start"]["ok"] and s["start"]["reason"] == "in_collision"
    assert "the start pose is not valid" in s["message"]


def test_snags_of_a_tree_list_are_skipped_unless_kept(tmp_path):
    """A `sylva detect` tree list with its class column, read as the CLI and the console read
    it (load_tree_list, demo_mission.load_targets), then selected: the snag is skipped and
    said so, and kept with keep_snags; an unknown class is an error naming the file."""
    from sylva import demo_mission as dm

    path = tmp_path / "trees.csv"
    path.write_text("id,x,y,dbh_m,class\nsnag,12.0,13.5,0.4,snag\nb,20.0,6.5,0.3,tree\n")
    listed = mission.load_tree_list(str(path))
    assert [t.snag for t in listed] == [True, False]
    assert [t["snag"] for t in dm.load_targets(str(path))] == [True, False]
    cfg = mission.TargetSelectionConfig()
    cfg.count = 2
    cfg.time_budget_s = 2.0
    g = _stand()
    s = mission.select_reachable_targets(g, core.Pose2(4.0, 10.0, 0.0), listed, cfg, _quick())
    assert [t["id"] for t in s["selected"]] == ["b"]
    assert [c["verdict"] for c in s["candidates"]] == ["snag", "selected"]
    assert s["candidates"][0]["snag"] and "1 snags (keep_snags is off)" in s["message"]
    # Dicts say it too (load_targets gives dicts with "snag").
    d = mission.select_reachable_targets(g, core.Pose2(4.0, 10.0, 0.0), dm.load_targets(str(path)), cfg, _quick())
    assert [c["verdict"] for c in d["candidates"]] == ["snag", "selected"]
    cfg.keep_snags = True
    k = mission.select_reachable_targets(g, core.Pose2(4.0, 10.0, 0.0), listed, cfg, _quick())
    assert [t["id"] for t in k["selected"]] == ["snag", "b"] and k["selected"][0]["snag"]
    assert "keep_snags: true" in cfg.to_yaml()
    path.write_text("id,x,y,class\na,1,2,dead\n")
    with pytest.raises(OSError, match=r"trees\.csv.*line 2.*'class'.*'dead'"):
        mission.load_tree_list(str(path))


def _snag_and_live_tree():
    """10 x 10 m: a bare stem broken off at 8 m at (3, 3) and a live tree seen to its crown at
    (7, 7), on flat ground."""
    rng = np.random.default_rng(3)
    g = np.arange(0.0, 10.0, 0.05)
    gx, gy = np.meshgrid(g, g)
    parts = [np.column_stack([gx.ravel(), gy.ravel(), 0.005 * rng.standard_normal(gx.size)])]
    for (x, y), top in (((3.0, 3.0), 8.0), ((7.0, 7.0), 9.0)):
        z, a = np.meshgrid(np.arange(0.0, top, 0.02), np.arange(0.0, 2 * np.pi, 0.02 / 0.15))
        parts.append(np.column_stack([x + 0.15 * np.cos(a.ravel()), y + 0.15 * np.sin(a.ravel()), z.ravel()]))
    crown = rng.uniform(-1.0, 1.0, (40000, 3))
    crown = crown[np.linalg.norm(crown, axis=1) <= 1.0]
    parts.append(np.array([7.0, 7.0, 10.5]) + crown * [2.5, 2.5, 2.0])  # from 8.5 m, around the last bark
    return np.vstack(parts)


def test_the_demos_detections_carry_the_snag_mark():
    """demo_mission.detect_trees passes the stand detector's snag mark on, so that the
    mission's selection skips a detected snag as it skips a tree list's: a bare stem broken
    off at 8 m is marked, a live tree seen to its crown is not."""
    from sylva import demo_mission as dm

    det = dm.detect_trees(_snag_and_live_tree())
    by_xy = {(round(d["x"]), round(d["y"])): d for d in det}
    assert set(by_xy) == {(3, 3), (7, 7)}, det
    assert by_xy[(3, 3)]["snag"] is True and by_xy[(7, 7)]["snag"] is False


def test_the_demo_detects_trees_as_sylva_detect_does(tmp_path):
    """The demo's and the mission eval's stand detection takes `sylva detect`'s path: the
    parameters chosen from the cloud's profile (here z is height above a flat ground: the
    plane z = 0, not a ground grid), with the choices and the diagnosis reported, and the same
    trees as profile_and_detect_file (what `sylva detect` runs) finds in the cloud written to
    a file."""
    from sylva import demo_mission as dm
    from sylva import io, perception

    cloud = _snag_and_live_tree()
    det, setup = dm.profile_and_detect_trees(cloud)
    path = str(tmp_path / "stand.las")
    io.write_point_cloud(path, core.PointCloud(cloud))
    profiled = perception.profile_and_detect_file(path)
    assert setup["choices"] == list(profiled.setup.choices) and setup["warnings"] == list(profiled.warnings)
    assert any("the plane z = 0" in c for c in setup["choices"]), setup
    a = profiled.result.arrays()
    from_file = sorted(zip(np.asarray(a["positions"])[:, 0], np.asarray(a["positions"])[:, 1], a["snag"]))
    demo = sorted((d["x"], d["y"], d["snag"]) for d in det)
    assert len(demo) == len(from_file) == 2
    for (x, y, snag), (fx, fy, fsnag) in zip(demo, from_file):
        assert abs(x - fx) < 0.01 and abs(y - fy) < 0.01 and snag == bool(fsnag)
    assert dm.detect_trees(cloud) == det
    # A cloud with no trunks: no trees, and the diagnosis says why.
    none, why = dm.profile_and_detect_trees(cloud[cloud[:, 2] < 0.1])
    assert none == [] and any("found 0 trees" in w for w in why["warnings"]), why


def test_the_demo_searches_the_stands_edges_for_a_start_when_nothing_is_reachable_from_its_own():
    """A start among the trunks can be a pocket: valid (footprint free, a path out) but no tree
    reachable from it. The demo's start search (the library's find_start_and_targets) then goes
    to the stand's edges and corners, through the library's find_start, and keeps the start
    whose selection reaches trees; a stand with no valid start anywhere says so."""
    from sylva import demo_mission as dm, sim

    from pocket_stand import pocket_stand

    # A closed ring of trunks 7 m around the centre (the layout's preferred start), and the
    # trees to harvest outside it.
    c, g, trees, stem = pocket_stand()
    world = sim.ForestWorld.generate(c)
    dets = [{"x": x, "y": y, "dbh_m": 0.4} for x, y in trees]
    planner = planning.HarvestPlanner(g, _quick())
    own = dm.choose_start(world, g, planner)
    assert own["found"] and np.hypot(own["pose"].x - 20, own["pose"].y - 20) < 6.5
    found, targets, selection = dm.choose_start_and_select(world, g, dets, count=2, planner=planner)
    assert found["found"] and found["from_stand_edge"] and 1 <= found["searched"] <= 8
    assert len(targets) == 2 and selection["complete"], selection["message"]
    assert np.hypot(found["pose"].x - 20, found["pose"].y - 20) > 7.5
    assert planner.check_start(found["pose"])["ok"]
    # A given tree list (run_mission's start without one given): the same search, the list's
    # trees in its order, no DBH given.
    listed = [{"id": "a", "x": trees[2][0], "y": trees[2][1]}, {"id": "b", "x": trees[0][0], "y": trees[0][1]}]
    lf, chosen, lsel = dm.choose_start_and_select(world, g, None, count=2, planner=planner, listed=listed,
                                                  keep_snags=True)
    assert lf["found"] and lf["from_stand_edge"] and chosen == listed, lsel["message"]
    # Every tree walled in by trunks 8 m around it: starts exist, none reaches a tree, and the
    # selection's answer says the edges and corners were tried too.
    yy, xx = np.mgrid[0:g.cells_y, 0:g.cells_x]
    px, py = (xx + 0.5) * g.resolution, (yy + 0.5) * g.resolution
    walled = stem.copy()
    for x, y in trees:
        walled[np.hypot(px - x, py - y) <= 8.0] = 1.0
    g.set("occupancy", walled)
    found, targets, selection = dm.choose_start_and_select(world, g, dets, count=2,
                                                           planner=planning.HarvestPlanner(g, _quick()))
    assert found["found"] and targets == [] and found["searched"] == 8, selection["message"]
    assert "edges and corners" in selection["message"], selection["message"]
    # Trunks everywhere: no start at all, and the answer says where it looked.
    g.set("occupancy", np.ones(stem.shape, np.float32))
    blocked = planning.HarvestPlanner(g, _quick())
    none, targets, selection = dm.choose_start_and_select(world, g, dets, count=2, planner=blocked)
    assert not none["found"] and targets == [] and selection is None and none["searched"] == 8
    assert "edges and corners" in none["check"]["detail"]


def test_find_start_and_targets_is_the_librarys_search_with_candidates_per_start():
    """sylva.mission.find_start_and_targets: from a pocket (a valid start that reaches no
    tree) to a start near the stand's edges from which the trees are reachable; the candidates
    may be a list or a function of the start (asked once per start tried); bad input is named."""
    from pocket_stand import pocket_stand

    _, g, trees, _ = pocket_stand()
    planner = planning.HarvestPlanner(g, _quick())
    cfg = mission.TargetSelectionConfig()
    cfg.count = 2
    cands = [{"id": "t{}".format(k), "x": x, "y": y, "dbh_m": 0.4} for k, (x, y) in enumerate(trees)]
    r = mission.find_start_and_targets(planner, core.Pose2(20.0, 20.0, 0.0), cands, cfg)
    start, sel = r["start"], r["selection"]
    assert start["found"] and start["from_stand_edge"] and 1 <= start["searched"] <= 8, start
    assert sel["complete"] and len(sel["selected"]) == 2, sel["message"]
    assert np.hypot(start["pose"].x - 20, start["pose"].y - 20) > 7.5
    assert start["preferred"] != (20.0, 20.0, 0.0)
    asked = []
    again = mission.find_start_and_targets(planner, core.Pose2(20.0, 20.0, 0.0),
                                           lambda p: asked.append((p.x, p.y)) or cands[::-1], cfg)
    assert len(asked) == 1 + again["start"]["edge_starts_tried"]
    assert [t["id"] for t in again["selection"]["candidates"]][0] == "t2"  # the function's order
    own = mission.StartSearchConfig()
    own.search_stand_edges = False
    pocket = mission.find_start_and_targets(planner, core.Pose2(20.0, 20.0, 0.0), cands, cfg, own)
    assert pocket["start"]["found"] and not pocket["start"]["from_stand_edge"] and pocket["start"]["searched"] == 0
    assert pocket["selection"]["selected"] == []
    bad = mission.StartSearchConfig()
    bad.edge_margin_m = float("nan")
    with pytest.raises(ValueError, match="edge_margin_m"):
        mission.find_start_and_targets(planner, core.Pose2(20.0, 20.0, 0.0), cands, cfg, bad)
    with pytest.raises(ValueError, match="'x' and 'y'"):
        mission.find_start_and_targets(planner, core.Pose2(20.0, 20.0, 0.0), lambda p: [{"x": 1.0}], cfg)


def test_plan_cli_searches_a_start_when_the_users_reaches_nothing(tmp_path):
    """`sylva plan --search-start`: from a pocket (valid, but the tree is not reachable from
    it) the command plans from the start the mission's search finds near the map's edges and
    says so; without the option it plans from the pocket and finds no path."""
    from pocket_stand import pocket_stand

    _, g, trees, stem = pocket_stand()
    npz = tmp_path / "pocket.npz"
    np.savez(npz, occupancy=stem, resolution=0.2, min_corner=np.array([0.0, 0.0]))
    out = tmp_path / "plan.json"
    common = ["plan", "--map", str(npz), "--start", "20,20,0", "--tree", "{},{}".format(*trees[0]), "--time-budget",
              "2", "-o", str(out)]

    def run(*extra):
        return subprocess.run([sys.executable, "-m", "sylva"] + common + list(extra), capture_output=True, text=True,
                              env=dict(os.environ), timeout=300)

    plain = run()
    assert plain.returncode == 3, plain.stderr
    assert json.loads(out.read_text())["status"] != "success"
    searched = run("--search-start")
    assert searched.returncode == 0, searched.stderr
    d = json.loads(out.read_text())
    s = d["start_search"]
    assert d["status"] == "success" and s["found"] and s["from_stand_edge"] and s["requested"] == [20.0, 20.0, 0.0]
    assert d["start"] == s["start"] and np.hypot(d["start"][0] - 20, d["start"][1] - 20) > 7.5
    assert d["start_check"]["ok"]
