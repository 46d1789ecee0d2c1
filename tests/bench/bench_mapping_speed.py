"""Speed of the point cloud -> elevation map conversion against the foundation issue's targets
(10 M points <= 5 s wall and <= 2 GB peak, 50 M <= 30 s, 100 M streamed <= 90 s and <= 8 GB),
from a LAS file to the map, on the paper's 1419 x 1318 cell stand (bench_mapping --mode file).

One line (the lead re-runs it on a quiet machine):
    /usr/bin/python3 tests/bench/bench_mapping_speed.py --build build
Prints one JSON document: per size the wall seconds (total_s, file to map), the process CPU
seconds, the stages, the peak RSS, and the load average before and after (the machine is shared),
plus whether each target is met. --points 10000000 50000000 picks sizes."""
import argparse
import json
import os
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent
TARGETS = {10_000_000: (5.0, 2048.0), 50_000_000: (30.0, None), 100_000_000: (90.0, 8192.0)}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", default=os.environ.get("SYLVA_BUILD", "build"))
    parser.add_argument("--points", type=int, nargs="*", default=sorted(TARGETS))
    parser.add_argument("--dir", default="/tmp", help="where the temporary LAS files go")
    parser.add_argument("--threads", type=int, default=0)
    args = parser.parse_args()
    exe = pathlib.Path(args.build) / "bench" / "bench_mapping"
    if not exe.exists():
        exe = HERE.parent.parent / args.build / "bench" / "bench_mapping"
    if not exe.exists():
        print(json.dumps({"error": "bench_mapping not built in {} (cmake --build {} --target bench_mapping)"
                          .format(args.build, args.build)}))
        return 1
    out = {"machine": {"cpus": os.cpu_count(), "note": "see docs/benchmarks.md"}, "runs": []}
    ok = True
    for n in args.points:
        load_before = os.getloadavg()
        proc = subprocess.run([str(exe), "--points", str(n), "--mode", "file", "--dir", args.dir,
                               "--threads", str(args.threads)], capture_output=True, text=True)
        load_after = os.getloadavg()
        if proc.returncode != 0:
            out["runs"].append({"points": n, "error": proc.stderr.strip()[-1000:]})
            ok = False
            continue
        text = proc.stdout
        # bench_mapping prints the stage CPU line before the JSON object.
        stage_line, _, body = text.partition("\n")
        r = json.loads(body)
        r["stage_cpu_s"] = json.loads("{" + stage_line.split("{", 1)[1].rsplit("}", 1)[0] + "}")
        r["load_avg_before"] = [round(x, 2) for x in load_before]
        r["load_avg_after"] = [round(x, 2) for x in load_after]
        wall_target, mem_target = TARGETS.get(n, (None, None))
        r["target_wall_s"] = wall_target
        r["target_peak_mb"] = mem_target
        r["wall_met"] = None if wall_target is None else r["total_s"] <= wall_target
        r["memory_met"] = None if mem_target is None else r["peak_rss_mb"] <= mem_target
        out["runs"].append(r)
    print(json.dumps(out, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
