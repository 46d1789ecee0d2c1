"""Evaluation cases of the three sources: a cloud file to run the CLI on, and its truth.

- ``sim``: a sylva::sim world and its handheld mapping walk (sylva.sim);
- ``standgen``: the independent stand model (sylva.standgen);
- ``real``: the labelled real plots of ../shared/data/real/reference and two transforms of
  them (a 30 % slope; heights above a ground model), and the airborne files (their class 2).

Every truth is in the cloud file's own coordinates. The transforms of the real plots move
each point vertically by a function of x, y only (z' = z + f(x, y)): vertical lines stay
vertical, so the labelled stem positions and diameters at 1.3 m above the ground remain
exact, and the file's class-2 points are moved with the rest so they stay its ground.
"""
import csv
import os

import numpy as np

SCORED_CONFIDENCE = ("certain", "probable")
REAL_PLOTS = ("treels_pine_plot", "spanner_mls_sparse")
ALS_FILES = ("lidr_topography.las", "laz/lasr_bcts_1.laz", "laz/lasr_bcts_2.laz", "laz/lasr_bcts_3.laz",
             "laz/lasr_bcts_4.laz")
STEEP_SLOPE = 0.30              # slopes of 30 % and more: the HEAP walks them
STEEP_AZIMUTH_DEG = 30.0        # fall line not along a file axis
GROUND_MODEL_CELL_M = 0.5       # lowest-point ground model of a plot without a ground class


class CaseTruth:
    """What a case's scores are computed against (any field may be None when the source has
    no such truth): terrain function, stems, footprints, true point classes, reference ground."""

    def __init__(self):
        self.terrain = None             # f(x, y) -> z, file frame
        self.extent = None              # (xmin, ymin, xmax, ymax) of the stand
        self.detection_area = None      # scored area for detection (None: everything)
        self.stems = None               # dict x, y (at 1.3 m), dbh_m, scored (bool), snag (bool)
        self.solid_discs = np.zeros((0, 3))
        self.solid_capsules = np.zeros((0, 5))
        self.vegetation_discs = np.zeros((0, 3))
        self.points_xyz = None          # true points with their classes (synthetic sources)
        self.points_ground = None       # bool: true ground return
        self.points_vegetation = None   # bool: neither ground nor noise
        self.reference_ground = None    # (N, 3) class-2 points of a real file

    def terrain_height(self, x, y):
        """The true terrain height z (m, file frame) at `x`, `y` (m, file frame; scalars or arrays
        of one shape, the result has that shape). Only for sources with a terrain function
        (TypeError when `terrain` is None)."""
        return self.terrain(x, y)

    def inside_cells(self, grid):
        """Boolean mask (cells_y, cells_x) of the cells of `grid` (a sylva.mapping.GridMap) whose
        centre lies inside the stand's `extent` (file frame)."""
        from .scoring import cell_centres

        xs, ys = cell_centres(grid)
        x0, y0, x1, y1 = self.extent
        return ((ys >= y0) & (ys <= y1))[:, None] & ((xs >= x0) & (xs <= x1))[None, :]

    def solid_cells(self, grid):
        """Boolean mask (cells_y, cells_x) of the cells of `grid` that a solid object's footprint
        touches: the discs (trunk butts, stumps, rocks) and capsules (logs) of the truth."""
        from .scoring import capsule_cells, disc_cells

        return disc_cells(grid, self.solid_discs) | capsule_cells(grid, self.solid_capsules)

    def vegetation_cells(self, grid):
        """Boolean mask (cells_y, cells_x) of the cells of `grid` that a shrub crown's footprint
        (`vegetation_discs`) touches."""
        from .scoring import disc_cells

        return disc_cells(grid, self.vegetation_discs)

    def ground_xy(self):
        """(x, y) arrays (m, file frame) of the true ground returns of the cloud (synthetic sources
        only)."""
        p = self.points_xyz[self.points_ground]
        return p[:, 0], p[:, 1]

    def low_vegetation_xy(self, max_height_m):
        """(x, y) arrays (m, file frame) of the true vegetation returns (neither ground nor noise)
        less than `max_height_m` (m) above the true terrain (synthetic sources only)."""
        p = self.points_xyz[self.points_vegetation]
        low = p[:, 2] - self.terrain(p[:, 0], p[:, 1]) < max_height_m
        return p[low, 0], p[low, 1]


class Case:
    """One evaluation case: `name` (e.g. "sim/alley-30m-s1"), the `pool` whose targets judge it
    (a key of three_sources.TARGETS), `build(work_dir)` writing its cloud and returning
    (cloud path, CaseTruth, info dict), the cell size to map it at (`resolution_m`, m; None:
    ``sylva map`` chooses) and a one-line `description`."""
    def __init__(self, name, pool, build, resolution_m=None, description=""):
        self.name = name
        self.pool = pool
        self._build = build
        self.resolution_m = resolution_m
        self.description = description

    def build(self, work_dir):
        """Writes the cloud into work_dir; returns (cloud path, CaseTruth, info dict). OSError
        when the source cannot be read (e.g. a LAZ file without a LAZ reader)."""
        os.makedirs(work_dir, exist_ok=True)
        return self._build(work_dir)


# -- sylva::sim ---------------------------------------------------------------------------
def sim_case(name, pool, seed, size_m, density=0.14, clutter="medium", layout="alley", slope_percent=None):
    """A case of the sylva::sim source: a `size_m` x `size_m` (m) stand of `layout` ("alley",
    "unstructured", "uniform") at `density` (trees per m^2) with `clutter` ("none" to
    "high"), generated from `seed`, on a planar slope of `slope_percent` (%; None: the
    simulator's default terrain), scanned by the handheld mapping walk; the cloud is written
    as LAS and its truth is sim_truth(). Returns the Case (nothing is generated before
    Case.build)."""
    def build(work_dir):
        from .. import io, sim

        cfg = sim.ForestConfig()
        cfg.size_x_m = cfg.size_y_m = float(size_m)
        cfg.density_trees_per_m2 = float(density)
        cfg.layout = layout
        cfg.apply_clutter_level(clutter)
        cfg.seed = int(seed)
        if slope_percent is not None:
            cfg.terrain.slope_deg = float(np.degrees(np.arctan(slope_percent / 100.0)))
        world = sim.ForestWorld.generate(cfg)
        walk = sim.HandheldWalkConfig()
        walk.seed = int(seed)
        run = sim.simulate_handheld_walk(world, walk)
        path = os.path.join(work_dir, "cloud.las")
        io.write_point_cloud(path, run.cloud)
        return path, sim_truth(world, run), {"points": len(run.cloud), "trees": len(world.trees), "seed": seed,
                                             "size_m": size_m, "density_trees_per_m2": density, "clutter": clutter,
                                             "layout": layout, "slope_percent": slope_percent}

    return Case(name, pool, build, description="sylva::sim {} stand {:.0f} m, {} clutter, seed {}{}".format(
        layout, size_m, clutter, seed, "" if slope_percent is None else ", slope {:.0f} %".format(slope_percent)))


def sim_truth(world, run):
    """The CaseTruth of a sylva::sim stand (`world`, a sylva.sim.ForestWorld) and its mapping
    walk (`run`, sylva.sim.simulate_handheld_walk's result), in the file (= world) frame:
    the terrain function, the stand extent (detection scored 1 m inside it), the stems at
    1.3 m, the solid footprints (trunks up to 0.5 m above their base, stumps, rocks, logs),
    the bushes and every point's true class."""
    t = CaseTruth()

    def terrain(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return np.asarray(world.terrain_height(x.ravel(), y.ravel())).reshape(x.shape)

    t.terrain = terrain
    cfg = world.config
    t.extent = (0.0, 0.0, cfg.size_x_m, cfg.size_y_m)
    t.detection_area = (1.0, 1.0, cfg.size_x_m - 1.0, cfg.size_y_m - 1.0)
    a = world.trees_arrays()
    bh = np.asarray(a["breast_height_center"])
    # The simulator's trees are all alive, each with its crown: none is a snag.
    t.stems = {"x": bh[:, 0], "y": bh[:, 1], "dbh_m": np.asarray(a["dbh_m"], float),
               "scored": np.ones(len(bh), dtype=bool), "snag": np.zeros(len(bh), dtype=bool)}
    discs = []
    for tree in world.trees:
        axis = np.asarray(tree.stem_axis)
        radius = np.asarray(tree.stem_radius_m) * (1.0 + tree.ellipticity)
        for h in np.arange(0.0, 0.501, 0.1):
            z = tree.base_z + h
            discs.append((np.interp(z, axis[:, 2], axis[:, 0]), np.interp(z, axis[:, 2], axis[:, 1]),
                          np.interp(z, axis[:, 2], radius)))
    discs += [(s.base[0], s.base[1], s.radius_m) for s in world.stumps]
    discs += [(r.center[0], r.center[1], float(max(r.semi_axes_m[0], r.semi_axes_m[1]))) for r in world.rocks]
    t.solid_discs = np.asarray(discs, float).reshape(-1, 3)
    t.solid_capsules = np.asarray([(l.end_a[0], l.end_a[1], l.end_b[0], l.end_b[1], l.radius_m) for l in world.logs],
                                  float).reshape(-1, 5)
    t.vegetation_discs = np.asarray([(b.center[0], b.center[1], float(max(b.semi_axes_m[0], b.semi_axes_m[1])))
                                     for b in world.bushes], float).reshape(-1, 3)
    from .. import sim

    cls = np.asarray(run.surface_class)
    t.points_xyz = np.asarray(run.cloud.xyz, dtype=np.float64) + np.asarray(run.cloud.origin)[None, :]
    t.points_ground = cls == int(sim.SurfaceClass.GROUND)
    t.points_vegetation = ~t.points_ground & (cls != int(sim.SurfaceClass.NONE)) & (cls != int(sim.SurfaceClass.MACHINE))
    return t


# -- sylva.standgen -----------------------------------------------------------------------
def standgen_case(name, pool, seed, size_m, **options):
    """A case of the sylva.standgen source: a `size_m` x `size_m` (m) stand generated from
    `seed`, written as the stand model writes it, its truth standgen_truth(). `options` set
    fields of sylva.standgen.StandConfig by name, ``terrain_NAME`` those of its terrain
    (TerrainConfig) and ``sensor_NAME`` those of its sensor (SensorConfig), e.g.
    ``terrain_slope_percent=30.0`` or ``sensor_preset="tls"``. Returns the Case (nothing is
    generated before Case.build)."""
    def build(work_dir):
        from .. import standgen

        cfg = standgen.StandConfig(seed=int(seed), size_x_m=float(size_m), size_y_m=float(size_m))
        for k, v in options.items():
            if k.startswith("terrain_"):
                setattr(cfg.terrain, k[len("terrain_"):], v)
            elif k.startswith("sensor_"):
                setattr(cfg.sensor, k[len("sensor_"):], v)
            else:
                setattr(cfg, k, v)
        stand = standgen.generate(cfg)
        paths = stand.write(work_dir)
        return paths["cloud"], standgen_truth(stand), {
            "points": int(len(stand.xyz)), "stems": len(stand.stems), "seed": seed, "size_m": size_m,
            "sensor": cfg.sensor.preset, "slope_percent": cfg.terrain.slope_percent, "heights": cfg.heights}

    desc = ", ".join("{}={}".format(k, v) for k, v in sorted(options.items()))
    return Case(name, pool, build, description="standgen {:.0f} m, seed {}{}".format(
        size_m, seed, (", " + desc) if desc else ""))


def standgen_truth(stand):
    """The CaseTruth of a sylva.standgen stand (`stand`, what standgen.generate returns), in
    the written cloud's frame: its terrain, extent (detection scored 1 m inside it), stems
    (saplings listed but not scored), footprints and true point classes."""
    from ..standgen import surfaces

    t = CaseTruth()
    t.terrain = stand.terrain_height
    o = stand.origin
    sx, sy = stand.size_m
    t.extent = (o[0], o[1], o[0] + sx, o[1] + sy)
    t.detection_area = (o[0] + 1.0, o[1] + 1.0, o[0] + sx - 1.0, o[1] + sy - 1.0)
    saplings = stand.clutter.get("saplings", [])
    # Saplings are below the inventory threshold: a detection of one counts neither way.
    t.stems = {"x": np.array([s["x"] for s in stand.stems] + [s["x"] for s in saplings], float),
               "y": np.array([s["y"] for s in stand.stems] + [s["y"] for s in saplings], float),
               "dbh_m": np.array([s["dbh_m"] for s in stand.stems] + [s["dbh_m"] for s in saplings], float),
               "scored": np.array([True] * len(stand.stems) + [False] * len(saplings)),
               "snag": np.array([s.get("class") == "snag" for s in stand.stems] + [False] * len(saplings))}
    fp = stand.footprints
    t.solid_discs = fp["solid_discs"][:, :3]
    t.solid_capsules = fp["solid_capsules"][:, :5]
    t.vegetation_discs = fp["vegetation_discs"][:, :3]
    t.points_xyz = stand.xyz
    t.points_ground = stand.classes == surfaces.GROUND
    t.points_vegetation = ~t.points_ground & (stand.classes != surfaces.NOISE)
    return t


# -- real files ---------------------------------------------------------------------------
# The labellers' phrase for a snag in a stem's notes ("not a snag" or "snag?" must not count).
_SNAG_NOTE = "snag/broken stem"


def read_reference_stems(path):
    """The labelled stems CSV (id, x, y, dbh_m, ..., confidence, notes); a stem whose notes
    call it a snag ("snag/broken stem") is a snag (key "snag"), the others live trees."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append(r)
    if not rows:
        raise ValueError("{}: no labelled stems".format(path))
    conf = np.array([r["confidence"].strip() for r in rows])
    unknown = set(conf) - {"certain", "probable", "doubtful"}
    if unknown:
        raise ValueError("{}: unknown confidence value(s) {}".format(path, sorted(unknown)))
    return {"x": np.array([float(r["x"]) for r in rows]), "y": np.array([float(r["y"]) for r in rows]),
            "dbh_m": np.array([float(r["dbh_m"]) for r in rows]), "scored": np.isin(conf, SCORED_CONFIDENCE),
            "confidence": conf, "snag": np.array([_SNAG_NOTE in (r.get("notes") or "").lower() for r in rows])}


def _read_cloud(path):
    from .. import io

    c = io.read_point_cloud(path)
    xyz = np.asarray(c.xyz, dtype=np.float64) + np.asarray(c.origin)[None, :]
    cls = np.asarray(c.classification) if len(np.asarray(c.classification)) == len(xyz) else np.zeros(len(xyz), int)
    return xyz, cls


def plane_shear(xyz, slope, azimuth_deg):
    """z + slope * (distance along the azimuth from the cloud's xy centre): a planar hillside."""
    a = np.radians(azimuth_deg)
    c = 0.5 * (xyz[:, :2].min(axis=0) + xyz[:, :2].max(axis=0))
    return slope * ((xyz[:, 0] - c[0]) * np.cos(a) + (xyz[:, 1] - c[1]) * np.sin(a))


def ground_model_from_points(ground_xyz, cell_m, use_lowest):
    """A ground function g(x, y): per cell the mean (class-2 points) or the lowest point, cells
    whose value stands more than 0.3 m above the median of their 3 x 3 neighbours dropped
    (stumps, logs), holes filled from their neighbours, bilinear between cell centres."""
    lo = ground_xyz[:, :2].min(axis=0) - cell_m
    ij = np.floor((ground_xyz[:, :2] - lo) / cell_m).astype(np.int64)
    nx, ny = ij.max(axis=0) + 2
    flat = ij[:, 1] * nx + ij[:, 0]
    if use_lowest:
        g = np.full(nx * ny, np.inf)
        np.minimum.at(g, flat, ground_xyz[:, 2])
        g[np.isinf(g)] = np.nan
    else:
        s = np.bincount(flat, weights=ground_xyz[:, 2], minlength=nx * ny)
        n = np.bincount(flat, minlength=nx * ny)
        g = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    g = g.reshape(ny, nx)
    pad = np.pad(g, 1, constant_values=np.nan)
    stack = np.stack([pad[1 + dy:1 + dy + ny, 1 + dx:1 + dx + nx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    with np.errstate(all="ignore"):
        med = np.nanmedian(stack, axis=0)
    g[g > med + 0.3] = np.nan
    for _ in range(max(nx, ny)):
        holes = np.isnan(g)
        if not holes.any():
            break
        pad = np.pad(g, 1, constant_values=np.nan)
        stack = np.stack([pad[1 + dy:1 + dy + ny, 1 + dx:1 + dx + nx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
        with np.errstate(all="ignore"):
            fill = np.nanmean(stack, axis=0)
        g[holes] = fill[holes]

    def f(x, y):
        u = (np.asarray(x) - lo[0]) / cell_m - 0.5
        v = (np.asarray(y) - lo[1]) / cell_m - 0.5
        i = np.clip(np.floor(u).astype(np.int64), 0, nx - 2)
        j = np.clip(np.floor(v).astype(np.int64), 0, ny - 2)
        fu, fv = np.clip(u - i, 0, 1), np.clip(v - j, 0, 1)
        return ((1 - fu) * (1 - fv) * g[j, i] + fu * (1 - fv) * g[j, i + 1] + (1 - fu) * fv * g[j + 1, i]
                + fu * fv * g[j + 1, i + 1])

    return f


def real_plot_case(name, pool, data_dir, plot, transform=None):
    """A case of the labelled real plot `plot` (the file PLOT.las of `data_dir` and its
    reference/PLOT_stems.csv), scored against the labelled stems (and the file's class 2
    as the reference ground). `transform`: None (the file as published), "steep" (z + 0.3 x
    the distance along an azimuth of 30 deg: a 30 % hillside) or "normalised" (z minus a
    ground model: the file's class 2 when it has one, else its lowest points); a transformed
    cloud is written as LAS into the work folder. Building it raises OSError when a file
    cannot be read and ValueError for an unknown transform or a stems file without stems."""
    def build(work_dir):
        from ..standgen.las import write_las

        las = os.path.join(data_dir, plot + ".las")
        stems = read_reference_stems(os.path.join(data_dir, "reference", plot + "_stems.csv"))
        xyz, cls = _read_cloud(las)
        info = {"file": plot + ".las", "points": int(len(xyz)), "labelled_stems": int(len(stems["x"])),
                "scored_stems": int(stems["scored"].sum()), "transform": transform}
        path = las
        if transform is not None:
            xyz = xyz.copy()
            if transform == "steep":
                xyz[:, 2] += plane_shear(xyz, STEEP_SLOPE, STEEP_AZIMUTH_DEG)
                info["shear"] = {"slope": STEEP_SLOPE, "azimuth_deg": STEEP_AZIMUTH_DEG}
            elif transform == "normalised":
                has_ground = np.count_nonzero(cls == 2) > 1000
                g = ground_model_from_points(xyz[cls == 2] if has_ground else xyz, GROUND_MODEL_CELL_M,
                                             use_lowest=not has_ground)
                xyz[:, 2] -= g(xyz[:, 0], xyz[:, 1])
                info["ground_model"] = "class 2 cell means" if has_ground else "lowest points"
            else:
                raise ValueError("real_plot_case: unknown transform '{}'".format(transform))
            path = os.path.join(work_dir, plot + "_" + transform + ".las")
            write_las(path, xyz, cls)
        t = CaseTruth()
        t.stems = stems
        if np.count_nonzero(cls == 2):
            t.reference_ground = xyz[cls == 2]
        return path, t, info

    return Case(name, pool, build, description="{}{}".format(plot, "" if transform is None else " (" + transform + ")"))


def als_case(name, pool, data_dir, rel_path, resolution_m):
    """A case of an airborne file `rel_path` of the real data folder `data_dir`, mapped at
    `resolution_m` (m) and scored against the file's own class-2 (ground) points. Building
    it raises ValueError when the file has no class-2 point and OSError when it cannot be
    read (e.g. a LAZ file without a LAZ reader)."""
    def build(_work_dir):
        path = os.path.join(data_dir, rel_path)
        xyz, cls = _read_cloud(path)
        if not np.any(cls == 2):
            raise ValueError("{}: no class-2 (ground) points to score against".format(path))
        t = CaseTruth()
        t.reference_ground = xyz[cls == 2]
        return path, t, {"file": rel_path, "points": int(len(xyz)), "ground_points": int(np.sum(cls == 2))}

    return Case(name, pool, build, resolution_m=resolution_m,
                description="{} at {} m cells".format(os.path.basename(rel_path), resolution_m))
