"""Scenario: the paper's forest-patch planning test (Sec. 9.2, Table 4) on a simulated stand.

A ForestWorld stand of density 0.14 trees/m^2 with a forest alley and clutter (stumps, logs
and rocks are obstacles too); targets are the trees nearest the alley centre line, as the
paper's operator picked them. Every target gets one plan with the 5 s budget; targets that
no planner reaches (also not in a long feasibility run) are discarded as in the paper. The
paper reports success 0.98 over 51 targets. CI plans all 51 with `hybrid_astar` (deterministic)
under the paper's CPU-time budget (5 s of planner CPU, so the machine's load does not change
the outcome) and asserts success >= 0.98 plus the validity of every returned plan, checked
here independently of the planner."""
import math

import numpy as np
import pytest

from sylva import core, machine, planning
from sylva.evaluation import planning as ev


def _check_plan(checker, model, plan, start, tree):
    """Planner-independent validity: footprint free at every dense pose, curvature within
    the turning radius, start and end where they belong, tree within reach, slab free."""
    arr = plan.path_array()
    assert arr[0, :3] == pytest.approx([start.x, start.y, start.yaw_rad], abs=1e-6)
    for row in arr:
        assert checker.is_polygon_free(model.path_footprint().transformed(core.Pose2(*row[:3])))
    ds = np.hypot(np.diff(arr[:, 0]), np.diff(arr[:, 1]))
    dyaw = np.abs((np.diff(arr[:, 2]) + np.pi) % (2 * np.pi) - np.pi)
    moving = ds > 1e-6
    assert np.all(dyaw[moving] / ds[moving] <= 1.02 / model.turning_radius_m + 1e-6)
    ap = plan.approach_pose
    assert math.hypot(arr[-1, 0] - ap.x, arr[-1, 1] - ap.y) < 1e-6
    reach = math.hypot(tree[0] - ap.x, tree[1] - ap.y)
    assert model.arm_min_reach_m - 1e-9 <= reach <= model.arm_reach_m + 1e-9
    gen = planning.ApproachPoseGenerator(model, planning.ApproachPoseConfig())
    assert checker.is_polygon_free(gen.arm_slab(ap, np.asarray(tree, dtype=float)))
    assert checker.is_free(planning.FootprintShape(model.approach_footprint()), ap)


def test_forest_patch_success_and_valid_plans():
    settings = {"seed": 2021, "size_m": 50.0, "resolution_m": 0.1, "budget_s": 5.0, "trials": 1,
                "planners": ["hybrid_astar"], "feasibility_budget_s": 30.0, "direct_connection": True,
                "clock": "cpu"}
    model = machine.MachineModel.heap_default()
    rng = np.random.default_rng(int(settings["seed"]) + 14)
    occ, trees, start_t, info = ev.make_forest("alley", 0.14, rng, size_m=50.0, resolution_m=0.1, source="sim",
                                               clutter="medium")
    assert abs(len(trees) - 0.14 * 50.0 * (50.0 - info["alley_width_m"])) < 0.15 * 0.14 * 50 * 50
    checker = planning.FootprintChecker(ev._grid(occ, 0.1))
    cand = trees[(trees[:, 0] > start_t[0] + 2.0) & (trees[:, 0] < 46.0)]
    targets = cand[np.argsort(np.abs(cand[:, 1] - 25.0), kind="stable")][:51]
    start = core.Pose2(*start_t)
    per_planner, feasible, _, per_target = ev.evaluate_targets(settings, checker, start, targets, model)
    recs = per_planner["hybrid_astar"]
    assert len(per_target["hybrid_astar"]) == sum(feasible)  # one [successes, attempts] per feasible target
    assert sum(c[1] for c in per_target["hybrid_astar"]) == len(recs)
    assert sum(feasible) >= 35, "too few feasible targets ({}) for a meaningful rate".format(sum(feasible))
    ok = [r for r in recs if r.success()]
    rate = len(ok) / len(recs)
    # Measured 44/44 = 1.0 (the slowest plan used 1.3 s of its 5 s CPU budget). The budget is CPU time and the planner deterministic, so CI load cannot lower
    # it; the floor is the paper's figure.
    assert rate >= 0.98, "success {}/{}".format(len(ok), len(recs))
    feasible_targets = [t for t, f in zip(targets, feasible) if f]
    for plan, tgt in zip(recs, feasible_targets):
        if plan.success():
            _check_plan(checker, model, plan, start, tgt[:2])
            assert plan.d_final_m >= plan.d_rs_lb_m - 0.05 and plan.d_final_m >= plan.d_lb_m - 1e-6
