"""LAZ benchmark (run by `make bench`, never by the tests): in one run, on the real LAZ files,
sylva's decoding with 1 and 2 threads and its encoding (bench_laz, C++) next to laz-perf (npm,
WASM build of a LASzip decoder) under node; then the elevation map, and all `sylva map` computes
(profile and map), on each LAZ against the same LAS (CPU and wall seconds, and whether the maps
are identical). Prints JSON with points per second
and the ratios the targets are stated in:

  decode, 1 thread  >= laz-perf           (ratio_1_thread_vs_laz_perf >= 1)
  decode, 2 threads >= 1.8 x laz-perf     (ratio_2_threads_vs_laz_perf >= 1.8)
  encode            >= 0.5 x decode       (ratio_encode_vs_decode >= 0.5)
  sylva map on LAZ  <= 1.5 x on the LAS   (max_time_ratio_laz_vs_las <= 1.5; for the whole
                                          command sylva_map_max_time_ratio_laz_vs_las)

Wall-clock figures are only meaningful on a quiet machine, so CPU seconds are reported too
(ratios "_cpu"), with the load average before and after. Usage: bench_laz.py [--build DIR]
[--repeats N] [--no-map]."""
import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "laz-perf"))
import lazperf_env  # noqa: E402

REAL = pathlib.Path(os.environ.get("SYLVA_REAL_DATA_DIR", HERE.parents[2] / "shared" / "data" / "real"))
PAIRS = ["treels_pine_plot", "lidr_topography", "spanner_mls_sparse", "lidr_dbh_slice"]


def machine():
    model = ""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": model, "cores": os.cpu_count(), "system": platform.platform(),
            "load_average": list(os.getloadavg())}


def sum_rate(files, key, field="wall_s"):
    points = sum(f["points"] for f in files)
    seconds = sum(f[key][field] for f in files)
    return points / seconds if seconds > 0 else 0.0


def same_map(a, b):
    import numpy as np
    return bool(list(a.layers) == list(b.layers) and all(
        np.array_equal(np.asarray(a[l]), np.asarray(b[l]), equal_nan=True) for l in a.layers))


def timed_pair(name, repeats, run):
    """`run(path)` -> MapPipelineResult on the LAZ file and on its LAS decompression, runs
    interleaved (LAZ, LAS, LAZ, ...) so that load changes hit both alike: best wall and CPU
    seconds, and of the map's read stage (the only stage that sees the file format), the ratios,
    and whether the maps are identical."""
    paths = {"laz": REAL / "laz" / (name + ".laz"), "las": REAL / (name + ".las")}
    best = {k: {"wall_s": float("inf"), "cpu_s": float("inf"), "read_s": float("inf")} for k in paths}
    maps = {}
    for _ in range(repeats):
        for kind, path in paths.items():
            w0, c0 = time.perf_counter(), time.process_time()
            result = run(str(path))
            b = best[kind]
            b["wall_s"] = min(b["wall_s"], time.perf_counter() - w0)
            b["cpu_s"] = min(b["cpu_s"], time.process_time() - c0)
            b["read_s"] = min(b["read_s"], result.elevation.read_s)
            maps[kind] = result.map
    row = {kind: {k: round(v, 4) for k, v in best[kind].items()} for kind in paths}
    row["same_map"] = same_map(maps["laz"], maps["las"])
    row["time_ratio_laz_vs_las"] = round(row["laz"]["wall_s"] / row["las"]["wall_s"], 3)
    row["cpu_ratio_laz_vs_las"] = round(row["laz"]["cpu_s"] / row["las"]["cpu_s"], 3)
    return row


def map_timing(repeats):
    """Per file: the elevation map's library call (MapPipeline.run_from_file, default
    configuration), and under "sylva_map" the whole of what `sylva map` computes
    (mapping.profile_and_map_file: the cloud's profile, then the map with the configuration
    chosen from it; a LAZ is decoded once for both, a LAS read twice)."""
    from sylva import mapping
    out = []
    for name in PAIRS:
        row = {"file": name}
        row.update(timed_pair(name, repeats, lambda p: mapping.MapPipeline(mapping.MapPipelineConfig()).run_from_file(p)))
        row["sylva_map"] = timed_pair(name, repeats, lambda p: mapping.profile_and_map_file(p).result)
        out.append(row)
    return out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", default=os.environ.get("SYLVA_BUILD_DIR", "build"))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-map", action="store_true")
    args = parser.parse_args()
    exe = pathlib.Path(args.build) / "bench" / "bench_laz"
    if not exe.is_file():
        raise SystemExit("{} not built (make build)".format(exe))
    result = {"machine": machine(), "command": "make bench (tests/bench/bench_laz.py)"}
    sylva = json.loads(subprocess.run([str(exe), str(args.repeats), str(REAL / "laz")], check=True,
                                      capture_output=True, text=True).stdout)
    modules = lazperf_env.ensure(pathlib.Path(args.build) / "laz-perf")
    files = []
    for f in sylva["files"]:
        lp = lazperf_env.run(["bench", REAL / "laz" / f["file"], args.repeats], modules)
        assert lp["points"] == f["points"], f["file"]
        f["laz_perf"] = {"wall_s": round(lp["seconds"], 4), "cpu_s": round(lp["cpu_seconds"], 4),
                         "points_per_s": round(lp["points"] / lp["seconds"])}
        for key in ("decode_1_thread", "decode_2_threads"):
            f["ratio_" + key[7:] + "_vs_laz_perf"] = round(lp["seconds"] / f[key]["wall_s"], 3)
        f["ratio_1_thread_vs_laz_perf_cpu"] = round(lp["cpu_seconds"] / f["decode_1_thread"]["cpu_s"], 3)
        f["ratio_encode_vs_decode"] = round(f["decode_1_thread"]["wall_s"] / f["encode_1_thread"]["wall_s"], 3)
        f["ratio_encode_vs_decode_cpu"] = round(f["decode_1_thread"]["cpu_s"] / f["encode_1_thread"]["cpu_s"], 3)
        files.append(f)
    big = [f for f in files if f["points"] >= 50000]  # a 1,369-point file measures start-up, not decoding
    total = {
        "files": [f["file"] for f in big],
        "points": sum(f["points"] for f in big),
        "laz_perf_points_per_s": round(sum_rate(big, "laz_perf")),
        "sylva_1_thread_points_per_s": round(sum_rate(big, "decode_1_thread")),
        "sylva_2_threads_points_per_s": round(sum_rate(big, "decode_2_threads")),
        "sylva_encode_1_thread_points_per_s": round(sum_rate(big, "encode_1_thread")),
        "sylva_encode_2_threads_points_per_s": round(sum_rate(big, "encode_2_threads")),
    }
    lp_wall = sum(f["laz_perf"]["wall_s"] for f in big)
    lp_cpu = sum(f["laz_perf"]["cpu_s"] for f in big)
    d1 = sum(f["decode_1_thread"]["wall_s"] for f in big)
    d1c = sum(f["decode_1_thread"]["cpu_s"] for f in big)
    d2 = sum(f["decode_2_threads"]["wall_s"] for f in big)
    e1 = sum(f["encode_1_thread"]["wall_s"] for f in big)
    e1c = sum(f["encode_1_thread"]["cpu_s"] for f in big)
    total.update({
        "ratio_1_thread_vs_laz_perf": round(lp_wall / d1, 3),
        "ratio_2_threads_vs_laz_perf": round(lp_wall / d2, 3),
        "ratio_encode_vs_decode": round(d1 / e1, 3),
        "ratio_1_thread_vs_laz_perf_cpu": round(lp_cpu / d1c, 3),
        "ratio_encode_vs_decode_cpu": round(d1c / e1c, 3),
        "speedup_2_threads": round(d1 / d2, 3),
    })
    result["decode_encode"] = {"files": files, "total": total}
    if not args.no_map:
        maps = map_timing(max(5, args.repeats))
        # The 1,369-point slice maps in a millisecond: its ratio measures start-up, not mapping.
        real = [m for m in maps if m["file"] != "lidr_dbh_slice"]
        result["map"] = {"files": maps,
                         "all_same_map": all(m["same_map"] and m["sylva_map"]["same_map"] for m in maps),
                         "max_time_ratio_laz_vs_las": max(m["time_ratio_laz_vs_las"] for m in real),
                         "max_cpu_ratio_laz_vs_las": max(m["cpu_ratio_laz_vs_las"] for m in real),
                         "sylva_map_max_time_ratio_laz_vs_las": max(m["sylva_map"]["time_ratio_laz_vs_las"] for m in real),
                         "sylva_map_max_cpu_ratio_laz_vs_las": max(m["sylva_map"]["cpu_ratio_laz_vs_las"] for m in real)}
    result["machine"]["load_average_after"] = list(os.getloadavg())
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
