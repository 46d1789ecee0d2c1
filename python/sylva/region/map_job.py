"""A regional map: every tile mapped by mapping.MapPipeline on a Dask worker from its core
plus halo, its core written as a GeoTIFF, the tiles mosaicked into one Cloud-Optimized
GeoTIFF per layer."""
import json
import math
import os
import sys
import time

import numpy as np

from .. import core, mapping
from .inputs import expand_inputs, index_region
from . import cluster as region_cluster
from .manifest import Manifest, previous_job
from .mosaic import mosaic_layers
from .scatter import tile_points
from .tile_jobs import (cpu_s, gather_warnings, peak_rss_bytes, print_job_setup, run_region_tiles, scatter_summary,
                        workers_summary)
from .tiling import RegionGrid, choose_tile_size

#: Layers of the tile files and of the mosaic, in band order: the ground and what the
#: planners read. An empty tile gets them from the same library calls as any map.
MAP_LAYERS = ("elevation", "slope", "roughness", "step_height", "traversability", "occupancy")

#: The stand inventory's region tile edge (m) by default (detect_job: a whole number of
#: detector tiles); a map's tiles by default follow choose_map_tile_size().
DEFAULT_TILE_SIZE_M = 100.0

#: Peak resident memory of a map tile's worker above the worker's own (bytes): a tile of P
#: points of core + halo and C cells takes MAP_BYTES_PER_POINT * P + MAP_BYTES_PER_CELL * C.
#: The points: as read (24 bytes as doubles), the mapper's cloud and buckets; the cells: the
#: layers of the map and the ground filter's grids. Fitted on single tiles mapped with the
#: airborne parameters by the job's workers (scripts/bench_region_tile.py; docs/region.md,
#: "Tile size"): a file of the benchmark survey (5 points per 0.1 m cell) at 0.1 m, and a real
#: airborne file, lasr_bcts_1.laz, at 0.1 m and 0.2 m (0.12 and 0.47 points per cell), where
#: the cells take nine tenths of the memory: 52-54 bytes per point, 114 per cell.
MAP_BYTES_PER_POINT = 55.0
MAP_BYTES_PER_CELL = 115.0

#: Resident memory of a worker before its first tile (bytes): the interpreter with numpy,
#: Dask and sylva imported, 168-169 MB measured in the job's LocalCluster workers.
WORKER_BYTES = 170e6

#: Share of a worker's memory limit the worker with its tile may fill: below Dask's pause
#: threshold (0.8 of the limit; the mapper's memory is not Dask's to spill).
TILE_MEMORY_SHARE = 0.7


def choose_map_tile_size(index, resolution_m, halo_m, workers, memory_limit_bytes):
    """The default tile edges (along x, along y; m) of a map: tiling.choose_tile_size() with
    a tile's memory (MAP_BYTES_PER_POINT per point and MAP_BYTES_PER_CELL per cell of core +
    halo) bounded by TILE_MEMORY_SHARE of a worker's `memory_limit_bytes` less WORKER_BYTES,
    and at least `workers` tiles. Returns (edges, how they were chosen)."""
    max_bytes = TILE_MEMORY_SHARE * float(memory_limit_bytes) - WORKER_BYTES
    if not max_bytes > 0:
        raise ValueError("a worker's memory limit of {:.2f} GB leaves no room for a tile: a worker takes about {:.2f} "
                         "GB before its first tile and may fill {:.0%} of its limit; give the workers more "
                         "memory".format(memory_limit_bytes / 1e9, WORKER_BYTES / 1e9, TILE_MEMORY_SHARE))
    edges, figures = choose_tile_size(index.files, index.min, index.max, resolution_m, halo_m, workers, max_bytes,
                                      MAP_BYTES_PER_POINT, MAP_BYTES_PER_CELL)
    figures.update({"rule": "fewest points on the busiest worker (tiles + halos), with at least one tile per "
                            "worker and a tile's memory (points and cells) under the bound", "workers": int(workers),
                    "worker_memory_limit_bytes": int(memory_limit_bytes), "bytes_per_point": MAP_BYTES_PER_POINT,
                    "bytes_per_cell": MAP_BYTES_PER_CELL, "worker_bytes": WORKER_BYTES,
                    "tile_memory_share": TILE_MEMORY_SHARE, "max_tile_bytes": max_bytes,
                    "tile_size_m": list(edges)})
    return edges, figures


def _previous_tile_size(out_dir, grid_of):
    """The tile edges of the job recorded in out_dir's manifest when its grid is the one
    `grid_of(edges)` would lay (same cells and halo): a rerun resumes the grid it started,
    whatever the cluster it now runs on. None otherwise."""
    job = previous_job(out_dir)
    g = (job or {}).get("grid")
    if not g or "tile_cells" not in g:
        return None
    edges = (g["tile_cells"] * g["resolution_m"], g.get("tile_cells_y", g["tile_cells"]) * g["resolution_m"])
    try:
        return edges if grid_of(edges).to_dict() == g else None
    except ValueError:
        return None

TILE_DIR = "tiles"


def _empty_map(task):
    """The map of a tile no point reaches: unknown elevation, then the pipeline's own
    hole filling, traversability and occupancy (unknown cells as the config says)."""
    cfg = mapping.MapPipelineConfig.from_yaml(task["config_yaml"])
    grid = mapping.GridMap(np.asarray(task["halo_min_local"]), task["resolution_m"], task["halo_shape"][1],
                           task["halo_shape"][0])
    grid.add("elevation", float("nan"))
    mapping.fill_holes(grid, cfg.traversability.elevation_layer, cfg.hole_filling)
    corrections = mapping.MapCorrections.load(task["corrections"]) if task.get("corrections") else None
    mapping.Traversability(cfg.traversability).compute(grid, corrections)
    mapping.Occupancy(cfg.occupancy).compute(grid, corrections)
    return grid


def map_tile(task, *_scattered):
    """Runs on a worker once the files it overlaps are scattered (`_scattered`: their
    results, which only order the tasks): reads the tile's spills, maps core + halo, writes
    the core. Returns the tile's figures for the manifest."""
    t0, cpu0 = time.monotonic(), cpu_s()
    origin = np.asarray(task["origin"])
    pts = tile_points(task)
    cloud = None
    if pts is not None:
        cloud = core.PointCloud(pts)
        cloud.origin = origin
        del pts
    read_s, read_cpu_s = time.monotonic() - t0, cpu_s() - cpu0
    t1, cpu1 = time.monotonic(), cpu_s()
    points = 0 if cloud is None else len(cloud)
    if points:
        # Points of the tile's own cells (the read box has a margin against rounding).
        xyz = np.asarray(cloud.xyz)
        b = np.asarray(task["bounds_m"]) - np.concatenate([origin[:2], origin[:2]])
        r = task["resolution_m"]
        inside = ((xyz[:, 0] >= b[0]) & (xyz[:, 0] < b[2] + 0.5 * r) & (xyz[:, 1] >= b[1]) &
                  (xyz[:, 1] < b[3] + 0.5 * r))
        points_in_cells = int(inside.sum())
        del xyz, inside
    else:
        points_in_cells = 0
    if points_in_cells:
        cfg = mapping.MapPipelineConfig.from_yaml(task["config_yaml"])
        cfg.elevation.bounds_m = list(task["bounds_m"])
        cfg.elevation.needed_box_m = list(task["needed_box_m"])
        cfg.elevation.num_threads = task["threads"]
        corrections = mapping.MapCorrections.load(task["corrections"]) if task.get("corrections") else None
        result = mapping.MapPipeline(cfg).run(cloud, corrections)
        grid = result.map
        warnings = list(mapping.diagnose_map(result, cfg))
        del result
    else:
        grid = _empty_map(task)
        warnings = ["no point of the input files lies in this tile or its halo"]
    del cloud
    if (grid.cells_y, grid.cells_x) != tuple(task["halo_shape"]):
        raise RuntimeError("tile {}: the mapper made {} x {} cells, the region grid expects {} x {}".format(
            task["key"], grid.cells_y, grid.cells_x, *task["halo_shape"]))
    map_s, map_cpu_s = time.monotonic() - t1, cpu_s() - cpu1

    t2, cpu2 = time.monotonic(), cpu_s()
    oy, ox = task["core_offset"]
    ny, nx = task["core_shape"]
    core_map = mapping.GridMap(np.asarray(task["core_min_local"]), task["resolution_m"], nx, ny)
    core_map.geo_origin = origin
    core_map.crs_wkt = task["crs_wkt"]
    for layer in task["layers"]:
        core_map.set(layer, np.ascontiguousarray(np.asarray(grid[layer])[oy:oy + ny, ox:ox + nx]))
    del grid
    rel = os.path.join(TILE_DIR, "tile_{:04d}_{:04d}.tif".format(task["tx"], task["ty"]))
    path = os.path.join(task["out_dir"], rel)
    tmp = path + ".part"
    # Uncompressed: the tile is read once by the mosaic, whose COG is compressed.
    options = mapping.GeoTiffOptions()
    options.compress = False
    mapping.write_geotiff(core_map, list(task["layers"]), tmp, options)
    os.replace(tmp, path)  # a worker killed mid-write leaves no file under the final name
    write_s, write_cpu_s = time.monotonic() - t2, cpu_s() - cpu2
    return {"files": [rel], "points": int(points), "points_in_cells": points_in_cells,
            "time_s": time.monotonic() - t0, "cpu_s": cpu_s() - cpu0, "read_s": read_s, "map_s": map_s,
            "write_s": write_s, "read_cpu_s": read_cpu_s, "map_cpu_s": map_cpu_s, "write_cpu_s": write_cpu_s, "peak_rss_bytes": peak_rss_bytes(), "worker_pid": os.getpid(), "warnings": warnings}


def sample_file(index):
    """The file the region's parameters are chosen from: the one whose centre is nearest the
    region's centre (a survey's tiles share sensor, density and flight pattern; the centre
    avoids a half-empty border tile). Independent of the tile size."""
    centre = 0.5 * (index.min[:2] + index.max[:2])
    return min(index.files, key=lambda f: (float(np.sum((0.5 * (f.min[:2] + f.max[:2]) - centre) ** 2)), f.path))


def choose_config(index, config=None, config_path=None, resolution_m=None, sensor="auto"):
    """The one MapPipelineConfig every tile is mapped with, and how it was chosen.

    `config` given: used as it is (`resolution_m` still overrides the cell size). Otherwise
    the library chooses the parameters from the data, once for the whole region: the cloud
    profile of sample_file(), mapping.map_config_for() with the sensor and resolution asked
    for, and the YAML of `config_path` over it (the keys it names win), as ``sylva map``
    does for one file. Tiles never choose their own: they would differ at their borders."""
    if resolution_m is not None and not resolution_m > 0:
        raise ValueError("--resolution must be > 0, got {}".format(resolution_m))
    if config is not None:
        cfg = mapping.MapPipelineConfig.from_yaml(config.to_yaml())
        if resolution_m is not None:
            cfg.elevation.resolution_m = float(resolution_m)
        cfg.validate()
        return cfg, {"source": "given"}
    sample = sample_file(index)
    profile = mapping.profile_cloud_file(sample.path)
    setup = mapping.map_config_for(profile, mapping.MapSetupRequest(sensor, float(resolution_m or 0.0)))
    cfg = setup.config
    if config_path:
        if not os.path.isfile(config_path):
            raise OSError("{}: no such file".format(config_path))
        with open(config_path) as f:
            mapping.apply_config_yaml(cfg, f.read(), config_path)
    return cfg, {"source": "profile", "sample_file": sample.path, "profile": profile.to_dict(),
                 "sensor": setup.sensor, "sensor_from_profile": setup.sensor_from_profile,
                 "choices": list(setup.choices), "evidence": list(profile.evidence), "config_file": config_path}


def map_tiles(inputs, out_dir, client=None, resolution_m=None, tile_size_m=None, halo_m=None, config=None, config_path=None, sensor="auto", corrections=None,
              scheduler=None, workers=None, layers=MAP_LAYERS, quiet=False, stream=None):
    """Maps the point cloud files `inputs` (paths, folders or globs) tile by tile on Dask and
    writes one Cloud-Optimized GeoTIFF per layer to `out_dir`, with manifest.json and
    tiles.jsonl (the job and its finished tiles: a rerun skips them) and summary.json.
    `client`: a distributed.Client to run on; else one connected to `scheduler`, else a
    LocalCluster of `workers` processes. The parameters: choose_config() (`config` as given,
    else chosen once from the data). Returns the summary (dict)."""
    stream = stream or sys.stderr
    t_start, cpu_start = time.monotonic(), cpu_s()
    paths = expand_inputs([inputs] if isinstance(inputs, str) else list(inputs))
    index = index_region(paths)
    cfg, setup = choose_config(index, config, config_path, resolution_m, sensor)
    setup_cpu_s = cpu_s() - cpu_start  # the headers' index and the parameters' profile, in this process
    for key in ("bounds_m", "frame_origin_m", "needed_box_m"):
        if getattr(cfg.elevation, key):
            raise ValueError("elevation.{} is set by the tiling; remove it from the configuration".format(key))
    # Every tile computes in the region's frame (its corner and lowest z): the same cells, float
    # coordinates and voxel lattice as the single-process map of the region.
    cfg.elevation.frame_origin_m = [float(index.min[0]), float(index.min[1]), float(index.min[2])]
    try:
        required_halo = mapping.required_halo_m(cfg)
        reaches = [{"stage": r.stage, "reach_m": r.reach_m, "total_m": r.total_m, "why": r.why}
                   for r in mapping.stage_reaches(cfg)]
    except ValueError as exc:  # a stage of unbounded support: no halo makes the tiles exact
        if halo_m is None:
            raise ValueError("{}; give --halo to map in tiles all the same (cells near tile borders may then "
                             "differ from the map of the whole region)".format(exc))
        required_halo, reaches = float("inf"), [{"stage": "unbounded", "why": str(exc)}]
    if halo_m is None:
        halo_m = required_halo
    if not halo_m >= 0:
        raise ValueError("--halo must be >= 0, got {}".format(halo_m))
    layers = list(layers)
    for layer in layers:
        if layer not in MAP_LAYERS:
            raise ValueError("layer '{}' is not one of {}".format(layer, ", ".join(MAP_LAYERS)))
    corrections = os.path.abspath(corrections) if corrections else None
    if corrections and not os.path.isfile(corrections):
        raise OSError("{}: no such file".format(corrections))
    os.makedirs(os.path.join(out_dir, TILE_DIR), exist_ok=True)
    clients = region_cluster.ClientOnDemand(client, scheduler, workers, stream)
    with clients:
        return _map_region(index, cfg, setup, out_dir, clients, tile_size_m, halo_m, required_halo, reaches, layers,
                           corrections, quiet, stream, t_start, cpu_start, setup_cpu_s)


def _map_region(index, cfg, setup, out_dir, clients, tile_size_m, halo_m, required_halo, reaches, layers, corrections,
                quiet, stream, t_start, cpu_start, setup_cpu_s):
    """map_tiles() from the grid on, with the client of `clients` opened when needed."""
    res = cfg.elevation.resolution_m

    def grid_of(edges):
        return RegionGrid(index.min, index.max, res, edges, halo_m)

    if tile_size_m is None:
        tile_size_m = _previous_tile_size(out_dir, grid_of)
        if tile_size_m is not None:
            setup["tile_layout"] = {"rule": "the grid of the job this run resumes (manifest.json)"}
        else:
            n, memory = region_cluster.worker_resources(clients.get())
            tile_size_m, setup["tile_layout"] = choose_map_tile_size(index, res, halo_m, n, memory)
    else:
        setup["tile_layout"] = {"rule": "given (--tile-size)"}
    grid = grid_of(tile_size_m)
    setup["required_halo_m"] = required_halo if math.isfinite(required_halo) else None
    setup["halo_reaches"] = reaches
    job = {"kind": "map", "files": [f.to_dict() for f in index.files], "grid": grid.to_dict(),
           "origin": index.origin.tolist(), "config": cfg.to_yaml(), "layers": layers, "corrections": corrections}
    manifest = Manifest(out_dir, job)
    manifest.save({"setup": setup})
    tiles = grid.tiles()
    unfinished = [t for t in tiles if not manifest.done(t.key, out_dir)]
    print("sylva map: {} file(s), {:,} points, {:.0f} x {:.0f} m; {} tiles of {:g} x {:g} m with a {:g} m halo at "
          "{:g} m cells; {} to do".format(len(index.files), index.points, grid.cells_x * grid.resolution_m,
                                          grid.cells_y * grid.resolution_m, len(tiles), *grid.tile_size_xy_m,
                                          grid.halo_m, grid.resolution_m, len(unfinished)), file=stream)
    layout = setup["tile_layout"]
    if not quiet and "points_read_estimate" in layout:
        heaviest = layout["largest_tile_memory_estimate"]
        print("sylva map: tiles chosen for the fewest points per worker: {:.2f} x the survey's points with the "
              "halos; the tile taking the most memory about {:.2f} GB ({:,.0f} points, {:,.0f} cells; bound {:.2f} "
              "GB: {:.0%} of a worker's {:.1f} GB less {:.1f} GB for the worker, at {:g} bytes per point and {:g} per "
              "cell; --tile-size overrides)".format(layout["points_read_over_points"], heaviest["bytes"] / 1e9,
                                                     heaviest["points"], heaviest["cells"],
                                                     layout["max_tile_bytes"] / 1e9, layout["tile_memory_share"],
                                                     layout["worker_memory_limit_bytes"] / 1e9,
                                                     layout["worker_bytes"] / 1e9, layout["bytes_per_point"],
                                                     layout["bytes_per_cell"]), file=stream)
    print_job_setup("map", setup, index, stream, quiet)
    if grid.halo_m < required_halo - 1e-9:
        print("sylva map: warning: a halo of {:g} m is less than the {:g} m the mapper's stages reach "
              "(mapping.required_halo_m): cells near tile borders may differ from the map of the whole region; "
              "leave --halo out for exact seams".format(grid.halo_m, required_halo), file=stream)
        setup["halo_warning"] = "halo {:g} m < required {:g} m".format(grid.halo_m, required_halo)

    origin = index.origin

    def tile_task(t):
        hx0, hy0, hx1, hy1 = t.halo
        cx0, cy0, cx1, cy1 = t.core
        # The mapper computes the core's cells only (needed_box_m): the outer halo, which
        # only SMRF's openings read, then costs the openings alone.
        return {"bounds_m": grid.map_bounds(t.halo), "needed_box_m": grid.map_bounds(t.core),
                "resolution_m": grid.resolution_m,
                "halo_shape": (hy1 - hy0, hx1 - hx0), "core_shape": (cy1 - cy0, cx1 - cx0),
                "core_offset": (cy0 - hy0, cx0 - hx0),
                "halo_min_local": (np.asarray(grid.cell_corner(hx0, hy0)) - origin[:2]).tolist(),
                "core_min_local": (np.asarray(grid.cell_corner(cx0, cy0)) - origin[:2]).tolist(),
                "crs_wkt": index.crs_wkt, "config_yaml": cfg.to_yaml(), "corrections": corrections,
                "layers": layers, "threads": 1}

    reads, scattered = run_region_tiles(index, grid, manifest, out_dir, unfinished, map_tile, tile_task, clients, stream,
                                        quiet, len(tiles), "map")
    t_mosaic, cpu_mosaic = time.monotonic(), cpu_s()
    tile_files = [os.path.join(out_dir, manifest.tiles[t.key]["files"][0]) for t in tiles]
    # On the workers, the layers in parallel, when the job has a cluster open; in this
    # process when every tile came from the manifest.
    outputs, mosaic_figures = mosaic_layers(tile_files, out_dir, layers, grid, origin, index.crs_wkt,
                                            clients.get() if clients.is_open else None, manifest.key)
    mosaic_s = time.monotonic() - t_mosaic
    summary = _summary(index, grid, cfg, manifest, tiles, outputs, len(unfinished), mosaic_s, time.monotonic() - t_start)
    summary["timings_s"]["mosaic_client_cpu"] = cpu_s() - cpu_mosaic
    summary["timings_s"]["mosaic_cpu"] = sum(f["cpu_s"] for f in mosaic_figures) + (
        summary["timings_s"]["mosaic_client_cpu"] if clients.is_open else 0.0)
    summary["mosaic"] = {"layers": mosaic_figures, "on_workers": clients.is_open}
    summary["timings_s"]["setup_cpu"] = setup_cpu_s
    summary["scatter"] = scatter_summary(reads, scattered)
    summary["setup"] = setup
    # Why parts of the map are empty or mostly unknown: the mapper's own diagnosis per tile.
    summary["warnings"] = gather_warnings(manifest, tiles, len(tiles), "map", stream)
    with open(os.path.join(out_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")
    print("sylva map: {} x {} cells; wrote {} in {:.1f} s".format(grid.cells_x, grid.cells_y,
                                                                 ", ".join(sorted(outputs.values())),
                                                                 summary["timings_s"]["total"]), file=stream)
    return summary


def _summary(index, grid, cfg, manifest, tiles, outputs, processed, mosaic_s, total_s):
    entries = [manifest.tiles[t.key] for t in tiles]
    workers = workers_summary(entries)
    cpu = [e["time_s"] for e in entries]
    return {
        "files": len(index.files), "points": index.points, "crs_wkt": index.crs_wkt,
        "origin": index.origin.tolist(), "grid": grid.to_dict(),
        "tiles": {"total": len(tiles), "processed_this_run": processed, "from_manifest": len(tiles) - processed,
                  "points_in_halo_total": sum(e["points"] for e in entries),
                  "time_s_mean": float(np.mean(cpu)) if cpu else 0.0, "time_s_max": float(np.max(cpu)) if cpu else 0.0},
        "workers": workers, "outputs": outputs, "parameters": cfg.to_yaml(),
        "timings_s": {"mosaic": mosaic_s, "total": total_s},
    }
