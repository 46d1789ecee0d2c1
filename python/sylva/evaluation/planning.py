"""``sylva eval planning``: the paper's planner evaluation (Sec. 9.2, Table 3) reproduced.

Forests come from ``sylva.sim.ForestWorld`` (``--forest sim``, the default): tree count
Poisson(density x stocked area), positions uniform (non-overlapping trunks), radii uniform,
flat ground and no clutter, so the ground-truth "obstacle" layer is exactly the paper's
occupancy map of trunk discs. Two scenarios:

* ``alley``: a forest alley along x through the map centre, width uniform in [2.8, 3.6] m
  (paper: at least 2.8 m), the start at its beginning; targets are trees within 6 m of the
  alley centre line;
* ``unstructured``: a 10 m x 10 m clearing in the middle with the start at its centre;
  targets are random trees.

``--forest circles`` uses numpy circle maps (the same distributions, trees that
fall into the alley / clearing dropped) for comparison.

For each density, up to N targets, T trials (seeds) per target and planner. A target is
feasible if any planner finds a path (any trial, or a long feasibility run of
``rrtconnect``: 30 s as the paper). Success rate = successful attempts / attempts on
feasible targets with the 5 s budget. The forest-patch scenario (paper Table 4: density
0.14, 51 targets along the alley, success 0.98) runs on a ForestWorld stand with the
default clutter (stumps, logs, rocks are obstacles too).
"""
import json
import math
import os
import sys
import time

import numpy as np

# Planners without randomness: one attempt per target stands for all trials.
DETERMINISTIC = ("hybrid_astar",)
DENSITIES = [0.01, 0.03, 0.05, 0.07, 0.09, 0.1, 0.11, 0.12, 0.14, 0.15, 0.2, 0.25, 0.3]
# The paper's Table 3: (successful, attempts) per density.
PAPER = {
    "alley": {0.01: (59, 60), 0.03: (180, 180), 0.05: (230, 230), 0.07: (380, 380), 0.09: (489, 490),
              0.1: (489, 490), 0.11: (477, 480), 0.12: (448, 460), 0.14: (428, 440), 0.15: (421, 440),
              0.2: (365, 370), 0.25: (283, 300), 0.3: (255, 260)},
    "unstructured": {0.01: (230, 230), 0.03: (499, 500), 0.05: (498, 500), 0.07: (486, 490), 0.09: (398, 440),
                     0.1: (332, 360), 0.11: (283, 320), 0.12: (269, 270), 0.14: (251, 260), 0.15: (224, 230),
                     0.2: (90, 90), 0.25: (70, 70), 0.3: (70, 70)},
}


def make_forest(scenario, density, rng, size_m=50.0, resolution_m=0.1, radius_range=(0.1, 0.3),
                alley_width_range=(2.8, 3.6), source="sim", clutter="none", seed=None):
    """Returns (occupancy float32 (ny, nx), trees (n, 3) [x, y, r], start (x, y, yaw), info).

    ``source="sim"``: a sylva.sim.ForestWorld stand (``clutter`` "none" gives the paper's
    trunk-disc maps; other levels add stumps, logs and rocks as obstacles); "circles": numpy
    circle maps."""
    if source == "circles":
        return make_circle_forest(scenario, density, rng, size_m, resolution_m, radius_range, alley_width_range)
    if source != "sim":
        raise ValueError("unknown forest source '{}' (sim or circles)".format(source))
    if scenario not in ("alley", "unstructured"):
        raise ValueError("unknown scenario '{}' (alley or unstructured)".format(scenario))
    from sylva import sim

    cfg = sim.ForestConfig()
    cfg.size_x_m = cfg.size_y_m = size_m
    cfg.density_trees_per_m2 = density
    cfg.layout = scenario
    width = float(rng.uniform(*alley_width_range))
    cfg.alley_width_m = width
    cfg.clearing_size_m = 10.0
    cfg.trunk_radius_min_m, cfg.trunk_radius_max_m = radius_range
    cfg.apply_clutter_level(clutter)
    if clutter == "none":
        # The paper's forests: vertical round trunks, uniform positions (only overlaps
        # rejected), flat ground; occupancy = trunk discs.
        cfg.min_trunk_gap_m = 0.0
        cfg.max_lean_deg = 0.0
        cfg.max_ellipticity = 0.0
        t = cfg.terrain
        t.slope_deg = 0.0
        t.bump_amplitude_m = 0.0
        t.roughness_amplitude_m = 0.0
        t.ditch_count = 0
        cfg.terrain = t
    cfg.seed = int(seed if seed is not None else rng.integers(1, 2 ** 31 - 1))
    world = sim.ForestWorld.generate(cfg)
    gt = world.ground_truth_map(resolution_m)
    occ = np.array(gt["obstacle"], dtype=np.float32)
    ta = world.trees_arrays()
    trees = np.column_stack([ta["position"], 0.5 * ta["dbh_m"]]) if len(ta["dbh_m"]) else np.zeros((0, 3))
    # The ground-truth layer marks cells whose centre a stem covers; thin stems can fall
    # between cell centres, so add every cell a trunk disc overlaps.
    rasterize_trunks(occ, trees, resolution_m)
    c = size_m / 2.0
    info = {"forest": "sim", "forest_seed": cfg.seed}
    if scenario == "alley":
        start = (4.0, c, 0.0)
        info["alley_width_m"] = width
    else:
        start = (c, c, float(rng.uniform(-math.pi, math.pi)))
    return occ, trees, start, info


def make_circle_forest(scenario, density, rng, size_m=50.0, resolution_m=0.1, radius_range=(0.1, 0.3),
                alley_width_range=(2.8, 3.6)):
    """Returns (occupancy float32 (ny, nx), trees (n, 3) [x, y, r], start (x, y, yaw), info)."""
    area = size_m * size_m
    n = rng.poisson(density * area)
    xy = rng.uniform(0.0, size_m, size=(n, 2))
    r = rng.uniform(radius_range[0], radius_range[1], size=n)
    trees = np.column_stack([xy, r])
    info = {"forest": "circles"}
    c = size_m / 2.0
    if scenario == "alley":
        width = rng.uniform(*alley_width_range)
        keep = np.abs(trees[:, 1] - c) - trees[:, 2] >= width / 2.0
        trees = trees[keep]
        start = (4.0, c, 0.0)
        info["alley_width_m"] = float(width)
    elif scenario == "unstructured":
        keep = ~((np.abs(trees[:, 0] - c) - trees[:, 2] < 5.0) & (np.abs(trees[:, 1] - c) - trees[:, 2] < 5.0))
        trees = trees[keep]
        start = (c, c, float(rng.uniform(-math.pi, math.pi)))
    else:
        raise ValueError("unknown scenario '{}' (alley or unstructured)".format(scenario))
    nx = ny = int(round(size_m / resolution_m))
    occ = np.zeros((ny, nx), dtype=np.float32)
    rasterize_trunks(occ, trees, resolution_m)
    return occ, trees, start, info


def rasterize_trunks(occ, trees, resolution_m):
    """Marks every cell a trunk disc overlaps (not only the cells whose centre it covers), so
    that a trunk thinner than a cell still blocks the planner, as a mapped trunk does."""
    ny, nx = occ.shape
    x0 = np.arange(nx) * resolution_m
    y0 = np.arange(ny) * resolution_m
    for x, y, rad in trees:
        i0, i1 = max(0, int((x - rad) / resolution_m) - 1), min(nx, int((x + rad) / resolution_m) + 2)
        j0, j1 = max(0, int((y - rad) / resolution_m) - 1), min(ny, int((y + rad) / resolution_m) + 2)
        # Distance from the disc centre to the nearest point of each cell square.
        dx = np.clip(x, x0[i0:i1], x0[i0:i1] + resolution_m)[None, :] - x
        dy = np.clip(y, y0[j0:j1], y0[j0:j1] + resolution_m)[:, None] - y
        occ[j0:j1, i0:i1][dx * dx + dy * dy <= rad * rad] = 1.0
    return occ


def pick_targets(scenario, trees, start, max_targets, rng, size_m=50.0):
    """At most ``max_targets`` trees (rows [x, y, r] in m) drawn with ``rng`` whose approach
    poses fit the forest: in an alley those within 6 m of its centre line ahead of the
    start, elsewhere those at least 4 m inside the square of ``size_m``."""
    if len(trees) == 0:
        return np.zeros((0, 3))
    c = size_m / 2.0
    if scenario == "alley":
        # Within 6 m of the alley centre, not behind the start, with the arm's reach inside the map.
        cand = trees[(np.abs(trees[:, 1] - c) <= 6.0) & (trees[:, 0] > start[0] + 2.0) & (trees[:, 0] < size_m - 4.0)]
    else:
        m = 4.0
        cand = trees[(trees[:, 0] > m) & (trees[:, 0] < size_m - m) & (trees[:, 1] > m) & (trees[:, 1] < size_m - m)]
    if len(cand) > max_targets:
        cand = cand[rng.choice(len(cand), size=max_targets, replace=False)]
    return cand


def _summary(values):
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return None
    return {"median": float(np.median(v)), "mean": float(v.mean()), "p90": float(np.percentile(v, 90)),
            "max": float(v.max()), "n": int(v.size)}


def _forest_rng(settings, scenario, density):
    return np.random.default_rng(int(settings["seed"] + 1000 * density + (0 if scenario == "alley" else 7)))


def _grid(occ, resolution_m):
    from sylva import mapping

    grid = mapping.GridMap(np.array([0.0, 0.0]), resolution_m, occ.shape[1], occ.shape[0])
    grid.set("occupancy", occ)
    return grid


def _planner_config(settings, name, seed, budget_s=None):
    from sylva import planning

    budget = budget_s if budget_s is not None else settings["budget_s"]
    direct = "true" if settings.get("direct_connection", True) else "false"
    return planning.BasePlannerConfig.from_yaml(
        "planner: {}\ntime_budget_s: {}\ntime_budget_clock: {}\nseed: {}\ndirect_connection: {}\n"
        "improve_direct_connection: {}\n"
        "lattice_heuristic_weight: {}\napproach:\n  num_headings: {}\n  headings_from_start: {}\n".format(
            name, float(budget), settings.get("clock", "cpu"), int(seed), direct,
            "true" if settings.get("improve_direct_connection", True) else "false",
            float(settings.get("lattice_heuristic_weight", 1.0)), int(settings.get("approach_headings", 5)),
            "true" if settings.get("headings_from_start", True) else "false"))


def evaluate_targets(settings, checker, start, targets, model, tag="", details=None):
    """Plans every target with every planner and trial; returns (per_planner records on
    feasible targets, feasible flags, count of targets without approach pose, per_planner
    [successes, attempts] per feasible target). With a list
    ``details``, appends per target {target, feasible, plans: {planner: [PlanResult]},
    feasibility_plan} for the failure analysis."""
    from sylva import planning

    per_planner = {p: [] for p in settings["planners"]}
    per_target = {p: [] for p in settings["planners"]}
    feasible = []
    n_no_candidates = 0
    for ti, tgt in enumerate(targets):
        tree_xy = np.array(tgt[:2], dtype=float)
        solved_any = False
        target_records = {}
        for pname in settings["planners"]:
            recs = []
            for trial in range(settings.get("planner_trials", {}).get(pname, settings["trials"])):
                cfg = _planner_config(settings, pname, 1 + trial + 100 * ti)
                plan = planning.BasePlanner(model, cfg).plan_with_checker(checker, start, tree_xy)
                recs.append(plan)
                solved_any = solved_any or plan.success()
                if plan.status in (planning.PlanStatus.NO_APPROACH_POSE, planning.PlanStatus.INVALID_START) \
                        or plan.proven_unreachable or pname in DETERMINISTIC:
                    break  # deterministic outcome: no need for more trials
            target_records[pname] = recs
        # Deterministic failures: no approach pose, start in collision, or proven unreachable.
        no_candidates = all((r.status != planning.PlanStatus.NO_PATH or r.proven_unreachable) and not r.success()
                            for recs in target_records.values() for r in recs)
        if no_candidates:
            n_no_candidates += 1
        is_feasible = solved_any
        feasibility_plan = None
        if not solved_any and not no_candidates:
            # The paper's feasibility test: a path within 30 s of planning (here the
            # bidirectional planner, which finds first solutions fastest).
            fplanner = settings.get("feasibility_planner", "rrtconnect")
            cfg = _planner_config(settings, fplanner, 7777 + ti, settings["feasibility_budget_s"])
            feasibility_plan = planning.BasePlanner(model, cfg).plan_with_checker(checker, start, tree_xy)
            is_feasible = feasibility_plan.success()
        feasible.append(is_feasible)
        if details is not None:
            details.append({"target": [float(v) for v in tgt[:3]], "feasible": bool(is_feasible),
                            "plans": target_records, "feasibility_plan": feasibility_plan})
        if is_feasible:
            for pname, recs in target_records.items():
                per_planner[pname].extend(recs)
                per_target[pname].append([sum(1 for r in recs if r.success()), len(recs)])
    return per_planner, feasible, n_no_candidates, per_target


def _path_margin(checker, model, plan, margins=(0.05, 0.1, 0.2, 0.3, 0.5)):
    """Largest lateral and longitudinal margin m of ``margins`` by which the path footprint
    can grow (each side) and the whole path of ``plan`` stays free: 0 means the path passes
    within 5 cm of an obstacle somewhere (a narrow passage for a sampling planner)."""
    from sylva import core

    verts = np.array([list(v) for v in model.path_footprint().vertices])
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    arr = plan.path_array()[::3]
    best = 0.0
    for m in margins:
        poly = core.Polygon2([np.array([lo[0] - m, lo[1] - m]), np.array([hi[0] + m, lo[1] - m]),
                              np.array([hi[0] + m, hi[1] + m]), np.array([lo[0] - m, hi[1] + m])])
        if all(checker.is_polygon_free(poly.transformed(core.Pose2(*row[:3]))) for row in arr):
            best = m
        else:
            break
    return best


def classify_failures(details, checker, model):
    """Why did the failed attempts on feasible targets fail? Per failed attempt: the status
    and, for budget timeouts, how hard the target is: the CPU time the reference solution
    (another attempt's, else the feasibility run's) needed to its first solution, its
    clearance margin (see _path_margin), its cusps, and the number of candidate goals."""
    from sylva import planning

    out = []
    for d in details:
        if not d["feasible"]:
            continue
        all_recs = [r for recs in d["plans"].values() for r in recs]
        ref = next((r for r in all_recs if r.success()), None) or d["feasibility_plan"]
        for pname, recs in d["plans"].items():
            for r in recs:
                if r.success():
                    continue
                if r.status == planning.PlanStatus.INVALID_START:
                    cause = "start_in_collision"
                elif r.status == planning.PlanStatus.NO_APPROACH_POSE:
                    cause = "no_surviving_candidate"
                elif "collision-free path footprint" in r.message:
                    cause = "no_candidate_with_free_path_footprint"
                elif "dense footprint check" in r.message:
                    cause = "post_processing_invalid"
                else:
                    cause = "budget_exhausted"
                item = {"target": d["target"], "planner": pname, "cause": cause, "message": r.message,
                        "candidates": len(r.approach.poses), "t_plan_cpu_s": r.t_plan_cpu_s, "t_plan_s": r.t_plan_s}
                if ref is not None and ref.success():
                    item["reference"] = {"t_init_cpu_s": ref.t_init_cpu_s, "d_final_m": ref.d_final_m,
                                         "d_lb_m": ref.d_lb_m, "cusps": max(0, len(ref.path) - 1),
                                         "direct": bool(ref.direct_connection),
                                         "margin_m": _path_margin(checker, model, ref)}
                out.append(item)
    return out


def _count_causes(failures):
    counts = {}
    for f in failures:
        counts[f["cause"]] = counts.get(f["cause"], 0) + 1
    return counts


def own_feasibility_stats(per_target):
    """The paper's success figure for one planner: its feasible targets are those it solved
    itself (the paper: its planner within 30 s; here: at least one of its trials), not those
    any planner of the comparison solved."""
    own = [c for c in per_target if c[0] > 0]
    return {"per_target_successes": per_target, "own_feasible_targets": len(own),
            "success_over_own_feasible": (sum(c[0] for c in own) / sum(c[1] for c in own)) if own else None}


def planner_stats(recs, per_target=None):
    """One planner's figures over its PlanResults: attempts, successes, the median / mean of
    its times (ms) and lengths (m) and their ratios to the lower bounds; with ``per_target``,
    the success over the targets it solved itself."""
    ok = [r for r in recs if r.success()]
    extra = own_feasibility_stats(per_target) if per_target is not None else {}
    return {
        **extra,
        "attempts": len(recs), "successes": len(ok),
        "success_rate": (len(ok) / len(recs)) if recs else None,
        "direct_fraction": (sum(1 for r in ok if getattr(r, "direct_connection", False)) / len(ok)) if ok else None,
        "t_approach_ms": _summary([r.t_approach_s * 1e3 for r in recs]),
        "t_init_ms": _summary([r.t_init_s * 1e3 for r in ok]),
        "t_init_cpu_ms": _summary([r.t_init_cpu_s * 1e3 for r in ok]),
        "t_total_ms": _summary([r.t_total_s * 1e3 for r in ok]),
        "t_plan_ms": _summary([r.t_plan_s * 1e3 for r in recs]),
        "t_plan_cpu_ms": _summary([r.t_plan_cpu_s * 1e3 for r in recs]),
        "d_init_m": _summary([r.d_init_m for r in ok]),
        "d_final_m": _summary([r.d_final_m for r in ok]),
        "d_lb_m": _summary([r.d_lb_m for r in ok]),
        "d_rs_lb_m": _summary([getattr(r, "d_rs_lb_m", float("nan")) for r in ok]),
        "d_final_over_d_lb": _summary([r.d_final_m / r.d_lb_m for r in ok if r.d_lb_m > 0]),
        # The turning-radius-aware bound: obstacle-free Reeds-Shepp distance to the nearest candidate.
        "d_final_over_d_rs_lb": _summary([r.d_final_m / r.d_rs_lb_m for r in ok if r.d_rs_lb_m > 0]),
        # Planner-independent floor of d_final/d_lb per target: min over the candidates of
        # RS(start, g) / |g - start| (no planner can end on a candidate with a smaller ratio).
        "d_ratio_floor": _summary([r.d_ratio_floor for r in ok]),
        # Rows where the start heading forces a turn (d_rs_lb > 1.1 d_lb): the d_final figure there.
        "turning_d_final_over_d_lb": _summary([r.d_final_m / r.d_lb_m for r in ok
                                               if r.d_lb_m > 0 and r.d_rs_lb_m > 1.1 * r.d_lb_m]),
        "candidates_feasible": _summary([len(r.approach.poses) for r in recs]),
    }


def run(settings, progress=True):
    """The evaluation over every scenario and density of ``settings``, every planner and
    trial; returns the result dict ``sylva eval planning`` writes (without the forest patch,
    forest_patch())."""
    from sylva import core, machine, planning

    model = machine.MachineModel.heap_default()
    res = {"settings": settings, "scenarios": {}}
    t_start = time.monotonic()
    c_start = time.process_time()
    for scenario in settings["scenarios"]:
        rows = []
        for density in settings["densities"]:
            t_row = time.monotonic()
            rng = _forest_rng(settings, scenario, density)
            occ, trees, start_t, info = make_forest(scenario, density, rng, size_m=settings["size_m"],
                                                    resolution_m=settings["resolution_m"],
                                                    source=settings.get("forest", "sim"))
            checker = planning.FootprintChecker(_grid(occ, settings["resolution_m"]))
            start = core.Pose2(*start_t)
            targets = pick_targets(scenario, trees, start_t, settings["max_targets"], rng, size_m=settings["size_m"])
            per_planner, feasible, n_no_candidates, per_target = evaluate_targets(settings, checker, start, targets,
                                                                                 model)
            row = {"density": density, "n_trees": int(len(trees)), "n_targets": int(len(targets)),
                   "n_feasible": int(sum(feasible)), "n_without_approach_pose": n_no_candidates, "planners": {}}
            row.update(info)
            for pname, recs in per_planner.items():
                row["planners"][pname] = planner_stats(recs, per_target[pname])
            paper = PAPER[scenario].get(density)
            row["paper_success_rate"] = (paper[0] / paper[1]) if paper else None
            row["wall_s"] = time.monotonic() - t_row
            rows.append(row)
            if progress:
                parts = ["{} {:.2f}: {} trees, {}/{} feasible".format(scenario, density, row["n_trees"],
                                                                         row["n_feasible"], row["n_targets"])]
                for pname, st in row["planners"].items():
                    parts.append("{} {}/{}".format(pname, st["successes"], st["attempts"]))
                parts.append("({:.0f} s)".format(time.monotonic() - t_start))
                print("  ".join(parts), file=sys.stderr, flush=True)
        res["scenarios"][scenario] = rows
    res["elapsed_s"] = time.monotonic() - t_start
    res["cpu_s"] = time.process_time() - c_start
    return res


def forest_patch(settings, n_targets=51, density=0.14, clutter="medium", progress=True):
    """The paper's forest-patch test (Table 4): a stand of density 0.14 with an alley,
    targets the trees nearest the alley centre line, infeasible ones (no path within the
    feasibility budget) discarded. Here a ForestWorld stand with clutter (stumps, logs and
    rocks are obstacles as well)."""
    from sylva import core, machine, planning

    model = machine.MachineModel.heap_default()
    t0 = time.monotonic()
    rng = np.random.default_rng(int(settings["seed"]) + 14)
    occ, trees, start_t, info = make_forest("alley", density, rng, size_m=settings["size_m"],
                                            resolution_m=settings["resolution_m"], source="sim", clutter=clutter)
    checker = planning.FootprintChecker(_grid(occ, settings["resolution_m"]))
    c = settings["size_m"] / 2.0
    cand = trees[(trees[:, 0] > start_t[0] + 2.0) & (trees[:, 0] < settings["size_m"] - 4.0)]
    cand = cand[np.argsort(np.abs(cand[:, 1] - c), kind="stable")][:n_targets]
    details = []
    per_planner, feasible, n_no, per_target = evaluate_targets(settings, checker, core.Pose2(*start_t), cand, model,
                                                               details=details)
    failures = classify_failures(details, checker, model)
    out = {"density": density, "clutter": clutter, "n_trees": int(len(trees)), "n_targets": int(len(cand)),
           "n_feasible": int(sum(feasible)), "n_without_approach_pose": n_no, "paper_success_rate": 0.98,
           "planners": {p: planner_stats(r, per_target[p]) for p, r in per_planner.items()},
           "wall_s": time.monotonic() - t0,
           "failures": failures,
           "failure_causes": {p: _count_causes([f for f in failures if f["planner"] == p]) for p in per_planner}}
    out.update(info)
    if progress:
        print("forest patch: " + ", ".join("{} {}/{}".format(p, s["successes"], s["attempts"])
                                           for p, s in out["planners"].items())
              + " ({}/{} feasible, {:.0f} s)".format(out["n_feasible"], out["n_targets"], out["wall_s"]),
              file=sys.stderr, flush=True)
    return out


def _fmt(d, key="median", spec="{:.1f}"):
    return spec.format(d[key]) if d else "-"


def markdown_table(result):
    """The result of run() as markdown tables, one per scenario."""
    lines = []
    for scenario, rows in result["scenarios"].items():
        planners = list(rows[0]["planners"]) if rows else []
        lines.append("### {}".format(scenario))
        lines.append("")
        lines.append("Success = successful / attempts on feasible targets; own = the same over the targets "
                     "this planner solved at least once (the paper's feasible set for its planner); times and "
                     "lengths are medians over successful attempts (t_approach over all attempts).")
        lines.append("")
        for p in planners:
            lines.append("#### planner `{}`".format(p))
            lines.append("")
            lines.append("| density | trees | targets | feasible | success | own | paper | direct | t_approach [ms] | "
                         "t_init [ms] | t_init CPU [ms] | t_plan CPU [ms] | t_total [ms] | d_init [m] | d_final [m] | "
                         "d_lb [m] | d_final/d_lb | floor of d_final/d_lb | d_final/d_rs_lb |")
            lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
            for r in rows:
                st = r["planners"][p]
                sr = "{}/{} = {:.3f}".format(st["successes"], st["attempts"], st["success_rate"]) \
                    if st["attempts"] else "-"
                paper = "{:.3f}".format(r["paper_success_rate"]) if r["paper_success_rate"] is not None else "-"
                direct = "{:.2f}".format(st["direct_fraction"]) if st["direct_fraction"] is not None else "-"
                own = "{:.3f} ({})".format(st["success_over_own_feasible"], st["own_feasible_targets"]) \
                    if st.get("success_over_own_feasible") is not None else "-"
                lines.append("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |".format(
                    r["density"], r["n_trees"], r["n_targets"], r["n_feasible"], sr, own, paper, direct,
                    _fmt(st["t_approach_ms"]), _fmt(st["t_init_ms"]), _fmt(st.get("t_init_cpu_ms")),
                    _fmt(st.get("t_plan_cpu_ms")), _fmt(st["t_total_ms"]),
                    _fmt(st["d_init_m"]), _fmt(st["d_final_m"]), _fmt(st["d_lb_m"]),
                    _fmt(st["d_final_over_d_lb"], spec="{:.3f}"), _fmt(st.get("d_ratio_floor"), spec="{:.3f}"),
                    _fmt(st.get("d_final_over_d_rs_lb"), spec="{:.3f}")))
            lines.append("")
    fp = result.get("forest_patch")
    if fp:
        lines.append("### forest patch (density {}, clutter {}, {} targets, {} feasible; paper success 0.98)".format(
            fp["density"], fp["clutter"], fp["n_targets"], fp["n_feasible"]))
        lines.append("")
        lines.append("| planner | success | t_approach [ms] | t_init [ms] | t_total [ms] | d_init [m] | d_final [m] "
                     "| d_lb [m] |")
        lines.append("|---|---|---|---|---|---|---|---|")
        for p, st in fp["planners"].items():
            sr = "{}/{} = {:.3f}".format(st["successes"], st["attempts"], st["success_rate"]) if st["attempts"] else "-"
            lines.append("| {} | {} | {} | {} | {} | {} | {} | {} |".format(
                p, sr, _fmt(st["t_approach_ms"]), _fmt(st["t_init_ms"]), _fmt(st["t_total_ms"]),
                _fmt(st["d_init_m"]), _fmt(st["d_final_m"]), _fmt(st["d_lb_m"])))
        lines.append("")
        if fp.get("failure_causes"):
            lines.append("Failure causes (attempts on feasible targets): " + "; ".join(
                "{}: {}".format(p, ", ".join("{} {}".format(k, v) for k, v in c.items()) or "none")
                for p, c in fp["failure_causes"].items()))
            lines.append("")
    mission = result.get("mission_10_trees")
    if mission:
        lines.append("### 10-tree mission: operator order vs optimised order")
        lines.append("")
        lines.append("| order | visited | total path [m] | method | time [s] |")
        lines.append("|---|---|---|---|---|")
        for k in ("operator", "optimized"):
            m = mission[k]
            lines.append("| {} | {} | {:.1f} | {} | {:.1f} |".format(k, m["visited"], m["total_length_m"], m["method"],
                                                                       m["time_s"]))
        if "reduction_percent" in mission:
            lines.append("")
            lines.append("Reduction of the total path: {:.1f} %".format(mission["reduction_percent"]))
        lines.append("")
    return "\n".join(lines)


def plot_results(result, out_prefix):
    """Plots of run()'s result (success, times, lengths over the density) as PNG files named
    ``{out_prefix}_{scenario}.png``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for scenario, rows in result["scenarios"].items():
        if not rows:
            continue
        dens = [r["density"] for r in rows]
        planners = list(rows[0]["planners"])
        fig, axes = plt.subplots(1, 3, figsize=(15, 4))
        ax = axes[0]
        ax.plot(dens, [r["n_feasible"] / r["n_targets"] if r["n_targets"] else np.nan for r in rows], "k--",
                label="feasible targets")
        ax.plot(dens, [r["paper_success_rate"] for r in rows], "k:", label="paper success")
        for p in planners:
            ax.plot(dens, [r["planners"][p]["success_rate"] if r["planners"][p]["success_rate"] is not None
                           else np.nan for r in rows], "o-", label=p + " success")
        ax.set_xlabel("density [trees/m^2]")
        ax.set_ylim(0, 1.05)
        ax.set_title(scenario + ": success rate")
        ax.legend(fontsize=7)
        ax = axes[1]
        for p in planners:
            for key, style in (("t_approach_ms", "s-"), ("t_init_ms", "o-"), ("t_total_ms", "^-")):
                ax.plot(dens, [r["planners"][p][key]["median"] if r["planners"][p][key] else np.nan for r in rows],
                        style, label="{} {}".format(p, key.replace("_ms", "")))
        ax.set_yscale("log")
        ax.set_xlabel("density [trees/m^2]")
        ax.set_ylabel("median [ms]")
        ax.set_title("planning times")
        ax.legend(fontsize=6)
        ax = axes[2]
        for p in planners:
            for key, style in (("d_init_m", "o-"), ("d_final_m", "s-")):
                ax.plot(dens, [r["planners"][p][key]["median"] if r["planners"][p][key] else np.nan for r in rows],
                        style, label="{} {}".format(p, key[:-2]))
        p0 = planners[0]
        ax.plot(dens, [r["planners"][p0]["d_lb_m"]["median"] if r["planners"][p0]["d_lb_m"] else np.nan
                       for r in rows], "k--", label="d_lb")
        ax.set_xlabel("density [trees/m^2]")
        ax.set_ylabel("median [m]")
        ax.set_title("path lengths")
        ax.legend(fontsize=6)
        fig.tight_layout()
        name = "{}_{}.png".format(out_prefix, scenario)
        fig.savefig(name, dpi=100)
        plt.close(fig)
        files.append(name)
    return files


def example_plot(settings, scenario, density, path_png):
    """The paper's Fig. 14a/15a: one forest with one planned path."""
    from sylva import core, machine, planning
    from sylva.planning_plot import plot_plan

    rng = _forest_rng(settings, scenario, density)
    occ, trees, start_t, _ = make_forest(scenario, density, rng, size_m=settings["size_m"],
                                         resolution_m=settings["resolution_m"], source=settings.get("forest", "sim"))
    grid = _grid(occ, settings["resolution_m"])
    targets = pick_targets(scenario, trees, start_t, settings["max_targets"], rng, size_m=settings["size_m"])
    model = machine.MachineModel.heap_default()
    planner = planning.BasePlanner(model, _planner_config(settings, settings["planners"][0], 1))
    # Prefer a target whose plan is not the trivial direct curve, to show the planner at work.
    best = None
    for tgt in targets:
        plan = planner.plan(grid, core.Pose2(*start_t), np.array(tgt[:2]))
        if plan.success():
            best = (plan, tgt)
            if not getattr(plan, "direct_connection", True):
                break
    if best is None:
        return None
    plan, tgt = best
    plot_plan(path_png, grid, plan, start_t, tgt[:2], footprint=model.path_footprint(),
              title="{} forest, density {}".format(scenario, density), targets=targets[:, :2])
    return path_png


def mission_benchmark(seed=2021, n_trees=10, density=0.05, size_m=50.0, resolution_m=0.1, forest="sim"):
    """Total driven path of a 10-tree mission: the operator's (random) order vs the optimised one."""
    from sylva import core, machine, planning

    rng = np.random.default_rng(seed)
    occ, trees, start_t, _ = make_forest("alley", density, rng, size_m=size_m, resolution_m=resolution_m,
                                         source=forest)
    grid = _grid(occ, resolution_m)
    targets = pick_targets("alley", trees, start_t, n_trees, rng, size_m=size_m)
    rng.shuffle(targets)  # the operator clicks trees in no particular order
    model = machine.MachineModel.heap_default()
    out = {"density": density, "n_trees": int(len(targets)), "seed": seed}
    for order in ("operator", "optimized"):
        cfg = planning.MissionPlannerConfig()
        cfg.order = order
        cfg.planner.planner = "rrtstar"
        cfg.planner.time_budget_s = 5.0
        cfg.planner.seed = 11
        t0 = time.monotonic()
        plan = planning.MissionPlanner(model, cfg).plan(grid, core.Pose2(*start_t),
                                                        [np.array(t[:2]) for t in targets])
        out[order] = {"total_length_m": plan.total_length_m, "visited": len(plan.order),
                      "order": [int(i) for i in plan.order],
                      "skipped": [s.reason for s in plan.skipped], "method": plan.method,
                      "estimated_length_m": plan.estimated_length_m, "time_s": time.monotonic() - t0}
    op, opt = out["operator"], out["optimized"]
    if op["visited"] == opt["visited"] and op["total_length_m"] > 0:
        out["reduction_percent"] = 100.0 * (1.0 - opt["total_length_m"] / op["total_length_m"])
    return out


def _load():
    try:
        return list(os.getloadavg())
    except OSError:
        return None


def _run(args):
    if args.quick:
        settings = {"densities": [0.01, 0.05, 0.1, 0.12, 0.15, 0.2, 0.3], "max_targets": 4, "trials": 2,
                    "feasibility_budget_s": 10.0, "patch_targets": 12, "patch_trials": 1}
    else:
        settings = {"densities": DENSITIES, "max_targets": 50, "trials": 10, "feasibility_budget_s": 30.0,
                    "patch_targets": 51, "patch_trials": 10}
    settings.update({"scenarios": ["alley", "unstructured"], "budget_s": args.budget, "size_m": 50.0,
                     "resolution_m": 0.1, "seed": args.seed, "planners": args.planners.split(","),
                     "forest": args.forest, "direct_connection": not args.no_direct, "clock": args.clock,
                     "improve_direct_connection": not args.no_improve_direct,
                     "feasibility_planner": args.feasibility_planner})
    if args.planner_trials:
        settings["planner_trials"] = {k: int(v) for k, v in (kv.split("=") for kv in args.planner_trials.split(","))}
    settings["approach_headings"] = args.approach_headings
    settings["headings_from_start"] = not args.world_headings
    if args.max_targets:
        settings["max_targets"] = args.max_targets
    if args.trials:
        settings["trials"] = settings["patch_trials"] = args.trials
    if args.feasibility_budget:
        settings["feasibility_budget_s"] = args.feasibility_budget
    if args.densities:
        settings["densities"] = [float(d) for d in args.densities.split(",")]
    if args.scenarios is not None:
        settings["scenarios"] = [x for x in args.scenarios.split(",") if x]
    if args.patch_targets is not None:
        settings["patch_targets"] = args.patch_targets
    load_before = _load()
    result = run(settings)
    if settings["patch_targets"] > 0:
        patch_settings = dict(settings, trials=settings["patch_trials"])
        result["forest_patch"] = forest_patch(patch_settings, n_targets=settings["patch_targets"])
    if not args.no_mission:
        result["mission_10_trees"] = mission_benchmark(seed=args.seed, forest=args.forest)
        print("mission: " + json.dumps(result["mission_10_trees"]), file=sys.stderr)
    out_prefix = os.path.splitext(args.json)[0] if args.json else "planning_eval"
    result["markdown"] = markdown_table(result)
    result["plots"] = plot_results(result, out_prefix)
    if result["scenarios"]:
        for scen, dens in (("alley", 0.1), ("unstructured", 0.1)):
            if scen in result["scenarios"]:
                ex = example_plot(settings, scen, dens, "{}_example_{}.png".format(out_prefix, scen))
                if ex:
                    result["plots"].append(ex)
    result["machine"] = {"load_before": load_before, "load_after": _load(), "cpus": os.cpu_count()}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
        with open(out_prefix + ".md", "w") as f:
            f.write(result["markdown"] + "\n")
    print(result["markdown"])
    return result


def register(eval_subparsers):
    """Adds ``sylva eval planning`` to the evaluation's verbs."""
    p = eval_subparsers.add_parser("planning", help="the paper's planner evaluation (alley / unstructured forests)",
                                   description=__doc__)
    p.add_argument("--json", help="write the figures as JSON (plus .md table and .png plots beside it)")
    p.add_argument("--quick", action="store_true", help="7 densities, 4 targets, 2 trials, 12 patch targets (minutes)")
    p.add_argument("--planners", default="hybrid_astar,rrtstar", help="comma-separated planners to compare")
    p.add_argument("--clock", default="cpu", choices=["cpu", "wall"],
                   help="the budget's clock: planner CPU time (the paper's t_cpu, default) or wall time")
    p.add_argument("--planner-trials", help="per-planner trial counts, e.g. rrtstar=2 (default: --trials)")
    p.add_argument("--feasibility-planner", default="rrtconnect",
                   help="planner of the long feasibility run for targets no attempt solved (paper: 30 s)")
    p.add_argument("--forest", default="sim", choices=["sim", "circles"],
                   help="forest maps from sylva.sim.ForestWorld (default) or numpy circle maps")
    p.add_argument("--budget", type=float, default=5.0, help="planning time budget per attempt (paper: 5 s)")
    p.add_argument("--feasibility-budget", type=float, help="feasibility run per unsolved target (paper: 30 s)")
    p.add_argument("--no-improve-direct", action="store_true",
                   help="hybrid A*: keep a direct curve to a later candidate without the bounded search for a "
                        "shorter path (the library and the eval search by default)")
    p.add_argument("--no-direct", action="store_true",
                   help="disable the direct Reeds-Shepp shot before sampling (the paper's plain RRT*)")
    p.add_argument("--approach-headings", type=int, default=5,
                   help="K headings per candidate position (paper's example grid: 5)")
    p.add_argument("--world-headings", action="store_true",
                   help="candidate headings start at -pi (world-fixed, the paper's) instead of at the "
                        "start yaw (the library's and the evaluation's default: the current heading is a "
                        "candidate, so a tree beside the alley ahead is reached by driving straight)")
    p.add_argument("--max-targets", type=int)
    p.add_argument("--trials", type=int)
    p.add_argument("--densities", help="comma-separated densities (trees/m^2)")
    p.add_argument("--scenarios", help="alley,unstructured (empty: only the forest patch / mission)")
    p.add_argument("--patch-targets", type=int, help="forest-patch targets (0 skips it; full run 51)")
    p.add_argument("--seed", type=int, default=2021)
    p.add_argument("--no-mission", action="store_true", help="skip the 10-tree visiting-order benchmark")
    p.set_defaults(func=_run)
