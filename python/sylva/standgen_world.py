"""A folder written by ``sylva sim standgen`` as the simulator's world (sylva.sim.ForestWorld
.from_stand), in a frame of the caller's choice: the stand's own coordinates minus `origin`
(e.g. a map's geo_origin, so that the world and the map built from the stand's cloud share
one frame).

What is read, and how it becomes the world (docs/stand_models.md):

- ``terrain.asc``: the terrain heights at the cell centres become the nodes of the world's
  bilinear terrain; one ring of nodes half a cell outside the outer centres takes the
  nearest centre's height, so the grid covers the whole stand (stems stand up to its edge).
  A NODATA cell is a hole: ValueError naming it (TerrainGrid.validate).
- ``stems.csv``: one stem per row (a fork below breast height is two rows, two stems). The
  axis is standgen's form, a curve A(h) = base + (t h + q h^2, h) (h the height above the
  base), through the row's base and its breast-height centre with the row's lean there:
  t and q follow from those two conditions. A branch of a fork below breast height starts at
  the fork on a curve of its own, which the row does not give: its axis runs straight from
  the base to its breast-height centre and on along its lean there. The stem is the simulator's chain of cones
  along it: the DBH's radius up to 1.3 m, then a linear taper to
  StandDescription.top_radius_fraction at the top (no butt swell, buttresses or bark, and
  a fork above breast height goes on as one stem). Snags end at their break height.
- ``ground_truth.json``: the stumps (cylinders of the stump's radius and height) and logs
  (cylinders of the larger end radius between the end centres, clipped to the terrain
  grid: standgen lets a log reach out of the stand, whose cloud ends at its edge). Saplings, shrubs, debris
  and crowns are not built: the simulated LiDAR sees stems, stumps, logs and the ground.
"""
import csv
import math
import os

import numpy as np

from .standgen.stand import read_ground_truth

#: The stems.csv columns the world needs.
STEM_FIELDS = ("x", "y", "z", "base_x", "base_y", "base_z", "dbh_m", "lean_deg", "lean_azimuth_deg", "height_m")


def read_terrain_asc(path):
    """An ESRI ASCII grid as (x_ll, y_ll, cellsize, heights): heights (nrows, ncols) with the
    first row the southernmost (y increasing), NODATA cells NaN. OSError when the file cannot
    be read, ValueError naming the file for a malformed header or a wrong number of values."""
    try:
        with open(path) as f:
            header = {}
            for _ in range(6):
                key, _, value = f.readline().strip().partition(" ")
                header[key.lower()] = value.strip()
            values = np.loadtxt(f, dtype=np.float64, ndmin=2)
    except OSError as exc:
        raise OSError("{}: cannot read the terrain grid: {}".format(path, exc))
    except ValueError as exc:
        raise ValueError("{}: not an ESRI ASCII grid: {}".format(path, exc))
    try:
        nx, ny = int(header["ncols"]), int(header["nrows"])
        cs = float(header["cellsize"])
        nodata = float(header.get("nodata_value", "nan"))
        if "xllcorner" in header:
            x_ll, y_ll = float(header["xllcorner"]), float(header["yllcorner"])
        else:  # the lower-left cell's centre
            x_ll, y_ll = float(header["xllcenter"]) - 0.5 * cs, float(header["yllcenter"]) - 0.5 * cs
    except (KeyError, ValueError) as exc:
        raise ValueError("{}: ESRI ASCII grid header incomplete or malformed ({}): {}".format(path, exc, header))
    if values.shape != (ny, nx):
        raise ValueError("{}: {} x {} values, the header says {} rows of {}".format(path, values.shape[0],
                                                                                 values.shape[1], ny, nx))
    heights = values[::-1].copy()  # ESRI grids start with the top (northern) row
    heights[heights == nodata] = np.nan
    return x_ll, y_ll, cs, heights


def terrain_grid(path, origin):
    """terrain.asc at `path` as a sylva.sim.TerrainGrid in the frame source - `origin` (3,):
    nodes at the cell centres plus the ring half a cell outside them (the module docstring)."""
    from . import sim

    x_ll, y_ll, cs, heights = read_terrain_asc(path)
    holes = np.argwhere(~np.isfinite(heights))
    if len(holes):
        j, i = holes[0]
        raise ValueError("{}: {} NODATA cell(s) (holes in the terrain), the first in data row {} (from the top), "
                         "column {}, centred at ({:.3f}, {:.3f}): the world needs the terrain everywhere".format(
                             path, len(holes), heights.shape[0] - j, i + 1, x_ll + (i + 0.5) * cs,
                             y_ll + (j + 0.5) * cs))
    padded = np.pad(heights, 1, mode="edge")
    node0 = np.array([x_ll - 0.5 * cs - origin[0], y_ll - 0.5 * cs - origin[1]])
    return sim.TerrainGrid(node0, cs, padded - origin[2])


def read_stems(path):
    """stems.csv as a list of dicts (STEM_FIELDS as floats, the rest as text). OSError when
    it cannot be read, ValueError naming the file and row for a missing column or a value
    that is not a number."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise OSError("{}: cannot read the stem list: {}".format(path, exc))
    out = []
    for k, r in enumerate(rows):
        d = dict(r)
        for name in STEM_FIELDS:
            try:
                d[name] = float(r[name])
            except (KeyError, TypeError, ValueError):
                raise ValueError("{}: row {}: column {!r} missing or not a number ({!r})".format(
                    path, k + 2, name, r.get(name)))
        out.append(d)
    return out


def stem_axis_coefficients(stem):
    """(t, q) of the axis A(h) = base + (t h + q h^2, h) through the stem's base and its
    breast-height centre with the stem's lean there (a stems.csv row as read_stems gives it;
    2-vectors, 1 and 1/m). A breast-height centre less than 0.5 m above the base (not a
    standgen row) gives a straight axis with the lean; so does a branch of a low fork above
    breast height (stem_axis)."""
    lean = math.radians(stem["lean_deg"])
    az = math.radians(stem["lean_azimuth_deg"])
    u = math.tan(lean) * np.array([math.cos(az), math.sin(az)])
    hb = stem["z"] - stem["base_z"]
    if hb < 0.5:
        return u, np.zeros(2)
    v = np.array([stem["x"] - stem["base_x"], stem["y"] - stem["base_y"]]) / hb
    q = (u - v) / hb
    return v - q * hb, q


def stem_axis(stem, origin, step_m=0.25):
    """The stem's axis above its base in the frame source - `origin`: points every `step_m`
    of height, at breast height and at the top (N x 3)."""
    t, q = stem_axis_coefficients(stem)
    h = np.arange(step_m, stem["height_m"], step_m)
    h = np.append(np.union1d(h[np.abs(h - 1.3) > 1e-6], [1.3]), stem["height_m"])
    if stem.get("form") == "low_fork":
        # Below breast height the chord from the base, above it the tangent there.
        hb = stem["z"] - stem["base_z"]
        u = t + 2.0 * q * hb
        v = np.array([stem["x"] - stem["base_x"], stem["y"] - stem["base_y"]]) / max(hb, 1e-9)
        xy = np.where(h[:, None] <= hb, v[None, :] * h[:, None], v[None, :] * hb + u[None, :] * (h[:, None] - hb))
        base = np.array([stem["base_x"], stem["base_y"], stem["base_z"]]) - np.asarray(origin, float)
        return np.column_stack([base[0] + xy[:, 0], base[1] + xy[:, 1], base[2] + h])
    base = np.array([stem["base_x"], stem["base_y"], stem["base_z"]]) - np.asarray(origin, float)
    return np.column_stack([base[0] + t[0] * h + q[0] * h ** 2, base[1] + t[1] * h + q[1] * h ** 2, base[2] + h])


def stand_description(folder, origin):
    """The standgen folder `folder` as a sylva.sim.StandDescription in the frame source -
    `origin` (3,), with the stems.csv rows it was built from (tree i is row i). OSError for a
    missing file, ValueError for a folder that is not standgen's or a bad value."""
    from . import sim

    origin = np.asarray(origin, float).reshape(3)
    for name in ("stems.csv", "ground_truth.json", "terrain.asc"):
        if not os.path.isfile(os.path.join(folder, name)):
            raise OSError("{}: no {} (a folder written by `sylva sim standgen` holds it)".format(folder, name))
    truth = read_ground_truth(folder)
    stand = sim.StandDescription()
    stand.terrain = terrain_grid(os.path.join(folder, "terrain.asc"), origin)
    stems = read_stems(os.path.join(folder, "stems.csv"))
    lo = np.asarray(stand.terrain.origin_m, float) + origin[:2]
    hi = np.asarray(stand.terrain.max_corner(), float) + origin[:2]
    for k, st in enumerate(stems):
        if not (lo[0] <= st["base_x"] <= hi[0] and lo[1] <= st["base_y"] <= hi[1]):
            raise ValueError("{}: row {} (stem id {}): the base ({:.3f}, {:.3f}) lies outside terrain.asc's grid "
                             "[{:.3f}, {:.3f}] x [{:.3f}, {:.3f}]".format(
                                 os.path.join(folder, "stems.csv"), k + 2, st.get("id"), st["base_x"], st["base_y"],
                                 lo[0], hi[0], lo[1], hi[1]))
    stand.trees = [sim.StandTree(np.array([s["base_x"], s["base_y"], s["base_z"]]) - origin, s["dbh_m"], s["height_m"],
                                 math.radians(s["lean_deg"]), math.radians(s["lean_azimuth_deg"]), stem_axis(s, origin))
                   for s in stems]
    stand.stumps = [sim.StumpTruth(np.array([s["x"], s["y"], s["z"]]) - origin, s["radius_m"], s["height_m"])
                    for s in truth.get("stumps", [])]
    lo, hi = np.asarray(stand.terrain.origin_m, float), np.asarray(stand.terrain.max_corner(), float)
    logs = []
    for o in truth.get("logs", []):
        ends = clip_segment(np.asarray(o["a"], float) - origin, np.asarray(o["b"], float) - origin, lo, hi)
        if ends is not None:
            logs.append(sim.LogTruth(ends[0], ends[1], max(o["radius_a_m"], o["radius_b_m"])))
    stand.logs = logs
    return stand, stems


def clip_segment(a, b, lo, hi, min_length_m=0.05):
    """The part of the segment a-b (3-vectors) whose x, y lie in the rectangle lo-hi (2-vectors),
    as its two ends, or None when less than `min_length_m` of it is inside."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for i in range(2):
        if abs(d[i]) < 1e-12:
            if not lo[i] <= a[i] <= hi[i]:
                return None
            continue
        ta, tb = sorted(((lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]))
        t0, t1 = max(t0, ta), min(t1, tb)
    if (t1 - t0) * np.linalg.norm(d) < min_length_m:
        return None
    return a + t0 * d, a + t1 * d


def load_world(folder, origin):
    """The standgen folder `folder` as the simulator's world (sylva.sim.ForestWorld.from_stand)
    in the frame source - `origin` (3,: e.g. a map's geo_origin). Returns (world, stems): the
    stems.csv rows, tree i of the world being row i. Errors as stand_description's, and
    ValueError naming the stem, stump or log that lies outside the terrain grid."""
    from . import sim

    stand, stems = stand_description(folder, origin)
    return sim.ForestWorld.from_stand(stand), stems
