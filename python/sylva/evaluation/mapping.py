"""``sylva eval mapping``: elevation and occupancy accuracy on simulated stands against
the simulator's ground truth (the foundation issue's targets).

Definitions (docs/benchmarks.md repeats them):
- ground cells: the true surface over the whole cell is ground (bushes stand on ground
  and count as ground); cells that touch a trunk, stump, log or rock cell (8-neighbourhood)
  are left out because part of their footprint is the object.
- with ground returns: at least one simulated return of class "ground" fell in the cell.
- trunk cells: cells whose centre lies in the cross-section of a trunk with DBH >= 0.2 m.
- open flat ground: ground cells without bush, at least 0.6 m from any object cell, where
  the true terrain slope is at most 10 deg.
"""
import json
import sys
import time

import numpy as np

SURFACE_GROUND = 0
SURFACE_TRUNK = 1

TARGETS = {
    "ground_rmse_m": 0.05,
    "ground_outlier_fraction": 0.01,   # share of ground cells off by more than 0.25 m
    "trunk_obstacle_fraction": 0.99,
    "open_ground_free_fraction": 0.98,
}


def _dilate(mask, radius_cells):
    """Binary dilation with a square structuring element (numpy only)."""
    out = mask.copy()
    r = int(radius_cells)
    if r <= 0:
        return out
    padded = np.pad(mask, r, mode="constant")
    h, w = mask.shape
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= padded[r + dy:r + dy + h, r + dx:r + dx + w]
    return out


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


def evaluate_map(grid, truth, ground_counts):
    """Compares a mapped GridMap with the simulator's ground-truth map of the same geometry."""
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

    ground = (cls == SURFACE_GROUND) & ~_dilate(objects, 1)
    with_returns = ground & (ground_counts > 0) & np.isfinite(elevation)
    err = elevation[with_returns] - true_z[with_returns]
    abs_err = np.abs(err)

    trunk = (cls == SURFACE_TRUNK) & np.isfinite(dbh) & (dbh >= 0.2)
    gy, gx = np.gradient(true_z, grid.resolution)
    slope_deg = np.degrees(np.arctan(np.hypot(gx, gy)))
    clearance_cells = int(np.ceil(0.6 / grid.resolution))
    open_flat = ground & ~bush & ~_dilate(objects, clearance_cells) & (slope_deg <= 10.0)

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
    scores = evaluate_map(result.map, truth, ground_return_counts(result.map, run.cloud, run.surface_class))
    scores.update({
        "seed": seed, "density_trees_per_m2": density, "layout": layout, "clutter": clutter,
        "trees": len(world.trees), "points": len(run.cloud), "simulation_s": t_sim,
        "mapping_s": result.total_s,
    })
    return scores


def _run(args):
    seeds = [1, 2] if args.quick else list(range(1, 6))
    clutters = ["low", "medium"] if args.quick else ["low", "medium", "high"]
    runs = []
    for clutter in clutters:
        for seed in seeds:
            print("sylva eval mapping: clutter={} seed={}".format(clutter, seed), file=sys.stderr, flush=True)
            runs.append(simulate_and_evaluate(seed=seed, clutter=clutter, size_m=(args.size, args.size)))
    summary = {"targets": TARGETS, "runs": runs}
    for clutter in clutters:
        rows = [r for r in runs if r["clutter"] == clutter]
        summary[clutter] = {k: float(np.mean([r[k] for r in rows])) for k in
                            ("ground_rmse_m", "ground_outlier_fraction", "trunk_obstacle_fraction",
                             "open_ground_free_fraction")}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=2))
    return summary


def register(subparsers):
    p = subparsers.add_parser("mapping", help="elevation/occupancy accuracy on simulated stands")
    p.add_argument("--json", help="write the figures to this file")
    p.add_argument("--quick", action="store_true", help="fewer seeds and clutter levels")
    p.add_argument("--size", type=float, default=30.0, help="stand size in metres (square)")
    p.set_defaults(func=_run)
