"""Arm grab evaluation (paper Sec. 7.2 and 8.3) in the MuJoCo simulator.

For every tree distance (horizontal, slewing axis to trunk axis) and tree direction
relative to the cabin (which starts at yaw 0 with the arm in the transport pose), a fresh
sylva.sim.SimulatedMachine is built, sylva.planning.ArmPlanner plans the three-stage
manoeuvre (retract, turn, extend) and sylva.control.ArmController tracks it with the
task-priority ArmIk, then closes the gripper. Reported per trial and in total: final
gripper position / yaw error to the planned grasp pose, the largest measured cylinder rod
speed and pump flow relative to their limits, cycles the machine had to clamp a command,
and the manoeuvre time. Target: every grab within 5 cm and 3 deg, no limit exceeded, for
trees inside the arm's reach; a tree beyond it (8.1 m) must be rejected by the planner
(status out_of_reach) instead of timing out in tracking.
"""
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import emit_result

TARGETS = {"position_m": 0.05, "yaw_deg": 3.0, "limit_ratio": 1.0}
FULL_DISTANCES = [3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 8.1]
QUICK_DISTANCES = [3.0, 5.5, 8.0, 8.1]
# Filled by _reach() on first use: the planner's reach for the evaluated 0.2 m trunks.
REACH = {}


def _reach(radius_m=0.2):
    from sylva import control

    if not REACH:
        REACH.update(control.arm_reach(radius_m))
    return REACH
FULL_DIRECTIONS_DEG = [0, 45, 90, 135, 180, 225, 270, 315]
QUICK_DIRECTIONS_DEG = [0, 90, 180, 270]


def run_trial(distance_m, direction_deg, radius_m=0.2):
    """One simulated grab of a trunk (radius `radius_m`) at `distance_m` from the slewing axis in
    the cabin direction `direction_deg` (base frame): returns (figures dict, tracking samples or None).
    """
    from sylva import control

    a = math.radians(direction_deg)
    t0 = time.perf_counter()
    res = control.simulate_grab([distance_m * math.cos(a), distance_m * math.sin(a), 0.0], radius_m)
    wall = time.perf_counter() - t0
    out = {"distance_m": distance_m, "direction_deg": direction_deg, "trunk_radius_m": radius_m,
           "plan_status": res["plan_status"], "wall_time_s": wall}
    if res["plan_status"] != "ok":
        out["plan_reason"] = res["plan_reason"]
        # Rejected at planning time: correct only for a trunk beyond the reach.
        out["success"] = False
        out["expected_rejection"] = bool(res["plan_status"] == "out_of_reach"
                                         and distance_m > REACH["max_trunk_distance_m"])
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
        "grasp_offset_m": res["grasp_offset_m"],
        "axis_error_m": res.get("axis_error_m", float("nan")),
    })
    # Within 5 cm of the planned grasp pose and of the trunk axis (they differ at the edge
    # of the reach, where the grasp lies short of the axis).
    out["success"] = bool(out["status"] == "reached" and out["final_position_error_m"] <= TARGETS["position_m"]
                          and out["axis_error_m"] <= TARGETS["position_m"]
                          and out["final_yaw_error_deg"] <= TARGETS["yaw_deg"]
                          and out["max_cylinder_speed_ratio"] <= 1.0 and out["max_flow_ratio"] <= 1.0
                          and out["limit_cycles"] == 0)
    return out, samples


def evaluate(distances, directions_deg, jobs=2, plot_prefix=None):
    """Every grab of `distances` (m) x `directions_deg`, `jobs` at a time; returns the figures
    (per trial and summarised against the reach); with `plot_prefix`, pictures of an example.
    """
    reach = dict(_reach())
    work = [(d, a) for d in distances for a in directions_deg]
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        outcomes = list(pool.map(lambda w: run_trial(*w), work))
    trials = [o for o, _ in outcomes]
    ok = [t for t in trials if t.get("plan_status") == "ok"]
    inside = [t for t in trials if t["distance_m"] <= reach["max_trunk_distance_m"]]
    beyond = [t for t in trials if t["distance_m"] > reach["max_trunk_distance_m"]]

    def agg(key, fn):
        vals = [t[key] for t in ok]
        return float(fn(vals)) if vals else float("nan")

    summary = {
        "num_trials": len(trials),
        "planned": len(ok),
        "reached": int(sum(t["status"] == "reached" for t in ok)),
        "success": int(sum(t["success"] for t in ok)),
        "inside_reach": len(inside),
        "inside_reach_success": int(sum(t.get("success", False) for t in inside)),
        "beyond_reach": len(beyond),
        "beyond_reach_rejected_at_planning": int(sum(t.get("expected_rejection", False) for t in beyond)),
        "max_axis_error_m": agg("axis_error_m", max),
        "max_grasp_offset_m": agg("grasp_offset_m", max),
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
        "reach": reach,
        "meets_target": (summary["inside_reach_success"] == len(inside)
                         and summary["beyond_reach_rejected_at_planning"] == len(beyond)),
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
    rows = ["| distance [m] | direction [deg] | status | pos err [cm] | to axis [cm] | yaw err [deg] "
            "| max rod speed / limit | max flow / limit | clamped cycles | time [s] |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for t in result["trials"]:
        if t.get("plan_status") != "ok":
            rows.append("| {} | {} | plan: {} | | | | | | | |".format(t["distance_m"], t["direction_deg"], t["plan_status"]))
            continue
        rows.append("| {:.1f} | {} | {} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {} | {:.1f} |".format(
            t["distance_m"], t["direction_deg"], t["status"], 100 * t["final_position_error_m"], 100 * t["axis_error_m"],
            t["final_yaw_error_deg"], t["max_cylinder_speed_ratio"], t["max_flow_ratio"], t["limit_cycles"],
            t["manoeuvre_time_s"]))
    r = result["reach"]
    rows.append("")
    rows.append("Reach (0.2 m trunk): stretched arm {:.3f} m, grasp reach {:.3f} m, farthest trunk planned {:.3f} m.".format(
        r["stretched_reach_m"], r["grasp_reach_m"], r["max_trunk_distance_m"]))
    return "\n".join(rows) + "\n"


def _run(args):
    distances = QUICK_DISTANCES if args.quick else FULL_DISTANCES
    directions = QUICK_DIRECTIONS_DEG if args.quick else FULL_DIRECTIONS_DEG
    prefix = os.path.splitext(args.json)[0] if args.json else None
    result = evaluate(distances, directions, jobs=args.jobs, plot_prefix=prefix)
    return emit_result(result, args.json, _markdown(result))


def register(eval_subparsers):
    """Adds ``sylva eval arm`` to the evaluation sub-verbs."""
    p = eval_subparsers.add_parser("arm", help="grab manoeuvres at 3-8 m in every cabin direction (MuJoCo)",
                                   description=__doc__)
    p.add_argument("--json", help="write the figures as JSON (plus .md table and _paths.png beside it)")
    p.add_argument("--quick", action="store_true", help="3 distances x 4 directions instead of 6 x 8")
    p.add_argument("--jobs", type=int, default=2, help="trials run in parallel (threads)")
    p.set_defaults(func=_run)
