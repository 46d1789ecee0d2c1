"""Arm grab evaluation (issue #5; paper Sec. 7.2 and 8.3) in the MuJoCo simulator.

For every tree distance (horizontal, slewing axis to trunk axis) and tree direction
relative to the cabin (which starts at yaw 0 with the arm in the transport pose), a fresh
sylva.sim.SimulatedMachine is built, sylva.planning.ArmPlanner plans the three-stage
manoeuvre (retract, turn, extend) and sylva.control.ArmController tracks it with the
task-priority ArmIk, then closes the gripper. Reported per trial and in total: final
gripper position / yaw error to the planned grasp pose, the largest measured cylinder rod
speed and pump flow relative to their limits, cycles the machine had to clamp a command,
and the manoeuvre time. Target: every grab within 5 cm and 3 deg, no limit exceeded.
"""
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import emit_result

TARGETS = {"position_m": 0.05, "yaw_deg": 3.0, "limit_ratio": 1.0}
FULL_DISTANCES = [3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
QUICK_DISTANCES = [3.0, 5.5, 8.0]
FULL_DIRECTIONS_DEG = [0, 45, 90, 135, 180, 225, 270, 315]
QUICK_DIRECTIONS_DEG = [0, 90, 180, 270]


def run_trial(distance_m, direction_deg, radius_m=0.2):
    from sylva import control

    a = math.radians(direction_deg)
    t0 = time.perf_counter()
    res = control.simulate_grab([distance_m * math.cos(a), distance_m * math.sin(a), 0.0], radius_m)
    wall = time.perf_counter() - t0
    out = {"distance_m": distance_m, "direction_deg": direction_deg, "trunk_radius_m": radius_m,
           "plan_status": res["plan_status"], "wall_time_s": wall}
    if res["plan_status"] != "ok":
        out["plan_reason"] = res["plan_reason"]
        return out, None
    tr = res["tracking"]
    samples = tr.pop("samples")
    out.update({
        "status": tr["status"],
        "final_position_error_m": tr["final_position_error_m"],
        "final_yaw_error_deg": math.degrees(tr["final_yaw_error_rad"]),
        "max_tracking_error_m": tr["max_tracking_error_m"],
        "mean_tracking_error_m": tr["mean_tracking_error_m"],
        "max_cylinder_speed_ratio": tr["max_cylinder_speed_ratio"],
        "max_flow_ratio": tr["max_flow_ratio"],
        "max_cabin_rate_ratio": tr["max_cabin_rate_ratio"],
        "limit_cycles": tr["limit_cycles"],
        "gripper_closed": tr["gripper_closed"],
        "manoeuvre_time_s": tr["duration_s"],
        "planned_duration_s": res["planned_duration_s"],
        "stage_durations_s": list(res["stage_durations_s"]),
        "grasp_height_m": res["grasp_height_m"],
    })
    out["success"] = bool(out["status"] == "reached" and out["final_position_error_m"] <= TARGETS["position_m"]
                          and out["final_yaw_error_deg"] <= TARGETS["yaw_deg"]
                          and out["max_cylinder_speed_ratio"] <= 1.0 and out["max_flow_ratio"] <= 1.0
                          and out["limit_cycles"] == 0)
    return out, samples


def evaluate(distances, directions_deg, jobs=2, plot_prefix=None):
    work = [(d, a) for d in distances for a in directions_deg]
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        outcomes = list(pool.map(lambda w: run_trial(*w), work))
    trials = [o for o, _ in outcomes]
    ok = [t for t in trials if t.get("plan_status") == "ok"]

    def agg(key, fn):
        vals = [t[key] for t in ok]
        return float(fn(vals)) if vals else float("nan")

    summary = {
        "num_trials": len(trials),
        "planned": len(ok),
        "reached": int(sum(t["status"] == "reached" for t in ok)),
        "success": int(sum(t["success"] for t in ok)),
        "max_final_position_error_m": agg("final_position_error_m", max),
        "mean_final_position_error_m": agg("final_position_error_m", np.mean),
        "max_final_yaw_error_deg": agg("final_yaw_error_deg", max),
        "max_cylinder_speed_ratio": agg("max_cylinder_speed_ratio", max),
        "max_flow_ratio": agg("max_flow_ratio", max),
        "total_limit_cycles": int(sum(t["limit_cycles"] for t in ok)),
        "mean_manoeuvre_time_s": agg("manoeuvre_time_s", np.mean),
        "max_manoeuvre_time_s": agg("manoeuvre_time_s", max),
        "max_tracking_error_m": agg("max_tracking_error_m", max),
        "wall_time_total_s": float(sum(t["wall_time_s"] for t in trials)),
    }
    result = {
        "machine": "Debian 12, 2 cores (shared)",
        "simulator": "MuJoCo 2.2.2, 2 ms step, 100 Hz control, flat dry ground",
        "distances_m": list(distances),
        "directions_deg": list(directions_deg),
        "targets": TARGETS,
        "summary": summary,
        "meets_target": summary["success"] == len(trials),
        "trials": trials,
    }
    if plot_prefix:
        example = [(o, s) for o, s in outcomes if s is not None]
        if example:
            result["plots"] = _plot(example, plot_prefix)
    return result


def _plot(examples, prefix):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 5))
    for trial, s in examples:
        ax.plot(s[:, 5], s[:, 6], "b-", lw=0.6)
        ax.plot(s[:, 2], s[:, 3], "r-", lw=0.6)
    ax.plot([0], [0], "k+")
    ax.set_title("gripper paths (top view, base frame): planned blue, driven red")
    ax.set_aspect("equal")
    trial, s = max(examples, key=lambda e: e[0]["manoeuvre_time_s"])
    ax2.plot(s[:, 0], s[:, 8] * 100.0, label="tracking error [cm]")
    from sylva import machine

    q_max = machine.HeapKinematicsConfig().pump_flow_max_m3ps
    ax2.plot(s[:, 0], 100.0 * s[:, 11] / q_max, label="pump flow [% of limit]")
    ax2.set_xlabel("time [s]")
    ax2.set_title("slowest trial: {} m, {} deg".format(trial["distance_m"], trial["direction_deg"]))
    ax2.legend()
    fig.tight_layout()
    png = prefix + "_paths.png"
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return [png]


def _markdown(result):
    rows = ["| distance [m] | direction [deg] | status | pos err [cm] | yaw err [deg] | max rod speed / limit "
            "| max flow / limit | clamped cycles | time [s] |",
            "|---|---|---|---|---|---|---|---|---|"]
    for t in result["trials"]:
        if t.get("plan_status") != "ok":
            rows.append("| {} | {} | plan: {} | | | | | | |".format(t["distance_m"], t["direction_deg"], t["plan_status"]))
            continue
        rows.append("| {:.1f} | {} | {} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {} | {:.1f} |".format(
            t["distance_m"], t["direction_deg"], t["status"], 100 * t["final_position_error_m"], t["final_yaw_error_deg"],
            t["max_cylinder_speed_ratio"], t["max_flow_ratio"], t["limit_cycles"], t["manoeuvre_time_s"]))
    return "\n".join(rows) + "\n"


def _run(args):
    distances = QUICK_DISTANCES if args.quick else FULL_DISTANCES
    directions = QUICK_DIRECTIONS_DEG if args.quick else FULL_DIRECTIONS_DEG
    prefix = os.path.splitext(args.json)[0] if args.json else None
    result = evaluate(distances, directions, jobs=args.jobs, plot_prefix=prefix)
    return emit_result(result, args.json, _markdown(result))


def register(eval_subparsers):
    p = eval_subparsers.add_parser("arm", help="grab manoeuvres at 3-8 m in every cabin direction (MuJoCo)",
                                   description=__doc__)
    p.add_argument("--json", help="write the figures as JSON (plus .md table and _paths.png beside it)")
    p.add_argument("--quick", action="store_true", help="3 distances x 4 directions instead of 6 x 8")
    p.add_argument("--jobs", type=int, default=2, help="trials run in parallel (threads)")
    p.set_defaults(func=_run)
