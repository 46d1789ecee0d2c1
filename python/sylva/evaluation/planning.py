"""``sylva eval planning``: the paper's planner evaluation (Sec. 9.2, Table 3) reproduced.

Simulated forests as occupancy maps of circular trunks (tree count Poisson, positions and
radii uniform, as the paper), two scenarios:

* ``alley``: a forest alley at least 2.8 m wide along x through the map centre, the start
  at its beginning; targets are trees within 6 m of the alley centre line;
* ``unstructured``: a 10 m x 10 m clearing in the middle with the start at its centre;
  targets are random trees.

For each density, up to N targets, T trials (seeds) per target and planner. A target is
feasible if any planner finds a path (any trial, or a long feasibility run of
``rrtconnect``: 30 s in the full run). Success rate = successful attempts / attempts on
feasible targets with the 5 s budget. The circle maps are generated here with numpy
(the paper's planning evaluation used such occupancy maps directly).
"""
import json
import math
import os
import sys
import time

import numpy as np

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
                alley_width_range=(2.8, 3.6)):
    """Returns (occupancy float32 (ny, nx), trees (n, 3) [x, y, r], start (x, y, yaw), info)."""
    area = size_m * size_m
    n = rng.poisson(density * area)
    xy = rng.uniform(0.0, size_m, size=(n, 2))
    r = rng.uniform(radius_range[0], radius_range[1], size=n)
    trees = np.column_stack([xy, r])
    info = {}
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
    # Keep the start footprint's surroundings inside the map for the alley start.
    nx = ny = int(round(size_m / resolution_m))
    occ = np.zeros((ny, nx), dtype=np.float32)
    cx = (np.arange(nx) + 0.5) * resolution_m
    cy = (np.arange(ny) + 0.5) * resolution_m
    for x, y, rad in trees:
        i0, i1 = max(0, int((x - rad) / resolution_m) - 1), min(nx, int((x + rad) / resolution_m) + 2)
        j0, j1 = max(0, int((y - rad) / resolution_m) - 1), min(ny, int((y + rad) / resolution_m) + 2)
        dx = cx[i0:i1][None, :] - x
        dy = cy[j0:j1][:, None] - y
        occ[j0:j1, i0:i1][dx * dx + dy * dy <= rad * rad] = 1.0
    return occ, trees, start, info


def pick_targets(scenario, trees, start, max_targets, rng, size_m=50.0):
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


def run(settings, progress=True):
    from sylva import core, machine, mapping, planning

    model = machine.MachineModel.heap_default()
    res = {"settings": settings, "scenarios": {}}
    t_start = time.monotonic()
    for scenario in settings["scenarios"]:
        rows = []
        for density in settings["densities"]:
            rng = np.random.default_rng(int(settings["seed"] + 1000 * density + (0 if scenario == "alley" else 7)))
            occ, trees, start_t, info = make_forest(scenario, density, rng, size_m=settings["size_m"],
                                                    resolution_m=settings["resolution_m"])
            grid = mapping.GridMap(np.array([0.0, 0.0]), settings["resolution_m"], occ.shape[1], occ.shape[0])
            grid.set("occupancy", occ)
            checker = planning.FootprintChecker(grid)
            start = core.Pose2(*start_t)
            targets = pick_targets(scenario, trees, start_t, settings["max_targets"], rng, size_m=settings["size_m"])
            per_planner = {p: [] for p in settings["planners"]}
            feasible = []
            n_no_candidates = 0
            for ti, tgt in enumerate(targets):
                tree_xy = np.array(tgt[:2])
                solved_any = False
                target_records = {}
                for pname in settings["planners"]:
                    recs = []
                    for trial in range(settings["trials"]):
                        cfg = planning.BasePlannerConfig()
                        cfg.planner = pname
                        cfg.time_budget_s = settings["budget_s"]
                        cfg.seed = 1 + trial + 100 * ti
                        plan = planning.BasePlanner(model, cfg).plan_with_checker(checker, start, tree_xy)
                        recs.append(plan)
                        solved_any = solved_any or plan.success()
                        if plan.status == planning.PlanStatus.NO_APPROACH_POSE or plan.status == planning.PlanStatus.INVALID_START:
                            break  # deterministic outcome: no need for more trials
                    target_records[pname] = recs
                no_candidates = all(r.status != planning.PlanStatus.NO_PATH and not r.success()
                                    for recs in target_records.values() for r in recs)
                if no_candidates:
                    n_no_candidates += 1
                is_feasible = solved_any
                if not solved_any and not no_candidates:
                    cfg = planning.BasePlannerConfig()
                    cfg.planner = "rrtconnect"
                    cfg.time_budget_s = settings["feasibility_budget_s"]
                    cfg.seed = 7777 + ti
                    is_feasible = planning.BasePlanner(model, cfg).plan_with_checker(checker, start, tree_xy).success()
                feasible.append(is_feasible)
                if is_feasible:
                    for pname, recs in target_records.items():
                        per_planner[pname].extend(recs)
            row = {"density": density, "n_trees": int(len(trees)), "n_targets": int(len(targets)),
                   "n_feasible": int(sum(feasible)), "n_without_approach_pose": n_no_candidates, "planners": {}}
            row.update(info)
            for pname, recs in per_planner.items():
                ok = [r for r in recs if r.success()]
                row["planners"][pname] = {
                    "attempts": len(recs), "successes": len(ok),
                    "success_rate": (len(ok) / len(recs)) if recs else None,
                    "t_approach_ms": _summary([r.t_approach_s * 1e3 for r in recs]),
                    "t_init_ms": _summary([r.t_init_s * 1e3 for r in ok]),
                    "t_total_ms": _summary([r.t_total_s * 1e3 for r in ok]),
                    "d_init_m": _summary([r.d_init_m for r in ok]),
                    "d_final_m": _summary([r.d_final_m for r in ok]),
                    "d_lb_m": _summary([r.d_lb_m for r in ok]),
                    "d_final_over_d_lb": _summary([r.d_final_m / r.d_lb_m for r in ok if r.d_lb_m > 0]),
                    "candidates_feasible": _summary([len(r.approach.poses) for r in recs]),
                }
            paper = PAPER[scenario].get(density)
            row["paper_success_rate"] = (paper[0] / paper[1]) if paper else None
            rows.append(row)
            if progress:
                parts = ["{} {:.2f}: {} trees, {}/{} feasible".format(scenario, density, row["n_trees"],
                                                                         row["n_feasible"], row["n_targets"])]
                for pname, s in row["planners"].items():
                    parts.append("{} {}/{}".format(pname, s["successes"], s["attempts"]))
                parts.append("({:.0f} s)".format(time.monotonic() - t_start))
                print("  ".join(parts), file=sys.stderr, flush=True)
        res["scenarios"][scenario] = rows
    res["elapsed_s"] = time.monotonic() - t_start
    return res


def markdown_table(result):
    lines = []
    for scenario, rows in result["scenarios"].items():
        planners = list(rows[0]["planners"]) if rows else []
        lines.append("### {}".format(scenario))
        lines.append("")
        head = "| density | trees | targets | feasible | paper success |"
        sep = "|---|---|---|---|---|"
        for p in planners:
            head += " {p} success | {p} t_approach med [ms] | {p} t_init med [ms] | {p} d_final/d_lb med |".format(p=p)
            sep += "---|---|---|---|"
        lines += [head, sep]
        for r in rows:
            line = "| {} | {} | {} | {} | {} |".format(
                r["density"], r["n_trees"], r["n_targets"], r["n_feasible"],
                "{:.3f}".format(r["paper_success_rate"]) if r["paper_success_rate"] is not None else "-")
            for p in planners:
                s = r["planners"][p]
                fmt = lambda d: "{:.1f}".format(d["median"]) if d else "-"
                fmt3 = lambda d: "{:.3f}".format(d["median"]) if d else "-"
                sr = "{}/{} = {:.3f}".format(s["successes"], s["attempts"], s["success_rate"]) if s["attempts"] else "-"
                line += " {} | {} | {} | {} |".format(sr, fmt(s["t_approach_ms"]), fmt(s["t_init_ms"]),
                                                     fmt3(s["d_final_over_d_lb"]))
            lines.append(line)
        lines.append("")
    return "\n".join(lines)


def plot_results(result, out_prefix):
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
    from sylva import core, machine, mapping, planning
    from sylva.planning_plot import plot_plan

    rng = np.random.default_rng(int(settings["seed"] + 1000 * density + (0 if scenario == "alley" else 7)))
    occ, trees, start_t, _ = make_forest(scenario, density, rng, size_m=settings["size_m"],
                                         resolution_m=settings["resolution_m"])
    grid = mapping.GridMap(np.array([0.0, 0.0]), settings["resolution_m"], occ.shape[1], occ.shape[0])
    grid.set("occupancy", occ)
    targets = pick_targets(scenario, trees, start_t, settings["max_targets"], rng, size_m=settings["size_m"])
    model = machine.MachineModel.heap_default()
    cfg = planning.BasePlannerConfig()
    cfg.seed = 1
    cfg.time_budget_s = settings["budget_s"]
    planner = planning.BasePlanner(model, cfg)
    for tgt in targets:
        plan = planner.plan(grid, core.Pose2(*start_t), np.array(tgt[:2]))
        if plan.success():
            plot_plan(path_png, grid, plan, start_t, tgt[:2], footprint=model.path_footprint(),
                      title="{} forest, density {}".format(scenario, density), targets=targets[:, :2])
            return path_png
    return None


def mission_benchmark(seed=2021, n_trees=10, density=0.05, size_m=50.0, resolution_m=0.1):
    """Total driven path of a 10-tree mission: the operator's (random) order vs the optimised one."""
    from sylva import core, machine, mapping, planning

    rng = np.random.default_rng(seed)
    occ, trees, start_t, _ = make_forest("alley", density, rng, size_m=size_m, resolution_m=resolution_m)
    grid = mapping.GridMap(np.array([0.0, 0.0]), resolution_m, occ.shape[1], occ.shape[0])
    grid.set("occupancy", occ)
    targets = pick_targets("alley", trees, start_t, n_trees, rng, size_m=size_m)
    rng.shuffle(targets)  # the operator clicks trees in no particular order
    model = machine.MachineModel.heap_default()
    out = {"density": density, "n_trees": int(len(targets))}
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
                      "skipped": [s.reason for s in plan.skipped], "method": plan.method,
                      "estimated_length_m": plan.estimated_length_m, "time_s": time.monotonic() - t0}
    op, opt = out["operator"], out["optimized"]
    if op["visited"] == opt["visited"] and op["total_length_m"] > 0:
        out["reduction_percent"] = 100.0 * (1.0 - opt["total_length_m"] / op["total_length_m"])
    return out


def _run(args):
    if args.quick:
        settings = {"densities": [0.01, 0.05, 0.1, 0.12, 0.15, 0.2, 0.3], "max_targets": 4, "trials": 2,
                    "feasibility_budget_s": 5.0}
    else:
        settings = {"densities": DENSITIES, "max_targets": 50, "trials": 10, "feasibility_budget_s": 30.0}
    settings.update({"scenarios": ["alley", "unstructured"], "budget_s": 5.0, "size_m": 50.0,
                     "resolution_m": 0.1, "seed": args.seed, "planners": args.planners.split(",")})
    if args.max_targets:
        settings["max_targets"] = args.max_targets
    if args.trials:
        settings["trials"] = args.trials
    if args.densities:
        settings["densities"] = [float(d) for d in args.densities.split(",")]
    if args.scenarios:
        settings["scenarios"] = args.scenarios.split(",")
    result = run(settings)
    out_prefix = os.path.splitext(args.json)[0] if args.json else "planning_eval"
    result["markdown"] = markdown_table(result)
    result["plots"] = plot_results(result, out_prefix)
    if not args.no_mission:
        result["mission_10_trees"] = mission_benchmark(seed=args.seed)
        print("mission: " + json.dumps(result["mission_10_trees"]), file=sys.stderr)
    ex = example_plot(settings, "alley", 0.1, out_prefix + "_example_alley.png")
    if ex:
        result["plots"].append(ex)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
        with open(out_prefix + ".md", "w") as f:
            f.write(result["markdown"] + "\n")
    print(result["markdown"])
    return result


def register(eval_subparsers):
    p = eval_subparsers.add_parser("planning", help="the paper's planner evaluation (alley / unstructured forests)",
                                   description=__doc__)
    p.add_argument("--json", help="write the figures as JSON (plus .md table and .png plots beside it)")
    p.add_argument("--quick", action="store_true", help="a few densities, 4 targets, 2 trials (minutes)")
    p.add_argument("--planners", default="rrtstar,rrtconnect", help="comma-separated planners to compare")
    p.add_argument("--max-targets", type=int)
    p.add_argument("--trials", type=int)
    p.add_argument("--densities", help="comma-separated densities (trees/m^2)")
    p.add_argument("--scenarios", help="alley,unstructured")
    p.add_argument("--seed", type=int, default=2021)
    p.add_argument("--no-mission", action="store_true", help="skip the 10-tree visiting-order benchmark")
    p.set_defaults(func=_run)
