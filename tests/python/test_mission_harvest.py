"""sylva.mission.HarvestMission on the simulated machine in a tiny flat world (the full
grab is covered by the C++ tests; these check the Python surface on short runs)."""
import json
import math

import numpy as np
import pytest

from sylva import mission, sim


@pytest.fixture(scope="module")
def world():
    c = sim.ForestConfig()
    c.size_x_m = c.size_y_m = 30.0
    c.layout = "unstructured"
    c.clearing_size_m = 12.0
    c.density_trees_per_m2 = 0.01
    c.apply_clutter_level("none")
    c.terrain.slope_deg = 0.0
    c.terrain.bump_amplitude_m = 0.0
    c.terrain.roughness_amplitude_m = 0.0
    c.terrain.ditch_count = 0
    c.max_lean_deg = 0.0
    c.seed = 1
    w = sim.ForestWorld.generate(c)
    m = w.ground_truth_map(0.2)
    m.set("occupancy", m["obstacle"].copy())
    tree = min(w.trees, key=lambda t: np.hypot(*(np.asarray(t.position) - [15.9, 7.8])))
    return w, m, tree


def machine(w):
    mc = sim.SimulatedMachineConfig()
    mc.start_x_m, mc.start_y_m, mc.terrain_size_m = 15.0, 16.0, 40.0
    mc.trunk_obstacles = False
    return sim.SimulatedMachine(mc, w)


def fast_config():
    c = mission.HarvestMissionConfig()
    c.planner.time_budget_s = 1.0
    c.planner.seed = 7
    return c


def test_config_yaml_round_trip_and_validation():
    c = fast_config()
    c.scan.stations = 3
    d = mission.HarvestMissionConfig.from_yaml(c.to_yaml())
    assert d.scan.stations == 3 and d.planner.time_budget_s == 1.0
    assert d.scan.sensor_list() == ["cabin_left", "cabin_right"]
    c.order = "random"
    with pytest.raises(ValueError, match="order"):
        c.validate()
    assert "next_tree" in mission.HarvestMission.task_types()
    assert "plan_approach" in mission.default_grab_sequence_yaml()


def test_bad_inputs_raise(world):
    w, m, tree = world
    with pytest.raises(ValueError, match="empty"):
        mission.HarvestMission(machine(w), m, [], fast_config())
    m2 = w.ground_truth_map(0.5)
    with pytest.raises(ValueError, match="occupancy"):
        mission.HarvestMission(machine(w), m2, [mission.TargetTree("a", 1.0, 1.0)], fast_config())


def test_unreachable_tree_is_skipped_with_reason_and_logged(world, tmp_path):
    w, m, tree = world
    walled = np.array(m["occupancy"], dtype=np.float32)
    ys, xs = np.mgrid[0:walled.shape[0], 0:walled.shape[1]]
    cx, cy = m.min_corner[0] + (xs + 0.5) * m.resolution, m.min_corner[1] + (ys + 0.5) * m.resolution
    walled[np.hypot(cx - 4.0, cy - 4.0) < 8.5] = 1.0
    m = w.ground_truth_map(0.2)
    m.set("occupancy", walled)
    cfg = fast_config()
    cfg.log_path = str(tmp_path / "log.jsonl")
    h = mission.HarvestMission(machine(w), m, [mission.TargetTree("walled", 4.0, 4.0)], cfg)
    events = []
    h.subscribe(events.append)
    assert h.run(60.0) == mission.MissionStatus.FINISHED
    (o,) = h.outcomes()
    assert o["status"] == "skipped" and o["reason"] == "no_plan" and o["plan_attempts"] == 3
    lines = [json.loads(l) for l in open(cfg.log_path)]
    assert len(lines) == len(events) == len(h.events())
    assert any(l["event"] == mission.EVENT_TREE_SKIPPED and l["tree"] == "walled" for l in lines)
    # Resuming from that log does nothing more.
    cfg2 = fast_config()
    cfg2.resume_log = cfg.log_path
    h2 = mission.HarvestMission(machine(w), m, [mission.TargetTree("walled", 4.0, 4.0)], cfg2)
    assert h2.outcomes()[0]["status"] == "skipped"
    assert h2.run(10.0) == mission.MissionStatus.FINISHED
    assert not any(e.event == "tree_started" for e in h2.events())


def test_step_task_and_operator_stop(world):
    w, m, tree = world
    sm = machine(w)
    h = mission.HarvestMission(sm, m, [mission.TargetTree("real", *tree.position)], fast_config())
    assert h.local_map().xyz.shape == (0, 3)  # no scan yet
    h.step_task()
    assert h.current_tree()["tree_id"] == "real"
    while not any(e.task == "follow_path" and e.event == "started" for e in h.events()):
        h.step_task()
    # The planned path is exposed (accessor and log event) for the report.
    (pp,) = h.planned_paths()
    assert pp["tree_id"] == "real" and pp["attempt"] == 1
    poses = np.asarray(pp["poses"])
    assert poses.shape[1] == 4 and len(poses) > 2 and set(np.unique(poses[:, 3])) <= {-1.0, 1.0}
    assert np.hypot(*(poses[-1, :2] - pp["approach_pose"][:2])) < 0.05
    assert np.hypot(*(poses[0, :2] - pp["start"][:2])) < 0.5
    (ev,) = [e for e in h.events() if e.event == "path_planned"]
    from sylva.demo_mission import parse_path_detail
    logged = parse_path_detail(ev.detail)
    assert np.hypot(*(logged[-1, :2] - poses[-1, :2])) < 0.01 and ev.values["length_m"] > 1.0
    h.run(4.0)
    assert abs(sm.state()["forward_speed_mps"]) > 0.2
    # The tree's wall time is split: the mission's computing (planning, pure pursuit) and
    # the machine's step (MuJoCo physics + estimator); no scan was read yet.
    o = h.current_tree()
    assert o["compute_time_s"] > 0.0 and o["machine_step_time_s"] > 0.0 and o["sensor_time_s"] == 0.0
    h.operator_stop(True)
    assert h.status == mission.MissionStatus.STOPPED and h.operator_stop_engaged
    for _ in range(300):
        h.tick()
    assert abs(sm.state()["forward_speed_mps"]) < 0.05
    assert [e.detail for e in h.events() if e.event == "operator_stop"] == ["engaged"]
    assert h.current_tree() is None
    h.operator_stop(False)
    assert h.status == mission.MissionStatus.RUNNING


def test_the_mission_the_selection_and_sylva_plan_make_one_plan(world, tmp_path):
    """The mission's plan, the target selection's check (its full plan) and `sylva plan` from
    the same pose to the same tree on the same map are one plan: they take one library call.
    All four plan with one planner configuration (`sylva plan` reads it as --config) without
    the planner's clock-limited steps (no shortcutting, which OMPL stops at a CPU-time limit;
    a budget of 60 s CPU, which the count-bounded hybrid A* searches do not come near here),
    so only a different call can make them differ (compared to 1e-6)."""
    import subprocess
    import sys

    from sylva import core, mapping, planning

    w, m, tree = world
    cfg = fast_config()
    cfg.planner.simplify_path = False
    cfg.planner.time_budget_s = 60.0
    h = mission.HarvestMission(machine(w), m, [mission.TargetTree("real", *tree.position)], cfg)
    while not h.planned_paths():
        h.step_task()
    (pp,) = h.planned_paths()
    driven = np.asarray(pp["poses"])
    start = core.Pose2(*pp["start"])
    xy = np.asarray(tree.position[:2], float)

    def poses(path):  # x, y, yaw, a cusp's pose once (the tracked segments repeat it)
        p = np.asarray(path, float)[:, :3]
        return p[np.r_[True, np.any(np.abs(np.diff(p, axis=0)) > 1e-12, axis=1)]]

    def same(path, approach):
        assert poses(path).shape == poses(driven).shape
        np.testing.assert_allclose(poses(path), poses(driven), atol=1e-6)
        np.testing.assert_allclose(approach, pp["approach_pose"], atol=1e-6)

    hp = planning.HarvestPlanner(m, cfg.harvest_planner())
    plan = hp.plan(start, xy)
    assert plan.success(), plan.message
    same(plan.path_array(), [plan.approach_pose.x, plan.approach_pose.y, plan.approach_pose.yaw_rad])

    sc = mission.TargetSelectionConfig()
    sc.count = 1
    sc.planner, sc.time_budget_s = cfg.planner.planner, cfg.planner.time_budget_s
    sc.first_solution_only = False
    sel = mission.select_reachable_targets(hp, start, [mission.TargetTree("real", *xy)], sc)
    checked = sel["candidates"][0]["plan"]
    assert checked is not None and checked.success(), sel["message"]
    same(checked.path_array(), [checked.approach_pose.x, checked.approach_pose.y, checked.approach_pose.yaw_rad])

    mapping.save_map(m, str(tmp_path / "map.sylvamap"))
    src = planning.map_to_source(m, start)
    tree_src = planning.map_to_source(m, xy)
    out = tmp_path / "plan.json"
    planner_yaml = tmp_path / "planner.yaml"
    planner_yaml.write_text(cfg.planner.to_yaml())
    subprocess.run([sys.executable, "-m", "sylva", "plan", "--map", str(tmp_path / "map.sylvamap"),
                    "--start", "{!r},{!r},{!r}".format(src.x, src.y, src.yaw_rad),
                    "--tree", "{!r},{!r}".format(*tree_src), "--config", str(planner_yaml),
                    "-o", str(out)], check=True, capture_output=True)
    cli = json.loads(out.read_text())
    assert cli["status"] == "success"
    path = np.asarray(cli["path"], float)
    for row in path:
        row[:2] = planning.source_to_map(m, row[:2])
    ap = cli["approach_pose"]
    same(path, list(planning.source_to_map(m, np.asarray(ap[:2], float))) + [ap[2]])


def test_mission_eval_rejects_an_unknown_localization_source():
    from sylva.evaluation import mission as mission_eval

    with pytest.raises(ValueError, match="localization must be one of scans, machine"):
        mission_eval.run_seed(1, localization="gps")
