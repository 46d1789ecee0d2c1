"""What the console does, behind its HTTP API: the harvest list, map corrections, planning
per tree, the optimised order, and the mission. Every method validates its input and raises
ValueError (the request is wrong: 4xx) with a message naming the input; the map in use
changes only after a request fully succeeded. A Python script can use this class directly
or, over HTTP, sylva.console.client.

Planning is the mission's own (sylva.mission.HarvestMission builds the same planner from
the same settings): a sylva.planning.HarvestPlanner on the map with the mission's planning
configuration (sylva.demo_mission.mission_config): its planning layers, the arm-slab
reachability, the FCL check of the grab manoeuvre against the stem layer's trunks, and the
MissionPlanner's optimised order with the same approach-pose tests. A pose the console
shows is therefore one the mission accepts on the same map.
"""
import math
import os
import tempfile
import threading
import time

import numpy as np

from . import layers
from .mission_process import MissionRunner

#: Limits of what one request may carry (a request beyond them gets a 4xx).
MAX_HARVEST_TREES = 1000       # trees in the harvest list
MAX_POLYGON_VERTICES = 10000   # vertices of one correction polygon
MAX_CORRECTIONS = 1000         # correction polygons on one map
MAX_ID_LENGTH = 64
MAX_NOTE_LENGTH = 500

CORRECTION_MODES = ("traversable", "not_traversable", "unknown")


class Busy(RuntimeError):
    """The request conflicts with work in progress (a running mission, a planning job): 409."""


def _finite(v, what):
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError("{} must be a number, got {!r}".format(what, v))
    if not math.isfinite(f):
        raise ValueError("{} must be finite, got {}".format(what, f))
    return f


class Console:
    """The console's state on one stand (sylva.console.stand.Stand)."""

    def __init__(self, stand, machine="sim", planning_time_s=5.0, seed=1, localization=None):
        if machine not in ("sim", "can"):
            raise ValueError("machine must be 'sim' or 'can', got {!r}".format(machine))
        self.stand = stand
        self.machine = machine
        self.planning_time_s = _finite(planning_time_s, "planning_time_s")
        self.seed = int(seed)
        self.localization = localization or ("scans" if stand.cloud_path else "machine")
        self._lock = threading.RLock()
        self.harvest = []  # dicts id, x, y, dbh_m (map coordinates), in the operator's order
        self.tree_by_id = {t["id"]: t for t in stand.trees}
        self.planning = {"status": "idle", "results": [], "done": 0, "total": 0, "error": None}
        self.optimisation = None
        self._pictures = {}
        self._stats = None
        self.mission = MissionRunner()
        self.version = 0

    # ---- the stand and its pictures -----------------------------------------------------

    def info(self):
        """The stand as the page shows it (``GET /api/stand``): Stand.info() (folder, map extent
        in map coordinates, m; layers, source files) plus the layer pictures offered, the number
        of detected trees, the start pose [x, y, yaw] (m, m, rad, map frame), the machine's path
        footprint (vertices in the machine base frame, m), the machine, whether the mission can run
        here (and why not), the occupancy counts and limits()."""
        from .. import machine as machine_mod

        foot = machine_mod.MachineModel.heap_default().path_footprint()
        d = self.stand.info()
        d.update(pictures=[{"name": n, "title": layers.PICTURES[n][0]} for n in layers.available(self.stand.grid)],
                 trees=len(self.stand.trees), start_pose=self.stand.start_pose,
                 footprint=[[float(v[0]), float(v[1])] for v in foot.vertices],
                 machine=self.machine, mission_available=self.stand.world is not None,
                 mission_unavailable_reason=None if self.stand.world is not None else
                 "the map folder has no simulated stand (world.yaml): the simulated machine needs the world it "
                 "drives in; open a folder written by 'sylva demo' or build one with 'sylva console' (no --map)",
                 occupancy=self._occupancy_stats(), limits=self.limits())
        return d

    @staticmethod
    def limits():
        """The request limits (dict): harvest_trees, polygon_vertices, corrections (counts)."""
        return {"harvest_trees": MAX_HARVEST_TREES, "polygon_vertices": MAX_POLYGON_VERTICES,
                "corrections": MAX_CORRECTIONS}

    def picture(self, name):
        """PNG bytes of a layer picture (cached until the map changes)."""
        grid = self.stand.grid
        key = (name, id(grid))
        png = self._pictures.get(key)
        if png is None:
            png = layers.render_png(grid, name)
            self._pictures = {k: v for k, v in self._pictures.items() if k[1] == id(grid)}
            self._pictures[key] = png
        return png

    def render_pictures(self, names=None):
        """Renders (and caches) the layer pictures, so a page opening gets them at once."""
        for name in names or layers.available(self.stand.grid):
            self.picture(name)

    def cell(self, x, y):
        """Layer values of the cell at map position (x, y)."""
        x, y = _finite(x, "x"), _finite(y, "y")
        grid = self.stand.grid
        idx = grid.index(np.array([x, y]))
        if idx is None:
            raise ValueError("({}, {}) is outside the map".format(x, y))
        ix, iy = idx
        out = {}
        for name in grid.layers:
            v = float(grid[name][iy, ix])
            out[name] = v if math.isfinite(v) else None
        return {"x": x, "y": y, "ix": int(ix), "iy": int(iy), "layers": out}

    # ---- harvest list ---------------------------------------------------------------------

    def _inside(self, x, y, what):
        if not self.stand.base_grid.is_inside(np.array([x, y])):
            lo, hi = self.stand.base_grid.min_corner, self.stand.base_grid.max_corner
            raise ValueError("{} at ({:.2f}, {:.2f}) is outside the map ({:.1f}..{:.1f} x {:.1f}..{:.1f} m)".format(
                what, x, y, lo[0], hi[0], lo[1], hi[1]))

    def _tree_record(self, t, i):
        if not isinstance(t, dict):
            raise ValueError("trees[{}] must be an object with id, x, y (and dbh_m, snag)".format(i))
        tid = t.get("id")
        if tid is None and "x" not in t:
            raise ValueError("trees[{}] needs an id or x, y".format(i))
        if tid is not None and (not isinstance(tid, str) or not tid or len(tid) > MAX_ID_LENGTH):
            raise ValueError("trees[{}].id must be a string of 1-{} characters".format(i, MAX_ID_LENGTH))
        if "x" not in t or "y" not in t:
            known = self.tree_by_id.get(tid)
            if known is None:
                raise ValueError("trees[{}]: no detected tree with id {!r} (give x and y for another tree)".format(i, tid))
            self._inside(known["x"], known["y"], "tree {}".format(tid))
            return dict({k: known[k] for k in ("id", "x", "y", "dbh_m")}, snag=bool(known.get("snag", False)))
        x, y = _finite(t["x"], "trees[{}].x".format(i)), _finite(t["y"], "trees[{}].y".format(i))
        self._inside(x, y, "trees[{}] ({})".format(i, tid or "no id"))
        dbh = t.get("dbh_m")
        if dbh is not None:
            dbh = _finite(dbh, "trees[{}].dbh_m".format(i))
            if not 0.0 < dbh < 5.0:
                raise ValueError("trees[{}].dbh_m must be in (0, 5) m, got {}".format(i, dbh))
        snag = t.get("snag", False)
        if not isinstance(snag, bool):
            raise ValueError("trees[{}].snag must be true or false, got {!r}".format(i, snag))
        return {"id": tid or "t{}".format(i + 1), "x": x, "y": y, "dbh_m": dbh, "snag": snag}

    def set_harvest(self, trees):
        """Replaces the harvest list (the order given is the operator's)."""
        if not isinstance(trees, list):
            raise ValueError("trees must be a list")
        if len(trees) > MAX_HARVEST_TREES:
            raise ValueError("{} trees in the harvest list: at most {} are allowed".format(len(trees), MAX_HARVEST_TREES))
        recs = [self._tree_record(t, i) for i, t in enumerate(trees)]
        ids = [r["id"] for r in recs]
        dup = sorted({i for i in ids if ids.count(i) > 1}) if len(set(ids)) != len(ids) else []
        if dup:
            raise ValueError("duplicate tree ids in the harvest list: {}".format(", ".join(dup[:10])))
        with self._lock:
            self.harvest = recs
            self.optimisation = None
            self.version += 1
        return self.harvest

    def add_tree(self, tree_id):
        """Appends a detected tree (a click on the map) to the harvest list."""
        with self._lock:
            if any(t["id"] == tree_id for t in self.harvest):
                raise ValueError("tree {!r} is already in the harvest list".format(tree_id))
            return self.set_harvest(self.harvest + [{"id": tree_id}])

    def remove_tree(self, tree_id):
        """Removes the tree `tree_id` (str) from the harvest list; returns the new list. KeyError
        when it is not in the list."""
        with self._lock:
            rest = [t for t in self.harvest if t["id"] != tree_id]
            if len(rest) == len(self.harvest):
                raise KeyError("tree {!r} is not in the harvest list".format(tree_id))
            return self.set_harvest(rest)

    def import_harvest(self, text, fmt):
        """A tree list as the CLI reads it (CSV or GeoJSON, sylva.mission.load_tree_list; source
        coordinates) becomes the harvest list."""
        if fmt not in ("csv", "geojson"):
            raise ValueError("format must be csv or geojson, got {!r}".format(fmt))
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "harvest." + fmt)
            with open(path, "w") as f:
                f.write(text)
            trees = self.stand.trees_from_file(path)
        return self.set_harvest([{k: t[k] for k in ("id", "x", "y", "dbh_m", "snag")} for t in trees])

    def folder_file(self, name):
        """A tree-list file named relative to the map folder; ValueError for a name that leaves
        the folder (.., an absolute path, a symbolic link out of it) or has another extension."""
        if not isinstance(name, str) or not name or len(name) > 255 or "\x00" in name:
            raise ValueError("path must be a file name of 1-255 characters in the map folder")
        root = self.stand.folder
        full = os.path.realpath(os.path.join(root, name))
        if os.path.commonpath([root, full]) != root or full == root:
            raise ValueError("path {!r} leaves the map folder {}".format(name, root))
        ext = os.path.splitext(full)[1].lower()
        if ext not in (".csv", ".geojson", ".json"):
            raise ValueError("path {!r}: a tree list is .csv, .geojson or .json".format(name))
        return full, "csv" if ext == ".csv" else "geojson"

    def import_harvest_file(self, name):
        """The harvest list from a tree-list file in the map folder (e.g. sylva detect's trees.csv)."""
        full, _ = self.folder_file(name)
        if not os.path.isfile(full):
            raise ValueError("no file {!r} in the map folder {}".format(name, self.stand.folder))
        trees = self.stand.trees_from_file(full)
        return self.set_harvest([{k: t[k] for k in ("id", "x", "y", "dbh_m", "snag")} for t in trees])

    def export_harvest_file(self, name):
        """Writes the harvest list to a file in the map folder (format by extension); returns its path."""
        full, fmt = self.folder_file(name)
        text = self.export_harvest(fmt)
        with open(full, "w") as f:
            f.write(text)
        return full

    def export_harvest(self, fmt):
        """The harvest list as CSV or GeoJSON text (sylva.mission.save_tree_list; source coordinates)."""
        from .. import mission

        if fmt not in ("csv", "geojson"):
            raise ValueError("format must be csv or geojson, got {!r}".format(fmt))
        trees = []
        for t in self.harvest:
            sx, sy = self.stand.to_source((t["x"], t["y"]))
            trees.append(mission.TargetTree(t["id"], sx, sy, t["dbh_m"] if t["dbh_m"] is not None else float("nan"),
                                            bool(t.get("snag", False))))
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "harvest." + fmt)
            mission.save_tree_list(path, trees)
            with open(path) as f:
                return f.read()

    # ---- corrections ----------------------------------------------------------------------

    def _polygon(self, vertices, what):
        from .. import core

        if not isinstance(vertices, list) or not 3 <= len(vertices) <= MAX_POLYGON_VERTICES:
            n = len(vertices) if isinstance(vertices, list) else "no list of"
            raise ValueError("{} must have 3 to {} vertices, got {}".format(what, MAX_POLYGON_VERTICES, n))
        pts = []
        for k, v in enumerate(vertices):
            if not isinstance(v, (list, tuple)) or len(v) != 2:
                raise ValueError("{} vertex {} must be [x, y]".format(what, k))
            pts.append([_finite(v[0], "{} vertex {} x".format(what, k)), _finite(v[1], "{} vertex {} y".format(what, k))])
        a = np.asarray(pts, float)
        lo, hi = np.asarray(self.stand.base_grid.min_corner), np.asarray(self.stand.base_grid.max_corner)
        if (a.max(axis=0) < lo).any() or (a.min(axis=0) > hi).any():
            raise ValueError("{} lies outside the map".format(what))
        poly = core.Polygon2([np.array(self.stand.to_source(p)) for p in pts])
        poly.validate(what)  # InvalidArgument (ValueError) for a degenerate polygon
        return poly

    def add_correction(self, vertices, mode, note=""):
        """Adds a correction polygon (map coordinates) marked traversable / not_traversable /
        unknown; occupancy is recomputed at once and the corrections are saved next to the map."""
        if mode not in CORRECTION_MODES:
            raise ValueError("mode must be one of {}, got {!r}".format(", ".join(CORRECTION_MODES), mode))
        if not isinstance(note, str) or len(note) > MAX_NOTE_LENGTH:
            raise ValueError("note must be a string of at most {} characters".format(MAX_NOTE_LENGTH))
        poly = self._polygon(vertices, "polygon")
        with self._lock:
            if self.mission.active:
                raise Busy("the map cannot change while a mission runs on it")
            if len(self.stand.corrections) >= MAX_CORRECTIONS:
                raise ValueError("the map has {} corrections already (at most {})".format(
                    len(self.stand.corrections), MAX_CORRECTIONS))
            new = self._copy_corrections()
            new.add(poly, mode, note)
            return self._apply(new)

    def remove_correction(self, index):
        """Removes the correction polygon number `index` (int, 0-based, as corrections_list()
        numbers them); occupancy is recomputed and the corrections file saved at once. Returns
        what add_correction() returns. KeyError for an index out of range, Busy while a mission
        runs."""
        with self._lock:
            if self.mission.active:
                raise Busy("the map cannot change while a mission runs on it")
            n = len(self.stand.corrections)
            if not isinstance(index, int) or not 0 <= index < n:
                raise KeyError("no correction {} (the map has {})".format(index, n))
            new = self._copy_corrections(skip=index)
            return self._apply(new)

    def _copy_corrections(self, skip=None):
        from .. import mapping

        new = mapping.MapCorrections()
        for i, c in enumerate(self.stand.corrections.corrections):
            if i != skip:
                new.add(c.polygon, c.mode, c.note)
        return new

    def _apply(self, corrections):
        before = layers.layer_stats(self.stand.grid, "occupancy")
        t0 = time.monotonic()
        self.stand.set_corrections(corrections)
        self._pictures = {}
        self.render_pictures([n for n in ("occupancy", "traversability", "drive_occupancy")
                              if n in layers.available(self.stand.grid)])
        self.version += 1
        return {"corrections": self.stand.corrections_list(), "occupancy_before": before,
                "occupancy": layers.layer_stats(self.stand.grid, "occupancy"), "recompute_s": time.monotonic() - t0,
                "file": self.stand.corrections_path}

    # ---- planning -------------------------------------------------------------------------

    def _mission_config(self):
        """The mission's configuration (Stand.mission_config: the map's traversability
        parameters in its planning layers) with the console's budget and seed: what the
        mission process runs with."""
        return self.stand.mission_config(planning_time_s=self.planning_time_s, seed=self.seed)

    def _harvest_planner(self, grid, config=None):
        """The mission's planner on `grid` (HarvestMissionConfig.harvest_planner of `config`,
        default _mission_config())."""
        from .. import demo_mission as dm

        return dm.harvest_planner(grid, config or self._mission_config())

    def set_start(self, x, y, yaw):
        """Sets the start pose of planning and of the mission: `x`, `y` (m, map frame, inside the
        map) and `yaw` (rad, counter-clockwise from +x). Returns [x, y, yaw]; ValueError for a
        value that is not a finite number or a position outside the map."""
        x, y, yaw = _finite(x, "start x"), _finite(y, "start y"), _finite(yaw, "start yaw")
        self._inside(x, y, "the start pose")
        with self._lock:
            self.stand.start_pose = [x, y, yaw]
            self.version += 1
        return self.stand.start_pose

    def plan(self, wait=False):
        """Plans every tree of the harvest list in order, each from the approach pose of the
        one before (from the start pose for the first and after a tree without a plan), in a
        background thread; the results appear in `planning` as they come."""
        with self._lock:
            if not self.harvest:
                raise ValueError("the harvest list is empty: add trees first")
            if self.planning["status"] == "running":
                raise Busy("planning is already running")
            trees = list(self.harvest)
            self.planning = {"status": "running", "results": [], "done": 0, "total": len(trees), "error": None}
            self.version += 1
        th = threading.Thread(target=self._plan_job, args=(trees, self.stand.grid, list(self.stand.start_pose)),
                              daemon=True)
        th.start()
        if wait:
            th.join()
        return self.planning

    def _plan_job(self, trees, grid, start):
        from .. import core
        from ..commands.plan import plan_to_dict

        try:
            planner = self._harvest_planner(grid)
            pose = core.Pose2(*start)
            for t in trees:
                # Each tree was selected as reachable from the start: a later tree plans first to
                # the candidates around the start's heading, as the mission's drive does.
                plan = planner.plan(pose, np.array([t["x"], t["y"]]), reference_yaw_rad=start[2])
                d = plan_to_dict(plan)
                # trunks_checked: the stem layer's trunks the grab manoeuvre was tested against
                d.update(tree_id=t["id"], start=[pose.x, pose.y, pose.yaw_rad], trunks_checked=planner.trunk_count)
                d["path"] = [[round(p[0], 3), round(p[1], 3)] for p in d["path"]]
                if plan.success():
                    pose = plan.approach_pose
                with self._lock:
                    self.planning["results"].append(d)
                    self.planning["done"] += 1
                    self.version += 1
            with self._lock:
                self.planning["status"] = "done"
                self.version += 1
        except (ValueError, OSError, RuntimeError) as exc:
            with self._lock:
                self.planning.update(status="failed", error="{}: {}".format(type(exc).__name__, exc))
                self.version += 1

    def optimise_order(self):
        """The MissionPlanner's optimised visiting order of the harvest list from the start
        pose, with the path it saves against the operator's order; the list takes that order."""
        from .. import core

        with self._lock:
            trees = list(self.harvest)
        if len(trees) < 2:
            raise ValueError("optimising needs at least 2 trees in the harvest list, it has {}".format(len(trees)))
        t0 = time.monotonic()
        config = self._mission_config()
        planner = self._harvest_planner(self.stand.grid, config)
        # As HarvestMission orders its trees: its mission_planner settings with its planner.
        mcfg = config.mission_planner
        mcfg.planner = config.planner
        mcfg.order = "optimized"
        plan = planner.plan_mission(core.Pose2(*self.stand.start_pose), [np.array([t["x"], t["y"]]) for t in trees],
                                    mcfg)
        op, best = plan.estimated_operator_length_m, plan.estimated_length_m
        saved = op - best if math.isfinite(op) and math.isfinite(best) else None
        order = [trees[i] for i in plan.order]
        skipped = [{"id": trees[s.index]["id"], "reason": s.reason} for s in plan.skipped]
        result = {"order": [t["id"] for t in order], "method": plan.method,
                  "operator_length_m": op if math.isfinite(op) else None,
                  "optimised_length_m": best if math.isfinite(best) else None,
                  "saved_m": saved, "saved_percent": 100.0 * saved / op if saved is not None and op > 0 else None,
                  "total_length_m": plan.total_length_m, "skipped": skipped, "time_s": time.monotonic() - t0}
        with self._lock:
            if [t["id"] for t in self.harvest] == [t["id"] for t in trees]:
                # the skipped trees stay, at the end, for the operator to decide
                self.harvest = order + [t for t in trees if t["id"] in {s["id"] for s in skipped}]
            self.optimisation = result
            self.version += 1
        return result

    # ---- the mission ----------------------------------------------------------------------

    def start_mission(self, tree_ids=None, planning_time_s=None, localization=None, machine=None, watch=True):
        """Starts the mission on the harvest list (or the listed ids of it) in its own process,
        on the console's machine or `machine` ("sim", "can": the simulated machine behind the
        HEAP CAN bus); `watch` false: without the console's hook (the benchmark's reference).
        The machine starts at the start pose the console plans from (the stand's, or the
        operator's set_start)."""
        from .. import mapping
        from .stand import WORLD_FILE

        if self.stand.world is None:
            raise ValueError(self.info()["mission_unavailable_reason"])
        with self._lock:
            trees = list(self.harvest)
            if tree_ids is not None:
                by_id = {t["id"]: t for t in trees}
                missing = [i for i in tree_ids if i not in by_id]
                if missing:
                    raise ValueError("not in the harvest list: {}".format(", ".join(map(str, missing[:10]))))
                trees = [by_id[i] for i in tree_ids]
            if not trees:
                raise ValueError("the harvest list is empty: add trees first")
            loc = localization or self.localization
            if loc not in ("scans", "machine"):
                raise ValueError("localization must be 'scans' or 'machine', got {!r}".format(loc))
            if loc == "scans" and not self.stand.cloud_path:
                raise ValueError("localization 'scans' needs the mapping cloud, which this map folder lacks")
            budget = self.planning_time_s if planning_time_s is None else _finite(planning_time_s, "planning_time_s")
            if not 0.1 <= budget <= 60.0:
                raise ValueError("planning_time_s must be in [0.1, 60] s, got {}".format(budget))
            machine = machine or self.machine
            if machine not in ("sim", "can"):
                raise ValueError("machine must be 'sim' or 'can', got {!r}".format(machine))
            if self.mission.active:
                raise Busy("a mission is running (abort it first)")
            out = os.path.join(self.stand.folder, "console_mission")
            os.makedirs(out, exist_ok=True)
            map_path = os.path.join(out, "prior_map.sylvamap")
            mapping.save_map(self.stand.grid, map_path)
            targets = [{"id": t["id"], "x": t["x"], "y": t["y"],
                        "dbh_m": t["dbh_m"] if t["dbh_m"] is not None else float("nan"), "true_id": -1}
                       for t in trees]
            spec = {"world_yaml": os.path.join(self.stand.folder, WORLD_FILE), "map_path": map_path,
                    "targets": targets, "out_dir": out, "seed": self.seed, "planning_time_s": budget,
                    "localization": loc, "cloud": self.stand.cloud_path, "machine": machine, "watch": watch,
                    "start": [float(v) for v in self.stand.start_pose],
                    "map_parameters": self.stand.pipeline_config.to_yaml()}
            run = self.mission.start(spec)
            self.version += 1
        return {"run": run, "trees": [t["id"] for t in targets], "out_dir": out, "machine": machine}

    def mission_command(self, name):
        """Sends the operator's command `name` to the running mission: "stop" (a safe stop),
        "resume" or "abort". Returns the mission's phase after it (str). ValueError for another
        name or when no mission runs."""
        self.mission.command(name)
        return self.mission.snapshot()["phase"]

    # ---- the whole state ------------------------------------------------------------------

    def state(self):
        """The console's whole state (``GET /api/state``), a consistent snapshot: harvest list,
        planning (status, results so far), optimisation, corrections, start pose, occupancy
        counts and a version that grows with every change."""
        with self._lock:
            return {"harvest": self.harvest, "planning": self.planning, "optimisation": self.optimisation,
                    "corrections": self.stand.corrections_list(), "start_pose": self.stand.start_pose,
                    "occupancy": self._occupancy_stats(), "version": self.version}

    def _occupancy_stats(self):
        grid = self.stand.grid
        if self._stats is None or self._stats[0] is not grid:
            self._stats = (grid, layers.layer_stats(grid, "occupancy"))
        return self._stats[1]

    def close(self):
        """Aborts a running mission and waits for its process to end (MissionRunner.close)."""
        self.mission.close()
