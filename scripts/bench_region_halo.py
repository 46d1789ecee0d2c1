"""What a halo smaller than the exact one (mapping.required_halo_m) costs in seams and saves in
points: FILES mapped in one process (the region's frame, the job's parameters chosen from the
data at --resolution) and by sylva.region.map_tiles on a LocalCluster of --workers workers with
square tiles of --tile-size and each halo of --halos. Prints JSON: the exact halo, the
single-process CPU, and per halo the points read (cores + halos) over the points and, per
layer, the largest difference from the single-process map over the cells known in both, the
cells that differ (elevation by more than 1e-4 m, or known in one map only) and those more
than 0.05 m and 0.2 m apart. docs/region.md ("The 1.3 x target") quotes these figures.

Usage: bench_region_halo.py FILES... [--resolution 1] [--tile-size 200] [--halos 0,5,10]
                            [--workers 2] [--out DIR]
"""
import argparse
import json
import os
import shutil
import sys
import tempfile
import time

import numpy as np

LAYERS = ("elevation", "traversability", "occupancy")


def _merged_cloud(paths, origin):
    """Every point of the files in one cloud relative to `origin`, as a tile gets them."""
    from sylva import core
    from sylva import io as sio

    parts = []
    for path in paths:
        c = sio.read_point_cloud(path, read_attributes=False)
        parts.append(np.asarray(c.xyz) + (np.asarray(c.origin) - origin))
    cloud = core.PointCloud(np.ascontiguousarray(np.vstack(parts)))
    cloud.origin = np.asarray(origin, dtype=float)
    return cloud


def _differences(got, want, layer):
    a, b = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    both = np.isfinite(a) & np.isfinite(b)
    d = np.abs(a - b)[both]
    tolerance = 1e-4 if layer == "elevation" else 0.0
    return {"max_abs": float(d.max()) if d.size else 0.0,
            "cells_differ": int((d > tolerance).sum() + (np.isfinite(a) != np.isfinite(b)).sum()),
            "cells_over_0.05": int((d > 0.05).sum()), "cells_over_0.2": int((d > 0.2).sum()), "cells": int(a.size)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="+")
    p.add_argument("--resolution", type=float, default=1.0)
    p.add_argument("--tile-size", type=float, default=200.0)
    p.add_argument("--halos", default="0,5,10", help="comma-separated halos (m)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=None, help="the jobs' folder (default: a temporary one, removed)")
    a = p.parse_args(argv)
    halos = [float(h) for h in a.halos.split(",") if h.strip()]
    import distributed

    from sylva import mapping, region
    from sylva.region import cluster as region_cluster
    from sylva.region.map_job import choose_config

    index = region.index_region(region.expand_inputs(a.files))
    paths = [f.path for f in index.files]
    cfg, setup = choose_config(index, resolution_m=a.resolution)
    res = cfg.elevation.resolution_m
    whole = region.RegionGrid(index.min, index.max, res, res, 0.0)
    ref_cfg = mapping.MapPipelineConfig.from_yaml(cfg.to_yaml())
    ref_cfg.elevation.frame_origin_m = [float(index.min[0]), float(index.min[1]), float(index.min[2])]
    exact = mapping.required_halo_m(ref_cfg)
    ref_cfg.elevation.bounds_m = whole.map_bounds((0, 0, whole.cells_x, whole.cells_y))
    ref_cfg.elevation.num_threads = 1
    t0 = time.process_time()
    ref = mapping.MapPipeline(ref_cfg).run(_merged_cloud(paths, index.origin)).map
    single_cpu = time.process_time() - t0
    out_dir = a.out or tempfile.mkdtemp(prefix="sylva_region_halo_")
    result = {"files": len(paths), "points": index.points, "resolution_m": res, "sensor": setup.get("sensor"),
              "tile_size_m": a.tile_size, "exact_halo_m": exact, "single_process_cpu_s": single_cpu, "halos": []}
    try:
        refs = {}
        os.makedirs(out_dir, exist_ok=True)
        for layer in LAYERS:  # through the same GeoTIFF writer (float32) as the mosaic's tiles
            refs[layer] = os.path.join(out_dir, "single_" + layer + ".tif")
            mapping.write_geotiff(ref, layer, refs[layer])
        with region_cluster.local_cluster(a.workers, dashboard_address=":0") as cluster, \
                distributed.Client(cluster) as client, open(os.devnull, "w") as quiet:
            for h in halos:  # the job's warning that the halo is under the exact one goes to devnull
                job = os.path.join(out_dir, "halo_{:g}".format(h))
                s = region.map_tiles(paths, job, client=client, config=cfg, tile_size_m=a.tile_size, halo_m=h,
                                     quiet=True, stream=quiet)
                row = {"halo_m": s["grid"]["halo_cells"] * res, "tiles": s["tiles"]["total"],
                       "points_read_over_points": s["tiles"]["points_in_halo_total"] / index.points}
                for layer in LAYERS:
                    got, want = mapping.read_geotiff(os.path.join(job, layer + ".tif")), mapping.read_geotiff(refs[layer])
                    row[layer] = _differences(got[got.layers[0]], want[want.layers[0]], layer)
                result["halos"].append(row)
    finally:
        if a.out is None:
            shutil.rmtree(out_dir, ignore_errors=True)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
