"""``sylva localize MAP SCANS -o trajectory.csv`` (or ``--map MAP --scans SCANS``): localize a recorded scan sequence in a prior map.

MAP is a point cloud file (LAS/LAZ/PCD/PLY/XYZ) of the stand; SCANS a scans directory
(``scan_NNNNNN.las`` in the sensor frame with per-point times, optional ``odometry.csv``
and ``trajectory.csv``; format in docs/map_building.md). Every scan is deskewed,
registered to the map with point-to-plane ICP (health-checked) starting from the last
pose composed with the odometry increment, and written as one CSV row with its status.
The start pose comes from ``--initial X,Y,YAW[,Z]`` (map coordinates, as in the MAP file)
or, without it, from the first row of trajectory.csv; ``--relocalize`` searches around the
start pose first (it may be metres and any heading off). When trajectory.csv is present
the errors against it are reported.
"""
import csv
import glob
import json
import math
import os
import re
import sys


def _parse_initial(text):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) not in (3, 4):
        raise ValueError("--initial must be X,Y,YAW or X,Y,YAW,Z (numbers), got '{}'".format(text))
    return vals


def read_pose_csv(path):
    """{index: (time_s, Pose3)} from a pose CSV (index,time_s,x,y,z,qx,qy,qz,qw)."""
    from .. import core

    poses = {}
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        expected = ["index", "time_s", "x", "y", "z", "qx", "qy", "qz", "qw"]
        if header is None or [h.strip() for h in header] != expected:
            raise OSError("{}: header must be {}".format(path, ",".join(expected)))
        for line, row in enumerate(reader, start=2):
            try:
                vals = [float(v) for v in row]
            except ValueError:
                raise OSError("{}: line {}: not numbers".format(path, line))
            if len(vals) != 9:
                raise OSError("{}: line {}: expected 9 columns, got {}".format(path, line, len(vals)))
            p = core.Pose3()
            p.translation = vals[2:5]
            p.quaternion_wxyz = [vals[8], vals[5], vals[6], vals[7]]
            poses[int(vals[0])] = (vals[1], p)
    return poses


def list_scans(directory):
    """(index, path) of every scan_NNNNNN.las / .laz in `directory`, by index; OSError if it
    is not a directory or holds no scan.
    """
    if not os.path.isdir(directory):
        raise OSError("{}: not a directory".format(directory))
    scans = []
    for path in glob.glob(os.path.join(directory, "scan_*.la[sz]")):  # LAS or LAZ
        m = re.match(r"scan_(\d+)\.la[sz]$", os.path.basename(path))
        if m:
            scans.append((int(m.group(1)), path))
    if not scans:
        raise OSError("{}: no scan_*.las (or .laz) files".format(directory))
    return sorted(scans)


def _pose_row(index, time_s, pose, origin):
    t = pose.translation + origin
    w, x, y, z = pose.quaternion_wxyz
    return [index, "{:.6f}".format(time_s)] + ["{:.6f}".format(v) for v in t] + ["{:.9f}".format(v) for v in (x, y, z, w)]


def localize_sequence(map_cloud, scan_paths, odometry, start_pose, start_time, relocalize=False,
                      config=None, progress=None):
    """Runs the localizer over the scans; returns (rows, summary). Poses are in MAP coordinates."""
    import numpy as np

    from .. import core
    from .. import io as sio
    from .. import localization as loc

    origin = np.asarray(map_cloud.origin, dtype=float)
    vm = loc.VoxelMap.build(map_cloud)
    cfg = config or loc.IcpLocalizerConfig()
    lz = loc.IcpLocalizer(vm, cfg)
    start = core.Pose3()
    start.translation = np.asarray(start_pose.translation) - origin
    start.quaternion_wxyz = start_pose.quaternion_wxyz
    first_index = scan_paths[0][0]
    reloc_info = None
    if relocalize:
        scan0 = sio.read_point_cloud(scan_paths[0][1], recentre=False)
        r = loc.Relocalizer(vm).relocalize(scan0, start)
        reloc_info = {"status": r.status_name, "time_ms": r.time_ms, "inlier_ratio": r.icp.inlier_ratio,
                      "candidates_scored": r.candidates_scored}
        if not r.ok():
            raise ValueError("re-localization failed ({}): check --initial".format(r.status_name))
        start = r.pose
    odo0 = odometry.get(first_index, (None, None))[1]
    lz.initialize(start, start_time, odo0)
    rows = [_pose_row(first_index, start_time, start, origin) + ["initial", "", "", ""]]
    statuses = {}
    times = []
    for k, (index, path) in enumerate(scan_paths[1:], start=1):
        scan = sio.read_point_cloud(path, recentre=False)
        if scan.timestamp is None or len(scan.timestamp) != len(scan):
            raise OSError("{}: the scan has no per-point times (gps_time)".format(path))
        t = odometry[index][0] if index in odometry else float(np.min(scan.timestamp))
        odo = odometry[index][1] if index in odometry else None
        r = lz.update(scan, t, odo)
        statuses[r.status_name] = statuses.get(r.status_name, 0) + 1
        times.append(r.time_ms)
        rows.append(_pose_row(index, t, r.pose, origin) +
                    [r.status_name, "{:.4f}".format(r.icp.inlier_ratio), "{:.4f}".format(r.icp.rmse_m),
                     "{:.2f}".format(r.time_ms)])
        if progress:
            progress(k, len(scan_paths) - 1)
    summary = {"scans": len(scan_paths), "statuses": statuses,
               "time_ms_mean": float(np.mean(times)) if times else None,
               "time_ms_max": float(np.max(times)) if times else None, "relocalization": reloc_info}
    return rows, summary


def _run(args):
    import numpy as np

    from .. import core
    from .. import io as sio

    for name in ("map", "scans"):
        pos, opt = getattr(args, name + "_pos"), getattr(args, name + "_opt")
        if pos and opt and pos != opt:
            raise ValueError("{0} given twice: '{1}' and --{0} '{2}'".format(name, pos, opt))
        if not (pos or opt):
            raise ValueError("no {0}: pass it as an argument or with --{0}".format(name))
        setattr(args, name, pos or opt)
    if not os.path.isfile(args.map):
        raise OSError("{}: no such file".format(args.map))
    scans = list_scans(args.scans)
    traj_path = os.path.join(args.scans, "trajectory.csv")
    odo_path = os.path.join(args.scans, "odometry.csv")
    truth = read_pose_csv(traj_path) if os.path.isfile(traj_path) else {}
    odometry = read_pose_csv(odo_path) if os.path.isfile(odo_path) else {}
    first = scans[0][0]
    if args.initial:
        vals = _parse_initial(args.initial)
        z = vals[3] if len(vals) == 4 else (truth[first][1].translation[2] if first in truth else 0.0)
        start = core.Pose3.from_rpy([vals[0], vals[1], z], 0.0, 0.0, vals[2])
        if first in odometry:  # keep the odometry's roll and pitch (gravity-referenced)
            r, p, _ = odometry[first][1].rpy()
            start = core.Pose3.from_rpy([vals[0], vals[1], z], r, p, vals[2])
    elif first in truth:
        start = truth[first][1]
    else:
        raise ValueError("no start pose: pass --initial X,Y,YAW (no trajectory.csv in {})".format(args.scans))
    start_time = odometry[first][0] if first in odometry else (truth[first][0] if first in truth else 0.0)
    map_cloud = sio.read_point_cloud(args.map)

    def progress(k, n):
        if k % 10 == 0 or k == n:
            print("sylva localize: {}/{} scans".format(k, n), file=sys.stderr, flush=True)

    rows, summary = localize_sequence(map_cloud, scans, odometry, start, start_time, args.relocalize,
                                      progress=progress)
    with open(args.output, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "time_s", "x", "y", "z", "qx", "qy", "qz", "qw", "status", "inlier_ratio", "rmse_m",
                    "time_ms"])
        w.writerows(rows)
    if truth:
        errs = [math.dist([float(v) for v in row[2:5]], truth[row[0]][1].translation) for row in rows if row[0] in truth]
        summary["error_m_mean"] = float(np.mean(errs))
        summary["error_m_max"] = float(np.max(errs))
    summary["output"] = args.output
    text = json.dumps(summary, indent=2)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0


def register(subparsers):
    """Adds ``sylva localize`` to the command's verbs."""
    p = subparsers.add_parser("localize", help="localize a scans directory in a prior map (ICP, health-checked)",
                              description=__doc__.split("\n\n")[0])
    # Positional or named (`sylva localize --map MAP.las --scans DIR`).
    p.add_argument("map_pos", nargs="?", metavar="map", help="prior map point cloud (LAS/LAZ/PCD/PLY/XYZ)")
    p.add_argument("scans_pos", nargs="?", metavar="scans",
                   help="scans directory (scan_NNNNNN.las, odometry.csv, trajectory.csv)")
    p.add_argument("--map", dest="map_opt", help="the prior map (instead of the first positional argument)")
    p.add_argument("--scans", dest="scans_opt", help="the scans directory (instead of the second positional argument)")
    p.add_argument("-o", "--output", required=True, help="trajectory CSV to write")
    p.add_argument("--initial", help="start pose X,Y,YAW[,Z] in map coordinates (default: trajectory.csv)")
    p.add_argument("--relocalize", action="store_true", help="search around the start pose first")
    p.add_argument("--json", help="write the summary JSON here too")
    p.set_defaults(func=_run)
