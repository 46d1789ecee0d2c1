"""Who stands where: tree positions, species, sizes and forms of the stand model.

- Positions: a mixture of clumps (Thomas process: offspring Gaussian around parents) and
  complete spatial randomness, thinned by a size-dependent hard core (Matern type II with
  the larger tree arriving first: d_ij >= 0.6 (dbh_i + dbh_j) + 0.4 m), then cut to the
  requested count. sylva::sim instead draws uniform positions with a fixed gap.
- DBH: dbh_min + Weibull(shape, scale), capped (sylva::sim: uniform radius).
- Height: Naslund's height curve h = 1.3 + D^2 / (a + b D)^2 (D in cm) with a lognormal
  residual (sylva::sim: linear in the radius).
- Forms: lean (Rayleigh angle, a few strongly leaning), butt sweep / straightening,
  forks above and below breast height, snags, buttresses, low crowns.
"""
import dataclasses

import numpy as np

# Naslund parameters (a, b) giving ~23 m at 30 cm and ~30 m at 60 cm for conifers (spruce /
# fir of Swiss yield tables) and slightly shorter broadleaves (beech).
NASLUND = {"conifer": (1.6, 0.16), "broadleaf": (1.4, 0.17)}
#: Margin around the plot where trees are also grown, so that crowns and stems reach over the
#: border as in a real plot cut from a stand (points outside the plot are dropped).
BUFFER_M = 6.0


@dataclasses.dataclass
class TreeSpec:
    """One tree as grow_trees() draws it, before its geometry is built (tree_geometry):
    position in the stand's local frame (m), species, size and form. Heights are metres
    above the tree's base."""

    id: int               #: index of the tree in the stand (its points' object id)
    x: float              #: stem base x (m, local frame)
    y: float              #: stem base y (m, local frame)
    species: str          #: conifer | broadleaf
    dbh_m: float          #: over bark at 1.3 m (a low fork: the parent's nominal size)
    height_m: float       #: total height (m)
    form: str             #: single | fork | low_fork | snag
    lean_rad: float       #: lean of the stem from the vertical at its base (rad)
    lean_azimuth_rad: float  #: direction the stem leans to, counter-clockwise from +x (rad)
    crown_base_m: float   #: height of the lowest live branches (m)
    crown_radius_m: float  #: horizontal radius of the crown envelope (m)
    buttressed: bool      #: strongly flared base with buttress lobes
    dead_branches: bool   #: dead branch stubs below the live crown
    fork_height_m: float = float("nan")    #: forks: height of the fork (m); NaN otherwise
    break_height_m: float = float("nan")   #: snags: top of the broken stem (m); NaN otherwise


def trail_geometry(config, rng):
    """(point, unit direction, width) of the skid trail, or None."""
    if config.trail_width_m <= 0:
        return None
    angle = rng.uniform(0.0, np.pi)
    centre = np.array([config.size_x_m, config.size_y_m]) * 0.5 + rng.uniform(-0.15, 0.15, 2) * np.array(
        [config.size_x_m, config.size_y_m])
    return centre, np.array([np.cos(angle), np.sin(angle)]), float(config.trail_width_m)


def distance_to_trail(xy, trail):
    """Distance (m) of the points `xy` (..., 2; local frame) from the centre line of the
    skid trail `trail` ((point, unit direction, width) as trail_geometry() gives), an array
    of the points' shape without the last axis."""
    p, d, _w = trail
    n = np.array([-d[1], d[0]])
    return np.abs((np.asarray(xy)[..., 0] - p[0]) * n[0] + (np.asarray(xy)[..., 1] - p[1]) * n[1])


def _candidate_positions(config, rng, n, lo, hi):
    n_clump = rng.binomial(n, config.clustering)
    pts = [rng.uniform(lo, hi, (n - n_clump, 2))]
    if n_clump:
        per_clump = 6.0
        parents = rng.uniform(lo, hi, (max(1, int(round(n_clump / per_clump))), 2))
        which = rng.integers(0, len(parents), n_clump)
        pts.append(parents[which] + rng.normal(0.0, 2.5, (n_clump, 2)))
    p = np.concatenate(pts)
    return p[np.all((p >= lo) & (p <= hi), axis=1)]


def draw_dbh(config, rng, n):
    """`n` diameters at breast height (m): config.dbh_min_m plus a Weibull draw of
    config.dbh_weibull_shape and config.dbh_weibull_scale_m, capped at config.dbh_max_m
    (`config`: StandConfig; `rng`: numpy.random.Generator)."""
    d = config.dbh_min_m + config.dbh_weibull_scale_m * rng.weibull(config.dbh_weibull_shape, n)
    return np.minimum(d, config.dbh_max_m)


def naslund_height(species, dbh_m, rng):
    """Tree height (m) for a DBH of `dbh_m` (m): Naslund's curve h = 1.3 + D^2 / (a + b D)^2
    (D in cm, (a, b) = NASLUND[species]) times a lognormal residual (sigma 0.08) drawn from
    `rng`. KeyError for a species other than "conifer" or "broadleaf"."""
    a, b = NASLUND[species]
    d_cm = 100.0 * dbh_m
    return 1.3 + d_cm ** 2 / (a + b * d_cm) ** 2 * float(np.exp(rng.normal(0.0, 0.08)))


def grow_trees(config, rng, trail):
    """The trees of the plot and its buffer, as TreeSpec, largest first."""
    lo = np.array([-BUFFER_M, -BUFFER_M])
    hi = np.array([config.size_x_m + BUFFER_M, config.size_y_m + BUFFER_M])
    area_ha = float(np.prod(hi - lo)) / 1e4
    target = rng.poisson(config.trees_per_ha * area_ha)
    cand = _candidate_positions(config, rng, int(target * 3.0) + 10, lo, hi)
    dbh = draw_dbh(config, rng, len(cand))
    order = np.argsort(-dbh, kind="stable")
    cand, dbh = cand[order], dbh[order]
    keep = []
    # Hard core on a bucket grid: each candidate checks the kept trees of its 3 x 3 buckets.
    cell = 0.6 * 2 * config.dbh_max_m + 0.4
    buckets = {}
    for i, (p, d) in enumerate(zip(cand, dbh)):
        if trail is not None and distance_to_trail(p, trail) < 0.5 * trail[2] + 0.6 * d + 0.3:
            continue
        kx, ky = int(np.floor(p[0] / cell)), int(np.floor(p[1] / cell))
        ok = True
        for bx in (kx - 1, kx, kx + 1):
            for by in (ky - 1, ky, ky + 1):
                for j in buckets.get((bx, by), ()):
                    if np.hypot(*(cand[j] - p)) < 0.6 * (d + dbh[j]) + 0.4:
                        ok = False
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            keep.append(i)
            buckets.setdefault((kx, ky), []).append(i)
    # The survivors are a random subset of the requested size (not the largest ones).
    if len(keep) > target:
        keep = sorted(rng.choice(keep, size=target, replace=False))
    trees = []
    for k, i in enumerate(keep):
        trees.append(_tree_form(config, rng, k, cand[i], dbh[i]))
    return trees


def _tree_form(config, rng, k, p, dbh):
    species = "conifer" if rng.random() < config.conifer_share else "broadleaf"
    height = naslund_height(species, dbh, rng)
    if rng.random() < config.strong_lean_share:
        lean = np.radians(rng.uniform(8.0, 20.0))
    else:
        lean = np.radians(min(15.0, rng.rayleigh(config.lean_deg_rms / np.sqrt(2.0))))
    form = "single"
    u = rng.random()
    if u < config.snag_share:
        form = "snag"
    elif u < config.snag_share + config.low_fork_share:
        form = "low_fork"
    elif u < config.snag_share + config.low_fork_share + config.fork_share:
        form = "fork"
    if rng.random() < config.low_crown_share:
        crown_base = rng.uniform(0.5, 2.5)
    elif species == "conifer":
        crown_base = height * rng.uniform(0.3, 0.6)
    else:
        crown_base = height * rng.uniform(0.35, 0.6)
    if species == "conifer":
        crown_r = (0.9 + 5.0 * dbh) * rng.uniform(0.8, 1.2)
    else:
        crown_r = (1.2 + 8.0 * dbh) * rng.uniform(0.8, 1.2)
    t = TreeSpec(id=k, x=float(p[0]), y=float(p[1]), species=species, dbh_m=float(dbh), height_m=float(height),
                 form=form, lean_rad=float(lean), lean_azimuth_rad=float(rng.uniform(-np.pi, np.pi)),
                 crown_base_m=float(min(crown_base, 0.9 * height)), crown_radius_m=float(min(crown_r, 7.0)),
                 buttressed=bool(dbh >= 0.25 and rng.random() < config.buttress_share),
                 dead_branches=bool(species == "conifer" and rng.random() < config.dead_branch_share))
    if form == "fork":
        top = 0.6 if species == "broadleaf" else 0.7
        t.fork_height_m = float(rng.uniform(2.0, max(2.5, top * height)))
    elif form == "low_fork":
        t.fork_height_m = float(rng.uniform(0.3, 1.0))
    elif form == "snag":
        t.break_height_m = float(rng.uniform(3.0, max(3.5, 0.6 * height)))
        t.dead_branches = True
    return t
