"""The stand model's terrain: a height function z = h(x, y) evaluated exactly at any point.

h(x, y) = plane (slope and azimuth)
        + valley: a parabolic trough across the fall line, `valley_depth_m` deep at the border
        + relief: value noise (uniform cubic B-spline through a random lattice), octaves of
          wavelength L, L/2, L/4 with amplitudes A, A/2, A/4 (A = RMS height of the first)
        + pit-and-mound pairs (windthrow microrelief): biweight bumps a (1 - (d/R)^2)^2
        + wheel ruts along the skid trail: two biweight furrows beside its centre line

The modelling choices differ on purpose from sylva::sim's terrain (plane + sum of sine waves +
cosine ditches): a lattice spline has no single wavelength or direction, and the microrelief is
local (compact bumps), as windthrow and machine traffic leave it. Coordinates are the stand's
local frame: x in [0, size_x], y in [0, size_y]; h is 0 at the stand centre before the
microrelief.
"""
import numpy as np


def _bspline_weights(t):
    """Uniform cubic B-spline weights of the 4 lattice nodes around a point at fraction t
    (shape (N,)) -> (N, 4) and their derivatives d/dt."""
    t2, t3 = t * t, t * t * t
    w = np.stack([(1 - t) ** 3 / 6.0, (3 * t3 - 6 * t2 + 4) / 6.0, (-3 * t3 + 3 * t2 + 3 * t + 1) / 6.0, t3 / 6.0],
                 axis=1)
    dw = np.stack([-(1 - t) ** 2 / 2.0, (3 * t2 - 4 * t) / 2.0, (-3 * t2 + 2 * t + 1) / 2.0, t2 / 2.0], axis=1)
    return w, dw


def _bspline_rms_gain():
    """RMS of a cubic B-spline through i.i.d. unit-variance lattice values (2-D, averaged over
    the cell): the lattice is scaled by its inverse so that an octave's amplitude is its RMS."""
    t = (np.arange(1000) + 0.5) / 1000.0
    w, _ = _bspline_weights(t)
    return float(np.mean(np.sum(w * w, axis=1)))  # 1-D mean of sum w^2; 2-D gain is its square


_GAIN_1D = _bspline_rms_gain()


class LatticeOctave:
    """One octave of value noise: values on a square lattice of `spacing_m` covering the
    stand plus a margin, interpolated with a uniform cubic B-spline (C2 smooth)."""

    def __init__(self, rng, spacing_m, amplitude_m, size_xy, margin_m):
        self.spacing = float(spacing_m)
        self.x0 = -margin_m - 2 * self.spacing
        self.y0 = -margin_m - 2 * self.spacing
        nx = int(np.ceil((size_xy[0] + 2 * margin_m) / self.spacing)) + 6
        ny = int(np.ceil((size_xy[1] + 2 * margin_m) / self.spacing)) + 6
        self.values = rng.standard_normal((ny, nx)) * (amplitude_m / _GAIN_1D)

    @classmethod
    def from_dict(cls, d):
        """The octave of dict `d` as to_dict() writes it (KeyError for a missing key)."""
        o = cls.__new__(cls)
        o.spacing, o.x0, o.y0 = float(d["spacing_m"]), float(d["x0"]), float(d["y0"])
        o.values = np.asarray(d["values"], dtype=np.float64)
        return o

    def to_dict(self):
        """The lattice as a JSON-ready dict: spacing_m, its first node x0, y0 (m, stand
        frame) and the values (m, rounded to 1e-6 m), rows along y."""
        return {"spacing_m": self.spacing, "x0": self.x0, "y0": self.y0, "values": self.values.round(6).tolist()}

    def evaluate(self, x, y, gradient=False):
        """The octave's height (m) at the points x, y (1-D arrays of equal length; m, stand
        frame), and with `gradient` also its derivatives d/dx, d/dy: (h, gx, gy). Points
        beyond the lattice extrapolate the spline of its border cells."""
        u = (x - self.x0) / self.spacing
        v = (y - self.y0) / self.spacing
        ny, nx = self.values.shape
        iu = np.clip(np.floor(u).astype(np.int64), 1, nx - 3)
        iv = np.clip(np.floor(v).astype(np.int64), 1, ny - 3)
        wu, dwu = _bspline_weights(u - iu)
        wv, dwv = _bspline_weights(v - iv)
        h = np.zeros_like(u)
        gx = np.zeros_like(u) if gradient else None
        gy = np.zeros_like(u) if gradient else None
        flat = self.values.ravel()
        for b in range(4):
            row = (iv - 1 + b) * nx
            # Interpolate along x for this lattice row first (4 gathers), then weight by y.
            along = np.zeros_like(u)
            dalong = np.zeros_like(u) if gradient else None
            for a in range(4):
                val = flat[row + iu - 1 + a]
                along += wu[:, a] * val
                if gradient:
                    dalong += dwu[:, a] * val
            h += wv[:, b] * along
            if gradient:
                gx += wv[:, b] * dalong
                gy += dwv[:, b] * along
        if gradient:
            return h, gx / self.spacing, gy / self.spacing
        return h


def biweight(d2, r):
    """(1 - d^2/r^2)^2 inside r, 0 outside: a C1 bump of compact support."""
    q = np.clip(1.0 - d2 / (r * r), 0.0, None)
    return q * q


class Terrain:
    """Height function of the stand's ground, in the stand's local frame (x, y, h in m).
    Build with Terrain.generate(), read with from_dict(); evaluate with height()."""

    def __init__(self):
        self.center = np.zeros(2)
        self.slope = np.zeros(2)          # dh/dx, dh/dy of the plane
        self.valley_axis = np.array([1.0, 0.0])  # unit vector across which the trough curves
        self.valley_curvature = 0.0       # d2h/ds2 of the trough (1/m)
        self.octaves = []
        self.bumps = np.zeros((0, 4))     # x, y, radius, amplitude (negative: pit)
        self.ruts = []                    # dicts: point, direction, offset, width, depth, half_length
        self.offset = 0.0

    # -- construction --------------------------------------------------------------------
    @classmethod
    def generate(cls, tc, size_xy, rng, trail=None, keep_out=None):
        """A terrain drawn from `rng` (numpy.random.Generator). tc: TerrainConfig. size_xy:
        the stand's extent (m). trail: (point, unit direction, width) of the skid trail or
        None (no ruts). keep_out: (N, 3) discs (x, y, radius; m) where no pit or mound is
        placed (tree bases). The height is 0 at the stand centre."""
        t = cls()
        size = np.asarray(size_xy, dtype=np.float64)
        t.center = 0.5 * size
        az = np.radians(tc.slope_azimuth_deg) if tc.slope_azimuth_deg is not None else rng.uniform(0, 2 * np.pi)
        t.slope = tc.slope_percent / 100.0 * np.array([np.cos(az), np.sin(az)])
        # The trough runs along the fall line, so its curvature is across it.
        t.valley_axis = np.array([-np.sin(az), np.cos(az)])
        half = 0.5 * float(np.hypot(*size))
        t.valley_curvature = 2.0 * tc.valley_depth_m / (half * half) if half > 0 else 0.0
        margin = 10.0
        lam = tc.relief_wavelength_m
        for k in range(tc.relief_octaves):
            t.octaves.append(LatticeOctave(rng, 0.5 * lam / 2 ** k, tc.relief_rms_m / 2 ** k, size, margin))
        t.bumps = _pit_mound_pairs(tc, size, rng, keep_out)
        if trail is not None and tc.rut_depth_m > 0:
            point, direction, width = trail
            for side in (-1.0, 1.0):
                t.ruts.append({"point": np.asarray(point, float), "direction": np.asarray(direction, float),
                               "offset": side * tc.rut_spacing_m / 2.0, "width": tc.rut_width_m,
                               "depth": tc.rut_depth_m * rng.uniform(0.6, 1.0)})
        t.offset = 0.0
        t.offset = float(t._raw(np.array([t.center[0]]), np.array([t.center[1]]))[0])
        return t

    # -- evaluation ----------------------------------------------------------------------
    def _raw(self, x, y, gradient=False):
        dx, dy = x - self.center[0], y - self.center[1]
        h = self.slope[0] * dx + self.slope[1] * dy
        s = self.valley_axis[0] * dx + self.valley_axis[1] * dy
        h = h + 0.5 * self.valley_curvature * s * s
        if gradient:
            gx = np.full_like(h, self.slope[0]) + self.valley_curvature * s * self.valley_axis[0]
            gy = np.full_like(h, self.slope[1]) + self.valley_curvature * s * self.valley_axis[1]
        for o in self.octaves:
            if gradient:
                v, ox, oy = o.evaluate(x, y, gradient=True)
                h, gx, gy = h + v, gx + ox, gy + oy
            else:
                h = h + o.evaluate(x, y)
        if len(self.bumps):
            if gradient:
                bh, bx, by = self._bumps(x, y, gradient=True)
                h, gx, gy = h + bh, gx + bx, gy + by
            else:
                h = h + self._bumps(x, y)
        for r in self.ruts:
            if gradient:
                rh, rx, ry = self._rut(r, x, y, gradient=True)
                h, gx, gy = h + rh, gx + rx, gy + ry
            else:
                h = h + self._rut(r, x, y)
        if gradient:
            return h, gx, gy
        return h

    def height(self, x, y):
        """Terrain height at x, y (scalars or arrays, stand frame)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        shape = np.broadcast(x, y).shape
        xf, yf = np.broadcast_to(x, shape).ravel(), np.broadcast_to(y, shape).ravel()
        return (self._raw(xf, yf) - self.offset).reshape(shape)

    def height_and_gradient(self, x, y):
        """(h, dh/dx, dh/dy) at x, y (flattened to 1-D; m, stand frame): the height as
        height() gives it and its exact gradient."""
        x = np.asarray(x, dtype=np.float64).ravel()
        y = np.asarray(y, dtype=np.float64).ravel()
        h, gx, gy = self._raw(x, y, gradient=True)
        return h - self.offset, gx, gy

    def sample_grid(self, x0, y0, resolution_m, nx, ny):
        """Heights at the nodes x0 + i res, y0 + j res; array (ny, nx)."""
        xs = x0 + resolution_m * np.arange(nx)
        ys = y0 + resolution_m * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys)
        return self.height(gx, gy)

    def _bumps(self, x, y, gradient=False):
        """Sum of the biweight bumps; each bump touches only the points in its square (the points
        are bucketed once so that a hundred bumps over a million points stay cheap)."""
        if len(x) * len(self.bumps) <= 200000:
            return self._bumps_direct(x, y, gradient)
        h = np.zeros_like(x)
        gx = np.zeros_like(x) if gradient else None
        gy = np.zeros_like(x) if gradient else None
        cell = max(2.0, float(self.bumps[:, 2].max()) * 2.0)
        kx = np.floor(x / cell).astype(np.int64)
        ky = np.floor(y / cell).astype(np.int64)
        key = kx * 1000003 + ky
        order = np.argsort(key, kind="stable")
        skey = key[order]
        for bx, by, r, a in self.bumps:
            ix0, ix1 = int(np.floor((bx - r) / cell)), int(np.floor((bx + r) / cell))
            iy0, iy1 = int(np.floor((by - r) / cell)), int(np.floor((by + r) / cell))
            for ix in range(ix0, ix1 + 1):
                lo = np.searchsorted(skey, ix * 1000003 + iy0, side="left")
                hi = np.searchsorted(skey, ix * 1000003 + iy1, side="right")
                if hi <= lo:
                    continue
                idx = order[lo:hi]
                ddx, ddy = x[idx] - bx, y[idx] - by
                d2 = ddx * ddx + ddy * ddy
                inside = d2 < r * r
                if not inside.any():
                    continue
                idx, ddx, ddy, d2 = idx[inside], ddx[inside], ddy[inside], d2[inside]
                q = 1.0 - d2 / (r * r)
                h[idx] += a * q * q
                if gradient:
                    g = a * 2.0 * q * (-2.0 / (r * r))
                    gx[idx] += g * ddx
                    gy[idx] += g * ddy
        if gradient:
            return h, gx, gy
        return h

    def _bumps_direct(self, x, y, gradient):
        b = self.bumps
        ddx, ddy = x[:, None] - b[None, :, 0], y[:, None] - b[None, :, 1]
        r2 = b[None, :, 2] ** 2
        q = np.clip(1.0 - (ddx * ddx + ddy * ddy) / r2, 0.0, None)
        h = np.sum(b[None, :, 3] * q * q, axis=1)
        if not gradient:
            return h
        g = b[None, :, 3] * 2.0 * q * (-2.0 / r2)
        return h, np.sum(g * ddx, axis=1), np.sum(g * ddy, axis=1)

    @staticmethod
    def _rut(r, x, y, gradient=False):
        p, d = r["point"], r["direction"]
        n = np.array([-d[1], d[0]])
        s = (x - p[0]) * n[0] + (y - p[1]) * n[1] - r["offset"]
        w = r["width"] / 2.0
        q = np.clip(1.0 - (s / w) ** 2, 0.0, None)
        h = -r["depth"] * q * q
        if gradient:
            g = -r["depth"] * 2.0 * q * (-2.0 * s / (w * w))
            return h, g * n[0], g * n[1]
        return h

    # -- serialisation -------------------------------------------------------------------
    FORMULA = ("h(x,y) = slope . (p - center) + 0.5 * valley_curvature * (valley_axis . (p - center))^2 "
               "+ sum_octaves cubic_bspline(lattice)(x, y) + sum_bumps a (1 - |p - c|^2/R^2)^2 [|p - c| < R] "
               "- sum_ruts depth (1 - (s/(w/2))^2)^2 [|s| < w/2], s = n . (p - point) - offset; - offset_m")

    def to_dict(self):
        """The terrain as a JSON-ready dict (ground_truth.json's ``terrain``): FORMULA and
        every term's parameters, from which from_dict() or any reader rebuilds h(x, y) in the
        stand's local frame."""
        return {
            "formula": self.FORMULA,
            "center": self.center.tolist(), "slope": self.slope.tolist(),
            "valley_axis": self.valley_axis.tolist(), "valley_curvature": self.valley_curvature,
            "octaves": [o.to_dict() for o in self.octaves],
            "bumps": [{"x": float(b[0]), "y": float(b[1]), "radius_m": float(b[2]), "amplitude_m": float(b[3])}
                      for b in self.bumps],
            "ruts": [{"point": r["point"].tolist(), "direction": r["direction"].tolist(), "offset_m": r["offset"],
                      "width_m": r["width"], "depth_m": r["depth"]} for r in self.ruts],
            "offset_m": self.offset,
        }

    @classmethod
    def from_dict(cls, d):
        """The terrain of dict `d` as to_dict() writes it (KeyError for a missing key)."""
        t = cls()
        t.center = np.asarray(d["center"], float)
        t.slope = np.asarray(d["slope"], float)
        t.valley_axis = np.asarray(d["valley_axis"], float)
        t.valley_curvature = float(d["valley_curvature"])
        t.octaves = [LatticeOctave.from_dict(o) for o in d["octaves"]]
        t.bumps = np.array([[b["x"], b["y"], b["radius_m"], b["amplitude_m"]] for b in d["bumps"]],
                           dtype=np.float64).reshape(-1, 4)
        t.ruts = [{"point": np.asarray(r["point"], float), "direction": np.asarray(r["direction"], float),
                   "offset": float(r["offset_m"]), "width": float(r["width_m"]), "depth": float(r["depth_m"])}
                  for r in d["ruts"]]
        t.offset = float(d["offset_m"])
        return t


def _pit_mound_pairs(tc, size, rng, keep_out):
    """Windthrow microrelief: a mound (the root plate's soil) beside the pit it left."""
    n = rng.poisson(tc.pit_mounds_per_ha * size[0] * size[1] / 1e4)
    out = []
    for _ in range(n):
        for _attempt in range(20):
            c = rng.uniform([0, 0], size)
            r = rng.uniform(*tc.mound_radius_m)
            a = rng.uniform(*tc.mound_height_m)
            direction = rng.uniform(0, 2 * np.pi)
            pit = c + 1.1 * r * np.array([np.cos(direction), np.sin(direction)])
            if keep_out is not None and len(keep_out):
                d = np.minimum(np.hypot(keep_out[:, 0] - c[0], keep_out[:, 1] - c[1]),
                               np.hypot(keep_out[:, 0] - pit[0], keep_out[:, 1] - pit[1]))
                if np.any(d < keep_out[:, 2] + r + 0.3):
                    continue
            out.append([c[0], c[1], r, a])
            out.append([pit[0], pit[1], 0.9 * r, -0.7 * a])
            break
    return np.asarray(out, dtype=np.float64).reshape(-1, 4)
