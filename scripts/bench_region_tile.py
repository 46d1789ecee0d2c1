"""The memory and CPU of one regional map tile: FILES mapped as a single tile (no halo, one
tile covering them) by sylva.region.map_tiles on a LocalCluster of one worker, the job's own
workers (cluster.local_cluster). Prints JSON: the tile's points and cells, the worker's
resident memory before the tile, its peak with the tile, the tile's read and map CPU
(getrusage, user + system), and what map_job's memory model (MAP_BYTES_PER_POINT,
MAP_BYTES_PER_CELL, WORKER_BYTES) predicts for that peak. The parameters are the job's,
chosen from the data at --resolution. docs/region.md ("Tile size") fits the model on these
figures.

Usage: bench_region_tile.py [--resolution 0.1] [--out DIR] FILES...
"""
import argparse
import json
import os
import resource
import shutil
import sys
import tempfile


def _worker_memory():
    """In the worker, before its first tile: (resident bytes now, peak so far, GLIBC_TUNABLES)."""
    import sylva.region.map_job  # noqa: F401  (what a tile task imports)

    with open("/proc/self/statm") as f:
        resident = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    return resident, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, os.environ.get("GLIBC_TUNABLES")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="+")
    p.add_argument("--resolution", type=float, default=0.1)
    p.add_argument("--out", default=None, help="the job's folder (default: a temporary one, removed)")
    a = p.parse_args(argv)
    import distributed

    from sylva import region
    from sylva.region import cluster as region_cluster
    from sylva.region import map_job
    from sylva.region.manifest import read_tiles

    index = region.index_region(region.expand_inputs(a.files))
    cfg, setup = map_job.choose_config(index, resolution_m=a.resolution)
    res = cfg.elevation.resolution_m
    out = a.out or tempfile.mkdtemp(prefix="sylva_region_tile_")
    try:
        with region_cluster.local_cluster(1, dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
            resident, peak_before, tunables = next(iter(client.run(_worker_memory).values()))
            extent = max(index.max[0] - index.min[0], index.max[1] - index.min[1])
            summary = region.map_tiles([f.path for f in index.files], out, client=client, config=cfg,
                                       tile_size_m=(int(extent / res) + 10) * res, halo_m=0.0, quiet=True)
        tile = next(iter(read_tiles(out).values()))
    finally:
        if a.out is None:
            shutil.rmtree(out, ignore_errors=True)
    g = summary["grid"]
    cells = g["cells_x"] * g["cells_y"]
    model = map_job.WORKER_BYTES + map_job.MAP_BYTES_PER_POINT * tile["points"] + map_job.MAP_BYTES_PER_CELL * cells
    print(json.dumps({"files": len(index.files), "resolution_m": res, "sensor": setup.get("sensor"),
                      "points": tile["points"], "cells": cells, "points_per_cell": tile["points"] / cells,
                      "worker_resident_before_bytes": resident, "worker_peak_before_bytes": peak_before,
                      "worker_glibc_tunables": tunables, "peak_rss_bytes": tile["peak_rss_bytes"],
                      "tile_bytes_over_resident_before": tile["peak_rss_bytes"] - resident,
                      "model_peak_bytes": model, "read_cpu_s": tile["read_cpu_s"], "map_cpu_s": tile["map_cpu_s"]},
                     indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
