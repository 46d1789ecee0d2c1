"""Python API of sylva.planning / sylva.machine, the `sylva plan` verb and the evaluation's
forest generator. Small maps and short budgets keep it to a few seconds."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import sylva
from sylva import core, machine, mapping, planning


def circle_map(size_x, size_y, res, circles):
    nx, ny = int(round(size_x / res)), int(round(size_y / res))
    cx = (np.arange(nx) + 0.5) * res
    cy = (np.arange(ny) + 0.5) * res
    occ = np.zeros((ny, nx), dtype=np.float32)
    for x, y, r in circles:
        occ[(cx[None, :] - x) ** 2 + (cy[:, None] - y) ** 2 <= r * r] = 1.0
    grid = mapping.GridMap(np.array([0.0, 0.0]), res, nx, ny)
    grid.set("occupancy", occ)
    return grid, occ


def brute_collides(occ, res, polygon):
    verts = np.array([list(v) for v in polygon.vertices])
    if verts.min() < 0 or verts[:, 0].max() > occ.shape[1] * res or verts[:, 1].max() > occ.shape[0] * res:
        return True
    iy, ix = np.nonzero((occ >= 0.5) | np.isnan(occ))
    for x, y in zip((ix + 0.5) * res, (iy + 0.5) * res):
        if polygon.contains(np.array([x, y])):
            return True
    return False


FOREST = [(25, 15, 0.3), (30, 21, 0.3), (28, 9, 0.35), (20, 22, 0.3), (34, 14, 0.3), (22, 8, 0.25)]


def test_machine_model_yaml_and_footprints(tmp_path):
    m = machine.MachineModel.heap_default()
    assert m.turning_radius_m == 8.3 and m.arm_reach_m == 8.0
    v = np.array([list(p) for p in m.approach_footprint().vertices])
    assert v[:, 1].max() - v[:, 1].min() == pytest.approx(4.8)
    f = tmp_path / "m.yaml"
    m.turning_radius_m = 7.0
    m.save(str(f))
    assert machine.MachineModel.from_yaml_file(str(f)).turning_radius_m == 7.0
    f.write_text("path_footprint_xy: [1, 2, 3]\n")
    with pytest.raises(ValueError, match="path_footprint_xy"):
        machine.MachineModel.from_yaml_file(str(f))
    with pytest.raises(OSError):
        machine.MachineModel.from_yaml_file(str(tmp_path / "missing.yaml"))


def test_footprint_checker_matches_brute_force():
    grid, occ = circle_map(30, 20, 0.2, [(10, 10, 0.4), (14, 8, 0.3), (20, 12, 0.5)])
    checker = planning.FootprintChecker(grid)
    shape = planning.FootprintShape(machine.MachineModel.heap_default().path_footprint())
    rng = np.random.default_rng(3)
    outcomes = set()
    for _ in range(60):
        pose = core.Pose2(rng.uniform(0, 30), rng.uniform(0, 20), rng.uniform(-math.pi, math.pi))
        expected = not brute_collides(occ, 0.2, shape.polygon.transformed(pose))
        assert checker.is_free(shape, pose) == expected
        outcomes.add(expected)
    assert outcomes == {True, False}


def test_approach_poses_with_python_heuristic():
    grid, _ = circle_map(30, 30, 0.1, [(15, 15, 0.3), (12, 15, 0.3)])
    checker = planning.FootprintChecker(grid)
    gen = planning.ApproachPoseGenerator(machine.MachineModel.heap_default())
    gen.add_heuristic("east_only", lambda c, t, s: c.x > t[0])
    r = gen.generate(checker, np.array([15.0, 15.0]), core.Pose2(3, 15, 0))
    assert r.num_candidates == 450
    assert r.removed_unreachable > 0  # the trunk at (12, 15) blocks the western slabs
    assert r.heuristic_names == ["east_only"] and r.removed_per_heuristic[0] > 0
    assert len(r.poses) + r.removed_unreachable + r.removed_in_collision + r.removed_by_heuristics == 450
    assert np.all(r.pose_array[:, 0] > 15.0)


def test_plan_is_valid_independently_of_the_planner():
    grid, occ = circle_map(40, 30, 0.2, FOREST)
    model = machine.MachineModel.heap_default()
    cfg = planning.BasePlannerConfig()
    cfg.time_budget_s = 1.0
    cfg.seed = 5
    for name, direct in (("rrtstar", False), ("rrtconnect", False), ("rrtstar", True)):
        cfg.planner = name
        cfg.direct_connection = direct
        plan = planning.BasePlanner(model, cfg).plan(grid, core.Pose2(6, 15, 0), np.array([25.0, 15.0]))
        assert plan.success(), plan.message
        assert plan.direct_connection == direct  # this open corridor always has a direct curve
        assert plan.d_final_m >= plan.d_rs_lb_m - 0.05
        arr = plan.path_array()
        assert arr.shape[1] == 4 and set(np.unique(arr[:, 3])) <= {-1.0, 1.0}
        assert arr[0, :3] == pytest.approx([6, 15, 0], abs=1e-6)
        fp = model.path_footprint()
        for row in arr[::3]:
            assert not brute_collides(occ, 0.2, fp.transformed(core.Pose2(*row[:3])))
        ds = np.hypot(np.diff(arr[:, 0]), np.diff(arr[:, 1]))
        dyaw = np.abs((np.diff(arr[:, 2]) + np.pi) % (2 * np.pi) - np.pi)
        moving = ds > 1e-6
        assert np.all(dyaw[moving] / ds[moving] <= 1.02 / model.turning_radius_m + 1e-6)
        reach = math.hypot(25 - plan.approach_pose.x, 15 - plan.approach_pose.y)
        assert model.arm_min_reach_m <= reach <= model.arm_reach_m
        assert plan.d_final_m >= plan.d_lb_m > 0
        # No planner beats the floor (RS length >= Euclidean distance, so the floor is >= 1).
        assert 1.0 - 1e-9 <= plan.d_ratio_floor <= plan.d_final_m / plan.d_lb_m + 1e-6
        assert plan.t_total_s >= plan.t_init_s


def test_mission_planner_orders_and_skips():
    ring = [(40, 15, 0.3)] + [(40 + 2.5 * math.cos(k * math.pi / 12), 15 + 2.5 * math.sin(k * math.pi / 12), 0.3)
                             for k in range(24)]
    grid, _ = circle_map(50, 30, 0.2, [(14, 15, 0.3), (28, 15, 0.3)] + ring)
    cfg = planning.MissionPlannerConfig()
    cfg.cost_time_budget_s = 0.3
    cfg.planner.planner = "rrtconnect"
    cfg.planner.time_budget_s = 0.5
    cfg.planner.seed = 2
    plan = planning.MissionPlanner(machine.MachineModel.heap_default(), cfg).plan(
        grid, core.Pose2(4, 15, 0), [np.array([28.0, 15.0]), np.array([40.0, 15.0]), np.array([14.0, 15.0])])
    assert [s.index for s in plan.skipped] == [1]
    assert "no_approach_pose" in plan.skipped[0].reason
    # With the start heading a candidate heading, the approach pose in front of tree 0 (28 m)
    # also reaches tree 2 (14 m) behind it, so either order can be the cheapest: the chosen
    # one is a permutation of the feasible trees and no costlier than the operator's.
    assert sorted(plan.order) == [0, 2]
    assert plan.estimated_length_m <= plan.estimated_operator_length_m
    order, method = planning.MissionPlanner(machine.MachineModel.heap_default()).solve_order(
        [[0, 1, 5], [1, 0, 1], [5, 1, 0]])
    assert order == [0, 1] and method == "exact"


def test_approach_swings_test_where_the_base_may_stop():
    from sylva import control
    from sylva.demo_mission import mission_config

    # The follower's goal tolerance is the default (planning cannot name control's config).
    c = planning.ApproachSwingConfig()
    assert c.stop_position_tolerance_m == control.PurePursuitConfig().goal_tolerance_m
    c.stop_position_tolerance_m = 0.4
    assert planning.ApproachSwingConfig.from_yaml(c.to_yaml()).stop_position_tolerance_m == 0.4
    with pytest.raises(ValueError, match="stop_position_tolerance_m"):
        planning.ApproachSwingConfig.from_yaml("stop_position_tolerance_m: -0.1\n")
    m = mission_config()
    assert m.harvest_planner().approach_swings.stop_position_tolerance_m == m.follower.pursuit.goal_tolerance_m


def test_config_yaml_round_trip_and_validation():
    cfg = planning.BasePlannerConfig()
    cfg.approach.num_headings = 8
    back = planning.BasePlannerConfig.from_yaml(cfg.to_yaml())
    assert back.approach.num_headings == 8
    with pytest.raises(ValueError, match="planner"):
        planning.BasePlannerConfig.from_yaml("planner: dijkstra\n")


def run_cli(*args):
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "sylva"] + list(args), capture_output=True, text=True, env=env,
                          timeout=120)


def test_plan_cli_on_npz(tmp_path):
    grid, occ = circle_map(40, 30, 0.2, FOREST)
    npz = tmp_path / "forest.npz"
    np.savez(npz, occupancy=occ, resolution=0.2, min_corner=np.array([0.0, 0.0]))
    out = tmp_path / "plan.json"
    r = run_cli("plan", "--map", str(npz), "--start", "6,15,0", "--tree", "25,15", "--time-budget", "1",
                "--seed", "3", "-o", str(out))
    assert r.returncode == 0, r.stderr
    plan = json.loads(out.read_text())
    assert plan["status"] == "success"
    assert len(plan["path"]) > 10 and len(plan["path"][0]) == 4
    assert set(plan["timings_s"]) == {"t_approach", "t_init", "t_total", "t_plan", "t_init_cpu", "t_plan_cpu"}
    assert plan["timings_s"]["t_plan_cpu"] <= plan["timings_s"]["t_plan"] + 1e-3
    assert os.path.getsize(plan["png"]) > 1000
    assert plan["approach_poses"]["removed_by_swing_check"] == 0  # no stem layer: no trunks to swing into
    # The machine file gives both the footprints and the kinematics the swing check moves:
    # HEAP's own file plans as the built-in HEAP. With the trunks as known stems (--stems) the
    # grab and swing checks run, and a neighbour 4.3 m from the target blocks the scan's or the
    # grab's swings from some candidates.
    stand = FOREST + [(27.5, 18.0, 0.15)]
    _, stand_occ = circle_map(40, 30, 0.2, stand)
    stand_npz = tmp_path / "stand.npz"
    np.savez(stand_npz, occupancy=stand_occ, resolution=0.2, min_corner=np.array([0.0, 0.0]))
    stems = tmp_path / "stems.csv"
    stems.write_text("id,x,y,dbh_m\n" + "".join("t{},{},{},{}\n".format(k, x, y, 2 * r)
                                               for k, (x, y, r) in enumerate(stand)))
    heap = os.path.join(os.path.dirname(__file__), "..", "..", "config", "machines", "heap.yaml")
    plans = []
    for machine_file in ([], ["--machine", heap]):
        out_m = tmp_path / "plan_machine.json"
        r = run_cli("plan", "--map", str(stand_npz), "--start", "6,15,0", "--tree", "25,15", "--time-budget", "1",
                    "--seed", "3", "--stems", str(stems), "-o", str(out_m), *machine_file)
        assert r.returncode == 0, r.stderr
        plans.append(json.loads(out_m.read_text()))
    assert plans[0]["status"] == "success"
    assert plans[0]["approach_poses"]["removed_by_swing_check"] > 0
    assert plans[1]["approach_poses"] == plans[0]["approach_poses"]
    assert plans[1]["approach_pose"] == plans[0]["approach_pose"]
    bad = run_cli("plan", "--map", str(npz), "--start", "6,15", "--tree", "25,15", "-o", str(out))
    assert bad.returncode == 1 and "--start" in bad.stderr
    missing = run_cli("plan", "--map", str(tmp_path / "nothing"), "--start", "6,15,0", "--tree", "25,15",
                      "-o", str(out))
    assert missing.returncode == 1 and "does not exist" in missing.stderr


def _georeferenced_forest(tmp_path, geo=(1000.0, 2000.0, 300.0)):
    """FOREST on a .sylvamap whose map frame is its source coordinates minus `geo`, and its
    trees as a tree list in source coordinates (as `sylva detect` writes them)."""
    grid, _ = circle_map(40, 30, 0.2, FOREST)
    grid.geo_origin = np.array(geo)
    path = tmp_path / "forest.sylvamap"
    mapping.save_map(grid, str(path))
    trees = tmp_path / "trees.csv"
    trees.write_text("id,x,y,dbh_m\n" + "".join("t{},{},{},{}\n".format(k, x + geo[0], y + geo[1], 2 * r)
                                               for k, (x, y, r) in enumerate(FOREST)))
    return grid, path, trees


def test_plan_cli_takes_a_tree_list_in_source_coordinates_and_gives_the_missions_answer(tmp_path):
    from sylva.demo_mission import mission_config

    grid, path, trees = _georeferenced_forest(tmp_path)
    out = tmp_path / "plan.json"
    r = run_cli("plan", "--map", str(path), "--start", "1006,2015,0", "--trees", str(trees), "--tree-id", "t0",
                "-o", str(out))
    assert r.returncode == 0, r.stderr
    plan = json.loads(out.read_text())
    assert plan["status"] == "success" and plan["tree_id"] == "t0" and plan["tree"] == [1025.0, 2015.0]
    assert plan["frame"] == "source" and plan["geo_origin"] == [1000.0, 2000.0, 300.0]
    # The library's planner with the mission's configuration, in the map frame.
    cfg = mission_config().harvest_planner()
    planning.add_planning_layers(grid, None, cfg.layers)
    cfg.build_layers = False
    ref = planning.HarvestPlanner(grid, cfg, machine.MachineModel.heap_default()).plan(
        planning.source_to_map(grid, core.Pose2(1006, 2015, 0)), planning.source_to_map(grid, np.array([1025.0, 2015])))
    assert ref.success()
    ap = planning.map_to_source(grid, ref.approach_pose)
    assert plan["approach_pose"] == pytest.approx([ap.x, ap.y, ap.yaw_rad], abs=1e-9)
    assert plan["lengths_m"]["d_final"] == pytest.approx(ref.d_final_m, abs=1e-9)
    assert np.asarray(plan["path"])[:, :2] == pytest.approx(ref.path_array()[:, :2] + [1000.0, 2000.0], abs=1e-9)
    # Every tree of the list within 20 m of the start, each on its own.
    r = run_cli("plan", "--map", str(path), "--start", "1006,2015,0", "--trees", str(trees), "--within", "20",
                "--each", "-o", str(out))
    assert r.returncode == 0, r.stderr
    each = json.loads(out.read_text())
    near = [k for k, (x, y, _) in enumerate(FOREST) if math.hypot(x - 6, y - 15) <= 20]
    assert [p["tree_id"] for p in each["plans"]] == ["t{}".format(k) for k in near]
    assert each["plans"][0]["approach_pose"] == plan["approach_pose"]
    assert each["reached"] == sum(p["status"] == "success" for p in each["plans"]) >= 1


def test_plan_cli_names_the_bad_input(tmp_path):
    grid, path, trees = _georeferenced_forest(tmp_path)
    out = str(tmp_path / "plan.json")
    common = ["plan", "--map", str(path), "--start", "1006,2015,0", "-o", out]
    missing = run_cli(*common, "--trees", str(tmp_path / "none.csv"))
    assert missing.returncode == 1 and "none.csv" in missing.stderr and "does not exist" in missing.stderr
    columns = tmp_path / "columns.csv"
    columns.write_text("id,east,north\na,1025,2015\n")
    wrong = run_cli(*common, "--trees", str(columns))
    assert wrong.returncode == 1 and "columns.csv" in wrong.stderr, wrong.stderr
    # A tree list in the map frame (the old convention) lies outside this map.
    map_frame = tmp_path / "map_frame.csv"
    map_frame.write_text("id,x,y\na,25,15\n")
    off = run_cli(*common, "--trees", str(map_frame))
    assert off.returncode == 1 and "map_frame.csv" in off.stderr and "outside the map" in off.stderr, off.stderr
    by_hand = run_cli(*common, "--tree", "25,15")
    assert by_hand.returncode == 1 and "--tree" in by_hand.stderr and "outside the map" in by_hand.stderr
    unknown = run_cli(*common, "--trees", str(trees), "--tree-id", "t0,t99")
    assert unknown.returncode == 1 and "t99" in unknown.stderr and "trees.csv" in unknown.stderr
    none_near = run_cli("plan", "--map", str(path), "--start", "6,15,0", "--trees", str(trees), "--within", "10",
                        "-o", out)
    assert none_near.returncode == 1 and "no tree within 10" in none_near.stderr
    neither = run_cli(*common)
    assert neither.returncode == 1 and "--trees" in neither.stderr


@pytest.mark.parametrize("source", ["sim", "circles"])
def test_forest_generator_follows_the_paper(source):
    from sylva.evaluation.planning import make_forest, pick_targets

    rng = np.random.default_rng(1)
    occ, trees, start, info = make_forest("alley", 0.1, rng, size_m=40.0, resolution_m=0.2, source=source)
    assert info["forest"] == source
    # Poisson count: within 5 sigma of density x stocked area (the alley is not stocked).
    stocked = 40.0 * (40.0 - info["alley_width_m"])
    expected = 0.1 * stocked
    assert abs(len(trees) - expected) < 5 * math.sqrt(expected) + 0.15 * expected
    assert np.all((trees[:, 2] >= 0.1 - 1e-6) & (trees[:, 2] <= 0.3 + 1e-6))
    # The alley band of the occupancy map is free.
    band = np.abs((np.arange(occ.shape[0]) + 0.5) * 0.2 - 20.0) < info["alley_width_m"] / 2 - 0.2
    assert not np.any(occ[band] >= 0.5)
    assert info["alley_width_m"] >= 2.8
    assert np.all(np.abs(trees[:, 1] - 20.0) - trees[:, 2] >= info["alley_width_m"] / 2 - 1e-9)
    targets = pick_targets("alley", trees, start, 50, rng, size_m=40.0)
    assert 0 < len(targets) <= 50 and np.all(np.abs(targets[:, 1] - 20.0) <= 6.0)
    occ, trees, start, _ = make_forest("unstructured", 0.2, rng, size_m=40.0, resolution_m=0.2, source=source)
    assert not np.any((np.abs(trees[:, 0] - 20) < 5 - 0.3) & (np.abs(trees[:, 1] - 20) < 5 - 0.3))
    assert occ.dtype == np.float32 and occ.mean() > 0
    # Every trunk shows in the occupancy map around its centre (3 x 3 cells).
    ij = np.clip(np.floor(trees[:, :2] / 0.2).astype(int), 1, occ.shape[0] - 2)
    hit = np.zeros(len(trees), dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            hit |= occ[ij[:, 1] + dy, ij[:, 0] + dx] >= 0.5
    assert np.all(hit)
    with pytest.raises(ValueError, match="forest source"):
        make_forest("alley", 0.1, rng, source="lidar")


def test_cpu_budget_hybrid_astar_and_proven_unreachable():
    # A wall with a 3 m gap (passable) or no gap (provably closed) between start and tree.
    def wall(gap):
        c = [(30, 15, 0.3)]
        y = 8 + gap / 2 + 0.3
        while y < 30.3:
            c.append((20, y, 0.3))
            y += 0.3
        y = 8 - gap / 2 - 0.3
        while y > -0.3:
            c.append((20, y, 0.3))
            y -= 0.3
        return circle_map(40, 30, 0.1, c)[0]

    model = machine.MachineModel.heap_default()
    cfg = planning.BasePlannerConfig.from_yaml("planner: hybrid_astar\ntime_budget_clock: cpu\ndirect_connection: false\n")
    assert cfg.time_budget_clock == "cpu" and cfg.lattice_headings == 72 and cfg.reachability_check
    plan = planning.BasePlanner(model, cfg).plan(wall(3.0), core.Pose2(5, 15, 0), np.array([30.0, 15.0]))
    assert plan.success(), plan.message
    assert 0 < plan.t_init_cpu_s <= plan.t_plan_cpu_s
    assert not plan.proven_unreachable
    assert plan.approach.removed_excluded == 0  # no stands excluded (HarvestPlanner.plan's re-approach)
    closed = planning.BasePlanner(model, cfg).plan(wall(1.0), core.Pose2(5, 15, 0), np.array([30.0, 15.0]))
    assert closed.status == planning.PlanStatus.NO_PATH and closed.proven_unreachable
    with pytest.raises(ValueError, match="time_budget_clock"):
        planning.BasePlannerConfig.from_yaml("time_budget_clock: sundial\n")


def test_zero_margin_lattice_path_passes_its_dense_check():
    # A hard target of the evaluation grid (alley, density 0.2): hybrid A*'s 4-cusp path to the
    # only candidate passes within centimetres of trunks. Checking each motion at uniform
    # fractions of its curve let a pose of the 0.1 m dense path, sampled between them, touch a
    # trunk ("failed the dense footprint check"); motions are checked at the dense path's own
    # samples, so the dense path consists of checked poses only.
    from sylva.evaluation.planning import _forest_rng, _grid, make_forest

    rng = _forest_rng({"seed": 2021}, "alley", 0.2)
    occ, _, start, _ = make_forest("alley", 0.2, rng, size_m=50.0, resolution_m=0.1, source="sim")
    grid = _grid(occ, 0.1)
    model = machine.MachineModel.heap_default()
    # World-fixed candidate headings (from the start yaw a direct curve would exist).
    cfg = planning.BasePlannerConfig.from_yaml("planner: hybrid_astar\napproach:\n  headings_from_start: false\n")
    plan = planning.BasePlanner(model, cfg).plan(grid, core.Pose2(*start), np.array([20.643506965537693, 20.006558806046908]))
    assert plan.success(), plan.message
    assert len(plan.path) >= 3  # the manoeuvre with cusps, not a direct curve
    # Every dense pose against the obstacle cell centres within the footprint's reach.
    iy, ix = np.nonzero(occ >= 0.5)
    cells = np.column_stack([(ix + 0.5) * 0.1, (iy + 0.5) * 0.1])
    fp = model.path_footprint()
    radius = max(math.hypot(v[0], v[1]) for v in fp.vertices) + 0.1
    for row in plan.path_array():
        poly = fp.transformed(core.Pose2(*row[:3]))
        near = cells[np.hypot(cells[:, 0] - row[0], cells[:, 1] - row[1]) < radius]
        assert not any(poly.contains(c) for c in near), row


def test_direct_curve_to_a_far_candidate_is_improved_by_a_bounded_search():
    # Unstructured 0.05 of the eval, target (44.85, 22.69): the direct Reeds-Shepp curves to
    # the nearest candidates are blocked, the first free one ends on a farther candidate
    # (23.5 m). It is optimal to that candidate only: a detour to a nearer one is 15.0 m.
    # The hybrid A* now searches for a path cheaper than the direct curve.
    from sylva.evaluation.planning import _forest_rng, _grid, make_forest

    rng = _forest_rng({"seed": 2021}, "unstructured", 0.05)
    occ, _, start, _ = make_forest("unstructured", 0.05, rng, size_m=50.0, resolution_m=0.1, source="sim")
    grid = _grid(occ, 0.1)
    model = machine.MachineModel.heap_default()
    tree = np.array([44.853777874428545, 22.69056943235719])
    base = "planner: hybrid_astar\napproach:\n  headings_from_start: true\n"
    direct_only = planning.BasePlanner(model, planning.BasePlannerConfig.from_yaml(
        base + "improve_direct_connection: false\n")).plan(grid, core.Pose2(*start), tree)
    assert direct_only.success() and direct_only.direct_connection
    assert planning.BasePlannerConfig().improve_direct_connection  # the default: search
    plan = planning.BasePlanner(model, planning.BasePlannerConfig.from_yaml(base)).plan(grid, core.Pose2(*start), tree)
    assert plan.success(), plan.message
    assert plan.d_init_m == pytest.approx(direct_only.d_final_m)  # t_init / d_init: the direct curve's
    assert not plan.direct_connection
    assert plan.d_final_m < direct_only.d_final_m - 5.0
    assert plan.d_final_m >= plan.d_rs_lb_m - 1e-9
    # Valid independently of the planner: every dense pose's footprint is free.
    checker = planning.FootprintChecker(grid)
    fp = model.path_footprint()
    assert all(checker.is_polygon_free(fp.transformed(core.Pose2(*row[:3]))) for row in plan.path_array())


def test_own_feasibility_success_counts_only_the_targets_the_planner_solved():
    # The paper's feasible set for a planner is the targets that planner solved itself; a
    # target only another planner solved ([0, 10]) leaves its denominator.
    from sylva.evaluation.planning import own_feasibility_stats

    s = own_feasibility_stats([[0, 10], [5, 10], [10, 10]])
    assert s["own_feasible_targets"] == 2
    assert s["success_over_own_feasible"] == pytest.approx(15 / 20)
    assert own_feasibility_stats([[0, 3]])["success_over_own_feasible"] is None


def test_the_cpp_mission_default_planner_is_the_clis():
    """A C++ embedder's HarvestMissionConfig plans as `sylva plan`, the console and the demo
    (sylva.demo_mission.mission_config) do."""
    from sylva import mission
    from sylva.demo_mission import mission_config

    cpp, cli = mission.HarvestMissionConfig().planner, mission_config().planner
    assert cpp.planner == cli.planner == "hybrid_astar"
    assert cpp.time_budget_s == cli.time_budget_s == 5.0
    assert list(cpp.approach.distances_m) == list(cli.approach.distances_m) == [4.5, 5.0, 5.6]
    assert cpp.approach.num_headings == cli.approach.num_headings
    assert cpp.to_yaml().replace("seed: 0", "seed: 1") == cli.to_yaml()


def test_the_cpp_mission_default_is_the_clis_mission():
    """Not only the planner: every setting of a C++ embedder's HarvestMissionConfig is the one
    the CLI, the console and the demo run (mission_config), but for the planner's seed, which
    mission_config takes as an argument (default 1). The path follower's budget per path is
    control.PathFollowerConfig's in both."""
    from sylva import control, mission
    from sylva.demo_mission import mission_config

    cpp, cli = mission.HarvestMissionConfig(), mission_config()
    assert cpp.follower.timeout_s == cli.follower.timeout_s == control.PathFollowerConfig().timeout_s
    planner = cpp.planner
    planner.seed = cli.planner.seed
    cpp.planner = planner
    assert cpp.to_yaml() == cli.to_yaml()


def test_plan_cli_skips_the_snags_of_a_tree_list_as_the_mission_does(tmp_path):
    # The list's class column (as `sylva detect` writes it): t1 is a snag. The mission's
    # selection skips it, naming it; --keep-snags plans it; a list of snags only is an error.
    grid, path, trees = _georeferenced_forest(tmp_path)
    rows = trees.read_text().splitlines()
    trees.write_text("\n".join([rows[0] + ",class"] + [r + (",snag" if r.startswith("t1,") else ",tree")
                                                      for r in rows[1:]]) + "\n")
    out = tmp_path / "plan.json"
    common = ["plan", "--map", str(path), "--start", "1006,2015,0", "--trees", str(trees), "--tree-id", "t0,t1",
              "--each", "-o", str(out)]
    r = run_cli(*common)
    assert r.returncode == 0, r.stderr
    plan = json.loads(out.read_text())
    assert [p["tree_id"] for p in plan["plans"]] == ["t0"]
    verdicts = {c["tree_id"]: c["verdict"] for c in plan["selection"]["candidates"]}
    assert verdicts["t1"] == "snag" and verdicts["t0"] != "snag" and not plan["selection"]["keep_snags"]
    assert "tree t1 skipped: a snag" in r.stderr and "snag" in plan["selection"]["message"]
    kept = run_cli(*common, "--keep-snags")
    assert kept.returncode == 0, kept.stderr
    assert [p["tree_id"] for p in json.loads(out.read_text())["plans"]] == ["t0", "t1"]
    only = run_cli("plan", "--map", str(path), "--start", "1006,2015,0", "--trees", str(trees), "--tree-id", "t1",
                   "-o", str(out))
    assert only.returncode == 1 and "every tree to plan is a snag" in only.stderr and "--keep-snags" in only.stderr


def clock_free_planner_yaml(tmp_path, planner_config):
    """A planner YAML file: `planner_config` without the planner's two clock-limited steps, so
    two plans of one problem are equal exactly when they take one call with the same
    arguments: no shortcutting (OMPL's PathSimplifier stops at a CPU-time limit) and a budget
    (60 s CPU) that the hybrid A* searches, which end on their own counts
    (lattice_improve_expansions) or on the lattice's end, are nowhere near on these
    problems (at most 0.15 s CPU)."""
    planner_config.simplify_path = False
    planner_config.time_budget_s = 60.0
    path = tmp_path / "clock_free_planner.yaml"
    path.write_text(planner_config.to_yaml())
    return path


def test_plan_cli_plans_each_tree_of_a_list_once_the_selections_plan(tmp_path, monkeypatch):
    # The selection's check from the start is the command's own plan (the full plan, same
    # planner and budget): no second planner.plan per tree, and each is the plan --tree gives,
    # exactly (the mission's planner without its clock-limited steps, so only a different
    # call can make the two differ).
    from sylva import cli
    from sylva.demo_mission import mission_config

    grid, path, trees = _georeferenced_forest(tmp_path)
    exact = ["--config", str(clock_free_planner_yaml(tmp_path, mission_config().harvest_planner().planner))]
    calls = []

    class CountingPlanner(planning.HarvestPlanner):
        def plan(self, *args, **kwargs):
            calls.append(args)
            return super().plan(*args, **kwargs)

    monkeypatch.setattr(planning, "HarvestPlanner", CountingPlanner)
    out = tmp_path / "each.json"
    common = ["plan", "--map", str(path), "--start", "1006,2015,0", "-o", str(out)]
    assert cli.main(common + exact + ["--trees", str(trees), "--within", "20", "--each"]) == 0
    assert calls == []
    each = json.loads(out.read_text())
    assert each["reached"] >= 2
    for p in each["plans"]:
        assert cli.main(common[:-2] + exact + ["-o", str(tmp_path / "one.json"),
                                               "--tree", "{},{}".format(*p["tree"])]) in (0, 3)
        one = json.loads((tmp_path / "one.json").read_text())
        assert one["status"] == p["status"] and one["approach_pose"] == p["approach_pose"]
        assert one["path"] == p["path"] and one["lengths_m"] == p["lengths_m"]
    assert len(calls) == len(each["plans"])  # --tree plans through planner.plan
    # A single tree of the list is the selection's plan too.
    calls.clear()
    assert cli.main(common + ["--trees", str(trees), "--tree-id", "t0"]) == 0
    single = json.loads(out.read_text())
    assert calls == [] and single["status"] == "success" and not single["selection"]["first_solution_only"]
    # A mission of several trees plans its legs itself: the selection only checks (first path).
    assert cli.main(common + ["--trees", str(trees), "--within", "20"]) in (0, 3)
    mission = json.loads(out.read_text())
    assert mission["selection"]["first_solution_only"] and "legs" in mission
    assert not each["selection"]["first_solution_only"]
    # With a reference heading the command plans each tree itself: the selection only checks.
    calls.clear()
    assert cli.main(common + ["--trees", str(trees), "--tree-id", "t0", "--reference-yaw", "0.5"]) == 0
    ref = json.loads(out.read_text())
    assert len(calls) == 1 and ref["selection"]["first_solution_only"] and ref["status"] == "success"


def test_check_swing_sees_the_tilt_of_the_base():
    # A trunk to the right, its surface 3.2 m from the slewing axis; the arm in the
    # planner's retract pose. Level, the swing through its bearing is free with a 0.2 m
    # margin (the open jaws reach 2.9 m); tilted 6.8 deg towards it, the jaws sweep past the
    # margin and the swing is refused (the planar approach check passes both).
    model = machine.MachineModel.heap_default()
    kin = machine.HeapKinematics()
    rc = planning.ArmPlannerConfig()
    arm = machine.ArmJoints()
    arm.boom_rad, arm.dipper_rad, arm.telescope_m = rc.retract_boom_rad, rc.retract_dipper_rad, rc.retract_telescope_m
    checker = planning.GrabManoeuvreChecker(model, [planning.Trunk(np.array([10.0, 6.6]), 0.2)])
    none = np.array([math.nan, math.nan])
    level = core.Pose3.from_rpy([10.0, 10.0, 0.0], 0.0, 0.0, 0.0)
    tilted = core.Pose3.from_rpy([10.0, 10.0, 0.0], math.radians(6.8), 0.0, 0.0)
    assert checker.check_swing(kin, level, arm, 0.0, math.radians(-170.0), none, 0.2).free
    blocked = checker.check_swing(kin, tilted, arm, 0.0, math.radians(-170.0), none, 0.2)
    assert not blocked and blocked.part == "open jaws" and "touches the trunk" in blocked.describe()
    turn, _ = checker.free_swing(kin, tilted, arm, 0.0, math.radians(-170.0), none, 0.2)
    assert turn == pytest.approx(math.radians(190.0))  # the other way round
    assert checker.is_free(core.Pose2(10.0, 10.0, 0.0), np.array([5.0, 9.1]))
    with pytest.raises(ValueError):
        checker.check_swing(kin, level, arm, 0.0, 1.0, none, -0.1)


def test_check_swing_sweeps_the_cabins_tail_and_leaves_out_only_the_target():
    # A trunk 1.5 m to the right of the slewing axis: the cabin's tail (the kinematics' cabin
    # body, corners 1.84 m out) strikes it as the cabin turns left. A target 3.2 m to the
    # right with a thinner neighbour 0.56 m from it: only the target's own trunk (matched by
    # its position and radius, though expected nearer the neighbour) is left out of the swing.
    model = machine.MachineModel.heap_default()
    kin = machine.HeapKinematics()
    assert kin.config.cabin_body_length_m == pytest.approx(2.2)
    rc = planning.ArmPlannerConfig()
    arm = machine.ArmJoints()
    arm.boom_rad, arm.dipper_rad, arm.telescope_m = rc.retract_boom_rad, rc.retract_dipper_rad, rc.retract_telescope_m
    level = core.Pose3.from_rpy([10.0, 10.0, 0.0], 0.0, 0.0, 0.0)
    none = planning.TargetStem(np.array([math.nan, math.nan]))
    tail = planning.GrabManoeuvreChecker(model, [planning.Trunk(np.array([10.0, 8.5]), 0.15)])
    blocked = tail.check_swing(kin, level, arm, 0.0, math.radians(90.0), none)
    assert not blocked and blocked.part == "cabin"
    target = planning.Trunk(np.array([10.0, 6.8]), 0.2)
    neighbour = planning.Trunk(np.array([10.0, 7.36]), 0.1)
    pair = planning.GrabManoeuvreChecker(model, [target, neighbour])
    c = pair.check_swing(kin, level, arm, 0.0, math.radians(-90.0), planning.TargetStem(np.array([10.0, 7.1]), 0.2))
    assert not c and c.trunk.position[1] == pytest.approx(7.36)
    alone = planning.GrabManoeuvreChecker(model, [target])
    assert alone.check_swing(kin, level, arm, 0.0, math.radians(-90.0), np.array([10.0, 6.8])).free


def test_the_drive_body_check_sees_the_cabin_lean_over_a_ditch():
    # A trunk 1.83 m beside the base (0.40 m outside the 1.2 m path footprint) and the ground
    # 0.5 m lower under the left wheels: the chassis rolls towards the trunk and its cabin
    # comes nearer than the 0.3 m clearance; on level ground the same pose keeps it.
    from sylva.demo_mission import mission_config

    res, nx, ny = 0.1, 400, 300
    cx = (np.arange(nx) + 0.5) * res
    cy = (np.arange(ny) + 0.5) * res
    across = np.clip((cy[:, None] - 15.5) / 0.4, 0.0, 1.0)
    along = np.clip(np.minimum(cx[None, :] - 14.0, 26.0 - cx[None, :]) / 2.0, 0.0, 1.0)
    clearances = []
    for ditch in (0.0, 0.5):
        grid = mapping.GridMap(np.array([0.0, 0.0]), res, nx, ny)
        grid.set("occupancy", np.zeros((ny, nx), dtype=np.float32))
        grid.set("elevation", (-ditch * across * along).astype(np.float32))
        cfg = mission_config().harvest_planner()
        planning.add_planning_layers(grid, np.array([[20.0, 16.83, 0.468]]), cfg.layers)
        cfg.build_layers = False
        assert cfg.drive_body.check and cfg.drive_body.clearance_m == pytest.approx(0.3)  # on by default
        hp = planning.HarvestPlanner(grid, cfg, machine.MachineModel.heap_default())
        pose = core.Pose2(20.5, 15.0, 0.0)
        clearances.append(hp.body_clearance(pose))
        assert hp.body_free(pose) == (clearances[-1] >= cfg.drive_body.clearance_m)
        # The straight drive past the trunk: kept on level ground, mended over the ditch.
        r = hp.base_planner.plan_to_poses(hp.drive_checker, core.Pose2(6.0, 15.0, 0.0), [core.Pose2(34.0, 15.0, 0.0)])
        assert r.success(), r.message
        assert (r.body_repairs, r.body_searches, r.body_search_all) == ((0, 0, False) if ditch == 0.0 else (1, 0, False))
        assert all(hp.body_free(p) for p in r.dense_path())
        cfg.drive_body.check = False
        blind = planning.HarvestPlanner(grid, cfg, machine.MachineModel.heap_default())
        assert blind.body_clearance(pose) == math.inf and blind.body_free(pose)
    assert clearances[0] > 0.5  # level: the cabin's side 0.7 m from the trunk's surface
    assert clearances[1] < 0.0  # rolled: the cabin's top edge meets the trunk
    body = planning.DriveBodyConfig()
    body.clearance_m = -1.0
    bad = planning.HarvestPlannerConfig()
    bad.drive_body = body
    with pytest.raises(ValueError, match="clearance_m"):
        bad.validate()
    few = planning.BasePlannerConfig()
    assert few.body_repair_expansions == 2000
    few.body_repair_expansions = 0
    with pytest.raises(ValueError, match="body_repair_expansions"):
        few.validate()
