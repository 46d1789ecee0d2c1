"""The stand the console works on: a map folder (what ``sylva map`` or ``sylva demo`` writes),
its detected trees, the operator's map corrections saved next to the map, and, when the
folder holds a simulated stand (``world.yaml``), the world the simulated machine drives in.

Every computation goes through the library functions the CLI and the mission use: the map
pipeline's traversability and occupancy with the corrections (sylva.mapping), the mission
layers and the stand detection's stems (sylva.demo_mission), the stand detection (a folder's
cloud as ``sylva detect`` detects it, sylva.detection_job.detect_file; a simulated
stand's own mapping cloud as ``sylva demo`` detects it, demo_mission.profile_and_detect_trees,
the same path in memory), the start pose (sylva.mission.find_start_and_targets, on a
simulated stand through demo_mission.choose_start_and_select), the coordinate conversions
(sylva.planning.source_to_map / map_to_source, as ``sylva plan``), the tree-list files
(sylva.mission).
"""
import json
import math
import os
import sys
import time

import numpy as np

from ..mapping_job import MAP_SUMMARY_FILES, read_map_summary

#: File names inside a stand folder.
MAP_FILE = "map.sylvamap"
CORRECTIONS_FILE = "corrections.geojson"  # read by `sylva map --corrections` too
TREES_FILE = "console_trees.json"         # the stand detection's trees with their scores
MAP_SOURCE_FILE = "console_map_source.json"  # the cloud `sylva console --cloud` mapped (cloud_record)
WORLD_FILE = "world.yaml"                 # a simulated stand (sylva demo / sim world)
CLOUD_FILE = "mapping_cloud.las"          # the mapping cloud (sylva demo)


def say(message):
    """Writes one progress line ``sylva console: MESSAGE`` to stderr and flushes it."""
    sys.stderr.write("sylva console: " + message + "\n")
    sys.stderr.flush()


def default_demo_folder():
    """Where ``sylva console`` without arguments keeps the default simulated stand of
    ``sylva demo`` (built once, then reused)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "sylva", "console", "demo-alley-seed1")


def build_demo_stand(folder, seed=1, trees_per_m2=0.14, layout="alley", size_m=40.0, clutter="medium",
                     resolution_m=0.1, progress=True):
    """Builds the simulated stand of ``sylva demo`` into `folder` (world.yaml, mapping cloud,
    maps, detected trees), as ``sylva demo --map-only`` does, plus the stand detection."""
    from .. import io
    from .. import demo_mission as dm
    from ..mapping_job import StageProgress, load_pipeline_config, write_map_outputs

    os.makedirs(folder, exist_ok=True)
    t0 = time.monotonic()
    if progress:
        say("building the simulated stand in {} ({} {:.0f} m, seed {}, {} m cells)".format(
            folder, layout, size_m, seed, resolution_m))
    world = dm.make_world(seed, trees_per_m2, layout, size_m, clutter)
    world.config.save(os.path.join(folder, WORLD_FILE))
    config = load_pipeline_config(None, resolution_m)
    result, run = dm.map_world(world, seed=seed, config=config, progress=StageProgress(quiet=not progress))
    io.write_point_cloud(os.path.join(folder, CLOUD_FILE), run.cloud)
    cloud = cloud_record(os.path.join(folder, CLOUD_FILE))
    write_map_outputs(result, folder, config, source=cloud["path"], summary_name=MAP_SUMMARY_FILES[0],
                      source_bytes={"size": cloud["size"], "sha256": cloud["sha256"]})
    trees, warnings = detected_trees(run.cloud, result.map)
    _write_json(os.path.join(folder, TREES_FILE),
                {"source": "stand detection of " + CLOUD_FILE, "key": trees_cache_key(cloud, DEMO_DETECTION),
                 "cloud": cloud, "trees": trees, "warnings": warnings})
    if progress:
        say("stand ready in {:.0f} s: {} detected trees".format(time.monotonic() - t0, len(trees)))
    return folder


def detected_trees(cloud, grid):
    """The stand detection of the simulated stand's `cloud` as ``sylva demo`` detects it
    (demo_mission.profile_and_detect_trees: ``sylva detect``'s path), as the console's tree
    records in the map frame of `grid`, and the detection's warnings. Returns (trees,
    warnings)."""
    from .. import demo_mission as dm

    detections, setup = dm.profile_and_detect_trees(cloud)
    return _in_map_frame(detections_to_trees(detections), grid), [str(w) for w in setup["warnings"]]


def detected_file_trees(path, grid):
    """The trees of the cloud file `path` as ``sylva detect`` finds them
    (demo_mission.profile_and_detect_file_trees: sylva.detection_job.detect_file with
    ``sylva detect``'s request, the parameters chosen from the cloud's profile, the snag mark
    kept; ``sylva demo --cloud``'s call too), as the console's tree records in the map frame
    of `grid`, and the detection's warnings (``sylva detect`` prints the same sentences: why
    it found nothing or very little, and what to do). Returns (trees, warnings)."""
    from .. import demo_mission as dm

    detections, setup, _ = dm.profile_and_detect_file_trees(path)
    return _in_map_frame(detections_to_trees(detections), grid), [str(w) for w in setup["warnings"]]


#: The two calls of the console's stand detection, both ``sylva detect``'s path with the same
#: request: a simulated stand's own mapping cloud as ``sylva demo`` detects it in memory
#: (detected_trees), any other cloud file as ``sylva detect`` reads it (detected_file_trees).
#: The names are recorded in the trees cache's key.
DEMO_DETECTION = "demo_mission.profile_and_detect_trees"
FILE_DETECTION = "detection_job.detect_file"


def cloud_record(path):
    """The cloud file `path` as the trees cache and the map check record it: absolute path,
    size (bytes), mtime_ns and the SHA-256 of its bytes (mapping_job.file_bytes_record, what a
    map's summary records of its source)."""
    from ..mapping_job import file_bytes_record

    mtime_ns = os.stat(path).st_mtime_ns
    return dict(file_bytes_record(path), path=os.path.abspath(path), mtime_ns=mtime_ns)


def trees_cache_key(cloud, method):
    """What a cached stand detection must match to be reused (`cloud`: the file's
    cloud_record): the cloud's bytes, by size and SHA-256 (a copied or touched file with the
    same bytes holds the same trees, a changed one is detected again; the mtime alone would
    miss an edit that keeps it and redo a mere copy), and the detection's parameters: the
    `method`, the detector's defaults, the request the console makes, and the library's
    version, with which the parameters chosen from a cloud's profile may change."""
    from .. import __version__, perception
    from ..detection_job import file_detection_request

    request = file_detection_request()
    return {"cloud_size": cloud["size"], "cloud_sha256": cloud["sha256"], "method": method,
            "detector_defaults": perception.StandDetectorConfig().to_yaml(), "sensor": request.setup.sensor,
            "config_yaml": request.config_yaml, "sylva": __version__}


def why_map_again(folder, cloud, resolution_m=None):
    """None when the map in `folder` is what ``sylva console --cloud CLOUD [--resolution R]``
    would make from the cloud (`cloud`: its cloud_record, made once per start); else why
    ``sylva map`` must run ('' when there is no map yet).

    MAP_SOURCE_FILE, written when the console maps, records the cloud's bytes and the
    --resolution: a map made from other bytes or at another --resolution is made again. A map
    without it (``sylva map``'s or ``sylva demo``'s) is judged by what its summary
    (MAP_SUMMARY_FILES) says it was made from: kept only when the bytes it records of its source
    (source_bytes: size and SHA-256) are this cloud's, whatever the file's path or mtime (a
    copied or touched cloud keeps its map, an edited one does not), and its cells are the
    --resolution asked for, if one is; any other map, or one whose summary does not record its
    source's bytes, is made again."""
    if not os.path.isfile(os.path.join(folder, MAP_FILE)):
        return ""
    record = os.path.join(folder, MAP_SOURCE_FILE)
    if not os.path.isfile(record):
        return _why_map_again_from_summary(folder, cloud, resolution_m)
    try:
        with open(record) as f:
            mapped = json.load(f)
    except ValueError:
        return ": its {} is not JSON".format(MAP_SOURCE_FILE)
    if not isinstance(mapped, dict) or (mapped.get("size"), mapped.get("sha256")) != (cloud["size"], cloud["sha256"]):
        return ": the folder's map was made from other bytes than {}'s".format(cloud["path"])
    if mapped.get("resolution_m") != resolution_m:
        return ": the folder's map was made with --resolution {}".format(mapped.get("resolution_m") or "chosen by sylva map")
    return None


def _why_map_again_from_summary(folder, cloud, resolution_m):
    # A map the console did not make: what its summary says it was made from (the one reader
    # of a map folder's summaries; a summary it cannot read is a reason, not an error, here).
    try:
        summary, path = read_map_summary(folder, recording="source")
    except ValueError as e:
        return ": {}, so the folder does not say which cloud its map was made from".format(e)
    if path is None or not isinstance(summary["source"], str):
        return ": the folder does not say which cloud its map was made from (no {} and no {} naming a source)".format(
            MAP_SOURCE_FILE, " or ".join(MAP_SUMMARY_FILES))
    name = os.path.basename(path)
    source, recorded = summary["source"], summary.get("source_bytes")
    if not isinstance(recorded, dict) or not recorded.get("sha256"):
        return (": its {} does not record the bytes of the cloud it was made from ({}), so whether it is a map of "
                "{}'s bytes is unknown".format(name, source, cloud["path"]))
    if (recorded.get("size"), recorded.get("sha256")) != (cloud["size"], cloud["sha256"]):
        if os.path.isfile(source) and os.path.samefile(source, cloud["path"]):
            return ": {} changed after the folder's map was made (its bytes are not the ones {} records)".format(
                cloud["path"], name)
        return ": the folder's map was made from {} (its {}), not from {}".format(source, name, cloud["path"])
    cells = (summary.get("map") or {}).get("resolution_m")
    if resolution_m is not None and not (isinstance(cells, (int, float)) and abs(cells - resolution_m) <= 1e-9):
        return ": the folder's map has {} m cells, not --resolution {}".format(cells, resolution_m)
    return None


def record_map_source(folder, cloud, resolution_m=None):
    """Records in `folder` (MAP_SOURCE_FILE) the cloud (`cloud`: its cloud_record) and
    --resolution its map was made from."""
    _write_json(os.path.join(folder, MAP_SOURCE_FILE), dict(cloud, resolution_m=resolution_m))


def _in_map_frame(trees, grid):
    # Detections come in the cloud's source coordinates; sylva.planning.source_to_map takes them
    # to the map frame, as ``sylva plan`` takes a tree list.
    from .. import planning

    for t in trees:
        t["x"], t["y"] = (float(v) for v in planning.source_to_map(grid, np.array([t["x"], t["y"]], float)))
    return trees


def detections_to_trees(detections):
    """Stand detections (dicts x, y, dbh_m, score, snag) as the console's tree records with ids."""
    out = []
    for i, d in enumerate(detections):
        dbh = d.get("dbh_m", float("nan"))
        out.append({"id": "d{}".format(i + 1), "x": float(d["x"]), "y": float(d["y"]),
                    "dbh_m": float(dbh) if dbh is not None and math.isfinite(dbh) else None,
                    "score": float(d["score"]) if d.get("score") is not None and math.isfinite(d["score"]) else None,
                    "snag": bool(d.get("snag", False))})
    return out


def _write_json(path, data):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def copy_grid(grid):
    """An independent copy of a GridMap (every layer copied), so a map being planned on is
    never changed under the planner."""
    from .. import mapping

    out = mapping.GridMap(np.asarray(grid.min_corner, float), float(grid.resolution), grid.cells_x, grid.cells_y)
    out.geo_origin = grid.geo_origin
    out.crs_wkt = grid.crs_wkt
    for name in grid.layers:
        out.set(name, np.array(grid[name], np.float32, copy=True))
    return out


class Stand:
    """A map folder opened for the console. `grid` is the map with the operator's
    corrections applied and the mission layers built; `trees` the detected trees (map
    coordinates); `world` the simulated stand or None. `cloud_bytes` is the cloud's
    cloud_record when the caller has made it (``sylva console --cloud`` hashes the cloud once
    per start, for the map and the trees alike); otherwise the stand makes it."""

    def __init__(self, folder, trees_csv=None, cloud=None, progress=True, cloud_bytes=None):
        from .. import mapping
        from ..mapping_job import load_pipeline_config, map_parameters, read_map_summary

        self.folder = os.path.realpath(folder)
        path = os.path.join(self.folder, MAP_FILE)
        if not os.path.isfile(path):
            raise OSError("map folder {} has no {} (write one with 'sylva map CLOUD -o {}' or 'sylva demo')".format(
                folder, MAP_FILE, folder))
        self.base_grid = mapping.load_map(path)  # as the map pipeline wrote it, without corrections
        # The parameters the map was made with, by the reader `sylva plan` takes too.
        self.summary = read_map_summary(self.folder)[0]
        parameters = map_parameters(self.folder)[0]
        self.pipeline_config = parameters or load_pipeline_config(None, float(self.base_grid.resolution))
        world_path = os.path.join(self.folder, WORLD_FILE)
        self.world = None
        if os.path.isfile(world_path):
            from .. import sim
            self.world = sim.ForestWorld.generate(sim.ForestConfig.load(world_path))
        self.cloud_path = cloud or (os.path.join(self.folder, CLOUD_FILE)
                                    if os.path.isfile(os.path.join(self.folder, CLOUD_FILE)) else None)
        if cloud_bytes is not None and (not self.cloud_path or cloud_bytes.get("path") != os.path.abspath(self.cloud_path)):
            raise ValueError("cloud_bytes is the record of {}, not of the stand's cloud {}".format(
                cloud_bytes.get("path"), self.cloud_path))
        self._cloud_bytes = cloud_bytes
        self.trees_warnings = []     # the stand detection's warnings, shown by the page
        self.trees_from_cache = False  # the trees were read from TREES_FILE, not detected now
        self.trees, self.trees_source = self._load_trees(trees_csv, progress)
        self.corrections_path = os.path.join(self.folder, CORRECTIONS_FILE)
        self.corrections = mapping.MapCorrections()
        if os.path.isfile(self.corrections_path):
            self.corrections = mapping.MapCorrections.load(self.corrections_path)
        self.grid = self.corrected_grid(self.corrections)
        self.start_pose = self._default_start()

    # ---- loading ---------------------------------------------------------------------------

    def _load_trees(self, trees_csv, progress):
        if trees_csv:
            return self.trees_from_file(trees_csv), os.path.abspath(trees_csv)
        cached_path = os.path.join(self.folder, TREES_FILE)
        cached, unreadable = None, None
        if os.path.isfile(cached_path):
            try:
                with open(cached_path) as f:
                    cached = json.load(f)
            except ValueError as e:
                unreadable = "not JSON ({})".format(e)
            if cached is not None and (not isinstance(cached, dict) or not isinstance(cached.get("trees"), list)):
                cached, unreadable = None, "not a JSON object with a 'trees' list"
        if not self.cloud_path:
            if unreadable:
                raise OSError("{}: {}; give --cloud CLOUD to detect the trees again, or --trees CSV".format(
                    cached_path, unreadable))
            if cached is None:
                return [], None
            self.trees_from_cache = True
            self.trees_warnings = list(cached.get("warnings", [])) + self._unchecked_cache_warning(cached)
            return cached["trees"], cached.get("source", TREES_FILE)
        method = self._detection_method()
        cloud = self._cloud_bytes or cloud_record(self.cloud_path)
        key = trees_cache_key(cloud, method)
        if cached is not None and cached.get("key") == key:
            self.trees_from_cache = True
            self.trees_warnings = list(cached.get("warnings", []))
            return cached["trees"], cached.get("source", TREES_FILE)
        if progress:
            why = ""
            if unreadable:
                why = " ({} is {})".format(TREES_FILE, unreadable)
            elif cached is not None and "key" not in cached:
                why = " ({} does not record the cloud and parameters it was detected with)".format(TREES_FILE)
            elif cached is not None:
                why = " ({} was detected in another cloud or with other parameters)".format(TREES_FILE)
            say("detecting trees in {}{}".format(self.cloud_path, why))
        if method == DEMO_DETECTION:
            from .. import io
            trees, warnings = detected_trees(io.read_point_cloud(self.cloud_path), self.base_grid)
        else:
            trees, warnings = detected_file_trees(self.cloud_path, self.base_grid)
        source = "stand detection of " + os.path.abspath(self.cloud_path)
        self.trees_warnings = warnings
        try:
            _write_json(cached_path, {"source": source, "key": key, "cloud": cloud,
                                      "trees": trees, "warnings": warnings})
        except OSError:
            pass  # a read-only folder: detect again next time
        return trees, source

    def _detection_method(self):
        # A simulated stand's own mapping cloud is detected as `sylva demo` detects it (as
        # build_demo_stand did), any other cloud as `sylva detect` detects it.
        own = os.path.join(self.folder, CLOUD_FILE)
        if self.world is not None and os.path.isfile(own) and os.path.samefile(self.cloud_path, own):
            return DEMO_DETECTION
        return FILE_DETECTION

    @staticmethod
    def _unchecked_cache_warning(cached):
        # No cloud given: the cache is all there is; say when it may be stale.
        path = (cached.get("cloud") or {}).get("path")
        if not path:
            return ["the trees come from {}, which does not record the cloud they were detected in: give --cloud "
                    "CLOUD to detect them again".format(TREES_FILE)]
        if not os.path.isfile(path):
            return []
        key = cached.get("key") or {}
        if trees_cache_key(cloud_record(path), key.get("method", FILE_DETECTION)) != key:
            return ["the trees come from {}, detected in {}, which has changed since, or with other parameters "
                    "than this sylva chooses: give --cloud {} to detect them again".format(TREES_FILE, path, path)]
        return []

    def trees_from_file(self, path):
        """A tree list (CSV / GeoJSON as sylva.mission.load_tree_list reads it, source
        coordinates) as tree records in map coordinates."""
        from .. import mission

        out = []
        for t in mission.load_tree_list(path):
            dbh = float(t.dbh_m)
            x, y = self.to_map(t.position_m)
            out.append({"id": t.id, "x": x, "y": y, "dbh_m": dbh if math.isfinite(dbh) else None, "score": None,
                        "snag": bool(t.snag)})
        return out

    def demo_selection(self, count):
        """Ids of the detected trees the demo would select on this simulated stand (the trees
        the machine reaches from the start pose: demo_mission.select_targets over
        sylva.mission.select_reachable_targets), in driving order."""
        from .. import demo_mission as dm

        if self.world is None:
            raise ValueError("the demo's selection needs a simulated stand (world.yaml)")
        ids = []
        targets, _ = dm.select_targets(self.world, self.grid, self._detections(), tuple(self.start_pose), count=count)
        for p in targets:
            best = min(self.trees, key=lambda t: (t["x"] - p["x"]) ** 2 + (t["y"] - p["y"]) ** 2)
            ids.append(best["id"])
        return ids

    def _detections(self):
        # The detected trees as demo_mission's selection takes them (dicts x, y, dbh_m, score, snag).
        return [{"x": t["x"], "y": t["y"], "dbh_m": t["dbh_m"] if t["dbh_m"] is not None else float("nan"),
                 "score": t["score"], "snag": bool(t.get("snag", False))} for t in self.trees]

    def _default_start(self):
        from .. import demo_mission as dm

        if self.world is not None:
            # The demo's start (demo_mission.choose_start_and_select, as `sylva demo` and `sylva eval
            # mission` choose it): the valid pose nearest the layout's preferred one, or, when no
            # tree is reachable from there, the one near the stand's edges and corners that
            # reaches the most; so demo_selection selects from where the demo starts.
            found, _, _ = dm.choose_start_and_select(self.world, self.grid, self._detections())
            return [found["pose"].x, found["pose"].y, found["pose"].yaw_rad] if found["found"] else list(
                found["preferred"])
        return self._map_start()

    def _map_start(self):
        # A map without a simulated stand: the library's start search
        # (sylva.mission.find_start_and_targets, as `sylva plan --search-start`) from the map's
        # centre facing +x, with the detected trees nearest each start first: the valid start
        # nearest the centre from which a tree is reachable, else one near the map's edges and
        # corners (each start checked against its three nearest trees); with no tree, the valid
        # start nearest the centre. No valid start anywhere: the centre itself (the planning then
        # says why nothing is reachable).
        from .. import core, mission
        from .. import demo_mission as dm

        lo, hi = np.asarray(self.base_grid.min_corner, float), np.asarray(self.base_grid.max_corner, float)
        c = 0.5 * (lo + hi)
        centre = [float(c[0]), float(c[1]), 0.0]
        trees = self.trees  # dicts id, x, y, dbh_m, snag: the library's candidates as they are

        def nearest_first(start):
            return sorted(trees, key=lambda t: math.hypot(t["x"] - start.x, t["y"] - start.y))

        selection = mission.TargetSelectionConfig()
        selection.count = 1  # a start that reaches one tree will do: the operator picks the rest
        selection.first_solution_only = True
        # The console answers at start-up: each start tries its three nearest trees, not every
        # tree (on a map where no tree is reachable and the planner cannot prove it, each check
        # may take the whole budget, for every tree at each of the starts searched).
        selection.max_checks = 3
        search = mission.StartSearchConfig()
        search.search_stand_edges = bool(trees)
        found = mission.find_start_and_targets(dm.harvest_planner(self.grid, self.mission_config()),
                                               core.Pose2(*centre), nearest_first, selection, search)["start"]
        if not found["found"]:
            return centre
        return [found["pose"].x, found["pose"].y, found["pose"].yaw_rad]

    def mission_config(self, planning_time_s=5.0, seed=1):
        """The mission's configuration on this map (demo_mission.mission_config with
        `planning_time_s` and `seed`), its planning layers eroding the contact layer by the
        traversability parameters the map was made with (the summary's, pipeline_config: the
        ones the console recomputes the traversability with), as ``sylva plan`` does
        (mapping_job.map_traversability): a map made with a smaller patch than the defaults
        keeps the cores of its smallest obstacles."""
        from .. import demo_mission as dm

        return dm.mission_config(planning_time_s=planning_time_s, seed=seed,
                                 traversability=self.pipeline_config.traversability)

    # ---- the map with corrections ---------------------------------------------------------

    def corrected_grid(self, corrections):
        """A new map: the map pipeline's recomputation (hole filling, traversability with
        `corrections`, occupancy; MapPipeline.recompute_map with the map's own pipeline
        parameters), then the mission layers with the detected stems."""
        from .. import mapping
        from .. import demo_mission as dm

        grid = copy_grid(self.base_grid)
        mapping.MapPipeline(self.pipeline_config).recompute_map(grid, corrections if len(corrections) else None)
        if grid.has("stem"):
            stems = [{"x": t["x"], "y": t["y"], "dbh_m": t["dbh_m"]} for t in self.trees if t["dbh_m"]]
            dm.add_detected_stems(grid, stems)
        return grid

    def to_source(self, xy):
        """Map coordinates (x, y, m) to the cloud's source coordinates
        (sylva.planning.map_to_source, as ``sylva plan`` writes its plans); returns [x, y]."""
        from .. import planning

        return [float(v) for v in planning.map_to_source(self.base_grid, np.asarray(xy[:2], float))]

    def to_map(self, xy):
        """Source coordinates (x, y, m; the cloud's, as tree lists give them) to map coordinates
        (sylva.planning.source_to_map, as ``sylva plan`` reads them); returns [x, y]."""
        from .. import planning

        return [float(v) for v in planning.source_to_map(self.base_grid, np.asarray(xy[:2], float))]

    def corrections_list(self):
        """The corrections as dicts index, mode, note, polygon (map coordinates)."""
        out = []
        for i, c in enumerate(self.corrections.corrections):
            out.append({"index": i, "mode": c.mode_name, "note": c.note,
                        "polygon": [self.to_map(v) for v in c.polygon.vertices]})
        return out

    def set_corrections(self, corrections):
        """Recomputes the map with `corrections`, saves them as GeoJSON next to the map and
        makes them current. The map in use changes only when all of that succeeded."""
        grid = self.corrected_grid(corrections)
        tmp = self.corrections_path + ".tmp"
        corrections.save(tmp)
        os.replace(tmp, self.corrections_path)
        self.corrections, self.grid = corrections, grid
        return grid

    def info(self):
        """The stand as a dict: folder, cells_x, cells_y, resolution_m, min_corner and max_corner
        (m, map frame), geo_origin (m, source coordinates of the map frame's origin), the layers,
        whether it is simulated (world.yaml), the mapping cloud, where the trees came from, the
        stand detection's warnings (why it found nothing or very little, or why the cached
        trees may be stale), whether the trees were read from TREES_FILE, and the corrections
        file."""
        g = self.base_grid
        return {
            "folder": self.folder,
            "cells_x": g.cells_x, "cells_y": g.cells_y, "resolution_m": g.resolution,
            "min_corner": [float(v) for v in g.min_corner], "max_corner": [float(v) for v in g.max_corner],
            "geo_origin": [float(v) for v in g.geo_origin],
            "layers": list(self.grid.layers),
            "simulated": self.world is not None,
            "cloud": self.cloud_path,
            "trees_source": self.trees_source,
            "trees_warnings": list(self.trees_warnings),
            "trees_from_cache": self.trees_from_cache,
            "corrections_file": self.corrections_path,
        }
