"""Speed of ``sylva detect --mode stand`` on a large stand of the independent stand model
(sylva.standgen: crowns, low branches, shrubs, stumps, logs, sloped and waved terrain,
uniform surface sampling), run as a user runs it, with its accuracy against the stand's stems.

    PYTHONPATH=build/python /usr/bin/python3 tests/bench/bench_stand_detection.py [--size-m 215] [--seed 1]

The default 215 x 215 m MLS stand holds about 26 M points. The verb (read, profile, detect,
write CSV, GeoJSON, PNG and summary) runs in this process; its CPU time is user + sys of all
threads of the process over the verb (getrusage), the figure to read on a shared machine,
where the wall time depends on the load (printed before and after). Prints one JSON document;
the target is the stand detection of 26 M points in <= 30 s."""
import argparse
import json
import os
import resource
import shutil
import sys
import tempfile
import time

TARGET_S = 30.0
TARGET_POINTS = 26e6


def _cpu_s():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--size-m", type=float, default=215.0, help="edge of the square stand (m)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--work-dir", help="keep the stand and the detections here (default: a temporary folder)")
    args = p.parse_args()
    if not args.size_m > 0:
        raise ValueError("--size-m must be > 0, got {}".format(args.size_m))

    from sylva.evaluation import cases, cli_runs, scoring

    work = args.work_dir or tempfile.mkdtemp(prefix="bench-stand-detection-")
    os.makedirs(work, exist_ok=True)
    try:
        case = cases.standgen_case("standgen/bench", "standgen", args.seed, args.size_m)
        c0, w0 = _cpu_s(), time.monotonic()
        cloud, truth, info = case.build(os.path.join(work, "stand"))
        build_cpu, build_wall = _cpu_s() - c0, time.monotonic() - w0
        load_before = os.getloadavg()
        c0 = _cpu_s()
        det, wall, text = cli_runs.run_stand_detection(cloud, os.path.join(work, "detect"))
        cpu = _cpu_s() - c0
        load_after = os.getloadavg()
        with open(os.path.join(work, "detect", "trees_summary.json")) as f:
            summary = json.load(f)
        fig = scoring.score_detection(det, truth.stems, truth.detection_area)
        out = {
            "bench": "stand_detection", "generator": "standgen", "seed": args.seed, "size_m": args.size_m,
            "points": info["points"], "stems": info["stems"], "sensor": info["sensor"],
            "build_cpu_s": round(build_cpu, 2), "build_wall_s": round(build_wall, 2),
            "detect_cpu_s": round(cpu, 2), "detect_wall_s": round(wall, 2),
            # The target is stated for 26 M points: smaller stands are not judged against it.
            "target_s": TARGET_S, "target_points": int(TARGET_POINTS),
            # The target is wall time on this 2-core machine, idle (as for the map's 5 s); on a
            # loaded machine read the CPU time, which bounds the idle wall time from above.
            "meets_target_wall": (wall <= TARGET_S) if info["points"] >= 0.95 * TARGET_POINTS else None,
            "meets_target_cpu": (cpu <= TARGET_S) if info["points"] >= 0.95 * TARGET_POINTS else None,
            "trees_found": int(len(det["x"])), "tiles": summary.get("tiles"),
            "recall": fig["recall"], "precision": fig["precision"], "dbh_rmse_m": fig["dbh_rmse_m"],
            "hardware_threads": os.cpu_count(), "loadavg_before": [round(x, 2) for x in load_before],
            "loadavg_after": [round(x, 2) for x in load_after], "terminal": text.strip().splitlines()[-1:],
        }
        print(json.dumps(out, indent=2))
    finally:
        if not args.work_dir:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
