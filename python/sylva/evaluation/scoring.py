"""Scores of a map (``sylva map`` output) and of a stand detection (``sylva detect --mode
stand`` output) against a case's ground truth, the same definitions for every source
(docs/evaluations.md gives them with the reasons):

Detection
  A detection matches the nearest unmatched stem within MATCH_RADIUS_M (greedy, closest pairs
  first; one detection per stem), stems at their position 1.3 m above the ground, detections
  at the CSV's x, y. Stems of confidence "doubtful" (and saplings of the stand model) count
  neither way: a detection matched to one is neither true nor false positive. Recall and
  precision over the other stems; DBH RMSE over the matched ones with a fitted DBH.
Ground
  Ground cells: cells not touched by a solid object's footprint (trunk butts, stumps, logs,
  debris, rocks) nor next to one (8-neighbourhood), holding at least one true ground return,
  inside the stand. Error = the map's `elevation` minus the terrain at the cell centre.
  Inliers are the cells within OUTLIER_M; the inlier RMSE is over them, the outlier share is
  the rest over all ground cells with an elevation.
Trunks
  A stem of DBH >= TRUNK_MIN_DBH_M is an obstacle when the `occupancy` layer marks at least
  half of the cells whose centre lies inside its breast-height circle, and the cell holding
  the circle's centre.
Open ground
  Ground cells at least OPEN_CLEARANCE_M from every solid footprint, outside shrub crowns,
  without any true non-ground return below OPEN_VEGETATION_HEIGHT_M above the terrain in the
  cell or its neighbours, on true slopes up to OPEN_MAX_SLOPE (the HEAP walks 30 %). Free =
  occupancy < 0.5 (unknown is not free).
Reference ground points (real and airborne files: their class 2)
  Per cell the mean z of the class-2 points is the reference; error = elevation - reference,
  over cells outside the stem zone (the map's `stem` cells, the labelled stems' circles, and
  their neighbours): cells under shrubs and low vegetation count. Coverage = share of class-2
  points in cells with an elevation.
"""
import numpy as np

MATCH_RADIUS_M = 0.5
OUTLIER_M = 0.25
TRUNK_MIN_DBH_M = 0.2
OPEN_CLEARANCE_M = 0.6
OPEN_VEGETATION_HEIGHT_M = 2.0
OPEN_MAX_SLOPE = 0.30


# -- grids -------------------------------------------------------------------------------
def cell_centres(grid):
    """x (cells_x,), y (cells_y,) of the cell centres in the cloud's own (file) coordinates."""
    o = np.asarray(grid.geo_origin, dtype=np.float64)
    mc = np.asarray(grid.min_corner, dtype=np.float64)
    res = grid.resolution
    return (o[0] + mc[0] + (np.arange(grid.cells_x) + 0.5) * res,
            o[1] + mc[1] + (np.arange(grid.cells_y) + 0.5) * res)


def cell_of(grid, x, y):
    """Cell indices (ix, iy) of file-frame points and whether they fall inside the grid."""
    o = np.asarray(grid.geo_origin, dtype=np.float64)
    mc = np.asarray(grid.min_corner, dtype=np.float64)
    ix = np.floor((np.asarray(x) - o[0] - mc[0]) / grid.resolution).astype(np.int64)
    iy = np.floor((np.asarray(y) - o[1] - mc[1]) / grid.resolution).astype(np.int64)
    inside = (ix >= 0) & (iy >= 0) & (ix < grid.cells_x) & (iy < grid.cells_y)
    return ix, iy, inside


def elevation_in_file_frame(grid):
    """The `elevation` layer of `grid` (a sylva.mapping.GridMap) as a float64 (cells_y,
    cells_x) array of heights in the cloud's own (file) frame (m; the map's geo_origin z
    added); NaN where the map has no elevation."""
    return np.asarray(grid["elevation"], dtype=np.float64) + float(np.asarray(grid.geo_origin)[2])


def point_counts(grid, x, y):
    """Number of points per cell of `grid`, an int64 (cells_y, cells_x) array, of the points at
    `x`, `y` (arrays, m, file frame); points outside the grid are not counted."""
    ix, iy, ok = cell_of(grid, x, y)
    counts = np.zeros((grid.cells_y, grid.cells_x), dtype=np.int64)
    np.add.at(counts, (iy[ok], ix[ok]), 1)
    return counts


def dilate(mask, radius_cells):
    """Binary dilation with a square of half-width radius_cells (numpy only)."""
    r = int(radius_cells)
    if r <= 0:
        return mask.copy()
    out = mask.copy()
    padded = np.pad(mask, r, mode="constant")
    h, w = mask.shape
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= padded[r + dy:r + dy + h, r + dx:r + dx + w]
    return out


def disc_cells(grid, discs, centres_only=False):
    """Cells whose square a disc (x, y, r) touches (or, with centres_only, whose centre lies
    inside it)."""
    mask = np.zeros((grid.cells_y, grid.cells_x), dtype=bool)
    xs, ys = cell_centres(grid)
    res = grid.resolution
    half = 0.5 * res
    for x, y, r in np.asarray(discs, dtype=np.float64).reshape(-1, 3)[:, :3]:
        i0 = max(0, int(np.floor((x - r - xs[0]) / res)))
        i1 = min(grid.cells_x - 1, int(np.ceil((x + r - xs[0]) / res)))
        j0 = max(0, int(np.floor((y - r - ys[0]) / res)))
        j1 = min(grid.cells_y - 1, int(np.ceil((y + r - ys[0]) / res)))
        if i0 > i1 or j0 > j1:
            continue
        cx, cy = xs[i0:i1 + 1], ys[j0:j1 + 1]
        if centres_only:
            dx, dy = cx - x, cy - y
        else:
            dx = np.maximum(0.0, np.abs(cx - x) - half)
            dy = np.maximum(0.0, np.abs(cy - y) - half)
        mask[j0:j1 + 1, i0:i1 + 1] |= dx[None, :] ** 2 + dy[:, None] ** 2 < r * r
    return mask


def capsule_cells(grid, capsules):
    """Cells a capsule (ax, ay, bx, by, r) touches, as a chain of discs along its axis."""
    discs = []
    for ax, ay, bx, by, r in np.asarray(capsules, dtype=np.float64).reshape(-1, 5):
        n = int(np.ceil(np.hypot(bx - ax, by - ay) / max(min(r, 0.5 * grid.resolution), 1e-3))) + 1
        t = np.linspace(0.0, 1.0, n)
        discs.append(np.column_stack([ax + t * (bx - ax), ay + t * (by - ay), np.full(n, r)]))
    if not discs:
        return np.zeros((grid.cells_y, grid.cells_x), dtype=bool)
    return disc_cells(grid, np.concatenate(discs))


def _rmse(e):
    return float(np.sqrt(np.mean(np.square(e)))) if len(e) else None


def _mean(e):
    return float(np.mean(e)) if len(e) else None


# -- ground against a terrain function ----------------------------------------------------
def score_ground_function(grid, truth):
    """Ground figures of a synthetic case (truth: CaseTruth with terrain_height)."""
    xs, ys = cell_centres(grid)
    gx, gy = np.meshgrid(xs, ys)
    true_z = truth.terrain_height(gx, gy)
    solid = truth.solid_cells(grid)
    inside = truth.inside_cells(grid)
    ground_returns = point_counts(grid, *truth.ground_xy())
    ground = inside & ~dilate(solid, 1) & (ground_returns > 0)
    elevation = elevation_in_file_frame(grid)
    known = ground & np.isfinite(elevation)
    err = (elevation - true_z)[known]
    inlier = np.abs(err) <= OUTLIER_M
    res = grid.resolution
    dzdy, dzdx = np.gradient(true_z, res)
    slope = np.hypot(dzdx, dzdy)
    clearance = dilate(solid, int(np.ceil(OPEN_CLEARANCE_M / res)))
    low_veg = point_counts(grid, *truth.low_vegetation_xy(OPEN_VEGETATION_HEIGHT_M)) > 0
    open_ground = (ground & ~clearance & ~dilate(low_veg, 1) & ~truth.vegetation_cells(grid)
                   & (slope <= OPEN_MAX_SLOPE + 1e-9))
    occupancy = np.asarray(grid["occupancy"], dtype=np.float64)
    free = open_ground & (occupancy < 0.5)
    return {
        "ground_cells": int(ground.sum()),
        "ground_cells_scored": int(known.sum()),
        "ground_known_fraction": float(known.sum() / max(1, ground.sum())),
        "ground_inlier_cells": int(inlier.sum()),
        "ground_inlier_rmse_m": _rmse(err[inlier]),
        "ground_rmse_m": _rmse(err),
        "ground_bias_m": _mean(err),
        "ground_outlier_fraction": float(np.mean(~inlier)) if len(err) else None,
        "ground_median_abs_error_m": float(np.median(np.abs(err))) if len(err) else None,
        "true_slope_max": float(np.max(slope[inside])) if inside.any() else None,
        "open_ground_cells": int(open_ground.sum()),
        "open_ground_free_cells": int(free.sum()),
        "open_ground_free_fraction": float(free.sum() / open_ground.sum()) if open_ground.any() else None,
    }


# -- ground against reference points (class 2) ---------------------------------------------
def stem_zone(grid, stems=None):
    """Cells the map gives a stem (its `stem` layer: there the elevation is the stem's height by
    design) and the labelled stems' breast-height circles, dilated by one cell."""
    zone = np.zeros((grid.cells_y, grid.cells_x), dtype=bool)
    if grid.has("stem"):
        zone |= np.asarray(grid["stem"]) > 0.5
    if stems is not None and len(stems["x"]):
        zone |= disc_cells(grid, np.column_stack([stems["x"], stems["y"], 0.5 * np.nan_to_num(stems["dbh_m"])]))
    return dilate(zone, 1)


def score_ground_points(grid, ground_xyz, stems=None):
    """Map elevation vs the per-cell mean of reference ground points (class 2)."""
    elevation = elevation_in_file_frame(grid)
    ix, iy, ok = cell_of(grid, ground_xyz[:, 0], ground_xyz[:, 1])
    flat = (iy * grid.cells_x + ix)[ok]
    n = grid.cells_x * grid.cells_y
    sums = np.bincount(flat, weights=ground_xyz[ok, 2], minlength=n)
    counts = np.bincount(flat, minlength=n)
    ref = np.full(n, np.nan)
    ref[counts > 0] = sums[counts > 0] / counts[counts > 0]
    ref = ref.reshape(grid.cells_y, grid.cells_x)
    covered_points = int(np.isfinite(elevation.ravel()[flat]).sum())
    zone = stem_zone(grid, stems)
    both = np.isfinite(ref) & np.isfinite(elevation) & ~zone
    err = (elevation - ref)[both]
    inlier = np.abs(err) <= OUTLIER_M
    return {
        "reference_points": int(len(ground_xyz)),
        "reference_points_in_map": int(ok.sum()),
        "reference_points_covered": covered_points,
        "reference_points_covered_fraction": float(covered_points / max(1, len(ground_xyz))),
        "reference_cells": int(np.isfinite(ref).sum()),
        "ground_cells_scored": int(both.sum()),
        "ground_inlier_cells": int(inlier.sum()),
        "ground_rmse_m": _rmse(err),
        "ground_inlier_rmse_m": _rmse(err[inlier]),
        "ground_bias_m": _mean(err),
        "ground_median_abs_error_m": float(np.median(np.abs(err))) if len(err) else None,
        "ground_outlier_fraction": float(np.mean(~inlier)) if len(err) else None,
    }


# -- trunks as obstacles ------------------------------------------------------------------
def score_trunks(grid, stems, min_dbh_m=TRUNK_MIN_DBH_M):
    """Per stem of DBH >= min_dbh_m (and not doubtful): obstacle when >= half of the cells
    centred in its breast-height circle and its centre cell are occupied."""
    occupancy = np.asarray(grid["occupancy"], dtype=np.float64)
    xs, ys = cell_centres(grid)
    res = grid.resolution
    sel = np.flatnonzero(np.isfinite(stems["dbh_m"]) & (stems["dbh_m"] >= min_dbh_m) & stems["scored"])
    ok_count, failures, checked = 0, [], 0
    for k in sel:
        x, y, r = stems["x"][k], stems["y"][k], 0.5 * stems["dbh_m"][k]
        cix, ciy, cin = cell_of(grid, np.array([x]), np.array([y]))
        if not cin[0]:
            continue
        checked += 1
        i0, i1 = max(0, int(np.floor((x - r - xs[0]) / res))), min(grid.cells_x - 1, int(np.ceil((x + r - xs[0]) / res)))
        j0, j1 = max(0, int(np.floor((y - r - ys[0]) / res))), min(grid.cells_y - 1, int(np.ceil((y + r - ys[0]) / res)))
        gx, gy = np.meshgrid(xs[i0:i1 + 1], ys[j0:j1 + 1])
        inside = (gx - x) ** 2 + (gy - y) ** 2 <= r * r
        occ = occupancy[j0:j1 + 1, i0:i1 + 1][inside] >= 0.5
        centre = bool(occupancy[ciy[0], cix[0]] >= 0.5)
        n_in = int(inside.sum())
        good = centre and (n_in == 0 or occ.sum() * 2 >= n_in)
        ok_count += int(good)
        if not good:
            failures.append({"x": round(float(x), 3), "y": round(float(y), 3), "dbh_m": round(float(2 * r), 3),
                             "cells_inside": n_in, "cells_occupied": int(occ.sum()), "centre_occupied": centre})
    return {"trunks_checked": checked, "trunks_obstacle": ok_count,
            "trunk_obstacle_fraction": float(ok_count / checked) if checked else None,
            "trunks_not_obstacle": failures}


# -- detection ----------------------------------------------------------------------------
def score_detection(det, stems, area=None):
    """det: dict x, y, dbh_m (arrays); stems: dict x, y, dbh_m, scored (bool: certain/probable,
    else counted neither way). area: (xmin, ymin, xmax, ymax) both are restricted to, or None."""
    from .detection import match

    dxy = np.column_stack([det["x"], det["y"]]).reshape(-1, 2)
    txy = np.column_stack([stems["x"], stems["y"]]).reshape(-1, 2)
    dsel = np.ones(len(dxy), dtype=bool)
    tsel = np.ones(len(txy), dtype=bool)
    if area is not None:
        lo, hi = np.asarray(area[:2]), np.asarray(area[2:])
        dsel = np.all((dxy >= lo) & (dxy <= hi), axis=1)
        tsel = np.all((txy >= lo) & (txy <= hi), axis=1)
    di, ti = np.flatnonzero(dsel), np.flatnonzero(tsel)
    pairs = match(dxy[di], txy[ti], MATCH_RADIUS_M)
    scored = stems["scored"]
    matched_det, matched_true = set(), set()
    tp, pos_err, dbh_err, doubtful_matches = 0, [], [], 0
    for i, j, dist in pairs:
        d, t = di[i], ti[j]
        matched_det.add(d)
        matched_true.add(t)
        if not scored[t]:
            doubtful_matches += 1
            continue
        tp += 1
        pos_err.append(dist)
        if np.isfinite(det["dbh_m"][d]) and np.isfinite(stems["dbh_m"][t]):
            dbh_err.append(det["dbh_m"][d] - stems["dbh_m"][t])
    snag_figures = _score_snag_mark(det, stems, pairs, di, ti)
    missed = [t for t in ti if scored[t] and t not in matched_true]
    false_pos = [d for d in di if d not in matched_det]
    n_true = int(np.sum(scored[ti]))
    dbh_err = np.asarray(dbh_err)
    return {
        "true_stems": n_true, "detections": int(len(di)), "true_positives": tp,
        "false_positives": len(false_pos), "false_negatives": len(missed),
        "matched_doubtful": doubtful_matches,
        "recall": tp / n_true if n_true else None,
        "precision": tp / (tp + len(false_pos)) if (tp + len(false_pos)) else None,
        "dbh_rmse_m": _rmse(dbh_err), "dbh_bias_m": _mean(dbh_err), "dbh_count": int(len(dbh_err)),
        "position_error_m": _mean(np.asarray(pos_err)),
        "missed": [{"x": round(float(stems["x"][t]), 3), "y": round(float(stems["y"][t]), 3),
                    "dbh_m": round(float(stems["dbh_m"][t]), 3)} for t in missed],
        "false": [{"x": round(float(det["x"][d]), 3), "y": round(float(det["y"][d]), 3),
                   "dbh_m": None if not np.isfinite(det["dbh_m"][d]) else round(float(det["dbh_m"][d]), 3)}
                  for d in false_pos],
        "_dbh_errors": dbh_err.tolist(), "_position_errors": [float(e) for e in pos_err],
        **snag_figures,
    }


#: The snag mark's counts score_detection adds (when the detections and the truth both say
#: which are snags), summed by pool_detection.
SNAG_COUNTS = ("live_trees_matched", "live_trees_marked_snag", "snags_true", "snags_matched", "snags_marked")


def _score_snag_mark(det, stems, pairs, di, ti):
    """The snag mark against the truth's snags: of the scored live stems matched, how many
    detections are marked snags (live_trees_marked_snag, its share live_marked_snag_fraction:
    trees a selection would skip); of the scored true snags, how many are detected and how
    many marked (snags_marked_fraction). {} when either side does not say."""
    if "snag" not in det or stems.get("snag") is None:
        return {}
    scored, true_snag, marked = stems["scored"], np.asarray(stems["snag"], bool), np.asarray(det["snag"], bool)
    live = [di[i] for i, j, _ in pairs if scored[ti[j]] and not true_snag[ti[j]]]
    snag_hits = [di[i] for i, j, _ in pairs if scored[ti[j]] and true_snag[ti[j]]]
    out = {"live_trees_matched": len(live), "live_trees_marked_snag": int(sum(marked[d] for d in live)),
           "snags_true": int(sum(1 for t in ti if scored[t] and true_snag[t])), "snags_matched": len(snag_hits),
           "snags_marked": int(sum(marked[d] for d in snag_hits))}
    return dict(out, **_snag_shares(out))


def _snag_shares(counts):
    n, s = counts["live_trees_matched"], counts["snags_true"]
    return {"live_marked_snag_fraction": counts["live_trees_marked_snag"] / n if n else None,
            "snags_marked_fraction": counts["snags_marked"] / s if s else None}


def pool_detection(rows):
    """Pools score_detection results of several cases (counts add, RMSEs over all pairs)."""
    tp = sum(r["true_positives"] for r in rows)
    fp = sum(r["false_positives"] for r in rows)
    n = sum(r["true_stems"] for r in rows)
    e = np.asarray([v for r in rows for v in r["_dbh_errors"]])
    p = np.asarray([v for r in rows for v in r["_position_errors"]])
    out = {"true_stems": n, "true_positives": tp, "false_positives": fp,
           "false_negatives": sum(r["false_negatives"] for r in rows),
           "recall": tp / n if n else None, "precision": tp / (tp + fp) if (tp + fp) else None,
           "dbh_rmse_m": _rmse(e), "dbh_bias_m": _mean(e), "dbh_count": int(len(e)), "position_error_m": _mean(p)}
    if rows and all("live_trees_matched" in r for r in rows):
        counts = {k: sum(r[k] for r in rows) for k in SNAG_COUNTS}
        out.update(counts, **_snag_shares(counts))
    return out


def pool_map(rows):
    """Pools map figures of several cases: shares over the summed cells / points / trunks,
    RMSEs weighted by their cell counts."""
    def total(key):
        return sum(r.get(key) or 0 for r in rows)

    def pooled_rmse(key, count_key):
        pairs = [(r[key], r[count_key]) for r in rows if r.get(key) is not None and r.get(count_key)]
        n = sum(c for _, c in pairs)
        return float(np.sqrt(sum(v * v * c for v, c in pairs) / n)) if n else None

    out = {}
    known = total("ground_cells_scored")
    if any("ground_inlier_rmse_m" in r for r in rows):
        inliers = total("ground_inlier_cells")
        out["ground_inlier_rmse_m"] = pooled_rmse("ground_inlier_rmse_m", "ground_inlier_cells")
        out["ground_outlier_fraction"] = (known - inliers) / known if known else None
        out["ground_rmse_m"] = pooled_rmse("ground_rmse_m", "ground_cells_scored")
        out["ground_cells_scored"] = known
    if any("trunks_checked" in r for r in rows):
        n = total("trunks_checked")
        out["trunks_checked"] = n
        out["trunk_obstacle_fraction"] = total("trunks_obstacle") / n if n else None
    if any("open_ground_cells" in r for r in rows):
        n = total("open_ground_cells")
        out["open_ground_cells"] = n
        out["open_ground_free_fraction"] = total("open_ground_free_cells") / n if n else None
    if any("reference_points" in r for r in rows):
        n = total("reference_points")
        out["reference_points"] = n
        out["reference_points_covered_fraction"] = total("reference_points_covered") / n if n else None
    return out
