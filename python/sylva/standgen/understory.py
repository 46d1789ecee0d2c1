"""Understory and deadwood of the stand model: saplings, shrubs, the herb layer, stumps,
logs and debris. Each placement returns its ground-truth records; sampling is in generator.py.
"""
import numpy as np

from . import crowns, tree_geometry
from .population import distance_to_trail
from .surfaces import SAPLING
from .terrain import LatticeOctave


def _clear_of(xy, discs, gap):
    """True where points xy (N, 2) are at least `gap` from every disc (x, y, r)."""
    if not len(discs):
        return np.ones(len(xy), dtype=bool)
    d = np.hypot(xy[:, None, 0] - discs[None, :, 0], xy[:, None, 1] - discs[None, :, 1]) - discs[None, :, 2]
    return np.all(d >= gap, axis=1)


def _free_points(rng, n, lo, hi, discs, gap, trail, trail_margin):
    """n points uniform in [lo, hi] clear of the discs and of the trail (best effort)."""
    out = []
    for _ in range(8):
        if len(out) >= n:
            break
        cand = rng.uniform(lo, hi, (max(4 * n, 16), 2))
        ok = _clear_of(cand, discs, gap)
        if trail is not None:
            ok &= distance_to_trail(cand, trail) > 0.5 * trail[2] + trail_margin
        out.extend(cand[ok][: n - len(out)])
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def _scatter(config, rng, per_ha, trees, gap, trail, trail_margin, terrain):
    """Positions (N, 2) and ground heights (N,) of per_ha items per hectare of the plot, clear of
    the stems by `gap` and of the skid trail by `trail_margin`."""
    n = rng.poisson(per_ha * config.size_x_m * config.size_y_m / 1e4)
    xy = _free_points(rng, n, [0, 0], [config.size_x_m, config.size_y_m], tree_discs(trees), gap, trail, trail_margin)
    return xy, terrain.height(xy[:, 0], xy[:, 1])


def tree_discs(trees):
    """(N, 3) discs (x, y, radius; m, stand frame) the understory keeps clear of: each
    TreeSpec's stem base with radius 0.6 DBH + 0.1 m."""
    return np.array([[t.x, t.y, 0.6 * t.dbh_m + 0.1] for t in trees], dtype=np.float64).reshape(-1, 3)


def place_saplings(config, rng, table, parts, terrain, trees, trail, vis_range):
    """config.saplings_per_ha saplings (Poisson) at random in the plot, clear of the trees
    and the skid trail: each a stem added to `table` (DBH 0.01 m up to the inventory
    threshold, at most 0.06 m; at least 2.3 m tall) and a small conifer or broadleaf crown
    added to `parts` (class SAPLING), visibility drawn from `vis_range` (min, max). Returns
    their ground-truth records (id, x, y, dbh_m, height_m, species; m, stand frame)."""
    xy, ground_z = _scatter(config, rng, config.saplings_per_ha, trees, 0.3, trail, 0.3, terrain)
    records = []
    for k, ((x, y), zg) in enumerate(zip(xy, ground_z)):
        dbh = rng.uniform(0.01, min(0.06, config.dbh_min_m))
        # At least 1 m above breast height, so the taper to 1.3 m stays that of a young stem.
        height = max(2.3, (1.5 + 60.0 * dbh) * rng.uniform(0.8, 1.25))
        conifer = rng.random() < config.conifer_share
        row = tree_geometry.add_sapling_stem(table, k, x, y, float(zg), dbh, height, rng, rng.uniform(*vis_range))
        rows = table.frozen([row])
        r_crown = 0.3 + 0.15 * height
        if conifer:
            crowns.conifer_whorls(parts, rows, 0, 0.3 * height, height, height, 0.3 * height, r_crown, rng, SAPLING, k)
        else:
            crowns.broadleaf_crown(parts, rows, 0, 0.4 * height, height, 0.4 * height, r_crown, rng, SAPLING, k)
        records.append({"id": k, "x": float(x), "y": float(y), "dbh_m": float(dbh), "height_m": float(height),
                        "species": "conifer" if conifer else "broadleaf"})
    return records


def place_shrubs(config, rng, terrain, trees, trail):
    """config.shrubs_per_ha shrub clumps (Poisson) at random in the plot, clear of the trees
    and the skid trail. Returns their records (id, x, y, z of the ground, radius_m and
    radius_y_m of the leaf dome 0.4-1.5 m, height_m 0.5-2.5 m, number of stems; m, stand
    frame); they are sampled in generator.py."""
    xy, ground_z = _scatter(config, rng, config.shrubs_per_ha, trees, 0.2, trail, 0.5, terrain)
    out = []
    for k, ((x, y), z) in enumerate(zip(xy, ground_z)):
        radius = rng.uniform(0.4, 1.5)
        out.append({"id": k, "x": float(x), "y": float(y), "z": float(z), "radius_m": float(radius),
                    "radius_y_m": float(radius * rng.uniform(0.7, 1.0)), "height_m": float(rng.uniform(0.5, 2.5)),
                    "stems": int(rng.integers(3, 13))})
    return out


class HerbLayer:
    """Ferns, grass and bilberry: where a smooth random field exceeds its (1 - cover) quantile,
    the ground carries vegetation of height 0.15-0.6 m (a second smooth field)."""

    def __init__(self, config, rng):
        size = (config.size_x_m, config.size_y_m)
        self.patches = LatticeOctave(rng, 4.0, 1.0, size, 2.0)
        self.tall = LatticeOctave(rng, 3.0, 1.0, size, 2.0)
        probe = rng.uniform([0, 0], size, (20000, 2))
        values = self.patches.evaluate(probe[:, 0], probe[:, 1])
        self.threshold = float(np.quantile(values, 1.0 - config.herb_cover)) if config.herb_cover > 0 else np.inf

    @classmethod
    def from_dict(cls, d):
        """The layer of dict `d` as to_dict() writes it (KeyError for a missing key)."""
        h = cls.__new__(cls)
        h.patches = LatticeOctave.from_dict(d["patches"])
        h.tall = LatticeOctave.from_dict(d["tall"])
        h.threshold = float(d["threshold"])
        return h

    def covered(self, x, y):
        """True where the herb layer grows at x, y (1-D arrays; m, stand frame)."""
        return self.patches.evaluate(np.asarray(x, float), np.asarray(y, float)) > self.threshold

    def height(self, x, y):
        """Height of the herb layer (m above the terrain, 0.15-0.6) at x, y (1-D arrays; m,
        stand frame); it counts where covered() is true."""
        v = self.tall.evaluate(np.asarray(x, float), np.asarray(y, float))
        return 0.15 + 0.45 / (1.0 + np.exp(-1.5 * v))

    def to_dict(self):
        """The layer as a JSON-ready dict (ground_truth.json's ``herb_layer``): both lattices,
        the threshold and the formula that evaluates them."""
        return {"patches": self.patches.to_dict(), "tall": self.tall.to_dict(), "threshold": self.threshold,
                "formula": "covered where patches(x, y) > threshold; height = 0.15 + 0.45 / (1 + exp(-1.5 tall(x, y)))"}


def place_stumps(config, rng, terrain, trees, trail):
    """config.stumps_per_ha thinning stumps (Poisson) at random in the plot, clear of the
    trees and the skid trail. Returns their records (id, x, y, z of the ground, radius_m
    0.12-0.35, height_m 0.1-0.6, top_normal: the unit normal of the cut, tilted up to
    10 deg; m, stand frame)."""
    xy, ground_z = _scatter(config, rng, config.stumps_per_ha, trees, 0.3, trail, 0.2, terrain)
    out = []
    for k, ((x, y), z) in enumerate(zip(xy, ground_z)):
        r = rng.uniform(0.12, 0.35)
        tilt = np.radians(rng.uniform(0.0, 10.0))
        az = rng.uniform(0, 2 * np.pi)
        normal = [np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)]
        out.append({"id": k, "x": float(x), "y": float(y), "z": float(z), "radius_m": float(r),
                    "height_m": float(rng.uniform(0.1, 0.6)), "top_normal": [float(v) for v in normal]})
    return out


def _segment_clear(a, b, discs, gap):
    t = np.linspace(0.0, 1.0, 17)[:, None]
    return bool(np.all(_clear_of(a[None, :] + t * (b - a)[None, :], discs, gap)))


def place_lying(config, rng, terrain, trees, trail, per_ha, length_m, radius_m, gap, sink):
    """Logs or debris lying on the ground: straight, ends resting on the terrain (sunk by
    `sink` x radius), kept clear of stems; parts under the terrain are not sampled."""
    area_ha = config.size_x_m * config.size_y_m / 1e4
    discs = tree_discs(trees)
    out = []
    for k in range(rng.poisson(per_ha * area_ha)):
        for _ in range(20):
            c = rng.uniform([0, 0], [config.size_x_m, config.size_y_m])
            yaw = rng.uniform(0, np.pi)
            length = rng.uniform(*length_m)
            r = rng.uniform(*radius_m)
            d = np.array([np.cos(yaw), np.sin(yaw)])
            a2, b2 = c - 0.5 * length * d, c + 0.5 * length * d
            if not _segment_clear(a2, b2, discs, r + gap):
                continue
            taper = min(0.5 * r, 0.01 * length)   # ~1 cm/m
            out.append({"id": len(out), "a": [float(a2[0]), float(a2[1]), (1.0 - sink) * r],
                        "b": [float(b2[0]), float(b2[1]), (1.0 - sink) * r], "radius_a_m": float(r),
                        "radius_b_m": float(r - taper)})
            break
    if out:
        ends = np.array([o["a"] for o in out] + [o["b"] for o in out])
        z = terrain.height(ends[:, 0], ends[:, 1])
        for o, za, zb in zip(out, z[:len(out)], z[len(out):]):
            o["a"][2] += float(za)
            o["b"][2] += float(zb)
    return out
