"""Stand: the points and ground truth of one generated stand, in the output frame (the LAS
file's coordinates: local x, y plus the origin; z plus the origin's z, or z minus the terrain
when heights are normalised), with writing to and reading from a folder.

Folder layout (docs/stand_models.md):
  cloud.las           the points (LAS 1.2, format 0, 1 mm; classification 0 unless asked)
  points_truth.npz    per point, in file order: `classes` (uint8, CLASS_NAMES), `objects` (int32)
  ground_truth.json   terrain function, stems, saplings, shrubs, stumps, logs, debris, footprints
  stems.csv           the inventory's stems (position and DBH at 1.3 m), one row per stem
  terrain.asc         terrain heights at cell centres (ESRI ASCII grid), under every base too
  stand.yaml          the StandConfig (regenerates the identical stand)
"""
import csv
import json
import os

import numpy as np

from . import stems as st
from .config import StandConfig
from .las import read_las, write_las
from .surfaces import ASPRS, CLASS_NAMES
from .terrain import Terrain
from .understory import HerbLayer

FORMAT_VERSION = 1
STEM_COLUMNS = ("id", "tree_id", "part", "x", "y", "z", "base_x", "base_y", "base_z", "dbh_m", "lean_deg",
                "lean_azimuth_deg", "height_m", "species", "form", "class", "crown_base_m", "buttressed",
                "visible_fraction")
#: Heights above the stem base at which the trunk footprint is taken (the butt, where the stem
#: covers ground cells).
FOOTPRINT_HEIGHTS_M = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)



def read_ground_truth(folder):
    """The parsed ground_truth.json of a folder `sylva sim standgen` wrote. OSError naming the
    file when it cannot be read, ValueError when it is not a sylva.standgen ground truth."""
    path = os.path.join(folder, "ground_truth.json")
    try:
        with open(path) as f:
            d = json.load(f)
    except (OSError, ValueError) as exc:
        raise OSError("{}: cannot read the stand's ground truth: {}".format(path, exc))
    if d.get("model") != "sylva.standgen":
        raise ValueError("{}: not a sylva.standgen ground truth (model {!r})".format(path, d.get("model")))
    return d

class Stand:
    """One generated stand, in the output frame (see the module docstring): what
    sylva.standgen.generate() returns and Stand.load() reads back.

    Attributes: `config` (StandConfig), `terrain` (terrain.Terrain, in local coordinates),
    `origin` (3,) and `heights` (the output frame), `xyz` (N, 3) points (m, output frame),
    `classes` (N,) uint8 indices into CLASS_NAMES, `objects` (N,) int32 ids of the object a
    point lies on within its class (the tree's id for stem, branch and foliage points; the
    sapling's, shrub's, stump's, log's or debris piece's id; 0 for ground, herb and noise),
    `stems` (inventory records, one dict per stem at 1.3 m), `clutter` (saplings, shrubs,
    stumps, logs, debris: lists of dicts), `footprints` (what stands or lies on the ground,
    arrays in output x, y), `herb` (understory.HerbLayer) and `trail` (the skid trail:
    point, direction, width_m; or None).
    """

    def __init__(self):
        self.config = None
        self.terrain = None
        self.origin = np.zeros(3)
        self.heights = "absolute"
        self.xyz = np.zeros((0, 3))
        self.classes = np.zeros(0, np.uint8)
        self.objects = np.zeros(0, np.int32)
        self.stems = []
        self.clutter = {}
        self.footprints = {}
        self.herb = None
        self.trail = None

    # -- frames ---------------------------------------------------------------------------
    def terrain_height(self, x, y):
        """Terrain height at output-frame x, y (0 when heights are normalised)."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        if self.heights == "normalised":
            return np.zeros(np.broadcast(x, y).shape)
        return self.terrain.height(x - self.origin[0], y - self.origin[1]) + self.origin[2]

    def _z_out(self, x_local, y_local, z_local):
        if self.heights == "normalised":
            return z_local - self.terrain.height(x_local, y_local)
        return z_local + self.origin[2]

    def herb_covered(self, x, y):
        """Where the herb layer grows (output-frame x, y)."""
        return self.herb.covered(np.asarray(x, float) - self.origin[0], np.asarray(y, float) - self.origin[1])

    @property
    def size_m(self):
        """The stand's extent (size_x_m, size_y_m) in metres, as an array (2,)."""
        return np.array([self.config.size_x_m, self.config.size_y_m])

    # -- construction from the generator ---------------------------------------------------
    @classmethod
    def from_local(cls, config, sensor, terrain, xyz, classes, objects, stems, rows, n_tree_rows, trail, clutter, herb):
        """The Stand of the generator's results, moved from the stand's local frame (x, y
        in [0, size], z above the terrain's datum, which is 0 at the stand centre) to the
        output frame of config.origin and config.heights: the points `xyz` (N, 3) with their `classes` and
        `objects`, the inventory `stems` (dicts), the `clutter` records, and the footprints
        computed from the frozen StemTable `rows` (the first `n_tree_rows` are the trees').
        `sensor`: the resolved SensorConfig; `terrain`, `herb`, `trail` are kept as they are
        (local coordinates; the trail is recorded in output x, y)."""
        s = cls()
        s.config, s.terrain, s.herb = config, terrain, herb
        s.origin = np.asarray(config.origin, dtype=np.float64)
        s.heights = config.heights
        s.sensor = sensor
        out = xyz.copy()
        out[:, 2] = s._z_out(xyz[:, 0], xyz[:, 1], xyz[:, 2])
        out[:, :2] += s.origin[:2]
        s.xyz, s.classes, s.objects = out, classes, objects
        ox, oy = s.origin[:2]
        s.stems = []
        for k, rec in enumerate(stems):
            r = dict(rec)
            r["id"] = k
            for px, py, pz in (("x", "y", "z"), ("base_x", "base_y", "base_z")):
                r[pz] = float(s._z_out(np.array(r[px]), np.array(r[py]), np.array(r[pz])))
                r[px], r[py] = r[px] + ox, r[py] + oy
            s.stems.append(r)
        s.clutter = _clutter_out(s, clutter)
        s.footprints = _footprints(s, rows, n_tree_rows)
        s.trail = None if trail is None else {"point": (trail[0] + s.origin[:2]).tolist(),
                                              "direction": trail[1].tolist(), "width_m": trail[2]}
        return s

    # -- files ----------------------------------------------------------------------------
    def truth_dict(self):
        """The ground truth as written to ground_truth.json: the frame, the terrain and herb
        layer functions (local coordinates), the trail, the stems, the footprints, the point
        counts per class and the clutter records; everything else in output coordinates."""
        return {
            "model": "sylva.standgen", "format_version": FORMAT_VERSION,
            "frame": {"origin": self.origin.tolist(), "heights": self.heights,
                      "note": "x, y = local + origin[0:2]; z = local z + origin[2] (absolute) or height above the "
                              "terrain (normalised); the terrain function takes local coordinates"},
            "size_m": self.size_m.tolist(), "seed": self.config.seed,
            "terrain": self.terrain.to_dict(), "herb_layer": self.herb.to_dict(), "trail": self.trail,
            "stems": self.stems, "footprints": {k: np.asarray(v).round(5).tolist() for k, v in self.footprints.items()},
            "class_names": list(CLASS_NAMES),
            "points": int(len(self.xyz)),
            "points_per_class": {CLASS_NAMES[c]: int(n) for c, n in zip(*np.unique(self.classes, return_counts=True))},
            **self.clutter,
        }

    def write(self, out_dir, las_classes="none", grid_resolution_m=0.25):
        """Writes the folder (see the module docstring); returns the file paths."""
        if las_classes not in ("none", "asprs"):
            raise ValueError("las_classes must be 'none' or 'asprs', got '{}'".format(las_classes))
        try:
            resolution = float(grid_resolution_m)
        except (TypeError, ValueError):
            resolution = float("nan")
        if not (np.isfinite(resolution) and resolution > 0.0):
            # Refused before any file is written: a folder is written whole or not at all.
            raise ValueError("grid_resolution_m (--grid-resolution, the cell size of terrain.asc) must be a positive "
                             "number of metres, got {!r}".format(grid_resolution_m))
        os.makedirs(out_dir, exist_ok=True)
        paths = {k: os.path.join(out_dir, v) for k, v in (
            ("cloud", "cloud.las"), ("points_truth", "points_truth.npz"), ("ground_truth", "ground_truth.json"),
            ("stems", "stems.csv"), ("terrain", "terrain.asc"), ("config", "stand.yaml"))}
        write_las(paths["cloud"], self.xyz, ASPRS[self.classes] if las_classes == "asprs" else None)
        np.savez_compressed(paths["points_truth"], classes=self.classes, objects=self.objects)
        with open(paths["ground_truth"], "w") as f:
            json.dump(self.truth_dict(), f)
            f.write("\n")
        with open(paths["stems"], "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=STEM_COLUMNS, extrasaction="ignore")
            w.writeheader()
            for r in self.stems:
                w.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
        self.write_terrain_grid(paths["terrain"], grid_resolution_m)
        self.config.save(paths["config"])
        return paths

    def write_terrain_grid(self, path, resolution_m):
        """Writes the terrain height at the centres of cells of `resolution_m` (m) to `path` as
        an ESRI ASCII grid, in output coordinates (heights 0 when they are normalised). The
        cells cover the stand (the lower-left corner at the origin) and, by whole cells past
        its edges, every base stems.csv lists: a stem is in the inventory when its
        breast-height position is in the stand, so a leaner near the edge can stand on
        ground outside it, and a reader must find the terrain under every stem it is given.
        OSError when the file cannot be written."""
        lo, hi = self.terrain_grid_extent(resolution_m)
        nx = int(round((hi[0] - lo[0]) / resolution_m))
        ny = int(round((hi[1] - lo[1]) / resolution_m))
        xs = lo[0] + (np.arange(nx) + 0.5) * resolution_m
        ys = lo[1] + (np.arange(ny) + 0.5) * resolution_m
        gx, gy = np.meshgrid(xs, ys[::-1])  # ESRI grids start at the top row
        z = self.terrain_height(gx, gy)
        with open(path, "w") as f:
            f.write("ncols {}\nnrows {}\nxllcorner {:.3f}\nyllcorner {:.3f}\ncellsize {}\nNODATA_value -9999\n".format(
                nx, ny, lo[0], lo[1], resolution_m))
            np.savetxt(f, z, fmt="%.4f")

    def terrain_grid_extent(self, resolution_m):
        """The corners (lo, hi), output coordinates (2,) each, of the terrain grid of cells of
        `resolution_m` (m) that write_terrain_grid writes: the stand grown by the fewest whole
        cells on each side that put every listed stem base inside. ValueError for a
        resolution that is not a positive finite number."""
        if not (np.isfinite(resolution_m) and resolution_m > 0.0):
            raise ValueError("terrain grid resolution must be a positive number of metres, got {!r}".format(resolution_m))
        lo = np.zeros(2)
        hi = np.ceil(self.size_m / resolution_m) * resolution_m  # whole cells over the stand
        if self.stems:
            bases = np.array([[r["base_x"], r["base_y"]] for r in self.stems], dtype=np.float64) - self.origin[:2]
            below = np.ceil(np.maximum(lo - bases.min(axis=0), 0.0) / resolution_m)
            above = np.ceil(np.maximum(bases.max(axis=0) - hi, 0.0) / resolution_m)
            lo = lo - below * resolution_m
            hi = hi + above * resolution_m
        return lo + self.origin[:2], hi + self.origin[:2]

    @classmethod
    def load(cls, folder, points=True):
        """Reads a folder written by write() (points too unless points=False)."""
        d = read_ground_truth(folder)
        s = cls()
        s.config = StandConfig.load(os.path.join(folder, "stand.yaml"))
        s.terrain = Terrain.from_dict(d["terrain"])
        s.origin = np.asarray(d["frame"]["origin"], dtype=np.float64)
        s.heights = d["frame"]["heights"]
        s.herb = HerbLayer.from_dict(d["herb_layer"])
        s.trail = d["trail"]
        s.stems = d["stems"]
        s.footprints = {k: np.asarray(v, dtype=np.float64) for k, v in d["footprints"].items()}
        s.clutter = {k: d[k] for k in ("saplings", "shrubs", "stumps", "logs", "debris")}
        if points:
            s.xyz, _ = read_las(os.path.join(folder, "cloud.las"))
            z = np.load(os.path.join(folder, "points_truth.npz"))
            s.classes, s.objects = z["classes"], z["objects"]
            if len(s.classes) != len(s.xyz):
                raise ValueError("{}: points_truth.npz holds {} points, cloud.las {}".format(
                    folder, len(s.classes), len(s.xyz)))
        return s


def _clutter_out(s, clutter):
    ox, oy = s.origin[:2]
    out = {}
    for kind, items in clutter.items():
        rows = []
        for it in items:
            r = dict(it)
            if "x" in r:
                z = r.get("z")
                if z is not None:
                    r["z"] = float(s._z_out(np.array(r["x"]), np.array(r["y"]), np.array(z)))
                r["x"], r["y"] = r["x"] + ox, r["y"] + oy
            for end in ("a", "b"):
                if end in r:
                    x, y, z = r[end]
                    r[end] = [x + ox, y + oy, float(s._z_out(np.array(x), np.array(y), np.array(z)))]
            rows.append(r)
        out[kind] = rows
    return out


def _footprints(s, rows, n_tree_rows):
    """Footprints of everything standing or lying on the ground, in output x, y:
    - solid_discs (x, y, r, kind): trunk butts (the stem's section bound between 0 and 0.5 m
      above its base, kind 0), stumps (1), sapling stems (2);
    - solid_capsules (ax, ay, bx, by, r, kind): logs (3), debris (4);
    - vegetation_discs (x, y, r): shrub crowns."""
    ox, oy = s.origin[:2]
    discs = []
    kinds = rows["kind"]
    ground_rows = [i for i in range(len(kinds)) if kinds[i] in ("main", "sapling")]
    for i in ground_rows:
        idx = np.full(len(FOOTPRINT_HEIGHTS_M), i)
        h = np.asarray(FOOTPRINT_HEIGHTS_M)
        c = st.axis_point(rows, idx, h)
        r = (st.profile_radius(rows, h, idx) * (1 + rows["a2"][i] + rows["a3"][i] + rows["a4"][i])
             * (1 + st.buttress_amplitude(rows, h, idx)) + rows["bark_d"][i])
        kind = 0 if kinds[i] == "main" else 2
        discs += [(cx + ox, cy + oy, rr, kind) for (cx, cy, _), rr in zip(c, r)]
    for t in s.clutter.get("stumps", []):
        discs.append((t["x"], t["y"], 1.1 * t["radius_m"], 1))
    caps = []
    for kind, code in (("logs", 3), ("debris", 4)):
        for o in s.clutter.get(kind, []):
            caps.append((o["a"][0], o["a"][1], o["b"][0], o["b"][1], max(o["radius_a_m"], o["radius_b_m"]), code))
    veg = [(o["x"], o["y"], o["radius_m"]) for o in s.clutter.get("shrubs", [])]
    return {"solid_discs": np.asarray(discs, dtype=np.float64).reshape(-1, 4),
            "solid_capsules": np.asarray(caps, dtype=np.float64).reshape(-1, 6),
            "vegetation_discs": np.asarray(veg, dtype=np.float64).reshape(-1, 3)}
