"""``sylva eval mapping``: elevation, trunk-obstacle and open-ground accuracy of ``sylva map``
(run as a user runs it) on three sources: sylva::sim stands, the independent stand model
sylva.standgen, and the real files (labelled plots, their steep and normalised forms, the
airborne files' class 2). Definitions and targets: sylva.evaluation.scoring and
three_sources; docs/evaluations.md.

The functions below the verb (evaluate_map, ground_return_counts, stem_contact_mask,
simulate_and_evaluate) compare a map with sylva::sim's own truth grid on the stand's bounds
(the demo's map figures and the regression test of the simulator's stands); their ground
cells:

- ground cells: the true surface over the whole cell is ground (bushes stand on ground
  and count as ground); cells that touch a trunk, stump, log or rock cell (8-neighbourhood)
  are left out because part of their footprint is the object, and so are cells whose square
  a stem covers partly near the ground: the true stem (its tapered, flared, leaning cones)
  between the terrain and STEM_CONTACT_HEIGHT_M. The "trunk" class of the truth grid is the
  breast-height cross-section, which misses up to ~0.13 m of a stem's base (lean up to 4 deg,
  butt flare +15 %), so the 8-neighbourhood alone leaves cells under a stem base as "ground".
- with ground returns: at least one simulated return of class "ground" fell in the cell.
- trunk cells: cells whose centre lies in the cross-section of a trunk with DBH >= 0.2 m.
- open flat ground: ground cells without bush, at least 0.6 m from any object cell, where
  the true terrain slope is at most 10 deg.
"""
import time

import numpy as np

from .scoring import dilate

SURFACE_GROUND = 0
SURFACE_TRUNK = 1
# Height above the terrain up to which a stem covering part of a cell makes that cell a stem
# cell rather than ground: the butt, where the stem meets the ground (flare included).
STEM_CONTACT_HEIGHT_M = 0.5

TARGETS = {
    "ground_rmse_m": 0.05,
    "ground_outlier_fraction": 0.01,   # share of ground cells off by more than 0.25 m
    "trunk_obstacle_fraction": 0.99,
    "open_ground_free_fraction": 0.98,
}


def stem_contact_mask(grid_geometry, trees, max_height_m=STEM_CONTACT_HEIGHT_M, step_m=0.05):
    """Cells (on the truth grid, x/y from 0) whose square the true stem covers at least partly
    between the terrain and max_height_m above it. Each stem is a chain of cones along
    `stem_axis` with radii `stem_radius_m`; the cross-section at height h is taken as a circle
    of the major semi-axis r(1 + e) (conservative by up to 8 %)."""
    res = grid_geometry.resolution
    nx, ny = grid_geometry.cells_x, grid_geometry.cells_y
    x0, y0 = grid_geometry.min_corner[0], grid_geometry.min_corner[1]
    mask = np.zeros((ny, nx), dtype=bool)
    heights = np.arange(0.0, max_height_m + 1e-9, step_m)
    for t in trees:
        axis = np.asarray(t.stem_axis, dtype=np.float64)
        radius = np.asarray(t.stem_radius_m, dtype=np.float64) * (1.0 + t.ellipticity)
        z_rel = axis[:, 2] - t.base_z
        for h in heights:
            cx, cy = np.interp(h, z_rel, axis[:, 0]), np.interp(h, z_rel, axis[:, 1])
            r = np.interp(h, z_rel, radius)
            ix0 = max(0, int(np.floor((cx - r - x0) / res)))
            ix1 = min(nx - 1, int(np.floor((cx + r - x0) / res)))
            iy0 = max(0, int(np.floor((cy - r - y0) / res)))
            iy1 = min(ny - 1, int(np.floor((cy + r - y0) / res)))
            if ix0 > ix1 or iy0 > iy1:
                continue
            xs = x0 + np.arange(ix0, ix1 + 1) * res
            ys = y0 + np.arange(iy0, iy1 + 1) * res
            # Distance from the circle centre to each cell square.
            dx = np.maximum(0.0, np.maximum(xs - cx, cx - (xs + res)))
            dy = np.maximum(0.0, np.maximum(ys - cy, cy - (ys + res)))
            mask[iy0:iy1 + 1, ix0:ix1 + 1] |= (dx[None, :] ** 2 + dy[:, None] ** 2) < r * r
    return mask


def ground_return_counts(grid, cloud, surface_class):
    """Per-cell count of points whose simulated class is ground, on the grid of `grid`."""
    xyz = np.asarray(cloud.xyz) + np.asarray(cloud.origin)[None, :] - np.asarray(grid.geo_origin)[None, :]
    cls = np.asarray(surface_class)
    sel = cls == SURFACE_GROUND
    ix = np.floor((xyz[sel, 0] - grid.min_corner[0]) / grid.resolution).astype(np.int64)
    iy = np.floor((xyz[sel, 1] - grid.min_corner[1]) / grid.resolution).astype(np.int64)
    inside = (ix >= 0) & (iy >= 0) & (ix < grid.cells_x) & (iy < grid.cells_y)
    counts = np.zeros((grid.cells_y, grid.cells_x), dtype=np.int64)
    np.add.at(counts, (iy[inside], ix[inside]), 1)
    return counts


def evaluate_map(grid, truth, ground_counts, stem_contact=None):
    """Compares a mapped GridMap with the simulator's ground-truth map of the same geometry.
    `stem_contact` (stem_contact_mask of the world's trees) removes cells that a stem base
    covers partly from the ground cells; without it only the 8-neighbourhood of the
    breast-height trunk cells is removed (the coarser definition, reported for comparison)."""
    # Compare in source coordinates: a cloud read from LAS is re-centred (geo_origin).
    grid_min = np.asarray(grid.min_corner) + np.asarray(grid.geo_origin)[:2]
    truth_min = np.asarray(truth.min_corner) + np.asarray(truth.geo_origin)[:2]
    if (grid.cells_x, grid.cells_y) != (truth.cells_x, truth.cells_y) or \
            not np.allclose(grid_min, truth_min, atol=1e-6) or grid.resolution != truth.resolution:
        raise ValueError("evaluate_map: the mapped grid and the truth grid must have the same geometry")
    cls = np.asarray(truth["surface_class"])
    true_z = np.asarray(truth["terrain_height"], dtype=np.float64)
    dbh = np.asarray(truth["trunk_diameter"])
    bush = np.asarray(truth["bush"]) > 0.5
    objects = np.asarray(truth["obstacle"]) > 0.5
    elevation = np.asarray(grid["elevation"], dtype=np.float64) + float(grid.geo_origin[2])
    occupancy = np.asarray(grid["occupancy"])

    ground = (cls == SURFACE_GROUND) & ~dilate(objects, 1)
    if stem_contact is not None:
        ground &= ~np.asarray(stem_contact, dtype=bool)
    with_returns = ground & (ground_counts > 0) & np.isfinite(elevation)
    err = elevation[with_returns] - true_z[with_returns]
    abs_err = np.abs(err)

    trunk = (cls == SURFACE_TRUNK) & np.isfinite(dbh) & (dbh >= 0.2)
    gy, gx = np.gradient(true_z, grid.resolution)
    slope_deg = np.degrees(np.arctan(np.hypot(gx, gy)))
    clearance_cells = int(np.ceil(0.6 / grid.resolution))
    open_flat = ground & ~bush & ~dilate(objects, clearance_cells) & (slope_deg <= 10.0)

    result = {
        "cells": int(cls.size),
        "ground_cells": int(ground.sum()),
        "ground_cells_with_returns": int(with_returns.sum()),
        "ground_cells_without_returns": int((ground & (ground_counts == 0)).sum()),
        "ground_rmse_m": float(np.sqrt(np.mean(err ** 2))) if err.size else float("nan"),
        "ground_mean_error_m": float(np.mean(err)) if err.size else float("nan"),
        "ground_outlier_fraction": float(np.mean(abs_err > 0.25)) if err.size else float("nan"),
        "no_return_ground_cells_off_by_0_25m": int(np.sum(
            (ground & (ground_counts == 0) & np.isfinite(elevation))
            & (np.abs(np.nan_to_num(elevation) - true_z) > 0.25)
            & ~(np.asarray(grid["ground_repaired"]) > 0.5))),
        "trunk_cells": int(trunk.sum()),
        "trunk_obstacle_fraction": float(np.mean(occupancy[trunk] > 0.5)) if trunk.any() else float("nan"),
        "open_ground_cells": int(open_flat.sum()),
        "open_ground_free_fraction": float(np.mean(occupancy[open_flat] < 0.5)) if open_flat.any() else float("nan"),
    }
    result["meets_targets"] = bool(
        result["ground_rmse_m"] <= TARGETS["ground_rmse_m"]
        and result["ground_outlier_fraction"] <= TARGETS["ground_outlier_fraction"]
        and result["trunk_obstacle_fraction"] >= TARGETS["trunk_obstacle_fraction"]
        and result["open_ground_free_fraction"] >= TARGETS["open_ground_free_fraction"])
    return result


def simulate_and_evaluate(seed=1, size_m=(30.0, 30.0), density=0.14, layout="alley", clutter="medium",
                          resolution_m=0.1, pipeline_config=None):
    """Generates a stand, maps it with the simulated handheld walk and scores the map."""
    from .. import mapping, sim

    t0 = time.monotonic()
    forest = sim.ForestConfig()
    forest.size_x_m, forest.size_y_m = float(size_m[0]), float(size_m[1])
    forest.density_trees_per_m2 = float(density)
    forest.layout = layout
    forest.seed = int(seed)
    forest.apply_clutter_level(clutter)
    world = sim.ForestWorld.generate(forest)
    walk = sim.HandheldWalkConfig()
    walk.seed = int(seed)
    run = sim.simulate_handheld_walk(world, walk)
    t_sim = time.monotonic() - t0

    config = pipeline_config or mapping.MapPipelineConfig()
    config.elevation.resolution_m = resolution_m
    # Map exactly the stand, so that the truth grid has the same geometry (GridMap bounds
    # include their max point, so stop just short of the stand's far edges).
    eps = 1e-6
    config.elevation.bounds_m = [0.0, 0.0, forest.size_x_m - eps, forest.size_y_m - eps]
    result = mapping.MapPipeline(config).run(run.cloud)
    truth = world.ground_truth_map(resolution_m)
    counts = ground_return_counts(result.map, run.cloud, run.surface_class)
    scores = evaluate_map(result.map, truth, counts, stem_contact_mask(truth, world.trees))
    # The coarser ground mask (no stem-base contact test), for comparison.
    old = evaluate_map(result.map, truth, counts)
    scores["ground_rmse_m_neighbourhood_mask"] = old["ground_rmse_m"]
    scores["ground_outlier_fraction_neighbourhood_mask"] = old["ground_outlier_fraction"]
    scores["ground_cells_with_returns_neighbourhood_mask"] = old["ground_cells_with_returns"]
    rep = result.elevation
    scores.update({"stems_fitted": int(rep.stems_fitted), "stem_groups": int(rep.stem_groups),
                   "stem_cells": int(rep.stem_cells), "stem_side_cells": int(rep.stem_side_cells)})
    scores.update({
        "seed": seed, "density_trees_per_m2": density, "layout": layout, "clutter": clutter,
        "trees": len(world.trees), "points": len(run.cloud), "simulation_s": t_sim,
        "mapping_s": result.total_s,
    })
    return scores


def register(subparsers):
    """Adds the verb ``sylva eval mapping`` to the eval parser's subparsers."""
    from . import three_sources

    p = subparsers.add_parser("mapping", help="sylva map accuracy on sylva::sim, sylva.standgen and real files")
    three_sources.add_arguments(p)
    p.set_defaults(func=lambda args: three_sources.run_from_args(args, ("mapping",)))
