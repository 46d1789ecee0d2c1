"""The mapping job shared by ``sylva map`` and ``sylva demo``: run the map pipeline on a
cloud and write GeoTIFFs, PNG pictures, the native map file and a JSON summary."""
import hashlib
import json
import os
import sys
import time

import numpy as np

from . import mapping

#: Layers written as GeoTIFF and PNG, with the PNG colour map of each.
PICTURE_LAYERS = (
    ("elevation", "viridis"),
    ("traversability", "red_green"),
    ("occupancy", "gray"),
)


class StageProgress:
    """Prints one line per stage and a percentage on long stages, to stderr."""

    def __init__(self, stream=None, quiet=False):
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self._stage = None
        self._last = -1
        self._t0 = time.monotonic()

    def __call__(self, stage, fraction):
        if self.quiet:
            return
        percent = int(round(100 * max(0.0, min(1.0, fraction))))
        if stage != self._stage:
            self._stage, self._last = stage, -1
        if percent // 10 != self._last // 10 or percent == 100 and self._last != 100:
            self._last = percent
            self.stream.write("  [{:6.1f} s] {:<16s} {:3d}%\n".format(time.monotonic() - self._t0, stage, percent))
            self.stream.flush()


def load_pipeline_config(config_path=None, resolution_m=None):
    """The MapPipelineConfig of a YAML file (the defaults without one), with the cell size
    resolution_m (m) when given; ValueError for a resolution that is not > 0."""
    config = mapping.MapPipelineConfig.load(config_path) if config_path else mapping.MapPipelineConfig()
    if resolution_m is not None:
        if not resolution_m > 0:
            raise ValueError("--resolution must be > 0, got {}".format(resolution_m))
        config.elevation.resolution_m = float(resolution_m)
    config.validate()
    return config


#: The summaries of a map folder, in the order they are read: ``sylva demo``'s map_summary.json
#: (its summary.json is the mission's), ``sylva map``'s summary.json.
MAP_SUMMARY_FILES = ("map_summary.json", "summary.json")


def read_map_summary(folder, recording="parameters"):
    """The summary of the map folder `folder` that records `recording` (the first of
    MAP_SUMMARY_FILES with that field: "parameters", the map pipeline's; "source", the cloud
    it was made from) and its path; ({}, None) for a folder without one. ValueError naming
    the file for a summary that is not a JSON object."""
    for name in MAP_SUMMARY_FILES:
        path = os.path.join(folder, name)
        if not os.path.isfile(path):
            continue
        try:
            with open(path) as f:
                summary = json.load(f)
        except ValueError as e:
            raise ValueError("{}: not JSON: {}".format(path, e))
        if not isinstance(summary, dict):
            raise ValueError("{}: not a JSON object (a map summary)".format(path))
        if recording in summary:
            return summary, path
    return {}, None


def map_parameters(path):
    """The map pipeline's parameters a map was made with, and where they come from: for a
    ``sylva map`` or ``sylva demo`` output folder, its summary's "parameters"
    (read_map_summary); None for a map file or a folder without them. Returns
    (MapPipelineConfig or None, text). ValueError naming the file for parameters that are no
    map pipeline config."""
    if not os.path.isdir(path):
        return None, "{} is a map file, not a folder with the summary of the parameters it was made with".format(path)
    summary, summary_path = read_map_summary(path)
    if summary_path is None:
        return None, "{} has no {} with the parameters it was made with".format(path, " or ".join(MAP_SUMMARY_FILES))
    try:
        return mapping.MapPipelineConfig.from_yaml(summary["parameters"]), "parameters of {}".format(summary_path)
    except (ValueError, TypeError, AttributeError) as e:
        raise ValueError("{}: its parameters are not a map pipeline config: {}".format(summary_path, e))


def map_traversability(path):
    """The traversability parameters a map was made with, and where they come from: those of
    map_parameters (a ``sylva map`` or ``sylva demo`` output folder's summary); for a map file
    or a folder without them, the defaults (``sylva map``'s own, which the mission's and the
    demo's maps use). Returns (TraversabilityConfig, text). The planner's contact layer takes
    the step filter's halo off the occupancy by these (PlanningLayersConfig.traversability):
    a map made with a smaller patch than the planner assumes would lose the cores of its
    smallest obstacles. ValueError as map_parameters'."""
    config, where = map_parameters(path)
    if config is not None:
        return config.traversability, "traversability " + where
    return mapping.TraversabilityConfig(), "defaults of the traversability parameters ({})".format(where)


def with_map_traversability(config, traversability):
    """`config` (a sylva.mission.HarvestMissionConfig or sylva.planning.HarvestPlannerConfig)
    with its planning layers' traversability parameters set to `traversability` (the
    TraversabilityConfig the map was made with: map_traversability, or the pipeline config the
    caller mapped with); returns `config`. ``sylva plan``, ``sylva demo`` and the console plan
    on a map through this, so a map made with other parameters than the defaults keeps the
    cores of its obstacles in the contact layer."""
    layers = config.layers
    layers.traversability = traversability
    config.layers = layers
    return config


def read_config_file(path):
    """The text of the YAML file `path` (a request's config_yaml, with `path` as its
    config_source). OSError naming it when it is not a file."""
    if not os.path.isfile(path):
        raise OSError("{}: no such file".format(path))
    with open(path) as f:
        return f.read()


def file_map_request(sensor="auto", resolution_m=None, config_path=None):
    """The sylva.mapping.ProfileAndMapRequest of ``sylva map CLOUD [--sensor SENSOR]
    [--resolution R] [--config YAML]``: `sensor` "auto" (judged from the cloud's profile),
    "als", "mls" or "tls"; `resolution_m` the cell size (None: chosen from the cloud);
    `config_path` a YAML whose keys override the chosen parameters (None: none). Every caller
    that maps a file as ``sylva map`` does makes this request. ValueError for a resolution that
    is not > 0, OSError for a missing config file."""
    if resolution_m is not None and not resolution_m > 0:
        raise ValueError("--resolution must be > 0, got {}".format(resolution_m))
    request = mapping.ProfileAndMapRequest()
    request.setup = mapping.MapSetupRequest(sensor, float(resolution_m or 0.0))
    if config_path:
        request.config_yaml = read_config_file(config_path)
        request.config_source = config_path
    return request


def profiled_summary(profiled):
    """The summary entries of a map made with parameters from the data (ProfiledMap): the
    cloud's profile, the sensor and the parameters chosen with their reasons, the warnings."""
    return {
        "profile": profiled.profile.to_dict(),
        "setup": {"sensor": profiled.setup.sensor, "sensor_from_profile": profiled.setup.sensor_from_profile,
                  "choices": list(profiled.setup.choices)},
        "warnings": list(profiled.result.warnings),
    }


def print_setup(profiled, stream=None):
    """Prints what the profile found and which parameters it chose, one line each."""
    stream = stream or sys.stderr
    for line in profiled.profile.evidence:
        stream.write("  profile: {}\n".format(line))
    for line in profiled.setup.choices:
        stream.write("  chosen:  {}\n".format(line))
    stream.flush()


def _layer_stats(grid, name):
    values = np.asarray(grid[name])
    finite = np.isfinite(values)
    stats = {"cells_known": int(finite.sum())}
    if finite.any():
        stats.update(min=float(values[finite].min()), max=float(values[finite].max()))
    return stats


def file_bytes_record(path):
    """The bytes of the file `path`: {"size": bytes, "sha256": hex digest of its content}. A
    map's summary records its source's (source_bytes), so that ``sylva console --cloud`` tells
    a map of these bytes from a map of other bytes by content (a copied or touched file keeps
    its map, an edited one is mapped again), not by the file's mtime. OSError when the file
    cannot be read."""
    digest = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
            size += len(block)
    return {"size": size, "sha256": digest.hexdigest()}


def write_map_outputs(result, out_dir, config, source, extra_summary=None, summary_name="summary.json",
                      source_bytes=None):
    """Writes elevation/traversability/occupancy .tif and .png, map.sylvamap and the JSON
    summary (`summary_name`; ``sylva demo`` keeps summary.json for the mission). The summary
    records the `source` file and its bytes (`source_bytes`, file_bytes_record of the source,
    computed here when not given; None when `source` is not a file)."""
    if source_bytes is None and isinstance(source, str) and os.path.isfile(source):
        source_bytes = file_bytes_record(source)
    os.makedirs(out_dir, exist_ok=True)
    grid = result.map
    t0 = time.monotonic()
    files = {}
    for layer, colormap in PICTURE_LAYERS:
        tif = os.path.join(out_dir, layer + ".tif")
        png = os.path.join(out_dir, layer + ".png")
        mapping.write_geotiff(grid, layer, tif)
        options = mapping.PngOptions()
        options.colormap = colormap
        if layer in ("traversability", "occupancy"):
            options.min, options.max = 0.0, 1.0
        mapping.write_png(grid, layer, png, options)
        files[layer] = {"geotiff": os.path.basename(tif), "png": os.path.basename(png)}
    native = os.path.join(out_dir, "map.sylvamap")
    mapping.save_map(grid, native)
    files["native"] = os.path.basename(native)
    write_s = time.monotonic() - t0

    er = result.elevation
    summary = {
        "source": source,
        "source_bytes": source_bytes,
        "map": {
            "cells_x": grid.cells_x,
            "cells_y": grid.cells_y,
            "cells": grid.cells_x * grid.cells_y,
            "resolution_m": grid.resolution,
            "min_corner": [float(v) for v in grid.min_corner],
            "geo_origin": [float(v) for v in grid.geo_origin],
            "layers": list(grid.layers),
        },
        "cells": {
            "with_points": int(er.cells_with_points),
            "with_elevation": int(er.cells_with_data),
            "wall": int(er.wall_cells + er.wall_interior_cells),
            "repaired": int(er.repaired_cells),
            "obstacle": int(result.occupancy.obstacle_cells),
            "free": int(result.occupancy.free_cells),
            "unknown": int(result.occupancy.unknown_cells),
        },
        "points": {
            "input": int(er.points_in),
            "after_filtering": int(er.points_after_filtering),
        },
        "timings_s": {
            "read": er.read_s,
            "bucket": er.bucket_s,
            "filter": er.filter_s,
            "cluster": er.cluster_s,
            "repair": er.repair_s,
            "elevation_total": er.total_s,
            "traversability": result.traversability.time_s,
            "pipeline_total": result.total_s,
            "write_outputs": write_s,
        },
        "layer_stats": {name: _layer_stats(grid, name) for name, _ in PICTURE_LAYERS},
        "files": files,
        "parameters": config.to_yaml(),
    }
    summary["warnings"] = list(result.warnings)
    if extra_summary:
        summary.update(extra_summary)
    with open(os.path.join(out_dir, summary_name), "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")
    return summary
