"""Point sampling of surfaces by area (no ray casting): every surface element of dA gets
Poisson(density * dA) points, the density being the sensor's points per m^2 times the
factors of the part (height above ground, the tree's visibility).

Shapes: frusta (branches, twigs, logs, shrub stems), flat discs (stump tops, log ends) and
volumes of foliage, whose leaf area (leaf area density x volume) is the surface sampled.
Everything is vectorised over many shapes at once.
"""
import numpy as np

#: Point classes of the stand model (the `classes` array of a Stand; docs/stand_models.md).
GROUND, STEM, BRANCH, FOLIAGE, SHRUB, HERB, SAPLING, STUMP, LOG, DEBRIS, NOISE = range(11)
CLASS_NAMES = ("ground", "stem", "branch", "foliage", "shrub", "herb", "sapling", "stump", "log", "debris", "noise")
#: ASPRS LAS classes for `--las-classes asprs` (stems, branches and crowns are high vegetation;
#: stumps, logs and debris have no ASPRS class and stay unclassified).
ASPRS = np.array([2, 5, 5, 5, 4, 3, 4, 1, 1, 1, 7], dtype=np.uint8)


def density_factor(height_above_ground_m, halving_height_m):
    """Sampling density relative to the lowest metres: 1 up to 2 m, then halving every
    `halving_height_m` (range and occlusion thin a ground-based scan upwards)."""
    h = np.asarray(height_above_ground_m, dtype=np.float64)
    return np.where(h <= 2.0, 1.0, 0.5 ** ((h - 2.0) / halving_height_m))


def perpendicular_frame(d):
    """Unit vectors e1, e2 perpendicular to unit directions d (N, 3); e1 is the world x (or y
    when d is near x) made perpendicular to d, so near-vertical axes have e1 ~ +x."""
    ref = np.zeros_like(d)
    near_x = np.abs(d[:, 0]) > 0.9
    ref[~near_x, 0] = 1.0
    ref[near_x, 1] = 1.0
    e1 = ref - np.sum(ref * d, axis=1)[:, None] * d
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(d, e1)
    return e1, e2


class PointSink:
    """Collects point blocks with their class and object id."""

    def __init__(self):
        self.xyz, self.cls, self.obj = [], [], []

    def add(self, xyz, cls, obj):
        """Adds the points `xyz` (N, 3; m, stand frame) with class `cls` and object id `obj`
        (each a scalar or an (N,) array); an empty block is ignored."""
        xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        if not len(xyz):
            return
        self.xyz.append(xyz)
        self.cls.append(np.broadcast_to(np.asarray(cls, dtype=np.uint8), (len(xyz),)).copy())
        self.obj.append(np.broadcast_to(np.asarray(obj, dtype=np.int32), (len(xyz),)).copy())

    def arrays(self):
        """(xyz (N, 3) float64, classes (N,) uint8, objects (N,) int32) of every block added,
        in the order added; empty arrays when there is none."""
        if not self.xyz:
            return np.zeros((0, 3)), np.zeros(0, np.uint8), np.zeros(0, np.int32)
        return np.concatenate(self.xyz), np.concatenate(self.cls), np.concatenate(self.obj)


def sample_frusta(rng, a, b, ra, rb, density_per_m2):
    """Lateral surfaces of frusta from a to b (M, 3) with end radii ra, rb (M,), sampled with
    `density_per_m2` (M,) points per m^2. Returns (points (N, 3), frustum index (N,))."""
    a, b = np.asarray(a, float).reshape(-1, 3), np.asarray(b, float).reshape(-1, 3)
    ra, rb = np.asarray(ra, float), np.asarray(rb, float)
    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    ok = length > 1e-9
    slant = np.sqrt(length ** 2 + (rb - ra) ** 2)
    area = np.pi * (ra + rb) * slant
    n = rng.poisson(np.where(ok, area * np.asarray(density_per_m2, float), 0.0))
    idx = np.repeat(np.arange(len(a)), n)
    if not len(idx):
        return np.zeros((0, 3)), idx
    d = axis[idx] / length[idx, None]
    e1, e2 = perpendicular_frame(d)
    r0, r1 = ra[idx], rb[idx]
    xi = rng.random(len(idx))
    # Inverse CDF of the pdf proportional to the radius along the axis (area-uniform on a cone).
    dr = r1 - r0
    cone = np.abs(dr) > 1e-9 * np.maximum(r0 + r1, 1e-12)
    u = xi.copy()
    u[cone] = (np.sqrt(r0[cone] ** 2 + (r1[cone] ** 2 - r0[cone] ** 2) * xi[cone]) - r0[cone]) / dr[cone]
    r = r0 + dr * u
    th = rng.uniform(0.0, 2.0 * np.pi, len(idx))
    p = a[idx] + (u * length[idx])[:, None] * d + (r * np.cos(th))[:, None] * e1 + (r * np.sin(th))[:, None] * e2
    return p, idx


def sample_discs(rng, center, normal, radius, density_per_m2):
    """Flat discs (stump tops, log ends): uniform by area. Returns (points, disc index)."""
    center = np.asarray(center, float).reshape(-1, 3)
    normal = np.asarray(normal, float).reshape(-1, 3)
    normal = normal / np.linalg.norm(normal, axis=1)[:, None]
    radius = np.asarray(radius, float)
    n = rng.poisson(np.pi * radius ** 2 * np.asarray(density_per_m2, float))
    idx = np.repeat(np.arange(len(center)), n)
    if not len(idx):
        return np.zeros((0, 3)), idx
    e1, e2 = perpendicular_frame(normal[idx])
    rr = radius[idx] * np.sqrt(rng.random(len(idx)))
    th = rng.uniform(0.0, 2.0 * np.pi, len(idx))
    return center[idx] + (rr * np.cos(th))[:, None] * e1 + (rr * np.sin(th))[:, None] * e2, idx


def sample_ellipsoid_shell(rng, center, semi_axes, inner_fraction, count, upper_only=False):
    """`count` (M,) points uniform in the volume between the ellipsoid (M, 3 semi-axes) and its
    copy scaled by inner_fraction (M,); with upper_only, the half above the centre.
    Returns (points, shell index)."""
    center = np.asarray(center, float).reshape(-1, 3)
    semi = np.asarray(semi_axes, float).reshape(-1, 3)
    idx = np.repeat(np.arange(len(center)), np.asarray(count, dtype=np.int64))
    if not len(idx):
        return np.zeros((0, 3)), idx
    v = rng.standard_normal((len(idx), 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    if upper_only:
        v[:, 2] = np.abs(v[:, 2])
    f = np.asarray(inner_fraction, float)[idx]
    # Radius of a point uniform in volume between f and 1 (unit sphere), then scaled per axis.
    s = np.cbrt(f ** 3 + (1.0 - f ** 3) * rng.random(len(idx)))
    return center[idx] + (v * s[:, None]) * semi[idx], idx


def ellipsoid_shell_volume(semi_axes, inner_fraction, upper_only=False):
    """Volumes (M,) in m^3 of the shells sample_ellipsoid_shell() samples: between the
    ellipsoids of `semi_axes` (M, 3; m) and their copies scaled by `inner_fraction` (M,);
    with upper_only, of the half above the centre."""
    semi = np.asarray(semi_axes, float).reshape(-1, 3)
    v = 4.0 / 3.0 * np.pi * np.prod(semi, axis=1) * (1.0 - np.asarray(inner_fraction, float) ** 3)
    return 0.5 * v if upper_only else v
