"""A regional stand inventory: the stand detector's own tile grid laid over the whole region,
cut into blocks of its tiles; each block detected on a Dask worker from its points plus the
detector's overlap (StandDetector.detect_tiles, the GIL released); the candidates of every
block resolved once, in the client, by the detector's border rule (resolve_stand_borders),
so that the inventory is the one StandDetector.detect gives on the whole region."""
import json
import math
import os
import sys
import time

import numpy as np

from .. import core, mapping, perception
from . import cluster as region_cluster
from .inputs import expand_inputs, index_region
from .manifest import Manifest
from .map_job import DEFAULT_TILE_SIZE_M, sample_file
from .scatter import tile_points
from .tile_jobs import (cpu_s, gather_warnings, peak_rss_bytes, print_job_setup, run_region_tiles, scatter_summary,
                        workers_summary)
from .tiling import RegionGrid

TILE_DIR = "tiles"


def job_dir(output):
    """The folder of the job behind `output` (trees.csv -> trees_region/): manifest, tiles."""
    return os.path.splitext(output)[0] + "_region"


def choose_stand_config(index, config=None, config_path=None, sensor="auto"):
    """The one StandDetectorConfig every block is detected with, and how it was chosen:
    `config` as given, else perception.stand_detector_config_for() on the cloud profile of
    sample_file() (as ``sylva detect`` does for one file) with the YAML of `config_path` over
    it. Returns (config, setup dict, StandSetup or None, profile or None)."""
    if config is not None:
        cfg = perception.StandDetectorConfig.from_yaml(config.to_yaml())
        cfg.validate()
        return cfg, {"source": "given"}, None, None
    sample = sample_file(index)
    profile = mapping.profile_cloud_file(sample.path)
    setup = perception.stand_detector_config_for(profile, perception.StandSetupRequest(sensor))
    cfg = setup.config
    choices = list(setup.choices)
    if config_path:
        if not os.path.isfile(config_path):
            raise OSError("{}: no such file".format(config_path))
        with open(config_path) as f:
            perception.apply_stand_config_yaml(cfg, f.read(), config_path)
        choices.append("the keys of {} override the choices above".format(config_path))
    return cfg, {"source": "profile", "sample_file": sample.path, "profile": profile.to_dict(), "sensor": setup.sensor,
                 "sensor_from_profile": setup.sensor_from_profile, "choices": choices,
                 "evidence": list(profile.evidence), "config_file": config_path}, setup, profile


def airborne_warning(stand_setup, setup):
    """Said before the tiles run (a regional job may take hours): the parameters were chosen
    for an airborne survey, whose returns rarely reach the trunks below the crowns, so the
    inventory will hold few stems or none. None for a ground-based survey or a given config."""
    if stand_setup is None or stand_setup.geometry != mapping.SensorGeometry.AIRBORNE:
        return None
    return ("the survey {} airborne (from {}): an airborne scan rarely samples the trunks below the crowns, so "
            "the stand detector will find few stems or none; inventory a ground-based (mls/tls) survey of the "
            "stands instead, or give --sensor mls/tls if this is one".format(
                "looks" if setup.get("sensor_from_profile") else "is declared",
                os.path.basename(setup.get("sample_file", ""))))


class DetectGrid(RegionGrid):
    """The region grid of an inventory: cells that divide the detector's tiles (at most
    0.25 m: the scatter's margin is one cell beyond the overlap), region tiles of `block` detector tiles from the detector grid's first
    corner, read with the detector's overlap. `block_range(tile)` gives the detector tiles
    of a region tile."""

    def __init__(self, tile_grid, origin, bounds_max, block, overlap_m):
        ts = tile_grid.size
        self.tile_grid = tile_grid
        self.block = int(block)
        cell = ts / math.ceil(ts / 0.25 - 1e-9)
        anchor = np.asarray(origin[:2], dtype=float) + np.asarray(tile_grid.min)
        super().__init__(anchor, bounds_max, cell, self.block * ts, overlap_m)

    def block_range(self, tile):
        """(col0, col1, row0, row1) of the detector tiles in region tile `tile` (the last
        region tile of a row or column takes the detector tiles to the grid's end)."""
        g, b = self.tile_grid, self.block
        col1 = g.nx if tile.tx == self.tiles_x - 1 else min(g.nx, (tile.tx + 1) * b)
        row1 = g.ny if tile.ty == self.tiles_y - 1 else min(g.ny, (tile.ty + 1) * b)
        return tile.tx * b, col1, tile.ty * b, row1

    def to_dict(self):
        """RegionGrid.to_dict() plus ``detector_tiles``: the detector grid's minimum corner
        (m, relative to the region's origin), its tile counts nx, ny, its tile edge size_m
        and the detector tiles per region tile edge (per_region_tile)."""
        d = super().to_dict()
        g = self.tile_grid
        d["detector_tiles"] = {"min": [float(v) for v in g.min], "nx": g.nx, "ny": g.ny, "size_m": g.size, "per_region_tile": self.block}
        return d


def detect_tile(task, *_scattered):
    """Runs on a worker once the files it overlaps are scattered: reads the block's spills,
    detects its detector tiles and writes their candidates (JSON, every field at full
    precision). Returns the block's figures for the manifest."""
    t0, cpu0 = time.monotonic(), cpu_s()
    origin = np.asarray(task["origin"])
    pts = tile_points(task)
    points = 0 if pts is None else len(pts)
    candidates = []
    if points:
        cloud = core.PointCloud(pts)
        cloud.origin = origin
        del pts
        g = task["tile_grid"]
        grid = perception.StandTileGrid(np.asarray(g["min"]), g["nx"], g["ny"], g["size_m"])
        detector = perception.StandDetector(perception.StandDetectorConfig.from_yaml(task["config_yaml"]))
        col0, col1, row0, row1 = task["block"]
        candidates = detector.detect_tiles(cloud, grid, col0, col1, row0, row1, threads=task["threads"])
        del cloud
    warnings = [] if points else ["no point of the input files lies in this tile or its overlap"]
    rel = os.path.join(TILE_DIR, "trees_{:04d}_{:04d}.json".format(task["tx"], task["ty"]))
    path = os.path.join(task["out_dir"], rel)
    tmp = path + ".part"
    with open(tmp, "w") as f:
        json.dump([c.to_dict() for c in candidates], f)
    os.replace(tmp, path)  # a worker killed mid-write leaves no file under the final name
    return {"files": [rel], "points": int(points), "candidates": len(candidates),
            "in_core": sum(1 for c in candidates if c.in_core), "time_s": time.monotonic() - t0,
            "cpu_s": cpu_s() - cpu0, "peak_rss_bytes": peak_rss_bytes(), "worker_pid": os.getpid(),
            "warnings": warnings}


def _block(tile_size_m, detector_tile_m):
    if tile_size_m is None:
        return max(1, int(math.ceil(DEFAULT_TILE_SIZE_M / detector_tile_m - 1e-9)))
    if not tile_size_m > 0:
        raise ValueError("--tile-size must be > 0, got {}".format(tile_size_m))
    k = tile_size_m / detector_tile_m
    if abs(k - round(k)) > 1e-6 or round(k) < 1:
        raise ValueError("--tile-size {:g} m is not a whole number of the stand detector's {:g} m tiles "
                         "(tile_size_m); use a multiple of it".format(tile_size_m, detector_tile_m))
    return int(round(k))


def detect_tiles(inputs, output, client=None, tile_size_m=None, halo_m=None, config=None, config_path=None,
                 sensor="auto", scheduler=None, workers=None, quiet=False, stream=None):
    """The stand inventory of the point cloud files `inputs` (paths, folders or globs), tile
    by tile on Dask: writes `output` (CSV), its GeoJSON and OUTPUT_summary.json; the job (its
    manifest, tiles.jsonl and the blocks' candidates) lives in job_dir(output), and a rerun
    skips the tiles it records. `tile_size_m`: the region tile edge, a whole number of the
    detector's tiles (default: the smallest such edge of at least 100 m). `halo_m`: the
    detector's tile_overlap_m (default: the configuration's). `client`, `scheduler`,
    `workers`: as map_tiles. The parameters: choose_stand_config(). Returns the summary."""
    stream = stream or sys.stderr
    t_start = time.monotonic()
    paths = expand_inputs([inputs] if isinstance(inputs, str) else list(inputs))
    index = index_region(paths)
    cfg, setup, stand_setup, profile = choose_stand_config(index, config, config_path, sensor)
    if halo_m is not None:
        if not halo_m >= 0:
            raise ValueError("--halo must be >= 0, got {}".format(halo_m))
        cfg.tile_overlap_m = float(halo_m)
    origin = index.origin
    # The detector's grid anchored on the region's origin: the grid a detection of the whole
    # region in one process lays with the same anchor, whatever the tiling.
    cfg.tile_anchor_xy_m = [float(origin[0]), float(origin[1])]
    cfg.validate()
    detector = perception.StandDetector(cfg)
    tile_grid = detector.tile_grid(index.min[:2] - origin[:2], index.max[:2] - origin[:2], origin)
    grid = DetectGrid(tile_grid, origin, index.max, _block(tile_size_m, cfg.tile_size_m), cfg.tile_overlap_m)
    out_dir = job_dir(output)
    os.makedirs(os.path.join(out_dir, TILE_DIR), exist_ok=True)
    job = {"kind": "detect", "files": [f.to_dict() for f in index.files], "grid": grid.to_dict(),
           "origin": origin.tolist(), "config": cfg.to_yaml()}
    manifest = Manifest(out_dir, job)
    manifest.save({"setup": setup})
    tiles = grid.tiles()
    unfinished = [t for t in tiles if not manifest.done(t.key, out_dir)]
    print("sylva detect: {} file(s), {:,} points, {:.0f} x {:.0f} m; {} tiles of {:g} m ({} x {} detector tiles of "
          "{:g} m) with the detector's {:g} m overlap; {} to do".format(
              len(index.files), index.points, *(index.max[:2] - index.min[:2]), len(tiles), grid.tile_size_m,
              grid.block, grid.block, cfg.tile_size_m, cfg.tile_overlap_m, len(unfinished)), file=stream)
    print_job_setup("detect", setup, index, stream, quiet)
    early = airborne_warning(stand_setup, setup)
    if early:
        print("sylva detect: warning: {}".format(early), file=stream)

    g = tile_grid
    grid_dict = {"min": [float(v) for v in g.min], "nx": g.nx, "ny": g.ny, "size_m": g.size}

    def tile_task(t):
        return {"tile_grid": grid_dict, "block": grid.block_range(t), "config_yaml": cfg.to_yaml(), "threads": 1}

    with region_cluster.ClientOnDemand(client, scheduler, workers, stream) as clients:
        reads, scattered = run_region_tiles(index, grid, manifest, out_dir, unfinished, detect_tile, tile_task, clients,
                                            stream, quiet, len(tiles), "detect")

    t_resolve = time.monotonic()
    candidates = []
    for t in tiles:
        with open(os.path.join(out_dir, manifest.tiles[t.key]["files"][0])) as f:
            candidates.extend(perception.StandTileCandidate.from_dict(d) for d in json.load(f))
    trees = perception.resolve_stand_borders(candidates, cfg.detector.merge_distance_m)
    base = os.path.splitext(output)[0]
    if os.path.dirname(output):
        os.makedirs(os.path.dirname(output), exist_ok=True)
    perception.write_trees_csv(output, trees, origin)
    perception.write_trees_geojson(base + ".geojson", trees, origin, index.crs_wkt)
    resolve_s = time.monotonic() - t_resolve

    entries = [manifest.tiles[t.key] for t in tiles]
    dbh = np.array([t.dbh_m for t in trees], dtype=float)
    fitted = np.isfinite(dbh)
    summary = {
        "files": len(index.files), "points": index.points, "crs_wkt": index.crs_wkt, "origin": origin.tolist(),
        "grid": grid.to_dict(), "mode": "stand", "trees": len(trees), "trees_with_dbh": int(fitted.sum()),
        "dbh_median_m": float(np.median(dbh[fitted])) if fitted.any() else None,
        "candidates": len(candidates),
        "tiles": {"total": len(tiles), "processed_this_run": len(unfinished), "from_manifest": len(tiles) - len(unfinished),
                  "points_in_overlap_total": sum(e["points"] for e in entries)},
        "workers": workers_summary(entries), "scatter": scatter_summary(reads, scattered), "setup": setup,
        "config": cfg.to_yaml(), "outputs": [os.path.abspath(output), os.path.abspath(base + ".geojson")],
        "timings_s": {"resolve_and_write": resolve_s, "total": time.monotonic() - t_start},
    }
    summary["warnings"] = gather_warnings(manifest, tiles, len(tiles), "detect", stream)
    if early:
        summary["warnings"].insert(0, {"warning": early, "tiles": []})
    if stand_setup is not None:
        # Nothing or very little found: the library's diagnosis, on the file the parameters
        # were chosen from and its trees.
        sample = sample_file(index)
        lo, hi = sample.min[:2] - origin[:2], sample.max[:2] - origin[:2]
        in_sample = [t for t in trees if np.all(np.asarray(t.position)[:2] >= lo) and
                     np.all(np.asarray(t.position)[:2] <= hi)]
        result = perception.StandDetectionResult(in_sample, origin, index.crs_wkt, sample.points)
        for w in perception.diagnose_stand_detection(result, stand_setup, profile):
            summary["warnings"].append({"warning": "{}: {}".format(os.path.basename(sample.path), w), "tiles": []})
            print("sylva detect: warning: {}: {}".format(os.path.basename(sample.path), w), file=stream)
    with open(base + "_summary.json", "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")
    print("sylva detect: {} trees ({} with DBH) from {} candidates of {} tiles; wrote {}, {}.geojson, "
          "{}_summary.json in {:.1f} s".format(len(trees), int(fitted.sum()), len(candidates), len(tiles), output,
                                               base, base, summary["timings_s"]["total"]), file=stream)
    return summary
