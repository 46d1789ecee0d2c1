"""generate(config) -> Stand: the whole stand model, seeded and deterministic.

Random streams are separate per part (layout, terrain, stems, crowns, understory, sampling),
so changing e.g. the debris count moves no tree. Points are sampled on every surface by area
(surfaces.py); nothing is ray cast, so occlusion appears only as the sensor model's density
factors (height, per-tree visibility, unseen sectors of some stems, sparser ground).
"""
import numpy as np

from . import crowns, population, stems, tree_geometry, understory
from .config import StandConfig
from .stand import Stand
from .surfaces import (BRANCH, DEBRIS, FOLIAGE, GROUND, HERB, LOG, NOISE, SAPLING, SHRUB, STEM, STUMP, PointSink,
                       density_factor, ellipsoid_shell_volume, sample_discs, sample_ellipsoid_shell,
                       sample_frusta)
from .terrain import Terrain

STREAMS = {"layout": 1, "terrain": 2, "stems": 3, "crowns": 4, "understory": 5, "sampling": 6}
SHRUB_LEAF_AREA_DENSITY = 1.5   # m^2/m^3 (hazel, bramble)
SHRUB_FOLIAGE_SEEN = 0.3        # low and close to the sensor: seen better than crowns
HERB_POINTS_FACTOR = 0.6        # herb-layer points per m^2 of covered ground, relative to the sensor's density
UNDER_COVER_GROUND_KEPT = 0.5   # ground returns kept under herbs and shrubs
LITTER_ROUGHNESS_M = 0.008      # litter and moss on the terrain surface (not part of the terrain function)


def _rng(seed, stream):
    return np.random.default_rng(np.random.SeedSequence([int(seed), STREAMS[stream]]))


class _DiscIndex:
    """Which points fall in any of many discs (x, y, r): points bucketed once on a grid."""

    def __init__(self, xy, cell=1.0):
        self.xy = xy
        self.cell = cell
        k = np.floor(xy / cell).astype(np.int64)
        self.key = k[:, 0] * 1000003 + k[:, 1]
        self.order = np.argsort(self.key, kind="stable")
        self.sorted = self.key[self.order]

    def inside(self, discs):
        mask = np.zeros(len(self.xy), dtype=bool)
        for x, y, r in discs:
            for ix in range(int(np.floor((x - r) / self.cell)), int(np.floor((x + r) / self.cell)) + 1):
                iy0, iy1 = int(np.floor((y - r) / self.cell)), int(np.floor((y + r) / self.cell))
                lo = np.searchsorted(self.sorted, ix * 1000003 + iy0, side="left")
                hi = np.searchsorted(self.sorted, ix * 1000003 + iy1, side="right")
                if hi > lo:
                    idx = self.order[lo:hi]
                    d = self.xy[idx] - (x, y)
                    mask[idx[np.einsum("ij,ij->i", d, d) < r * r]] = True
        return mask


def generate(config=None):
    """The stand of `config` (StandConfig; default: 60 x 60 m mixed stand, MLS-like scan)."""
    config = config or StandConfig()
    config.validate()
    sensor = config.sensor.resolved()
    size = np.array([config.size_x_m, config.size_y_m])
    layout_rng = _rng(config.seed, "layout")
    trail = population.trail_geometry(config, layout_rng)
    trees = population.grow_trees(config, layout_rng, trail)
    keep_out = np.array([[t.x, t.y, 0.6 * t.dbh_m + 0.5] for t in trees]).reshape(-1, 3)
    terrain = Terrain.generate(config.terrain, size, _rng(config.seed, "terrain"), trail, keep_out)

    stem_rng = _rng(config.seed, "stems")
    table = stems.StemTable()
    mains, children = [], []
    ground_z = terrain.height([t.x for t in trees], [t.y for t in trees])
    for t, zg in zip(trees, ground_z):
        m, c = tree_geometry.add_tree_stems(table, t, float(zg), sensor, stem_rng, config.sweep_share)
        mains.append(m)
        children.append(c)
    n_tree_rows = len(table.rows)
    parts = crowns.CrownParts()
    under_rng = _rng(config.seed, "understory")
    saplings = understory.place_saplings(config, under_rng, table, parts, terrain, trees, trail,
                                         sensor.tree_visibility_range)
    rows = table.frozen()
    crown_rng = _rng(config.seed, "crowns")
    for t, m, c in zip(trees, mains, children):
        crowns.grow_tree_crown(parts, rows, t, m, c, crown_rng)
    shrubs = understory.place_shrubs(config, under_rng, terrain, trees, trail)
    herbs = understory.HerbLayer(config, under_rng)
    stumps = understory.place_stumps(config, under_rng, terrain, trees, trail)
    logs = understory.place_lying(config, under_rng, terrain, trees, trail, config.logs_per_ha, (1.5, 10.0),
                                  (0.08, 0.3), 0.2, 0.2)
    debris = understory.place_lying(config, under_rng, terrain, trees, trail, config.debris_per_ha, (0.3, 2.5),
                                    (0.008, 0.04), 0.05, 0.3)

    rng = _rng(config.seed, "sampling")
    sink = PointSink()
    pts = sensor.points_per_m2
    half_h = sensor.density_halving_height_m
    _sample_stems(rng, rows, n_tree_rows, terrain, pts, half_h, sink)
    _sample_crowns(rng, parts, pts, half_h, sink)
    _sample_shrubs(rng, shrubs, terrain, pts, sink)
    _sample_deadwood(rng, stumps, logs, debris, terrain, pts, sink)
    _sample_herbs(rng, herbs, terrain, size, pts, sink)
    _sample_ground(rng, terrain, size, pts * sensor.ground_density_factor, herbs.covered, shrubs, stumps, logs, rows,
                   n_tree_rows, sink)
    xyz, cls, obj = sink.arrays()
    _add_outliers(rng, xyz, size, terrain, sensor.outlier_share, sink)
    xyz, cls, obj = sink.arrays()
    xyz = xyz + rng.normal(0.0, sensor.range_noise_m, xyz.shape)
    inside = (xyz[:, 0] >= 0) & (xyz[:, 1] >= 0) & (xyz[:, 0] < size[0]) & (xyz[:, 1] < size[1])
    xyz, cls, obj = xyz[inside], cls[inside], obj[inside]
    order = rng.permutation(len(xyz))  # no structure in the point order (a real file's is the scan's)
    xyz, cls, obj = xyz[order], cls[order], obj[order]

    stems_truth = tree_geometry.inventory_stems(rows, trees, mains, children)
    stems_truth = [s for s in stems_truth if 0.0 <= s["x"] < size[0] and 0.0 <= s["y"] < size[1]]
    return Stand.from_local(config, sensor, terrain, xyz, cls, obj, stems_truth, rows, n_tree_rows, trail,
                            {"saplings": saplings, "shrubs": shrubs, "stumps": stumps, "logs": logs, "debris": debris},
                            herbs)


def _below_ground(terrain, xyz, candidates):
    """Mask of the candidate points (bool mask) that lie under the terrain surface."""
    out = np.zeros(len(xyz), dtype=bool)
    idx = np.flatnonzero(candidates)
    if len(idx):
        out[idx] = xyz[idx, 2] < terrain.height(xyz[idx, 0], xyz[idx, 1])
    return out


def _sample_stems(rng, rows, n_tree_rows, terrain, pts, half_h, sink):
    p, idx, h = stems.sample_stems(rng, rows, pts, half_h)
    near_ground = rows["sz"][idx] - rows["ground_z"][idx] + h < 1.5
    drop = _below_ground(terrain, p, near_ground)
    # In a fork's crotch each branch's surface inside the other branch is not seen.
    child = np.flatnonzero((rows["kind"][idx] == "child") & (h < 1.5) & ~drop)
    if len(child):
        tree_of = rows["tree"]
        for i in np.unique(idx[child]):
            sib = [j for j in np.flatnonzero((rows["kind"] == "child") & (tree_of == tree_of[i])) if j != i]
            if not sib:
                continue
            sel = child[idx[child] == i]
            sidx = np.full(len(sel), sib[0])
            dist, hs = stems.distance_to_axis(rows, sidx, p[sel])
            drop[sel[dist < stems.profile_radius(rows, hs, sidx)]] = True
    p, idx = p[~drop], idx[~drop]
    sapling = idx >= n_tree_rows
    sink.add(p[~sapling], STEM, rows["tree"][idx[~sapling]])
    sink.add(p[sapling], SAPLING, rows["tree"][idx[sapling]])


def _sample_crowns(rng, parts, pts, half_h, sink):
    b, s = parts.arrays()
    if len(b["ra"]):
        mid = 0.5 * (b["a"][:, 2] + b["b"][:, 2]) - b["ground_z"]
        dens = pts * density_factor(mid, half_h) * b["vis"]
        p, i = sample_frusta(rng, b["a"], b["b"], b["ra"], b["rb"], dens)
        sink.add(p, b["cls"][i].astype(np.uint8), b["obj"][i].astype(np.int32))
        # Needles around the outer 3/4 of the conifer branches.
        leafy = np.flatnonzero(b["leaf_area"] > 0)
        n = rng.poisson(b["leaf_area"][leafy] * crowns.FOLIAGE_SEEN * dens[leafy])
        j = np.repeat(leafy, n)
        t = rng.uniform(0.25, 1.0, len(j))
        axis = b["b"][j] - b["a"][j]
        length = np.linalg.norm(axis, axis=1)
        sigma = 0.06 + 0.05 * length * t
        p = b["a"][j] + t[:, None] * axis + rng.standard_normal((len(j), 3)) * sigma[:, None]
        cls = np.where(b["cls"][j] == BRANCH, FOLIAGE, b["cls"][j]).astype(np.uint8)
        sink.add(p, cls, b["obj"][j].astype(np.int32))
    if len(s["inner"]):
        low = s["center"][:, 2] - s["semi"][:, 2] - s["ground_z"]
        f_low = density_factor(low, half_h)
        n = rng.poisson(s["leaf_area"] * crowns.FOLIAGE_SEEN * pts * f_low * s["vis"])
        p, i = sample_ellipsoid_shell(rng, s["center"], s["semi"], s["inner"], n)
        keep = rng.random(len(p)) * f_low[i] < density_factor(p[:, 2] - s["ground_z"][i], half_h)
        sink.add(p[keep], s["cls"][i[keep]].astype(np.uint8), s["obj"][i[keep]].astype(np.int32))


def _sample_shrubs(rng, shrubs, terrain, pts, sink):
    if not shrubs:
        return
    a, b, r, own = [], [], [], []
    centers, semi, ids = [], [], []
    for sh in shrubs:
        c = np.array([sh["x"], sh["y"], sh["z"]])
        for _ in range(sh["stems"]):
            base = c + np.array([*rng.normal(0.0, 0.15 * sh["radius_m"], 2), -0.1])
            az = rng.uniform(0, 2 * np.pi)
            off = rng.uniform(0.3, 0.9) * sh["radius_m"]
            top = c + np.array([off * np.cos(az), off * np.sin(az), sh["height_m"] * rng.uniform(0.6, 1.0)])
            a.append(base)
            b.append(top)
            r.append(rng.uniform(0.005, 0.02))
            own.append(sh["id"])
        centers.append(c)
        semi.append([sh["radius_m"], sh["radius_y_m"], sh["height_m"]])
        ids.append(sh["id"])
    r = np.asarray(r)
    p, i = sample_frusta(rng, np.array(a), np.array(b), r, 0.4 * r, np.full(len(r), pts))
    xyz = [p]
    obj = [np.asarray(own)[i]]
    semi = np.asarray(semi)
    volume = ellipsoid_shell_volume(semi, np.full(len(semi), 0.5), upper_only=True)
    n = rng.poisson(volume * SHRUB_LEAF_AREA_DENSITY * SHRUB_FOLIAGE_SEEN * pts)
    p, i = sample_ellipsoid_shell(rng, np.asarray(centers), semi, np.full(len(semi), 0.5), n, upper_only=True)
    xyz.append(p)
    obj.append(np.asarray(ids)[i])
    xyz, obj = np.concatenate(xyz), np.concatenate(obj)
    keep = ~_below_ground(terrain, xyz, np.ones(len(xyz), dtype=bool))
    sink.add(xyz[keep], SHRUB, obj[keep])


def _sample_deadwood(rng, stumps, logs, debris, terrain, pts, sink):
    if stumps:
        base = np.array([[s["x"], s["y"], s["z"] - 0.2] for s in stumps])
        normal = np.array([s["top_normal"] for s in stumps])
        top = np.array([[s["x"], s["y"], s["z"] + s["height_m"]] for s in stumps])
        r = np.array([s["radius_m"] for s in stumps])
        p, i = sample_frusta(rng, base, top, 1.1 * r, r, np.full(len(r), pts))
        # The side ends at the (tilted) cut.
        keep = np.einsum("ij,ij->i", p - top[i], normal[i]) < 0.0
        p, i = p[keep], i[keep]
        q, k = sample_discs(rng, top, normal, r, np.full(len(r), pts))
        xyz = np.concatenate([p, q])
        obj = np.concatenate([i, k])
        keep = ~_below_ground(terrain, xyz, np.ones(len(xyz), dtype=bool))
        sink.add(xyz[keep], STUMP, obj[keep])
    for items, cls in ((logs, LOG), (debris, DEBRIS)):
        if not items:
            continue
        a = np.array([o["a"] for o in items])
        b = np.array([o["b"] for o in items])
        ra = np.array([o["radius_a_m"] for o in items])
        rb = np.array([o["radius_b_m"] for o in items])
        p, i = sample_frusta(rng, a, b, ra, rb, np.full(len(ra), pts))
        xyz, obj = [p], [i]
        if cls == LOG:
            axis = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
            for end, n, rr in ((a, -axis, ra), (b, axis, rb)):
                q, k = sample_discs(rng, end, n, rr, np.full(len(rr), pts))
                xyz.append(q)
                obj.append(k)
        xyz, obj = np.concatenate(xyz), np.concatenate(obj)
        keep = ~_below_ground(terrain, xyz, np.ones(len(xyz), dtype=bool))
        sink.add(xyz[keep], cls, obj[keep])


def _sample_herbs(rng, herbs, terrain, size, pts, sink):
    """Herb-layer points: uniform in height up to the layer's local height where it grows."""
    n = rng.poisson(size[0] * size[1] * pts * HERB_POINTS_FACTOR)
    xy = rng.uniform([0, 0], size, (n, 2))
    xy = xy[herbs.covered(xy[:, 0], xy[:, 1])]
    z = terrain.height(xy[:, 0], xy[:, 1]) + rng.uniform(0.03, 1.0, len(xy)) * herbs.height(xy[:, 0], xy[:, 1])
    sink.add(np.column_stack([xy, z]), HERB, 0)


def _sample_ground(rng, terrain, size, density, covered, shrubs, stumps, logs, rows, n_tree_rows, sink):
    """Ground points; `covered(x, y)` says where the herb layer grows."""
    # Area element sqrt(1 + |grad h|^2): rejection against a bound from a probe grid.
    gx, gy = np.meshgrid(np.linspace(0, size[0], 121), np.linspace(0, size[1], 121))
    _, ddx, ddy = terrain.height_and_gradient(gx.ravel(), gy.ravel())
    bound = 1.1 * float(np.sqrt(1.0 + np.max(ddx * ddx + ddy * ddy)))
    n = rng.poisson(size[0] * size[1] * density * bound)
    xy = rng.uniform([0, 0], size, (n, 2))
    z, ddx, ddy = terrain.height_and_gradient(xy[:, 0], xy[:, 1])
    keep = rng.random(n) * bound < np.sqrt(1.0 + ddx * ddx + ddy * ddy)
    xy, z = xy[keep], z[keep]
    index = _DiscIndex(xy)
    # Ground under stems, stumps and logs is not seen at all; under herbs and shrubs in part.
    tree_rows = np.arange(n_tree_rows)
    main = tree_rows[rows["kind"][:n_tree_rows] == "main"]
    r0 = stems.profile_radius(rows, np.zeros(len(main)), main) * (1.0 + rows["butt_b"][main]) * (1.0 + rows["a2"][main])
    hidden = [(rows["sx"][m], rows["sy"][m], r) for m, r in zip(main, r0)]
    hidden += [(s["x"], s["y"], s["radius_m"]) for s in stumps]
    for lg in logs:
        a, b = np.array(lg["a"][:2]), np.array(lg["b"][:2])
        r = 0.8 * lg["radius_b_m"]
        steps = int(np.ceil(np.linalg.norm(b - a) / max(r, 0.05))) + 1
        hidden += [(*(a + (b - a) * k / (steps - 1)), r) for k in range(steps)]
    drop = index.inside(hidden)
    under = covered(xy[:, 0], xy[:, 1])
    if shrubs:
        under |= index.inside([(s["x"], s["y"], 0.8 * s["radius_y_m"]) for s in shrubs])
    drop |= under & (rng.random(len(xy)) > UNDER_COVER_GROUND_KEPT)
    xy, z = xy[~drop], z[~drop]
    z = z + rng.normal(0.0, LITTER_ROUGHNESS_M, len(z))
    sink.add(np.column_stack([xy, z]), GROUND, 0)


def _add_outliers(rng, xyz, size, terrain, share, sink):
    n = rng.poisson(share * len(xyz))
    if n == 0:
        return
    xy = rng.uniform([0, 0], size, (n, 2))
    h = terrain.height(xy[:, 0], xy[:, 1])
    above = rng.random(n) < 0.5
    z = np.where(above, h + rng.uniform(0.5, 30.0, n), h - rng.uniform(0.1, 1.0, n))
    sink.add(np.column_stack([xy, z]), NOISE, 0)
