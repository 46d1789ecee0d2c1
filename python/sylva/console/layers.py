"""Pictures of the map layers for the page: RGBA PNG images, one pixel per cell, north up
(the page lays them over the map extent in metres). Colours only; the values come from the
map the library computed.

- elevation: grey from the lowest to the highest ground, shaded by a hillshade (light from
  the north-west, 45 deg up) so relief reads at a glance;
- traversability: red (0) to green (1);
- occupancy / drive_occupancy: obstacles dark, free cells clear, unknown cells grey;
- high: cells with returns more than 2 m above the ground (max_z - elevation) in yellow:
  trunks and canopy, the operator's view of where the trees stand.
"""
import io

import numpy as np

#: Layer pictures the console offers: name -> (title, map layers needed).
PICTURES = {
    "elevation": ("Elevation (hillshade)", ("elevation",)),
    "traversability": ("Traversability", ("traversability",)),
    "occupancy": ("Occupancy", ("occupancy",)),
    "drive_occupancy": ("Occupancy with trunks (planning)", ("drive_occupancy",)),
    "high": ("Higher than 2 m", ("elevation", "max_z")),
}

#: Height above the ground from which a return counts as "high" (the paper's GUI shows
#: everything higher than 2 m in yellow: trunks and canopy).
HIGH_ABOVE_GROUND_M = 2.0


def available(grid):
    """Names of the pictures of PICTURES that `grid` (a sylva.mapping.GridMap) can show: those
    whose needed layers it has, in the order of PICTURES."""
    return [name for name, (_, need) in PICTURES.items() if all(grid.has(n) for n in need)]


def hillshade(z, resolution_m, azimuth_deg=315.0, altitude_deg=45.0):
    """Lambertian shading of a height field (rows = +y) in [0, 1]; NaN where z is NaN."""
    zf = np.where(np.isfinite(z), z, np.nanmean(z) if np.isfinite(z).any() else 0.0)
    dzdy, dzdx = np.gradient(zf, resolution_m)
    az, alt = np.radians(azimuth_deg), np.radians(altitude_deg)
    # Light direction in map axes (x east, y north), azimuth clockwise from north.
    lx, ly, lz = np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt)
    norm = np.sqrt(dzdx ** 2 + dzdy ** 2 + 1.0)
    shade = (-dzdx * lx - dzdy * ly + lz) / norm
    return np.clip(shade, 0.0, 1.0)


def _rgba(grid, name):
    shape = (grid.cells_y, grid.cells_x)
    out = np.zeros(shape + (4,), np.uint8)
    if name == "elevation":
        z = np.asarray(grid["elevation"], float)
        ok = np.isfinite(z)
        if ok.any():
            lo, hi = np.percentile(z[ok], [1, 99])
            g = np.clip((z - lo) / max(hi - lo, 1e-6), 0, 1)
            v = (0.3 + 0.7 * np.where(ok, g, 0)) * (0.35 + 0.65 * hillshade(z, grid.resolution))
            v = np.clip(v * 255, 0, 255).astype(np.uint8)
            out[..., 0] = out[..., 1] = out[..., 2] = v
            out[..., 3] = np.where(ok, 255, 0)
    elif name == "traversability":
        t = np.asarray(grid["traversability"], float)
        ok = np.isfinite(t)
        tt = np.clip(np.where(ok, t, 0), 0, 1)
        out[..., 0] = (220 * (1 - tt)).astype(np.uint8)
        out[..., 1] = (60 + 160 * tt).astype(np.uint8)
        out[..., 2] = 40
        out[..., 3] = np.where(ok, 200, 0)
    elif name in ("occupancy", "drive_occupancy"):
        o = np.asarray(grid[name], float)
        unknown = ~np.isfinite(o)
        obstacle = np.isfinite(o) & (o >= 0.5)
        out[obstacle] = (30, 20, 60, 230)
        out[unknown] = (128, 128, 128, 120)
    elif name == "high":
        h = np.asarray(grid["max_z"], float) - np.asarray(grid["elevation"], float)
        high = np.isfinite(h) & (h > HIGH_ABOVE_GROUND_M)
        out[high] = (255, 215, 0, 210)
    else:
        raise ValueError("no picture '{}' (one of {})".format(name, ", ".join(PICTURES)))
    return out[::-1]  # north up: image row 0 is the largest y


def render_png(grid, name):
    """The picture of layer `name` as PNG bytes."""
    from PIL import Image

    if name not in available(grid):
        raise ValueError("the map has no picture '{}' (available: {})".format(name, ", ".join(available(grid))))
    buf = io.BytesIO()
    Image.fromarray(_rgba(grid, name), "RGBA").save(buf, "PNG", compress_level=1)
    return buf.getvalue()


def layer_stats(grid, name):
    """Cells obstacle / free / unknown of an occupancy layer."""
    o = np.asarray(grid[name], float)
    known = np.isfinite(o)
    return {"obstacle": int((known & (o >= 0.5)).sum()), "free": int((known & (o < 0.5)).sum()),
            "unknown": int((~known).sum())}
