"""Regional mapping at scale: a simulated 400 x 400 m survey (about 80 M points in 16 LAS
files of 100 x 100 m), mapped at 0.1 m by sylva.region on a LocalCluster of 1 and of 2
workers, against the single-process throughput of the same pipeline on one 10 M-point file.
Prints JSON: wall and CPU times, points per second, the speed-up from 1 to 2 workers, the
time against the target 1.3 x (points / single-process throughput) / workers, peak memory
per worker, per-tile cost. The survey is generated once into --data (default
out/bench_region/data) and reused.

Usage: bench_region.py [--size 400] [--density 500] [--tile-size M] [--halo M]
                       [--workers 2] [--data DIR] [--out DIR]
"""
import argparse
import json
import os
import resource
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "scenarios"))

import region_setup  # noqa: E402

import sylva  # noqa: E402
from sylva import io as sio  # noqa: E402
from sylva import mapping, region  # noqa: E402
from sylva.region import cluster as region_cluster  # noqa: E402
from sylva.region.manifest import read_tiles  # noqa: E402
from sylva.region.map_job import choose_config  # noqa: E402

FILE_M = 100.0
OFFSET = [620000.0, 5180000.0, 450.0]


def make_survey(data, size_m, density):
    """Writes the survey's LAS files (each with its own offset) and one 10 M-point file for
    the single-process baseline; reuses them when present."""
    done = os.path.join(data, "done.json")
    if os.path.exists(done):
        with open(done) as f:
            return json.load(f)
    os.makedirs(data, exist_ok=True)
    t0 = time.monotonic()
    world = region_setup.forest_world(size_m, seed=11, density=0.03)
    files = []
    # Strip by strip (one row of files), so the generator holds 1/4 of the points at most.
    for row in range(int(size_m // FILE_M)):
        pts = region_setup.airborne_scan_box(world, (0.0, row * FILE_M, size_m, (row + 1) * FILE_M), density,
                                             seed=100 + row)
        files += region_setup.write_tiles(pts, os.path.join(data, "survey"), FILE_M, OFFSET, 0.001)
    # The baseline: about 10 M points of the same survey in one file (two files' area).
    n_base = 0
    parts = []
    for name in ("tile_0_0.las", "tile_1_0.las"):
        c = sio.read_point_cloud(os.path.join(data, "survey", name), read_attributes=False)
        parts.append(np.asarray(c.xyz) + np.asarray(c.origin))
        n_base += len(c)
    base = os.path.join(data, "baseline_10M.las")
    sio.write_point_cloud(base, sylva.core.PointCloud(np.ascontiguousarray(np.vstack(parts))),
                          las_scale=np.array([0.001] * 3))
    info = {"files": sorted(files), "baseline": base, "baseline_points": n_base, "generate_s": time.monotonic() - t0}
    with open(done, "w") as f:
        json.dump(info, f)
    return info


def cpu_s():
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def baseline(path, cfg):
    """Single-process, single-thread throughput of MapPipeline.run_from_file (the pipeline
    of `sylva map`) with the job's parameters."""
    one = mapping.MapPipelineConfig.from_yaml(cfg.to_yaml())
    one.elevation.num_threads = 1
    t0, c0 = time.monotonic(), cpu_s()
    result = mapping.MapPipeline(one).run_from_file(path)
    wall, cpu = time.monotonic() - t0, cpu_s() - c0
    n = int(result.elevation.points_in)
    return {"points": n, "wall_s": wall, "cpu_s": cpu, "points_per_s_wall": n / wall, "points_per_s_cpu": n / cpu,
            "peak_memory_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}


def regional(files, out, cfg, tile_m, halo_m, workers):
    import distributed

    load_before = os.getloadavg()
    cluster = region_cluster.local_cluster(workers, dashboard_address=":0")
    client = distributed.Client(cluster)
    try:
        t0, c0 = time.monotonic(), cpu_s()
        summary = region.map_tiles(files, out, client=client, config=cfg, tile_size_m=tile_m, halo_m=halo_m,
                                   quiet=True)
        wall, client_cpu = time.monotonic() - t0, cpu_s() - c0
    finally:
        client.close()
        cluster.close()
    tiles = read_tiles(out)
    task = [t["time_s"] for t in tiles.values()]
    # CPU each worker process spent in the job's tasks (tiles and scatters, then the mosaic's
    # layers): on a machine whose cores are shared, the busiest worker's CPU is the job's span
    # as a quiet machine would run it.
    busy = dict(summary["scatter"]["cpu_s_per_worker"])
    for t in tiles.values():
        busy[str(t["worker_pid"])] = busy.get(str(t["worker_pid"]), 0.0) + t["cpu_s"]
    busy_tiles = dict(busy)
    layers = summary["mosaic"]["layers"]
    for m in layers:
        busy[str(m["worker_pid"])] = busy.get(str(m["worker_pid"]), 0.0) + m["cpu_s"]
    g = summary["grid"]
    timings = summary["timings_s"]
    # CPU by stage (seconds, user + system): in the workers the tiles' own stages and the
    # scatter, in this process (the client) the index and parameters, the mosaic, and the
    # rest (Dask's client threads, the manifest).
    stages = {"setup_index_and_parameters": timings["setup_cpu"],
              "tile_reads": sum(t["read_cpu_s"] for t in tiles.values()),
              "tile_mapping_core_and_halo": sum(t["map_cpu_s"] for t in tiles.values()),
              "tile_geotiff_writes": sum(t["write_cpu_s"] for t in tiles.values()),
              "scatter": summary["scatter"]["cpu_s"], "mosaic": timings["mosaic_cpu"]}
    # The mosaic's stage: its layer tasks on the workers and what the client did meanwhile.
    stages["client_other"] = max(0.0, client_cpu - stages["setup_index_and_parameters"] - timings["mosaic_client_cpu"])
    return {"workers": workers, "wall_s": wall, "halo_m": g["halo_cells"] * g["resolution_m"],
            "tile_size_m": g["tile_cells"] * g["resolution_m"], "tile_size_y_m": g["tile_cells_y"] * g["resolution_m"],
            "tile_layout": summary["setup"].get("tile_layout"),
            "tiles_read": summary["scatter"]["tiles_read"], "cpu_s_by_stage": stages,
            "job_cpu_s": sum(stages.values()) + sum(t["cpu_s"] - t["read_cpu_s"] - t["map_cpu_s"] - t["write_cpu_s"]
                                                    for t in tiles.values()),
            "loadavg_1min_before_after": [load_before[0], os.getloadavg()[0]],
            "task_cpu_s_per_worker": busy, "task_cpu_s_busiest_worker": max(busy.values()),
            "tile_task_cpu_s_busiest_worker": max(busy_tiles.values()),
            "tiles": len(tiles), "task_s_sum": sum(task),
            "task_cpu_s_sum": sum(t["cpu_s"] for t in tiles.values()),
            "task_s_mean": float(np.mean(task)), "task_s_max": float(np.max(task)),
            "read_s_sum": sum(t["read_s"] for t in tiles.values()), "map_s_sum": sum(t["map_s"] for t in tiles.values()),
            "write_s_sum": sum(t["write_s"] for t in tiles.values()),
            "points_in_halos": sum(t["points"] for t in tiles.values()),
            "points_read": summary["scatter"]["points_read"], "scatter_cpu_s": summary["scatter"]["cpu_s"],
            "scatter_s_sum": summary["scatter"]["time_s"],
            "peak_rss_bytes_per_worker": {k: v["peak_rss_bytes"] for k, v in summary["workers"].items()},
            "peak_rss_bytes_max": max(v["peak_rss_bytes"] for v in summary["workers"].values()),
            "points_in_halo_max": max(t["points"] for t in tiles.values()),
            "mosaic_s": summary["timings_s"]["mosaic"], "mosaic_cpu_s": summary["timings_s"]["mosaic_cpu"],
            "mosaic_client_cpu_s": summary["timings_s"]["mosaic_client_cpu"],
            "mosaic_on_workers": summary["mosaic"]["on_workers"],
            # Per layer, in the worker that wrote it: the VRT of the tiles, and the COG pass
            # (the tiles read through the VRT, DEFLATE, overviews).
            "mosaic_cpu_s_by_layer": {m["layer"]: {"vrt": m["vrt_cpu_s"], "cog": m["cog_cpu_s"], "wall_s": m["time_s"]}
                                      for m in layers}}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--size", type=float, default=400.0)
    p.add_argument("--density", type=float, default=500.0, help="returns per m^2")
    p.add_argument("--tile-size", type=float, default=None,
                   help="default: the job's with the most workers (map_job.choose_map_tile_size), which the "
                        "1-worker run then uses too: the speed-up compares the same tiles")
    p.add_argument("--halo", type=float, default=None,
                   help="default: the job's, mapping.required_halo_m (exact seams)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--data", default=os.path.join("out", "bench_region", "data"))
    p.add_argument("--out", default=os.path.join("out", "bench_region", "runs"))
    p.add_argument("--skip-one-worker", action="store_true")
    a = p.parse_args()
    survey = make_survey(a.data, a.size, a.density)
    index = region.index_region(survey["files"])
    cfg, setup = choose_config(index, resolution_m=0.1)
    base = baseline(survey["baseline"], cfg)
    runs = {}
    counts = [a.workers] if a.skip_one_worker else [a.workers, 1]
    tile_size = a.tile_size
    for w in counts:
        out = os.path.join(a.out, "w{}".format(w))
        if os.path.exists(out):
            import shutil

            shutil.rmtree(out)
        runs[str(w)] = regional(survey["files"], out, cfg, tile_size, a.halo, w)
        tile_size = (runs[str(w)]["tile_size_m"], runs[str(w)]["tile_size_y_m"])
    n = index.points
    w = a.workers
    target = 1.3 * (n / base["points_per_s_wall"]) / w
    res = {
        "machine": {"cores": os.cpu_count(), "loadavg_at_end": os.getloadavg()},
        "survey": {"files": len(survey["files"]), "points": n, "size_m": a.size, "density_per_m2": a.density,
                   "generate_s": survey["generate_s"]},
        "parameters": {"resolution_m": 0.1, "tile_size_m": runs[str(w)]["tile_size_m"],
                       "tile_size_y_m": runs[str(w)]["tile_size_y_m"], "halo_m": runs[str(w)]["halo_m"],
                       "sensor": setup.get("sensor")},
        "baseline_single_process_1_thread": base,
        "runs": runs,
        "target_wall_s": target,
        "wall_over_ideal": runs[str(w)]["wall_s"] / target * 1.3,
        "within_target": runs[str(w)]["wall_s"] <= target,
        # Load-independent: the job's CPU over the single-process CPU for the same points,
        # without the client (the workers' tasks) and whole (every stage, the client's too).
        "cpu_overhead_factor": (runs[str(w)]["task_cpu_s_sum"] + runs[str(w)]["scatter_cpu_s"]) /
                               (n / base["points_per_s_cpu"]),
        "job_cpu_over_single_process": runs[str(w)]["job_cpu_s"] / (n / base["points_per_s_cpu"]),
        "points_in_halos_over_points": runs[str(w)]["points_in_halos"] / n,
        "cpu_s_per_million_points_in_halos": 1e6 * runs[str(w)]["task_cpu_s_sum"] / runs[str(w)]["points_in_halos"],
    }
    if "1" in runs and w != 1:
        res["speedup_1_to_{}".format(w)] = runs["1"]["wall_s"] / runs[str(w)]["wall_s"]
        # From the CPU the workers spent (load-independent): all tasks' CPU on one worker over
        # the busiest worker's CPU with w workers, with the mosaic's layer tasks and without.
        res["speedup_1_to_{}_from_worker_cpu".format(w)] = (
            runs["1"]["task_cpu_s_busiest_worker"] / runs[str(w)]["task_cpu_s_busiest_worker"])
        res["speedup_1_to_{}_from_worker_cpu_without_mosaic".format(w)] = (
            runs["1"]["tile_task_cpu_s_busiest_worker"] / runs[str(w)]["tile_task_cpu_s_busiest_worker"])
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
