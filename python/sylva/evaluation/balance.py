"""Chassis balancing evaluation (paper Sec. 7.1) in the MuJoCo simulator.

The machine drives a straight path with pure pursuit + Ackermann steering while the hip
balancing controller (sylva.control.ChassisBalancer: virtual model control, contact
force QP, flexion cylinder forces) levels the chassis, in two scenarios:

- ``stump``: flat dry ground, a 0.4 m stump (cylinder) in the track of the left wheels;
- ``slope``: along a 15 deg lateral slope (dry ground; the wet preset slides, see
  ``sylva eval tracking``).

Each scenario runs with the balancer on and, as the baseline, with the legs held at
their neutral flexion (what the tracking experiments do). Reported: chassis roll and
pitch (RMS and peak), the longest time any wheel was off the ground (load < 1 kN),
wheel loads, flexion cylinder forces relative to their limit, flexion range used and
what limited the balancer (force saturation, flexion stops, legs near vertical, contact
constraints binding). Targets: roll and pitch within 2 deg RMS, no wheel off
the ground for more than 0.2 s.
"""
import math
import time
from concurrent.futures import ThreadPoolExecutor

from . import emit_result

TARGETS = {"attitude_rms_deg": 2.0, "contact_loss_s": 0.2}
STUMP = {"x_m": 8.0, "height_m": 0.4, "radius_m": 0.35}
STATS_AFTER_S = 5.0


def _straight(length_m, direction=1, step=0.2):
    import numpy as np

    n = max(2, int(math.ceil(length_m / step)) + 1)
    xs = np.linspace(0.0, direction * length_m, n)
    return np.column_stack([xs, np.zeros(n), np.zeros(n)])


def scenario_setup(name):
    """Keyword arguments of control.simulate_drive for a scenario (path along +x from the origin)."""
    from sylva import control, machine

    if name == "stump":
        kin = machine.HeapKinematics()
        # Track of the left wheels: the lateral position of their contacts at neutral flexion.
        leg = machine.Leg.LEFT_FRONT
        y_left = float(kin.contact_point(leg, kin.neutral_flexion(leg))[1])
        path = control.TrackingPath([control.TrackingSegment(1, _straight(16.0))])
        return dict(path=path, friction="dry", slope_deg=0.0,
                    obstacles=[STUMP["x_m"], y_left, STUMP["radius_m"], STUMP["height_m"]])
    if name == "slope":
        path = control.TrackingPath([control.TrackingSegment(1, _straight(16.0))])
        # The slope falls towards -y: the machine drives along it with its left side uphill.
        return dict(path=path, friction="dry", slope_deg=15.0, slope_azimuth_rad=-math.pi / 2)
    raise ValueError("unknown balance scenario: " + name)


def follower_config(balance):
    """The PathFollowerConfig of a balancing trial: chassis balancing on or off (`balance`), slow
    driving, a 1.5 m stance, figures from STATS_AFTER_S on.
    """
    from sylva import control

    cfg = control.PathFollowerConfig()
    cfg.balance_chassis = bool(balance)
    cfg.pursuit.max_speed_forward_mps = 0.5  # slow over obstacles, as an operator would
    cfg.timeout_s = 120.0
    # A lower stance than the 1.65 m neutral one leaves leg travel both ways (up onto the
    # stump, down on the far side): measured 1.55-1.65 m lose the right front wheel.
    cfg.balancer.height_ref_m = 1.5
    # Figures from 5 s on: the machine starts with held legs (15 deg roll on the slope) and
    # the balancer needs ~3 s to level it; on a site it would be level before driving off.
    cfg.balance_stats_after_s = STATS_AFTER_S
    return cfg


def run_trial(name, balance):
    """Drives scenario `name` ("stump" or "slope") with the balancer on or off (`balance`) and
    returns its figures (attitude, wheel loads, contact losses, whether the targets are met).
    """
    from sylva import control

    t0 = time.perf_counter()
    res = control.simulate_drive(follower=follower_config(balance), **scenario_setup(name))
    wall = time.perf_counter() - t0
    res.pop("trajectory")
    b = res["balance"]
    out = {
        "scenario": name,
        "balancer": bool(balance),
        "status": res["status"],
        "mean_track_error_m": res["mean_error_m"],
        "distance_m": res["distance_forward_m"] + res["distance_backward_m"],
        "sim_time_s": res["duration_s"],
        "wall_time_s": wall,
    }
    out.update(b)
    out["meets_target"] = bool(b["roll_rms_deg"] <= TARGETS["attitude_rms_deg"]
                               and b["pitch_rms_deg"] <= TARGETS["attitude_rms_deg"]
                               and b["longest_contact_loss_max_s"] <= TARGETS["contact_loss_s"]
                               and res["status"] == "goal_reached")
    return out


def limiting_factor(t):
    """A one-line reading of what limited the balancer in a trial."""
    if not t["balancer"]:
        return "legs held (no balancing)"
    reasons = []
    n = max(1, t["samples"])
    if t["force_saturated_cycles"] > 0:
        reasons.append("flexion force at the cylinder limit {:.0%} of cycles".format(t["force_saturated_cycles"] / n))
    if t["flexion_stop_cycles"] > 0:
        reasons.append("a flexion joint at its stop {:.0%} of cycles".format(t["flexion_stop_cycles"] / n))
    if t["vertical_leg_cycles"] > 0:
        reasons.append("a leg near vertical (no vertical force authority) {:.0%} of cycles".format(
            t["vertical_leg_cycles"] / n))
    # Leg travel used: a leg within 0.1 rad of a flexion stop (+-1.2 rad) or of the branch
    # guard near vertical (0.2 rad) had no travel left in that direction.
    from sylva import control

    stop = 1.2
    branch = control.ChassisBalancerConfig().branch_margin_rad
    names = ["LF", "RF", "LR", "RR"]
    for i, name in enumerate(names):
        lo, hi = t["flexion_min_rad"][i], t["flexion_max_rad"][i]
        if lo < -stop + 0.1 or hi > stop - 0.1:
            reasons.append("{} flexion near its stop ({:.2f}..{:.2f} rad)".format(name, lo, hi))
        if (i < 2 and hi > -branch - 0.1) or (i >= 2 and lo < branch + 0.1):
            reasons.append("{} leg near vertical ({:.2f}..{:.2f} rad)".format(name, lo, hi))
    if t["wrench_shortfall_cycles"] > 0:
        reasons.append("contact constraints cut the attitude torque {:.0%} of cycles".format(
            t["wrench_shortfall_cycles"] / n))
    return "; ".join(reasons) if reasons else "none (gains / dynamics only)"


def evaluate(scenarios=("stump", "slope"), jobs=2):
    """Every scenario with and without balancing, `jobs` at a time; returns the figures."""
    work = [(s, b) for s in scenarios for b in (True, False)]
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        trials = list(pool.map(lambda w: run_trial(*w), work))
    for t in trials:
        t["limited_by"] = limiting_factor(t)
    balanced = [t for t in trials if t["balancer"]]
    return {
        "machine": "Debian 12, 2 cores (shared)",
        "simulator": "MuJoCo 2.2.2, 2 ms step, 100 Hz control",
        "stump": STUMP,
        "stats_after_s": STATS_AFTER_S,
        "targets": TARGETS,
        "meets_target": all(t["meets_target"] for t in balanced),
        "trials": trials,
    }


def _markdown(result):
    rows = ["| scenario | balancer | status | roll RMS / max [deg] | pitch RMS / max [deg] | longest contact loss [s] "
            "| min wheel load [kN] | max flexion force / limit | limited by |",
            "|---|---|---|---|---|---|---|---|---|"]
    for t in result["trials"]:
        rows.append("| {} | {} | {} | {:.2f} / {:.2f} | {:.2f} / {:.2f} | {:.2f} | {:.1f} | {:.2f} | {} |".format(
            t["scenario"], "on" if t["balancer"] else "off (held)", t["status"], t["roll_rms_deg"],
            t["roll_max_abs_deg"], t["pitch_rms_deg"], t["pitch_max_abs_deg"], t["longest_contact_loss_max_s"],
            min(t["min_contact_force_n"]) / 1000.0, t["max_flexion_force_ratio"], t["limited_by"]))
    return "\n".join(rows) + "\n"


def _run(args):
    scenarios = ["stump"] if args.quick else ["stump", "slope"]
    result = evaluate(scenarios, jobs=args.jobs)
    return emit_result(result, args.json, _markdown(result))


def register(eval_subparsers):
    """Adds ``sylva eval balance`` to the evaluation sub-verbs."""
    p = eval_subparsers.add_parser("balance", help="chassis balancing over a 0.4 m stump and along a 15 deg slope (MuJoCo)",
                                   description=__doc__)
    p.add_argument("--json", help="write the figures as JSON (plus a .md table beside it)")
    p.add_argument("--quick", action="store_true", help="the stump scenario only")
    p.add_argument("--jobs", type=int, default=2, help="trials run in parallel (threads)")
    p.set_defaults(func=_run)
