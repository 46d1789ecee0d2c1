"""Stem geometry of the stand model and its sampling.

A stem (a tree's trunk, each branch of a fork, a sapling's stem) is an axis curve::

    A(h) = S + (t h + q h^2, h),  h = height above the stem's start S (vertical),

t the lean (dx/dz, dy/dz at the start) and q a curvature (butt sweep, or a leaning stem
turning back towards the vertical). Its cross-section perpendicular to the axis at h is::

    r(h, th) = R(h) (1 + sum_k a_k cos(k (th - phi_k - w h))) (1 + b e^(-h/lb) g(th)) + bark(h, th)

- R(h) = R_ref ((Z - h)/(Z - h_ref))^c F(h)/F(h_ref): a power taper (c 0.55-0.85 gives the
  ~1 cm/m of stems 20-40 cm thick; sylva::sim uses linear cones) with a butt swell
  F(h) = 1 + f e^(-h/l) (sylva::sim: a linear 15 % flare below 1.3 m);
- harmonics k = 2, 3, 4 (ellipticity and irregular sections, turning slowly with height);
- buttress lobes g(th) = max(0, cos(n (th - phi_b)))^3 dying out with height;
- bark: furrows ``D (2/pi - |sin(m th / 2 + wiggle(h))|)``, zero mean around the section.

The diameter at breast height is twice the mean of r over th (bark furrows have zero mean),
perpendicular to the axis at h = 1.3 m above the stem base.
Stems reach 0.5 m below the terrain and points under the terrain are removed, so the stem
meets sloping and bumpy ground as a real one does.
"""
import numpy as np

from .surfaces import density_factor

G_MEAN = 2.0 / (3.0 * np.pi)   # mean over th of max(0, cos)^3
BIN_M = 0.2                    # sampling bins along h


class StemTable:
    """Stems as columns of arrays (one row per stem), built with add() and frozen()."""

    FIELDS = ("tree", "kind", "sx", "sy", "sz", "tx", "ty", "qx", "qy", "h_start", "h_end", "r_ref", "h_ref",
              "z_top", "c", "flare", "flare_l", "butt_b", "butt_l", "butt_n", "butt_phi", "a2", "a3", "a4",
              "p2", "p3", "p4", "twist", "bark_d", "bark_m", "bark_phase", "hide_az", "hide_half", "vis",
              "ground_z")

    def __init__(self):
        self.rows = []

    def add(self, **kw):
        """Appends one stem whose FIELDS are given as keywords (the symbols of the module
        docstring: start sx, sy, sz (m, stand frame), lean tx, ty, curvature qx, qy (1/m),
        heights h_start, h_end, h_ref, z_top (m along the axis's z from the start), r_ref
        (m), ...); a field not given is 0, `vis` 1. Returns the stem's row index."""
        row = dict.fromkeys(self.FIELDS, 0.0)
        row["hide_half"] = 0.0
        row["vis"] = 1.0
        row.update(kw)
        self.rows.append(row)
        return len(self.rows) - 1

    def frozen(self, indices=None):
        """Columns of all rows, or of the rows `indices` (then indexed 0..len-1)."""
        rows = self.rows if indices is None else [self.rows[i] for i in indices]
        out = {k: np.array([r[k] for r in rows], dtype=np.float64) for k in self.FIELDS if k != "kind"}
        out["kind"] = np.array([r["kind"] for r in rows], dtype=object)
        out["tree"] = out["tree"].astype(np.int64)
        out["butt_n"] = out["butt_n"].astype(np.int64)
        out["bark_m"] = out["bark_m"].astype(np.int64)
        return out


def profile_radius(s, h, idx=None):
    """R(h) of stems idx (all when None) at heights h."""
    g = (lambda k: s[k]) if idx is None else (lambda k: s[k][idx])
    z_top, h_ref, c = g("z_top"), g("h_ref"), g("c")
    hc = np.clip(h, 0.0, None)
    rel = np.clip((z_top - hc) / (z_top - h_ref), 0.0, None)
    flare = 1.0 + g("flare") * np.exp(-hc / np.maximum(g("flare_l"), 1e-6))
    flare_ref = 1.0 + g("flare") * np.exp(-np.clip(h_ref, 0.0, None) / np.maximum(g("flare_l"), 1e-6))
    return g("r_ref") * rel ** c * flare / flare_ref


def buttress_amplitude(s, h, idx):
    """b e^(-h/lb): the relative height of the buttress lobes of stems `idx` of the frozen
    table `s` at heights `h` (m above each stem's start); 0 for a stem without buttresses."""
    return s["butt_b"][idx] * np.exp(-np.clip(h, 0.0, None) / np.maximum(s["butt_l"][idx], 1e-6))


def section_radius(s, idx, h, th):
    """r(h, th) without bark."""
    harm = 1.0 + (s["a2"][idx] * np.cos(2 * (th - s["p2"][idx] - s["twist"][idx] * h))
                  + s["a3"][idx] * np.cos(3 * (th - s["p3"][idx] - s["twist"][idx] * h))
                  + s["a4"][idx] * np.cos(4 * (th - s["p4"][idx] - s["twist"][idx] * h)))
    lobe = np.clip(np.cos(s["butt_n"][idx] * (th - s["butt_phi"][idx])), 0.0, None) ** 3
    return profile_radius(s, h, idx) * harm * (1.0 + buttress_amplitude(s, h, idx) * lobe)


def bark_offset(s, idx, h, th):
    """The bark term of r(h, th) (m) of stems `idx` at heights `h` (m) and section angles `th`
    (rad): furrows of depth bark_d (deeper near the butt) with zero mean around the section."""
    d = s["bark_d"][idx] * (0.4 + 0.6 * np.exp(-np.clip(h, 0.0, None) / 4.0))
    wiggle = 0.4 * np.sin(h / 0.5 + s["bark_phase"][idx])
    return d * (2.0 / np.pi - np.abs(np.sin(0.5 * s["bark_m"][idx] * th + wiggle)))


def mean_diameter(s, idx, h):
    """Diameter (twice the mean section radius) of stems idx at heights h: the DBH at 1.3 m."""
    return 2.0 * profile_radius(s, h, idx) * (1.0 + buttress_amplitude(s, h, idx) * G_MEAN)


def axis_point(s, idx, h):
    """A(h): points (..., 3) on the axis of stems `idx` of the frozen table `s` at heights
    `h` (m above each stem's start), in the stand's local frame (m)."""
    x = s["sx"][idx] + s["tx"][idx] * h + s["qx"][idx] * h * h
    y = s["sy"][idx] + s["ty"][idx] * h + s["qy"][idx] * h * h
    return np.stack([x, y, s["sz"][idx] + h], axis=-1)


def axis_tangent(s, idx, h):
    """Unit tangents (..., 3) of the axis of stems `idx` at heights `h` (m), pointing up."""
    d = np.stack([s["tx"][idx] + 2 * s["qx"][idx] * h, s["ty"][idx] + 2 * s["qy"][idx] * h, np.ones_like(h)], axis=-1)
    return d / np.linalg.norm(d, axis=-1)[..., None]


def section_frame(d):
    """e1, e2 perpendicular to the (near-vertical) tangent d: e1 is +x made perpendicular."""
    e1 = np.zeros_like(d)
    e1[..., 0] = 1.0
    e1 = e1 - np.sum(e1 * d, axis=-1)[..., None] * d
    e1 /= np.linalg.norm(e1, axis=-1)[..., None]
    return e1, np.cross(d, e1)


def sample_stems(rng, s, points_per_m2, halving_height_m):
    """Points on every stem of the table; returns (xyz (N, 3), stem index (N,), h (N,)).
    Rejection sampling against a per-bin bound of r gives density uniform by area."""
    n_stems = len(s["sx"])
    if n_stems == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0)
    nb = np.ceil((s["h_end"] - s["h_start"]) / BIN_M).astype(np.int64)
    sid = np.repeat(np.arange(n_stems), nb)
    first = np.repeat(np.cumsum(nb) - nb, nb)
    h_lo = s["h_start"][sid] + (np.arange(len(sid)) - first) * BIN_M
    h_hi = np.minimum(h_lo + BIN_M, s["h_end"][sid])
    h_mid = 0.5 * (h_lo + h_hi)
    bound = (profile_radius(s, h_lo, sid) * (1.0 + s["a2"][sid] + s["a3"][sid] + s["a4"][sid])
             * (1.0 + buttress_amplitude(s, h_lo, sid)) + s["bark_d"][sid])
    tan = np.hypot(s["tx"][sid] + 2 * s["qx"][sid] * h_mid, s["ty"][sid] + 2 * s["qy"][sid] * h_mid)
    stretch = np.sqrt(1.0 + tan * tan)  # axis length per metre of h
    height_above_ground = s["sz"][sid] - s["ground_z"][sid] + h_mid
    dens = points_per_m2 * density_factor(height_above_ground, halving_height_m) * s["vis"][sid]
    expected = 2.0 * np.pi * bound * (h_hi - h_lo) * stretch * dens
    n = rng.poisson(np.clip(expected, 0.0, None))
    b = np.repeat(np.arange(len(sid)), n)
    idx = sid[b]
    h = h_lo[b] + rng.random(len(b)) * (h_hi[b] - h_lo[b])
    th = rng.uniform(0.0, 2.0 * np.pi, len(b))
    r = section_radius(s, idx, h, th) + bark_offset(s, idx, h, th)
    keep = rng.random(len(b)) * bound[b] < r
    idx, h, th, r = idx[keep], h[keep], th[keep], r[keep]
    d = axis_tangent(s, idx, h)
    e1, e2 = section_frame(d)
    radial = np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2
    p = axis_point(s, idx, h) + r[:, None] * radial
    # One-sided scanning: a sector (world azimuth) of some stems is never seen.
    hidden = s["hide_half"][idx] > 0
    if hidden.any():
        az = np.arctan2(radial[:, 1], radial[:, 0])
        off = np.abs(np.angle(np.exp(1j * (az - s["hide_az"][idx]))))
        drop = hidden & (off < s["hide_half"][idx])
        p, idx, h = p[~drop], idx[~drop], h[~drop]
    return p, idx, h


def distance_to_axis(s, idx, xyz, iterations=3):
    """Distance of points from the axis of stems idx (perpendicular to the axis), found by a
    few fixed-point steps on h; returns (distance, h of the foot point)."""
    h = xyz[:, 2] - s["sz"][idx]
    for _ in range(iterations):
        a = axis_point(s, idx, h)
        d = axis_tangent(s, idx, h)
        # Moving by l along the axis changes h by l d_z (dA/dh has unit z component).
        h = h + np.sum((xyz - a) * d, axis=1) * d[:, 2]
    a = axis_point(s, idx, h)
    d = axis_tangent(s, idx, h)
    v = xyz - a
    v -= np.sum(v * d, axis=1)[:, None] * d
    return np.linalg.norm(v, axis=1), h
