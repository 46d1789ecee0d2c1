"""Crowns and branches of the stand model: woody parts are frusta, foliage is leaf area
sampled as points (no volume extinction as in sylva::sim's foliage ellipsoids).

- Conifers (spruce/fir-like, excurrent): whorls of 3-6 branches every 0.35-0.7 m from the
  crown base to the top, drooping low in the crown and rising near the top, their length
  following a conical envelope; needle foliage scattered around the outer 3/4 of each branch.
- Broadleaves (beech-like, decurrent): the stem ends inside the crown in 3-5 limbs reaching
  the envelope (an ellipsoid), each with secondary branches; leaves fill the outer shell of
  the envelope.
- Dead branch stubs below the live crown of conifers and snags; a few epicormic twigs on
  broadleaves.

Only part of the leaf area is visible from the ground (the outer leaves shadow the inner and
upper ones): FOLIAGE_SEEN of it is sampled.
"""
import numpy as np

from . import stems as st
from .surfaces import BRANCH, FOLIAGE

FOLIAGE_SEEN = 0.15           # share of the leaf area a ground-based scan samples
NEEDLE_AREA_PER_M = 0.35      # m^2 of needles per m of conifer branch (sprays on the outer 3/4)
LEAF_AREA_DENSITY = 0.8       # m^2/m^3 in the broadleaf crown shell (beech: LAI 4-6 over the crown)


class CrownParts:
    """Branch frusta and foliage descriptions of all crowns, as blocks of arrays."""

    BRANCH_KEYS = ("a", "b", "ra", "rb", "cls", "obj", "vis", "ground_z", "leaf_area")
    SHELL_KEYS = ("center", "semi", "inner", "leaf_area", "cls", "obj", "vis", "ground_z")

    def __init__(self):
        self.branch = {k: [] for k in self.BRANCH_KEYS}
        self.shell = {k: [] for k in self.SHELL_KEYS}

    def add_branches(self, a, b, ra, rb, cls, obj, vis, ground_z, leaf_area=0.0):
        """k branches: a, b (k, 3); the other arguments are scalars or (k,) arrays."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        k = len(a)
        self.branch["a"].append(a)
        self.branch["b"].append(np.asarray(b, dtype=np.float64).reshape(-1, 3))
        for key, v in (("ra", ra), ("rb", rb), ("cls", cls), ("obj", obj), ("vis", vis), ("ground_z", ground_z),
                       ("leaf_area", leaf_area)):
            self.branch[key].append(np.broadcast_to(np.asarray(v, dtype=np.float64), (k,)))

    def add_shell(self, center, semi, inner, leaf_area, cls, obj, vis, ground_z):
        """One foliage shell of a broadleaf crown: the volume between the ellipsoid of centre
        `center` (3,) and semi-axes `semi` (3,) (m, stand frame) and its copy scaled by
        `inner` (a fraction); `leaf_area` (m^2) is the area sampled in it. `cls`, `obj`: the
        points' class (surfaces.FOLIAGE, ...) and object id; `vis`: the tree's visibility
        factor; `ground_z`: the terrain height under the tree (m)."""
        for key, v in (("center", center), ("semi", semi), ("inner", inner), ("leaf_area", leaf_area), ("cls", cls),
                       ("obj", obj), ("vis", vis), ("ground_z", ground_z)):
            self.shell[key].append(np.atleast_1d(np.asarray(v, dtype=np.float64)))

    def arrays(self):
        """(branches, shells): dicts of the BRANCH_KEYS and SHELL_KEYS, each an array of all
        blocks added so far (end points, centres and semi-axes (N, 3); the rest (N,)), empty
        arrays when nothing was added."""
        def cat(d, keys, vec):
            return {k: (np.concatenate(d[k]) if d[k] else np.zeros((0, 3) if k in vec else 0)).reshape(
                (-1, 3) if k in vec else (-1,)) for k in keys}

        return (cat(self.branch, self.BRANCH_KEYS, ("a", "b")),
                cat(self.shell, self.SHELL_KEYS, ("center", "semi")))


def _directions(az, el):
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def _stem_points(rows, row, h):
    """Axis points and profile radii of stem `row` at its own heights h (array)."""
    h = np.asarray(h, dtype=np.float64)
    i = np.full(len(h), row)
    return st.axis_point(rows, i, h), st.profile_radius(rows, h, i)


def _whorl_heights(rng, z_lo, z_hi, spacing):
    z, out = z_lo + rng.uniform(0.0, 0.5), []
    while z < z_hi:
        out.append(z)
        z += rng.uniform(*spacing)
    return np.asarray(out)


def _radial_branches(rows, row, z, az, el, length, radius, tip_fraction):
    """Branches from the bark of stem `row` at tree-relative heights z (one per entry)."""
    z_off = rows["sz"][row] - rows["ground_z"][row]
    p, r_stem = _stem_points(rows, row, z - z_off)
    start = p + 0.9 * r_stem[:, None] * np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1)
    end = start + length[:, None] * _directions(az, el)
    return start, end, radius, tip_fraction * radius


def conifer_whorls(parts, rows, row, z_lo, z_hi, crown_top, crown_base, r_max, rng, cls, obj, foliage=True):
    """Whorls on stem `row` between tree-relative heights z_lo and z_hi (the stem's own h plus
    its start's height above the tree base)."""
    zw = _whorl_heights(rng, z_lo, z_hi - 0.2, (0.35, 0.7))
    if not len(zw):
        return
    n = rng.integers(3, 7, len(zw))
    span = max(crown_top - crown_base, 1e-3)
    rel = np.clip((np.repeat(zw, n) - crown_base) / span, 0.0, 1.0)
    first = np.repeat(np.cumsum(n) - n, n)
    k = np.arange(len(rel)) - first
    az = (np.repeat(rng.uniform(0, 2 * np.pi, len(zw)), n) + 2 * np.pi * k / np.repeat(n, n)
          + rng.normal(0, 0.3, len(rel)))
    el = np.radians(-25.0 + 60.0 * rel + rng.normal(0, 8.0, len(rel)))
    envelope = r_max * np.clip(1.0 - rel, 0.0, None) ** 0.85
    length = np.maximum(0.15, envelope * rng.uniform(0.7, 1.05, len(rel)))
    rb = 0.006 + 0.012 * length
    a, b, ra, rt = _radial_branches(rows, row, np.repeat(zw, n), az, el, length, rb, 0.3)
    parts.add_branches(a, b, ra, rt, cls, obj, rows["vis"][row], rows["ground_z"][row],
                       NEEDLE_AREA_PER_M * 0.75 * length if foliage else 0.0)


def broadleaf_crown(parts, rows, row, z_lo, crown_top, crown_base, r_max, rng, cls, obj, foliage=True):
    """Limbs from the upper stem `row` (from tree-relative z_lo to its end) into an ellipsoid
    envelope from crown_base to crown_top, and the leaf shell."""
    z_off = rows["sz"][row] - rows["ground_z"][row]
    vis, gz = rows["vis"][row], rows["ground_z"][row]
    z_end = rows["h_end"][row] + z_off
    half_h = 0.5 * (crown_top - crown_base)
    ends, _ = _stem_points(rows, row, [max(crown_base, z_lo) - z_off, z_end - z_off])
    center = 0.5 * (ends[0] + ends[1])
    center[2] = gz + crown_base + half_h
    semi = np.array([r_max, r_max * rng.uniform(0.8, 1.0), half_h])
    for _ in range(int(rng.integers(3, 6))):
        zs = rng.uniform(max(z_lo, crown_base), z_end)
        start, r_stem = _stem_points(rows, row, [zs - z_off])
        start, r_stem = start[0], r_stem[0]
        az = rng.uniform(0, 2 * np.pi)
        el = np.radians(rng.uniform(30.0, 65.0))
        target = center + 0.8 * semi * _directions(az, el)
        rl = max(0.02, r_stem * rng.uniform(0.35, 0.6))
        parts.add_branches(start, target, rl, 0.03, cls, obj, vis, gz)
        for _ in range(3):
            t = rng.uniform(0.3, 0.8)
            s0 = start + t * (target - start)
            tgt = center + 0.9 * semi * _directions(rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(-10, 60)))
            parts.add_branches(s0, s0 + 0.7 * (tgt - s0), 0.3 * rl, 0.01, cls, obj, vis, gz)
    if foliage:
        inner = 0.7
        volume = 4.0 / 3.0 * np.pi * np.prod(semi) * (1.0 - inner ** 3)
        parts.add_shell(center, semi, inner, LEAF_AREA_DENSITY * volume, FOLIAGE if cls == BRANCH else cls, obj, vis, gz)


def dead_stubs(parts, rows, row, z_lo, z_hi, rng, cls, obj):
    """Dead branch stubs (0-4 per whorl, 0.25-0.6 m apart, drooping, 0.05-0.85 m long)
    on stem `row` of the frozen StemTable `rows`, between tree-relative heights z_lo and
    z_hi (m above the tree's base), added to `parts` as branches of class `cls` and object
    `obj`. Stubs are longer higher up, towards the live crown."""
    zw = _whorl_heights(rng, z_lo, z_hi, (0.25, 0.6))
    if not len(zw):
        return
    n = rng.integers(0, 5, len(zw))
    z = np.repeat(zw, n)
    if not len(z):
        return
    rel = np.clip(z / max(z_hi, 1e-3), 0.0, 1.0)
    az = rng.uniform(0, 2 * np.pi, len(z))
    el = np.radians(rng.uniform(-35.0, 5.0, len(z)))
    length = rng.uniform(0.05, 0.25 + 0.6 * rel)
    rb = rng.uniform(0.005, 0.018, len(z))
    a, b, ra, rt = _radial_branches(rows, row, z, az, el, length, rb, 0.5)
    parts.add_branches(a, b, ra, rt, cls, obj, rows["vis"][row], rows["ground_z"][row])


def epicormic_twigs(parts, rows, row, z_hi, rng, cls, obj):
    """A few (Poisson, mean 1.5) thin twigs sprouting from the bark of broadleaf stem
    `row` between 1 m and tree-relative height z_hi (m), each 0.2-0.8 m long with a little
    leaf area, added to `parts` with class `cls` and object `obj`."""
    n = rng.poisson(1.5)
    z = rng.uniform(1.0, max(1.1, z_hi), n)
    z = z[z < rows["h_end"][row]]
    if not len(z):
        return
    az = rng.uniform(0, 2 * np.pi, len(z))
    el = np.radians(rng.uniform(10, 50, len(z)))
    r = rng.uniform(0.004, 0.01, len(z))
    a, b, ra, rt = _radial_branches(rows, row, z, az, el, rng.uniform(0.2, 0.8, len(z)), r, 0.5)
    parts.add_branches(a, b, ra, rt, cls, obj, rows["vis"][row], rows["ground_z"][row], 0.02)


def grow_tree_crown(parts, rows, tree, main, children, rng):
    """Branches and foliage of one tree (TreeSpec) on its stem rows."""
    cls, obj = BRANCH, tree.id
    if tree.form == "snag":
        dead_stubs(parts, rows, main, rng.uniform(0.3, 1.0), tree.break_height_m, rng, cls, obj)
        return
    hc, top = tree.crown_base_m, tree.height_m
    if tree.dead_branches:
        dead_stubs(parts, rows, main, rng.uniform(0.3, 1.0), min(hc, rows["h_end"][main]), rng, cls, obj)
    elif tree.species == "broadleaf":
        epicormic_twigs(parts, rows, main, hc, rng, cls, obj)
    stems_with_crown = [(main, 1.0)] + [(c, 0.7) for c in children]
    for row, scale in stems_with_crown:
        z_off = rows["sz"][row] - rows["ground_z"][row]
        z_lo, z_hi = z_off + max(rows["h_start"][row], 0.0), z_off + rows["h_end"][row]
        if tree.species == "conifer":
            lo = max(z_lo, hc)
            if lo < z_hi:
                conifer_whorls(parts, rows, row, lo, z_hi, top, hc, tree.crown_radius_m * scale, rng, cls, obj)
        elif row != main or not children:
            # A forked broadleaf carries its crown on the fork branches.
            broadleaf_crown(parts, rows, row, z_lo, top, max(hc, z_lo - 1.0) if row != main else hc,
                            tree.crown_radius_m * scale, rng, cls, obj)
