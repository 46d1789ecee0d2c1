"""Speed of the independent stand model (sylva.standgen): the default 60 x 60 m stand (about
300 trees, 2 M points) should take a few seconds, the dense TLS form proportionally more.

    PYTHONPATH=build/python /usr/bin/python3 tests/bench/bench_standgen.py [--seeds 1 2 3]
Prints one JSON document: per stand the points, stems, wall and process CPU seconds of
generate() and of writing the folder, and the load average before and after (shared machine)."""
import argparse
import json
import os
import shutil
import sys
import tempfile
import time

from sylva import standgen

TARGET_CPU_S = 5.0   # "a few seconds" for the default stand


def _timed(f):
    w, c = time.monotonic(), time.process_time()
    out = f()
    return out, time.monotonic() - w, time.process_time() - c


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, nargs="*", default=[1, 2, 3])
    p.add_argument("--tls-size", type=float, default=30.0, help="edge of the dense TLS stand (m)")
    args = p.parse_args()
    runs = []
    configs = [("mls-60m-s{}".format(s), standgen.StandConfig(seed=s)) for s in args.seeds]
    tls = standgen.StandConfig(seed=args.seeds[0], size_x_m=args.tls_size, size_y_m=args.tls_size)
    tls.sensor.preset = "tls"
    configs.append(("tls-{:.0f}m-s{}".format(args.tls_size, args.seeds[0]), tls))
    for name, cfg in configs:
        load = os.getloadavg()[0]
        stand, wall, cpu = _timed(lambda: standgen.generate(cfg))
        d = tempfile.mkdtemp(prefix="bench-standgen-")
        try:
            _, wwall, wcpu = _timed(lambda: stand.write(d))
        finally:
            shutil.rmtree(d, ignore_errors=True)
        runs.append({"stand": name, "points": int(len(stand.xyz)), "stems": len(stand.stems),
                     "generate_wall_s": round(wall, 2), "generate_cpu_s": round(cpu, 2),
                     "write_wall_s": round(wwall, 2), "write_cpu_s": round(wcpu, 2),
                     "load_before": round(load, 2), "load_after": round(os.getloadavg()[0], 2)})
    default = [r for r in runs if r["stand"].startswith("mls-60m")]
    out = {"target_generate_cpu_s_default_stand": TARGET_CPU_S, "runs": runs,
           "meets_target": all(r["generate_cpu_s"] <= TARGET_CPU_S for r in default)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
