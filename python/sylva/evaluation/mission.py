"""``sylva eval mission``: the whole simulated mission over seeds (issue 6, "What it must show" 1).

Per seed: the default demo's pipeline (alley stand at --density, handheld mapping walk, maps
at --resolution, whole-stand detection, the demo's tree selection of --trees trees, the
mission on the MuJoCo machine through the state estimator). "Selected feasible trees" are
the trees the selection rule picks (detected, DBH 0.15-0.5 m, 0.1-2 m outside the alley,
spread along it); every one of them is counted, whatever its outcome. The figures are
also given over the feasible trees: those the planner did not prove infeasible before any
driving (no approach pose survives, or none is connected to the start).

Figures: the share of selected trees grabbed, the true-axis grasp error (the simulator's
true base pose and joint readings to the TRUE stem axis at the gripper's height, when the
gripper closed), the share grabbed within 0.1 m of the true axis, the machine time per tree
(simulated) and the wall times per tree split into the mission's computing (planning,
detection, control: the issue's target <= 1 s), the machine's step (MuJoCo physics and the
state estimator) and the LiDAR simulation.
"""

import os
import tempfile
import time

import numpy as np

from . import emit_result


# "scans": ICP of the sensor module's scans in the mapping cloud; "machine": the simulator's pose.
LOCALIZATION_SOURCES = ("scans", "machine")


def run_seed(seed, density=0.14, resolution_m=0.1, trees=5, size_m=40.0, clutter="medium", out_dir=None,
             localization="scans"):
    """One seed's mission; returns the per-tree rows and the seed's totals."""
    from .. import demo_mission as dm
    from ..mapping_job import load_pipeline_config

    if localization not in LOCALIZATION_SOURCES:
        raise ValueError("localization must be one of {} (got {!r})".format(", ".join(LOCALIZATION_SOURCES),
                                                                           localization))

    t0 = time.monotonic()
    world = dm.make_world(seed, density, "alley", size_m, clutter)
    result, run = dm.map_world(world, seed=seed, config=load_pipeline_config(None, resolution_m))
    detections = dm.detect_trees(run.cloud)
    dm.add_detected_stems(result.map, detections)
    targets = dm.select_targets(world, detections, count=trees)
    row = {"seed": seed, "selected": len(targets), "trees": []}
    if not targets:
        row.update(grabbed=0, status="no_targets", wall_s=time.monotonic() - t0)
        return row
    out = out_dir or tempfile.mkdtemp(prefix="sylva_eval_mission_")
    res = dm.run_mission(world, result.map, targets, os.path.join(out, "seed{}".format(seed)), seed=seed,
                         config=dm.mission_config(seed=seed), say_fn=lambda msg: None,
                         prior_map=dm.localization_map(run.cloud) if localization == "scans" else None)
    s = dm.summarize(res, targets)
    row.update(grabbed=s["trees_grabbed"], grabbed_blind=s["trees_grabbed_blind"], status=s["mission_status"],
               machine_time_s=res["machine_time_s"], mission_wall_s=res["wall_time_s"], wall_s=time.monotonic() - t0,
               localization=res["localization"])
    for t in s["trees"]:
        row["trees"].append({k: t.get(k) for k in (
            "id", "status", "reason", "detail", "machine_time_s", "compute_time_s", "machine_step_time_s",
            "sensor_time_s", "compute_by_task_s", "true_axis_error_m", "grasp_error_m", "detected")})
    return row


def _stats(values):
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if v.size == 0:
        return None
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "max": float(v.max())}


def evaluate(seeds, density=0.14, resolution_m=0.1, trees=5, out_dir=None, progress=None, localization="scans"):
    rows = []
    for seed in seeds:
        rows.append(run_seed(seed, density, resolution_m, trees, out_dir=out_dir, localization=localization))
        if progress:
            r = rows[-1]
            progress("seed {}: {} of {} grabbed ({:.0f} s wall)".format(seed, r["grabbed"], r["selected"], r["wall_s"]))
    per_tree = [t for r in rows for t in r["trees"]]
    grabbed = [t for t in per_tree if t["status"] in ("grabbed", "grabbed_blind")]
    worked = [t for t in per_tree if t["status"] != "pending" and (t["machine_time_s"] or 0.0) > 0.0]
    selected = sum(r["selected"] for r in rows)
    within = [t for t in grabbed if t["true_axis_error_m"] is not None and t["true_axis_error_m"] < 0.1]
    # Infeasible: the planner proved there is nothing to drive to (every approach pose of the
    # map rejected, or no approach pose connected to the start at all), before any driving.
    infeasible = [t for t in per_tree if t["status"] == "skipped" and t["reason"] == "no_plan" and
                  ((t["detail"] or "").startswith("no_approach_pose") or "not even the footprint's inscribed disc"
                   in (t["detail"] or ""))]
    feasible = selected - len(infeasible)
    by_task = {}
    for t in worked:
        for k, v in (t["compute_by_task_s"] or {}).items():
            by_task.setdefault(k, []).append(v)
    reasons = {}
    for t in per_tree:
        if t["status"] not in ("grabbed", "grabbed_blind"):
            key = "{}: {}".format(t["status"], t["reason"] or "")
            reasons[key] = reasons.get(key, 0) + 1
    return {
        "what": "sylva eval mission: the default demo's mission over seeds (alley stand, MuJoCo machine)",
        "density_trees_per_m2": density, "resolution_m": resolution_m, "trees_per_seed": trees,
        "seeds": list(seeds), "seeds_run": len(rows),
        "trees_selected": selected, "trees_grabbed": len(grabbed),
        "grabbed_share": len(grabbed) / selected if selected else None,
        "grabbed_blind": sum(t["status"] == "grabbed_blind" for t in per_tree),
        "grabbed_within_0_1m_share": len(within) / selected if selected else None,
        "trees_infeasible": len(infeasible), "trees_feasible": feasible,
        "grabbed_share_of_feasible": len(grabbed) / feasible if feasible else None,
        "grabbed_within_0_1m_share_of_feasible": len(within) / feasible if feasible else None,
        "not_grabbed": reasons,
        "true_axis_error_m": _stats([t["true_axis_error_m"] for t in grabbed]),
        "machine_time_per_tree_s": _stats([t["machine_time_s"] for t in worked]),
        "compute_time_per_tree_s": _stats([t["compute_time_s"] for t in worked]),
        "compute_time_target_per_tree_s": 1.0,
        "compute_time_per_tree_by_task_s": {k: float(np.mean(v)) for k, v in sorted(by_task.items())},
        "machine_step_time_per_tree_s": _stats([t["machine_step_time_s"] for t in worked]),
        "sensor_time_per_tree_s": _stats([t["sensor_time_s"] for t in worked]),
        "localization": _localization_figures(rows, localization),
        "per_seed": rows,
    }


def _localization_figures(rows, localization):
    """The localization over the seeds: source, estimate-vs-truth error over all trajectory
    samples (worst seed's mean and max), ICP scans, fixes and CPU per machine minute."""
    locs = [r["localization"] for r in rows if r.get("localization")]
    out = {"source": "scan_to_map_icp" if localization == "scans" else "machine_pose"}
    errs = [l["error_m"] for l in locs if l.get("error_m")]
    if errs:
        out["error_m_mean_worst_seed"] = max(e["mean"] for e in errs)
        out["error_m_mean_over_seeds"] = float(np.mean([e["mean"] for e in errs]))
        out["error_m_max"] = max(e["max"] for e in errs)
    icp = [l["icp"] for l in locs if l.get("icp")]
    if icp:
        machine_s = sum(r.get("machine_time_s", 0.0) for r in rows if r.get("localization", {}).get("icp"))
        out["scans"] = sum(i["scans"] for i in icp)
        out["fixes_accepted"] = sum(i["fixes_accepted"] for i in icp)
        out["fixes_rejected"] = sum(i["fixes_rejected"] for i in icp)
        out["icp_not_ok"] = sum(i["icp_not_ok"] for i in icp)
        out["icp_cpu_ms_per_scan"] = 1000.0 * sum(i["cpu_s"] for i in icp) / max(1, out["scans"])
        out["icp_cpu_s_per_machine_minute"] = 60.0 * sum(i["cpu_s"] for i in icp) / machine_s if machine_s else None
    return out


def _fmt(s, key="mean", scale=1.0, digits=3):
    return "-" if not s else "{:.{}f}".format(s[key] * scale, digits)


def _markdown(r):
    lines = ["Mission over {} seeds (density {}, {} m maps, {} trees per seed)".format(
        r["seeds_run"], r["density_trees_per_m2"], r["resolution_m"], r["trees_per_seed"]), "",
        "| figure | value |", "|---|---|",
        "| trees selected / grabbed | {} / {} ({}) |".format(
            r["trees_selected"], r["trees_grabbed"],
            "-" if r["grabbed_share"] is None else "{:.1%}".format(r["grabbed_share"])),
        "| grabbed within 0.1 m of the true axis (of selected) | {} |".format(
            "-" if r["grabbed_within_0_1m_share"] is None else "{:.1%}".format(r["grabbed_within_0_1m_share"])),
        "| infeasible (no approach pose / proven unreachable) | {} |".format(r["trees_infeasible"]),
        "| grabbed / within 0.1 m, of feasible trees | {} / {} |".format(
            "-" if r["grabbed_share_of_feasible"] is None else "{:.1%}".format(r["grabbed_share_of_feasible"]),
            "-" if r["grabbed_within_0_1m_share_of_feasible"] is None else "{:.1%}".format(
                r["grabbed_within_0_1m_share_of_feasible"])),
        "| true-axis error mean / p95 / max [m] | {} / {} / {} |".format(
            _fmt(r["true_axis_error_m"]), _fmt(r["true_axis_error_m"], "p95"), _fmt(r["true_axis_error_m"], "max")),
        "| machine time per tree mean / max [s] | {} / {} |".format(
            _fmt(r["machine_time_per_tree_s"], digits=1), _fmt(r["machine_time_per_tree_s"], "max", digits=1)),
        "| computing per tree mean / max [s, wall] (target <= 1) | {} / {} |".format(
            _fmt(r["compute_time_per_tree_s"], digits=2), _fmt(r["compute_time_per_tree_s"], "max", digits=2)),
        "| physics + estimator (+ localization) per tree mean [s, wall] | {} |".format(
            _fmt(r["machine_step_time_per_tree_s"], digits=2)),
        "| localization | {} |".format(", ".join("{} {}".format(k, "{:.4g}".format(v) if isinstance(v, float) else v)
                                                 for k, v in r["localization"].items())),
        "| LiDAR simulation per tree mean [s, wall] | {} |".format(_fmt(r["sensor_time_per_tree_s"], digits=2)),
        "| computing by task per tree [s] | {} |".format(", ".join(
            "{} {:.3f}".format(k, v) for k, v in sorted(r["compute_time_per_tree_by_task_s"].items(), key=lambda kv: -kv[1]))),
        "| not grabbed | {} |".format(", ".join("{} x{}".format(k, v) for k, v in r["not_grabbed"].items()) or "-"),
        "", "| seed | selected | grabbed | machine time [s] | wall [s] |", "|---|---|---|---|---|"]
    for s in r["per_seed"]:
        lines.append("| {} | {} | {} | {:.0f} | {:.0f} |".format(s["seed"], s["selected"], s["grabbed"],
                                                            s.get("machine_time_s", 0.0), s["wall_s"]))
    return "\n".join(lines) + "\n"


def _run(args):
    import sys

    if args.seeds < 1:
        raise ValueError("--seeds must be >= 1, got {}".format(args.seeds))
    if args.resolution <= 0.0:
        raise ValueError("--resolution must be > 0, got {}".format(args.resolution))
    seeds = list(range(args.first_seed, args.first_seed + (1 if args.quick else args.seeds)))
    result = evaluate(seeds, args.density, args.resolution, args.trees, out_dir=args.out,
                      progress=lambda m: print(m, file=sys.stderr, flush=True), localization=args.localization)
    return emit_result(result, args.json, _markdown(result))


def register(eval_subparsers):
    p = eval_subparsers.add_parser("mission", help="the whole simulated mission over seeds: grabbed share, "
                                                   "true-axis error, machine and computing time per tree",
                                   description=__doc__)
    p.add_argument("--seeds", type=int, default=20, help="number of seeds (issue 6: 20)")
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--density", type=float, default=0.14, help="trees per m^2 (paper's test site: about 0.14)")
    p.add_argument("--resolution", type=float, default=0.1, help="map cell size in metres (the default demo's 0.1)")
    p.add_argument("--trees", type=int, default=5, help="trees selected per seed")
    p.add_argument("--out", help="folder for the per-seed mission logs (default: a temporary folder)")
    p.add_argument("--json", help="write the figures as JSON (plus the .md table beside it)")
    p.add_argument("--quick", action="store_true", help="one seed")
    p.add_argument("--localization", choices=list(LOCALIZATION_SOURCES), default="scans",
                   help="scans: ICP of the sensor module's scans in the mapping cloud (the demo's default); "
                        "machine: the simulator's pose as the fix")
    p.set_defaults(func=_run)
