"""Path tracking evaluation (paper Sec. 9.1, Table "tracking") in the MuJoCo simulator.

Scenarios, each with randomised paths (seeded):
  fwd          mostly-forward paths of ~55 m (straights and 40-90 deg turns)
  bck          mostly-backward paths of ~57 m
  maneuvering  tight manoeuvring of ~62 m with 2-7 cusps and a 90 or 180 deg heading change
  slope_fwd / slope_bck  forward / reverse along a 15 deg lateral slope on wet ground

Each trial drives one path with the chassis controller (pure pursuit + Ackermann steering)
and reports the mean x-y distance of the base to the path while tracking. Paths use turn
radii >= 9 m (the planner's minimum is 8.3 m, paper Sec. 8.2); the planning module's
planner is not used here so that the evaluation runs without maps.
"""
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import emit_result

PAPER = {  # paper Table "tracking" (RTK GPS on the real machine) and Sec. 9.1 slope runs
    "fwd": 0.23, "bck": 0.16, "maneuvering": 0.13, "total": 0.17, "slope_fwd": 0.461, "slope_bck": 0.684,
}
TARGETS = {"flat_overall_m": 0.10, "wet_slope_m": 0.30}


def build_path(primitives, start=(0.0, 0.0, 0.0), step=0.2):
    """Poses of a path made of (direction, length_m, curvature) pieces.

    direction +1 forward / -1 backward; curvature 1/R (+ turns left when driving forward;
    yaw rate = signed speed * curvature, as the controller uses it). Consecutive pieces with
    the same direction form one segment. Returns a list of (direction, (N, 3) poses)."""
    x, y, th = start
    segments = []
    for direction, length, kappa in primitives:
        if not segments or segments[-1][0] != direction:
            segments.append((direction, [(x, y, th)]))
        n = max(1, int(math.ceil(length / step)))
        ds = length / n
        for _ in range(n):
            th_mid = th + 0.5 * direction * kappa * ds
            x += direction * ds * math.cos(th_mid)
            y += direction * ds * math.sin(th_mid)
            th += direction * kappa * ds
            segments[-1][1].append((x, y, math.atan2(math.sin(th), math.cos(th))))
    return [(d, np.asarray(p, dtype=float)) for d, p in segments]


def _driving_path(rng, direction, total):
    """Straights and turns of 40-90 deg on radii 10-16 m, about `total` metres, one direction."""
    prims = []
    length = 0.0
    sign = rng.choice([-1.0, 1.0])
    while length < total - 1e-6:
        straight = min(rng.uniform(6.0, 12.0), total - length)
        prims.append((direction, straight, 0.0))
        length += straight
        if length >= total - 1e-6:
            break
        radius = rng.uniform(10.0, 16.0)
        angle = math.radians(rng.uniform(40.0, 90.0))
        arc = min(radius * angle, total - length)
        prims.append((direction, arc, sign / radius))
        length += arc
        sign = -sign
    return prims


def _maneuvering_path(rng, total=62.0):
    """A multi-point turn: 3-8 alternating segments (2-7 cusps) that change the heading by 90 or 180 deg."""
    cusps = int(rng.integers(2, 8))
    target = math.radians(rng.choice([90.0, 180.0])) * rng.choice([-1.0, 1.0])
    segs = cusps + 1
    dtheta = target / segs
    radius = rng.uniform(9.0, 11.0)
    arc = abs(dtheta) * radius
    straight = max(1.5, (total - segs * arc) / segs)
    prims = []
    for i in range(segs):
        direction = 1 if i % 2 == 0 else -1
        # Heading change per segment: direction * kappa * arc = dtheta.
        kappa = dtheta / (direction * arc)
        prims.append((direction, 0.5 * straight, 0.0))
        prims.append((direction, arc, kappa))
        prims.append((direction, 0.5 * straight, 0.0))
    return prims


def make_scenario_path(scenario, rng):
    """The path of a tracking scenario ("fwd", "bck", "maneuvering", "slope_fwd", "slope_bck")
    as (direction, poses) segments, drawn with `rng` (numpy Generator); ValueError for an unknown one.
    """
    if scenario == "fwd":
        return build_path(_driving_path(rng, 1, 55.0))
    if scenario == "bck":
        return build_path(_driving_path(rng, -1, 57.0))
    if scenario == "maneuvering":
        return build_path(_maneuvering_path(rng))
    if scenario in ("slope_fwd", "slope_bck"):
        # Along the slope (x) with gentle S-bends, as on the paper's test field (~34-44 m).
        d = 1 if scenario == "slope_fwd" else -1
        r = rng.uniform(25.0, 35.0)
        return build_path([(d, 8.0, 0.0), (d, 8.0, 1.0 / r), (d, 8.0, -1.0 / r), (d, 12.0, 0.0)])
    raise ValueError("unknown tracking scenario: " + scenario)


def to_tracking_path(segments):
    """A sylva.control.TrackingPath from (direction, N x 3 poses) segments."""
    from sylva import control

    return control.TrackingPath([control.TrackingSegment(int(d), p) for d, p in segments])


def run_trial(scenario, seed):
    """Drives one path of `scenario` (seeded by `seed`) on the MuJoCo machine; returns (figures,
    trajectory, path).
    """
    from sylva import control

    rng = np.random.default_rng(seed)
    path = to_tracking_path(make_scenario_path(scenario, rng))
    slope = scenario.startswith("slope")
    t0 = time.perf_counter()
    res = control.simulate_drive(path, friction="wet" if slope else "dry", slope_deg=15.0 if slope else 0.0,
                                 slope_azimuth_rad=-math.pi / 2)
    wall = time.perf_counter() - t0
    traj = res.pop("trajectory")
    res.update({"scenario": scenario, "seed": int(seed), "path_length_m": path.length(),
                "path_cusps": path.cusp_count(), "wall_time_s": wall})
    return res, traj, path


def summarize(trials):
    """The paper's tracking table row over trials: count, successes, mean / std / max error (m),
    lengths, cusps and times.
    """
    errors = np.array([t["mean_error_m"] for t in trials])
    return {
        "num_trials": len(trials),
        "succeeded": int(sum(t["status"] == "goal_reached" for t in trials)),
        "avg_track_error_m": float(errors.mean()) if len(errors) else float("nan"),
        "std_track_error_m": float(errors.std()) if len(errors) else float("nan"),
        "max_error_m": float(max(t["max_error_m"] for t in trials)) if trials else float("nan"),
        "avg_length_fwd_m": float(np.mean([t["distance_forward_m"] for t in trials])),
        "avg_length_bck_m": float(np.mean([t["distance_backward_m"] for t in trials])),
        "avg_num_cusps": float(np.mean([t["cusps_done"] for t in trials])),
        "traveled_total_m": float(sum(t["distance_forward_m"] + t["distance_backward_m"] for t in trials)),
        "sim_time_total_s": float(sum(t["duration_s"] for t in trials)),
        "wall_time_total_s": float(sum(t["wall_time_s"] for t in trials)),
    }


def evaluate(trials=10, slope_trials=2, seed=2021, jobs=2, plot_prefix=None):
    """`trials` paths of each flat scenario and `slope_trials` of each slope one, `jobs` at a time;
    returns the table per scenario and in total; with `plot_prefix`, pictures of an example.
    """
    flat = ["fwd", "bck", "maneuvering"]
    work = [(s, seed + 1000 * i + k) for i, s in enumerate(flat) for k in range(trials)]
    work += [(s, seed + 5000 + 1000 * i + k) for i, s in enumerate(["slope_fwd", "slope_bck"]) for k in range(slope_trials)]
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        outcomes = list(pool.map(lambda w: run_trial(*w), work))
    by = {}
    examples = {}
    for res, traj, path in outcomes:
        by.setdefault(res["scenario"], []).append(res)
        examples.setdefault(res["scenario"], (traj, path))
    table = {s: summarize(by[s]) for s in by}
    flat_trials = [t for s in flat for t in by.get(s, [])]
    table["total_flat"] = summarize(flat_trials)
    slope_trials_list = [t for s in ("slope_fwd", "slope_bck") for t in by.get(s, [])]
    if slope_trials_list:
        table["total_wet_slope"] = summarize(slope_trials_list)
    result = {
        "machine": "Debian 12, 2 cores (shared)",
        "simulator": "MuJoCo 2.2.2, 2 ms step, 100 Hz control",
        "table": table,
        "paper_avg_track_error_m": PAPER,
        "targets": TARGETS,
        "meets_flat_target": table["total_flat"]["avg_track_error_m"] <= TARGETS["flat_overall_m"],
        "meets_slope_target": (table["total_wet_slope"]["avg_track_error_m"] <= TARGETS["wet_slope_m"]
                               if slope_trials_list else None),
        "trials": [t for s in by for t in by[s]],
    }
    if plot_prefix:
        result["plots"] = _plot(examples, plot_prefix)
    return result


def _plot(examples, prefix):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    out = []
    fig, axes = plt.subplots(1, len(examples), figsize=(4.5 * len(examples), 4.5))
    axes = np.atleast_1d(axes)
    for ax, (name, (traj, path)) in zip(axes, sorted(examples.items())):
        for seg in path.segments:
            p = seg.poses
            ax.plot(p[:, 0], p[:, 1], "b-", lw=1.0)
        ax.plot(traj[:, 1], traj[:, 2], "r-", lw=0.8)
        ax.set_title(name)
        ax.set_aspect("equal")
    fig.tight_layout()
    png = prefix + "_paths.png"
    fig.savefig(png, dpi=100)
    plt.close(fig)
    out.append(png)
    return out


def _markdown(result):
    rows = ["| scenario | trials | ok | avg err [m] | std [m] | max [m] | fwd [m] | bck [m] | cusps | total [m] |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for name, t in result["table"].items():
        rows.append("| {} | {} | {} | {:.3f} | {:.3f} | {:.2f} | {:.1f} | {:.1f} | {:.2f} | {:.0f} |".format(
            name, t["num_trials"], t["succeeded"], t["avg_track_error_m"], t["std_track_error_m"], t["max_error_m"],
            t["avg_length_fwd_m"], t["avg_length_bck_m"], t["avg_num_cusps"], t["traveled_total_m"]))
    return "\n".join(rows) + "\n"


def _run(args):
    trials = args.trials if args.trials else (2 if args.quick else 10)
    slope_trials = args.slope_trials if args.slope_trials is not None else (1 if args.quick else 2)
    prefix = os.path.splitext(args.json)[0] if args.json else None
    result = evaluate(trials=trials, slope_trials=slope_trials, seed=args.seed, jobs=args.jobs, plot_prefix=prefix)
    return emit_result(result, args.json, _markdown(result))


def register(eval_subparsers):
    """Adds ``sylva eval tracking`` to the evaluation sub-verbs."""
    p = eval_subparsers.add_parser("tracking", help="the paper's path tracking experiments in the MuJoCo simulator",
                                   description=__doc__)
    p.add_argument("--json", help="write the figures as JSON (plus .md table and _paths.png beside it)")
    p.add_argument("--quick", action="store_true", help="2 trials per flat scenario, 1 per slope run")
    p.add_argument("--trials", type=int, help="trials per flat scenario (default 10)")
    p.add_argument("--slope-trials", type=int, help="trials per wet-slope run (default 2)")
    p.add_argument("--seed", type=int, default=2021)
    p.add_argument("--jobs", type=int, default=2, help="trials run in parallel (threads)")
    p.set_defaults(func=_run)
