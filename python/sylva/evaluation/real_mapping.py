"""``sylva eval real-mapping``: map the real public scans and compare the elevation with
the files' own ground class (LAS class 2), the foundation issue's real-data check.

Per cell holding class-2 points, the reference is the mean z of those points; the error
is the mapped elevation minus that reference (cells where either is unknown are left out).

Stem cells are scored apart: the mapper gives a stem's cells the stem's height (the paper's
"the height of the tree trunk determines the height", so that trunks are obstacles), while
the file's class 2 holds ground returns under and beside stems. A cell is a "stem cell" when
the file's own non-ground points over it form a vertical structure, at least
STEM_MIN_EXTENT_M of z extent between STEM_BAND_M above the cell's class-2 reference, or
when the mapper put a fitted stem on it ("stem" layer); cells within one cell of those are
left out of the trunk-free figures too (a cell a stem covers partly)."""
import json
import os
import sys
import time

import numpy as np

STEM_BAND_M = (0.5, 2.0)
STEM_MIN_EXTENT_M = 1.0


def _dilate(mask):
    out = mask.copy()
    padded = np.pad(mask, 1, mode="constant")
    h, w = mask.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out |= padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
    return out


def _stats(err):
    if err.size == 0:
        return {"cells": 0, "rmse_m": float("nan"), "median_abs_error_m": float("nan"),
                "p95_abs_error_m": float("nan"), "off_by_0_25m_fraction": float("nan")}
    a = np.abs(err)
    return {"cells": int(err.size), "rmse_m": float(np.sqrt(np.mean(err ** 2))),
            "median_abs_error_m": float(np.median(a)), "p95_abs_error_m": float(np.percentile(a, 95)),
            "off_by_0_25m_fraction": float(np.mean(a > 0.25))}

# (file, cell size, points a cell needs, outlier filter): the airborne file has about one
# return per m^2, so its 1 m cells are mapped from single points and the 0.2 m radius
# outlier filter (made for dense handheld clouds, where it removes isolated specks) would
# remove every point; the defaults suit dense MLS/TLS clouds.
CASES = (
    ("lidr_topography.las", 1.0, 1, "none"),
    ("spanner_mls_sparse.las", 0.1, 2, "radius"),
)


def real_data_dir():
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.environ.get("SYLVA_REAL_DATA_DIR", ""),
                  os.path.join(here, "..", "..", "..", "..", "shared", "data", "real"),
                  os.path.join(os.getcwd(), "..", "shared", "data", "real")]
    for c in candidates:
        if c and os.path.isdir(c):
            return os.path.abspath(c)
    return None


def evaluate_file(path, resolution_m, min_points_per_cell=2, outlier_removal="radius"):
    from .. import io, mapping

    cloud = io.read_point_cloud(path)
    cls = np.asarray(cloud.classification)
    if cls.size == 0 or not np.any(cls == 2):
        raise ValueError("{}: no ground class (2) to compare with".format(path))
    config = mapping.MapPipelineConfig()
    config.elevation.resolution_m = resolution_m
    config.elevation.min_points_per_cell = min_points_per_cell
    config.elevation.min_cluster_size = min(config.elevation.min_cluster_size, min_points_per_cell)
    config.elevation.outlier_removal = outlier_removal
    t0 = time.monotonic()
    result = mapping.MapPipeline(config).run(cloud)
    seconds = time.monotonic() - t0
    grid = result.map
    xyz = np.asarray(cloud.xyz)[cls == 2] + np.asarray(cloud.origin)[None, :] - np.asarray(grid.geo_origin)[None, :]
    ix = np.floor((xyz[:, 0] - grid.min_corner[0]) / grid.resolution).astype(np.int64)
    iy = np.floor((xyz[:, 1] - grid.min_corner[1]) / grid.resolution).astype(np.int64)
    ok = (ix >= 0) & (iy >= 0) & (ix < grid.cells_x) & (iy < grid.cells_y)
    flat = iy[ok] * grid.cells_x + ix[ok]
    sums = np.bincount(flat, weights=xyz[ok, 2], minlength=grid.cells_x * grid.cells_y)
    counts = np.bincount(flat, minlength=grid.cells_x * grid.cells_y)
    ref = np.full(counts.shape, np.nan)
    ref[counts > 0] = sums[counts > 0] / counts[counts > 0]
    elev = np.asarray(grid["elevation"], dtype=np.float64).ravel()
    both = np.isfinite(ref) & np.isfinite(elev)
    err = elev[both] - ref[both]
    if err.size == 0:
        raise ValueError("{}: no cell has both a mapped elevation and ground points".format(path))
    # Vertical structures over the reference ground, from the file's non-ground points.
    other = np.asarray(cloud.xyz)[cls != 2] + np.asarray(cloud.origin)[None, :] - np.asarray(grid.geo_origin)[None, :]
    ox = np.floor((other[:, 0] - grid.min_corner[0]) / grid.resolution).astype(np.int64)
    oy = np.floor((other[:, 1] - grid.min_corner[1]) / grid.resolution).astype(np.int64)
    ok_o = (ox >= 0) & (oy >= 0) & (ox < grid.cells_x) & (oy < grid.cells_y)
    oflat = oy[ok_o] * grid.cells_x + ox[ok_o]
    oz = other[ok_o, 2]
    h = oz - ref[oflat]
    band = np.isfinite(h) & (h >= STEM_BAND_M[0]) & (h <= STEM_BAND_M[1])
    ncell = grid.cells_x * grid.cells_y
    zmax = np.full(ncell, -np.inf)
    zmin = np.full(ncell, np.inf)
    np.maximum.at(zmax, oflat[band], oz[band])
    np.minimum.at(zmin, oflat[band], oz[band])
    vertical = (zmax - zmin) >= STEM_MIN_EXTENT_M
    if grid.has("stem"):
        vertical |= np.asarray(grid["stem"]).ravel() > 0.5
    stem_zone = _dilate(vertical.reshape(grid.cells_y, grid.cells_x)).ravel()
    trunk_free = both & ~stem_zone
    stem_cells = both & stem_zone
    return {
        "file": os.path.basename(path), "points": len(cloud), "ground_points": int(np.sum(cls == 2)),
        "resolution_m": resolution_m, "cells": grid.cells_x * grid.cells_y, "cells_compared": int(both.sum()),
        "rmse_m": float(np.sqrt(np.mean(err ** 2))), "mean_error_m": float(np.mean(err)),
        "median_abs_error_m": float(np.median(np.abs(err))), "p95_abs_error_m": float(np.percentile(np.abs(err), 95)),
        "trunk_free": _stats(elev[trunk_free] - ref[trunk_free]),
        "stem_zone": _stats(elev[stem_cells] - ref[stem_cells]),
        "stems_fitted": int(result.elevation.stems_fitted),
        "filled_cells": int(result.filled_cells),
        "map_seconds": seconds,
    }


def _run(args):
    data = args.data or real_data_dir()
    if not data:
        raise OSError("real data folder not found: pass --data or set SYLVA_REAL_DATA_DIR (../shared/data/real)")
    results = []
    for name, res, min_points, outliers in CASES:
        print("sylva eval real-mapping:", name, "at", res, "m", file=sys.stderr, flush=True)
        results.append(evaluate_file(os.path.join(data, name), res, min_points, outliers))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)
    print(json.dumps(results, indent=2))
    return {"cases": results}


def register(subparsers):
    p = subparsers.add_parser("real-mapping", help="elevation vs the ground class of the real public scans")
    p.add_argument("--json", help="write the figures to this file")
    p.add_argument("--quick", action="store_true", help="(same as the full run: two small files)")
    p.add_argument("--data", help="folder with the real scans (default ../shared/data/real)")
    p.set_defaults(func=_run)
