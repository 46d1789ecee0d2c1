"""``sylva detect CLOUD -o trees.csv``: tree (trunk) detection with stem diameters.

``--mode stand`` (default) tiles the whole cloud and reports every tree once (a tree
inventory / mission-planning aid). Its parameters come from the cloud itself
(sylva.detection_job.detect_file, the call ``sylva demo --cloud`` and the console make too:
sylva.perception.profile_and_detect_file, the cloud profile `sylva map` uses, then
stand_detector_config_for); ``--sensor`` overrides the sensor guess and ``--config`` any
parameter. What was chosen and why is printed and written to OUTPUT_summary.json, and so is
the reason when it finds nothing or very little. ``--mode local`` runs the local-map
detector of the paper's Sec. 6 on the cloud as one patch and marks the detection closest to
``--expected X,Y`` as the grasp target. Writes the CSV, a GeoJSON beside it and a PNG of
the detections over the cloud seen from above.
"""
import json
import os
import sys

from ..detection_job import PICTURE_MAX_POINTS, detect_file, file_detection_request
from ..region import cli as region_cli


def _parse_xy(text):
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError("--expected must be X,Y (two numbers), got '{}'".format(text))
    return x, y


def plot_detections(png_path, xyz, positions, dbh, title, target=None, max_points=PICTURE_MAX_POINTS):
    """Writes a top view to `png_path` (PNG, 120 dpi): the cloud `xyz` ((N, 3) array, m; every
    k-th point, at most `max_points`) coloured by height, each detection of `positions`
    ((M, 2+) array, m, same frame) a red circle of its DBH (`dbh`, (M,) m; NaN: a small
    circle without a label) labelled in cm, the grasp `target` (x, y, m) as a cross, and
    `title` above. Raises OSError when the file cannot be written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    step = max(1, len(xyz) // max_points)
    pts = xyz[::step]
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.scatter(pts[:, 0], pts[:, 1], c=pts[:, 2], s=0.2, cmap="viridis", linewidths=0, rasterized=True)
    for i, (p, d) in enumerate(zip(positions, dbh)):
        r = 0.5 * d if np.isfinite(d) else 0.15
        ax.add_patch(plt.Circle((p[0], p[1]), max(r, 0.1), fill=False, color="red", lw=1.5))
        if np.isfinite(d):
            ax.annotate("{:.0f}".format(d * 100), (p[0], p[1]), xytext=(4, 4), textcoords="offset points",
                        fontsize=7, color="darkred")
    if target is not None:
        ax.plot([target[0]], [target[1]], "x", color="magenta", ms=12, mew=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)
    plt.close(fig)


def _run(args):
    import numpy as np

    from .. import io as sio
    from .. import perception

    if region_cli.wants_region(args, args.cloud):
        return region_cli.run_detect(args, args.cloud)
    args.cloud = args.cloud[0]
    if not os.path.isfile(args.cloud):
        raise OSError("{}: no such file".format(args.cloud))
    base, _ = os.path.splitext(args.output)
    if os.path.dirname(args.output):
        os.makedirs(os.path.dirname(args.output), exist_ok=True)
    expected = _parse_xy(args.expected) if args.expected else None
    warnings = []
    if args.mode == "stand":
        # The picture's every k-th point comes from the profile's pass over the file (a LAZ
        # that fits in memory is decoded once, for the profile, the picture and the detection).
        profiled = detect_file(args.cloud, file_detection_request(args.sensor, args.config))
        for line in profiled.profile.evidence:
            print("  profile: {}".format(line), file=sys.stderr)
        for line in profiled.setup.choices:
            print("  chosen:  {}".format(line), file=sys.stderr)
        result = profiled.result
        xyz_abs = np.asarray(profiled.picture_xyz)
        warnings = list(profiled.warnings)
        result.write_csv(args.output)
        result.write_geojson(base + ".geojson")
        arrays = result.arrays()
        target = None
        extra = "{} tiles, {} strip(s)".format(result.tiles, result.strips)
        elapsed = result.time_s
        fitted = np.isfinite(arrays["dbh_m"])
        summary = {
            "source": os.path.abspath(args.cloud), "mode": "stand", "trees": int(len(arrays["dbh_m"])),
            "trees_with_dbh": int(fitted.sum()),
            "dbh_median_m": float(np.median(arrays["dbh_m"][fitted])) if fitted.any() else None,
            "tiles": result.tiles, "strips": result.strips, "points": int(result.points), "detect_s": elapsed,
            "profile": profiled.profile.to_dict(),
            "setup": {"sensor": profiled.setup.sensor, "sensor_from_profile": profiled.setup.sensor_from_profile,
                      "choices": list(profiled.setup.choices)},
            "config": profiled.setup.config.to_yaml(),
            "warnings": warnings,
        }
        with open(base + "_summary.json", "w") as f:
            json.dump(summary, f, indent=1)
    else:
        cloud = sio.read_point_cloud(args.cloud)
        origin = np.asarray(cloud.origin)
        xyz_abs = np.asarray(cloud.xyz) + origin
        cfg = perception.TreeDetectorConfig.load(args.config) if args.config else perception.TreeDetectorConfig()
        exp_local = None if expected is None else (expected[0] - origin[0], expected[1] - origin[1])
        result = perception.TreeDetector(cfg).detect(cloud, exp_local)
        perception.write_trees_csv(args.output, result.trees, origin)
        perception.write_trees_geojson(base + ".geojson", result.trees, origin)
        arrays = result.arrays()
        arrays["positions"] = arrays["positions"] + origin
        target = None if result.target is None else np.asarray(result.target.position) + origin
        extra = "status {}".format(result.status)
        elapsed = result.stats["time_s"]
    png = args.png or base + ".png"
    fitted = np.isfinite(arrays["dbh_m"])
    title = "{}: {} trees ({} with DBH)".format(os.path.basename(args.cloud), len(arrays["dbh_m"]), int(fitted.sum()))
    plot_detections(png, xyz_abs, arrays["positions"], arrays["dbh_m"], title, target)
    print("sylva detect: {} trees ({} with DBH, median {:.3f} m), {}; {:.2f} s; wrote {}, {}.geojson, {}{}".format(
        len(arrays["dbh_m"]), int(fitted.sum()),
        float(np.median(arrays["dbh_m"][fitted])) if fitted.any() else float("nan"), extra, elapsed,
        args.output, base, png, ", {}_summary.json".format(base) if args.mode == "stand" else ""), file=sys.stderr)
    for w in warnings:
        print("sylva detect: warning: " + w, file=sys.stderr)
    return 0


def register(subparsers):
    """Adds ``sylva detect`` to the command's verbs (`subparsers`: the argparse sub-parsers of
    ``sylva``)."""
    p = subparsers.add_parser("detect", help="detect trees (trunks) and their diameters in a point cloud",
                              description="Writes a CSV (id,x,y,z,dbh_m,height_m,score,source,grasp_diameter_m,"
                                          "breast_height_x,breast_height_y,stem_top_m,class: tree or snag), a "
                                          "GeoJSON and a PNG top view, in the "
                                          "cloud's coordinates; in stand mode "
                                          "also OUTPUT_summary.json with the cloud's profile, the parameters chosen "
                                          "from it with their reasons, and any warning.")
    p.add_argument("cloud", nargs="+", help="point cloud file (LAS 1.0-1.4, LAZ, PCD, PLY, XYZ/CSV), z up; several "
                                            "files, folders or globs make a regional inventory (sylva.region, "
                                            "--mode stand)")
    p.add_argument("-o", "--output", required=True, help="CSV of the detections")
    p.add_argument("--mode", choices=["stand", "local"], default="stand",
                   help="stand: tiled whole-stand inventory (default); local: one local map (paper Sec. 6)")
    p.add_argument("--expected", help="X,Y of the expected tree (local mode): the closest detection is the target")
    p.add_argument("--sensor", choices=("auto", "als", "mls", "tls"), default="auto",
                   help="stand mode: airborne (als) or ground-based (mls, tls) scan; default: judged from the cloud")
    p.add_argument("--config", help="YAML of StandDetectorConfig (stand: the keys it names override the values "
                                    "chosen from the cloud) or TreeDetectorConfig (local)")
    p.add_argument("--png", help="picture of the detections (default: OUTPUT with .png)")
    region_cli.add_arguments(p)
    p.set_defaults(func=_run)
