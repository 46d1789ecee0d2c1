"""``sylva sim drive --path plan.json``: drive a path with the chassis controller on the
MuJoCo machine and write the tracked trajectory and its errors (JSON, PNG).

Accepted path files (JSON):
  {"segments": [{"direction": 1 | -1 | "forward" | "backward", "poses": [[x, y, yaw], ...]}, ...]}
  {"poses": [[x, y, yaw], ...], "directions": [1, -1, ...]}   (directions optional: inferred)
  {"path": {...one of the above...}}                           (e.g. a planner result)
"""
import json
import math
import sys

import numpy as np


def load_tracking_path(path_json):
    """A sylva.control.TrackingPath from a path JSON: ``sylva plan`` output, a list of segments
    (direction, poses [[x, y, yaw], ...]) or poses with optional per-pose directions.
    ValueError naming the file for bad content, OSError if it cannot be read.
    """
    from sylva import control

    with open(path_json) as f:
        data = json.load(f)
    if isinstance(data, dict) and "path" in data and isinstance(data["path"], (dict, list)):
        data = data["path"]
    if isinstance(data, list):
        data = {"segments": data} if data and isinstance(data[0], dict) else {"poses": data}
    if "segments" in data:
        segs = []
        for i, s in enumerate(data["segments"]):
            d = s.get("direction", 1)
            if isinstance(d, str):
                if d.lower() not in ("forward", "backward", "fwd", "bck"):
                    raise ValueError("{}: segment {} has direction {!r} (want forward/backward)".format(path_json, i, d))
                d = 1 if d.lower() in ("forward", "fwd") else -1
            poses = np.asarray(s.get("poses", []), dtype=float)
            if poses.ndim != 2 or poses.shape[1] < 3:
                raise ValueError("{}: segment {} poses must be [[x, y, yaw], ...]".format(path_json, i))
            segs.append(control.TrackingSegment(int(d), poses[:, :3]))
        return control.TrackingPath(segs)
    if "poses" in data:
        poses = np.asarray(data["poses"], dtype=float)
        if poses.ndim != 2 or poses.shape[1] < 3:
            raise ValueError("{}: poses must be [[x, y, yaw], ...]".format(path_json))
        if "directions" in data:
            return control.TrackingPath.from_poses(poses[:, :3], [int(d) for d in data["directions"]])
        return control.TrackingPath.from_poses_infer_direction(poses[:, :3])
    raise ValueError("{}: no 'segments' or 'poses' in the path file".format(path_json))


def _run_drive(args):
    from sylva import control

    path = load_tracking_path(args.path)
    cfg = control.PathFollowerConfig()
    cfg.record_every = 10
    if args.max_speed:
        cfg.pursuit.max_speed_forward_mps = args.max_speed
        cfg.pursuit.max_speed_backward_mps = min(args.max_speed, cfg.pursuit.max_speed_backward_mps)
    res = control.simulate_drive(path, friction=args.friction, slope_deg=args.slope_deg,
                                 slope_azimuth_rad=math.radians(args.slope_azimuth_deg), follower=cfg)
    traj = res.pop("trajectory")
    out = dict(res)
    out["path_length_m"] = path.length()
    out["path_cusps"] = path.cusp_count()
    out["trajectory"] = {"columns": ["time_s", "x", "y", "yaw", "speed_mps", "error_m", "segment"],
                         "rows": traj.tolist()}
    text = json.dumps(out, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    if args.png:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.5))
            for seg in path.segments:
                a.plot(seg.poses[:, 0], seg.poses[:, 1], "b-", lw=1, label="planned" if seg is path.segments[0] else None)
            a.plot(traj[:, 1], traj[:, 2], "r-", lw=0.8, label="driven")
            a.set_aspect("equal")
            a.legend()
            b.plot(traj[:, 0], traj[:, 5])
            b.set_xlabel("time [s]")
            b.set_ylabel("x-y error [m]")
            fig.tight_layout()
            fig.savefig(args.png, dpi=100)
            plt.close(fig)
        except ImportError:
            print("sylva sim drive: matplotlib missing, no PNG written", file=sys.stderr)
    summary = {k: v for k, v in out.items() if k != "trajectory"}
    print(json.dumps(summary, indent=1))
    return 0 if res["status"] == "goal_reached" else 3


def add_drive_parser(sim_subparsers):
    """Adds ``sylva sim drive`` to the ``sylva sim`` sub-verbs."""
    p = sim_subparsers.add_parser("drive", help="drive a path on the simulated machine (tracking errors, JSON/PNG)",
                                  description=__doc__, formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    p.add_argument("--path", required=True, help="path JSON (segments of poses with directions)")
    p.add_argument("--friction", choices=["dry", "wet"], default="dry")
    p.add_argument("--slope-deg", type=float, default=0.0, help="terrain slope (plane through the start)")
    p.add_argument("--slope-azimuth-deg", type=float, default=-90.0, help="direction the slope falls towards")
    p.add_argument("--max-speed", type=float, help="forward speed limit (m/s)")
    p.add_argument("--out", help="write the result and trajectory as JSON")
    p.add_argument("--png", help="write a plot of planned vs driven path and the error")
    p.set_defaults(func=_run_drive)
    return p
