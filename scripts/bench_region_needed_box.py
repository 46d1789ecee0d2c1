"""What the needed box (elevation.needed_box_m) saves a regional tile: one tile of FILES (its
core given in metres from the region's corner, clipped to the region, plus the exact halo,
mapping.required_halo_m), read as a tile task reads it (scatter.read_box), mapped in the
region's frame with the job's parameters chosen from the data at --resolution, once for the
whole tile and once for its core only, each in a process of its own and the two side by side,
so that both see the same machine. Prints JSON: the tile's points and cells, the core's cells,
per run the CPU of the map (getrusage, user + system; the read apart) and the elevation
mapper's stage timings, and the layers whose core cells are equal in both runs (all of them:
the box changes no needed cell). docs/region.md ("What the halo costs") quotes these figures.

Usage: bench_region_needed_box.py FILES... --core X0 Y0 X1 Y1 [--resolution 0.1]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np


def _grid(files, core_m, resolution_m):
    """The region's index, the job's configuration, the region's cell grid, and the tile's
    core and halo (cells [c0, c1), [h0, h1)); ValueError for a core outside the region."""
    from sylva import mapping, region
    from sylva.region.map_job import choose_config

    index = region.index_region(region.expand_inputs(files))
    cfg, _ = choose_config(index, resolution_m=resolution_m)
    cfg.elevation.frame_origin_m = [float(index.min[0]), float(index.min[1]), float(index.min[2])]
    res = cfg.elevation.resolution_m
    halo = int(round(mapping.required_halo_m(cfg) / res))
    whole = region.RegionGrid(index.min, index.max, res, res, 0.0)
    n = np.array([whole.cells_x, whole.cells_y])
    c0 = np.clip(np.floor(np.asarray(core_m[:2]) / res + 1e-6).astype(int), 0, n)
    c1 = np.clip(np.floor(np.asarray(core_m[2:]) / res + 1e-6).astype(int), 0, n)
    if (c1 <= c0).any():
        raise ValueError("--core {} holds no cell of the region ({:g} x {:g} m)".format(
            core_m, n[0] * res, n[1] * res))
    return index, cfg, whole, c0, c1, np.maximum(c0 - halo, 0), np.minimum(c1 + halo, n)


def _tile(files, core_m, resolution_m):
    """The tile's configuration (halo bounds, core bounds), its points and its cell offsets."""
    from sylva.region.scatter import read_box

    index, cfg, whole, c0, c1, h0, h1 = _grid(files, core_m, resolution_m)
    halo_cells, core_cells = (h0[0], h0[1], h1[0], h1[1]), (c0[0], c0[1], c1[0], c1[1])
    lo, hi = whole.read_box(halo_cells)
    pts = read_box([f.path for f in index.overlapping(lo, hi)], [lo[0], lo[1], hi[0], hi[1]], index.origin.tolist(),
                   index.points)
    cfg.elevation.bounds_m = whole.map_bounds(halo_cells)
    cfg.elevation.num_threads = 1
    return cfg, whole.map_bounds(core_cells), pts, index.origin, c0 - h0, c1 - c0, (h1 - h0)


def _run(files, core_m, resolution_m, mode, out_path):
    """In a process of its own: maps the tile (mode "whole" or "core") and saves its core."""
    import resource

    from sylva import core, mapping

    cfg, needed, pts, origin, offset, shape, tile_shape = _tile(files, core_m, resolution_m)
    points = len(pts)
    cloud = core.PointCloud(pts)
    cloud.origin = origin
    del pts
    cfg.elevation.needed_box_m = needed if mode == "core" else []
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    result = mapping.MapPipeline(cfg).run(cloud)
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    e = result.elevation
    figures = {"points": points, "tile_cells": [int(v) for v in tile_shape], "core_cells": [int(v) for v in shape],
               "map_cpu_s": r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime,
               "stages_s": {k: getattr(e, k) for k in ("bucket_s", "filter_s", "cluster_s", "repair_s")},
               "traversability_s": result.traversability.time_s}
    np.savez(out_path, **{n: np.asarray(result.map[n])[offset[1]:offset[1] + shape[1], offset[0]:offset[0] + shape[0]]
                          for n in result.map.layers})
    print(json.dumps(figures))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="+")
    p.add_argument("--core", type=float, nargs=4, required=True, metavar=("X0", "Y0", "X1", "Y1"),
                   help="the tile's core in metres from the region's corner")
    p.add_argument("--resolution", type=float, default=0.1)
    p.add_argument("--run", choices=("whole", "core"), help=argparse.SUPPRESS)
    p.add_argument("--save", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.run:
        _run(a.files, a.core, a.resolution, a.run, a.save)
        return 0
    _grid(a.files, a.core, a.resolution)  # a core outside the region is refused here
    with tempfile.TemporaryDirectory(prefix="sylva_needed_box_") as tmp:
        procs, saved = {}, {}
        for mode in ("whole", "core"):
            saved[mode] = os.path.join(tmp, mode + ".npz")
            procs[mode] = subprocess.Popen([sys.executable, os.path.abspath(__file__), *a.files, "--core", *map(str, a.core),
                                            "--resolution", str(a.resolution), "--run", mode, "--save", saved[mode]],
                                           stdout=subprocess.PIPE, text=True)
        runs = {}
        for mode, proc in procs.items():
            out, _ = proc.communicate()
            if proc.returncode != 0:
                raise RuntimeError("the {} run failed (status {})".format(mode, proc.returncode))
            runs[mode] = json.loads(out.strip().splitlines()[-1])
        maps = {mode: np.load(path) for mode, path in saved.items()}
        layers = sorted(maps["whole"].files)
        equal = [n for n in layers if np.array_equal(maps["whole"][n], maps["core"][n], equal_nan=True)]
    first = runs["whole"]
    print(json.dumps({"points": first["points"], "tile_cells": first["tile_cells"], "core_cells": first["core_cells"],
                      "runs": runs, "map_cpu_core_over_whole": runs["core"]["map_cpu_s"] / runs["whole"]["map_cpu_s"],
                      "layers": len(layers), "layers_equal": len(equal),
                      "layers_differ": [n for n in layers if n not in equal]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
