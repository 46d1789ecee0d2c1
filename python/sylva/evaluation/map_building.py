"""``sylva eval map_building``: map-building accuracy on simulated handheld walks.

For each stand: simulate the walk's scan sequence (sensor-frame scans with per-point
timestamps, ground truth, drifting odometry prior, gyro stream), run the MapBuilder (LiDAR
odometry with each sweep's rotation deskewed by the gyro unless --no-gyro, loop closures,
gravity priors, pose graph), and report

- ATE (m) of the odometry alone ("without loop closure") and of the optimised trajectory
  ("with loop closure"), both unaligned (the map frame is the first prior pose, which is the
  truth) and after a rigid Horn alignment;
- the elevation-map RMSE (m) of the built map against the elevation map of the ground-truth
  cloud map (the same rays placed at their true poses), both made by the same
  ElevationMapper, over cells known in both.

Definitions are repeated in docs/map_building.md; figures go to docs/benchmarks.md.
"""
import time

import numpy as np

from . import emit_result

TARGETS = {"ate_with_loops_m": 0.05}


def _elevation(points_xyz, size_x, size_y, resolution_m, with_centres=False):
    from .. import mapping

    cfg = mapping.ElevationMapperConfig()
    cfg.resolution_m = resolution_m
    eps = 1e-6
    cfg.bounds_m = [0.0, 0.0, size_x - eps, size_y - eps]
    grid = mapping.ElevationMapper(cfg).compute_map(np.ascontiguousarray(points_xyz, dtype=np.float64))
    elev = np.asarray(grid["elevation"], dtype=np.float64) + float(grid.geo_origin[2])
    if not with_centres:
        return elev
    # Cell centres (layers are (cells_y, cells_x)) in the cloud's frame.
    o = np.asarray(grid.geo_origin, dtype=np.float64)
    x0, y0 = np.asarray(grid.position(0, 0), dtype=np.float64)
    res = grid.resolution
    xs = o[0] + x0 + res * np.arange(grid.cells_x)
    ys = o[1] + y0 + res * np.arange(grid.cells_y)
    cx, cy = np.meshgrid(xs, ys)
    return elev, cx, cy


def _rmse(d):
    return float(np.sqrt(np.mean(d * d))) if d.size else float("nan")


def _rotation_vector(m):
    """Axis times angle (rad) of a 3 x 3 rotation matrix."""
    angle = float(np.arccos(np.clip((np.trace(m) - 1.0) / 2.0, -1.0, 1.0)))
    skew = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    return skew * (0.5 if angle < 1e-9 else angle / (2.0 * np.sin(angle)))


def _step_errors(estimate, truth):
    """Per-axis RMS (in the sensor frame) of the error of every scan-to-scan step of `estimate`
    against the truth's: (translation m, rotation rad about x, y, z)."""
    dt, dr = [], []
    for k in range(1, len(truth)):
        e = (truth[k - 1].inverse() * truth[k]).inverse() * (estimate[k - 1].inverse() * estimate[k])
        dt.append(np.asarray(e.translation, dtype=np.float64))
        dr.append(_rotation_vector(np.asarray(e.matrix())[:3, :3]))
    rms = lambda a: np.sqrt(np.mean(np.square(a), axis=0)).tolist() if a else [float("nan")] * 3  # noqa: E731
    return rms(dt), rms(dr)


def evaluate_walk(size_m=40.0, seed=1, max_length_m=0.0, beams=64, horizontal_samples=512, scan_spacing_m=1.0,
                  resolution_m=0.2, progress=None, config=None, gyro=True):
    """One stand and walk; returns a dict of figures. `config`: a MapBuilderConfig (default: defaults);
    `gyro`: deskew each sweep's rotation with the sequence's simulated gyro (else estimate it from the scan)."""
    from .. import localization, sim

    t0 = time.monotonic()
    forest = sim.ForestConfig()
    forest.size_x_m = forest.size_y_m = float(size_m)
    forest.seed = int(seed)
    world = sim.ForestWorld.generate(forest)
    seq_cfg = sim.ScanSequenceConfig()
    seq_cfg.walk.lidar.beams = int(beams)
    seq_cfg.walk.lidar.horizontal_samples = int(horizontal_samples)
    seq_cfg.scan_spacing_m = float(scan_spacing_m)
    seq_cfg.max_length_m = float(max_length_m)
    seq_cfg.seed = int(seed)
    seq = sim.simulate_scan_sequence(world, seq_cfg)
    t_sim = time.monotonic() - t0

    t1 = time.monotonic()
    builder = localization.MapBuilder(config or localization.MapBuilderConfig())
    if gyro:
        builder.set_gyro(localization.GyroStream(seq.gyro_time_s, seq.gyro_rate_radps, "simulated gyro"))
    for k in range(len(seq)):
        builder.add_scan(seq.scans[k], seq.time_s[k], seq.odometry[k])
        if progress:
            progress("map building: odometry", (k + 1) / len(seq))
    t_odo = time.monotonic() - t1
    rep = builder.optimize()
    t_total = time.monotonic() - t1
    built = builder.build_map()

    truth = list(seq.ground_truth)
    ate = localization.absolute_trajectory_error
    step_t, step_r = _step_errors(builder.odometry_poses(), truth)
    res = {
        "stand_m": size_m, "seed": seed, "trees": len(world.trees), "scans": len(seq), "gyro": bool(gyro),
        "trajectory_length_m": seq.path_length_m,
        "ate_prior_m": ate(list(seq.odometry), truth, False),
        "ate_without_loops_m": ate(builder.odometry_poses(), truth, False),
        "ate_without_loops_aligned_m": ate(builder.odometry_poses(), truth, True),
        "ate_with_loops_m": ate(builder.poses(), truth, False),
        "ate_with_loops_aligned_m": ate(builder.poses(), truth, True),
        "loop_candidates": rep.loop_candidates, "loops_accepted": rep.loops_accepted,
        "loops_rejected_outlier": rep.loops_rejected_outlier, "odometry_failures": rep.odometry_failures,
        "first_scan_anchored": rep.first_scan_anchored, "first_scan_correction_m": rep.first_scan_correction_m,
        # Where the ATE comes from: the odometry's scan-to-scan steps against the truth's (rms per
        # axis, sensor frame), and the final trajectory's position error per axis (map frame).
        "odometry_step_error_rms_m": step_t, "odometry_step_error_rms_rad": step_r,
        "position_error_rms_m": np.sqrt(np.mean(np.square([np.asarray(p.translation) - np.asarray(t.translation)
                                                            for p, t in zip(builder.poses(), truth)]), axis=0)).tolist(),
        # Mean position error: the part of the unaligned ATE that is a shift of the whole map.
        "mean_position_error_m": np.mean([np.asarray(p.translation) - np.asarray(t.translation)
                                          for p, t in zip(builder.poses(), truth)], axis=0).tolist(),
        "map_points": len(built), "simulation_s": t_sim, "odometry_s": t_odo, "map_building_s": t_total,
    }
    # Ground-truth cloud map: the same rays (same seeds) placed at their true poses.
    truth_cfg = sim.ScanSequenceConfig.from_yaml(seq_cfg.to_yaml())
    truth_cfg.world_frame = True
    truth_seq = sim.simulate_scan_sequence(world, truth_cfg)
    pts = np.concatenate([np.asarray(c.xyz) for c in truth_seq.scans])
    pts = localization.voxel_downsample(pts, 0.05)
    e_truth, cx, cy = _elevation(pts, size_m, size_m, resolution_m, with_centres=True)
    e_built = _elevation(np.asarray(built.xyz), size_m, size_m, resolution_m)
    both = np.isfinite(e_truth) & np.isfinite(e_built)
    d = e_built[both] - e_truth[both]
    # Ground cells: where the ground-truth cloud's map is on the true terrain (within 0.3 m).
    # Elsewhere (stems, which take their bark's mean height, bushes, logs) the mapper's pick
    # between ground and object flips on centimetres of map difference and a cell differs
    # by metres: those few cells dominate the RMSE over all cells.
    terrain = np.asarray(world.terrain_height(cx.ravel(), cy.ravel()), dtype=np.float64).reshape(cx.shape)
    ground = both & (np.abs(e_truth - terrain) <= 0.3)
    dg = e_built[ground] - e_truth[ground]
    # The same after moving the built map by the trajectory's rigid alignment onto the truth
    # (what a comparison against a survey scan does): the map's shape, without the offset of
    # its frame that the first scans leave.
    a = localization.trajectory_alignment(builder.poses(), truth)  # as ate(..., align=True)
    m = np.asarray(a.matrix())
    r, t = m[:3, :3], m[:3, 3]
    e_aligned = _elevation(np.asarray(built.xyz) @ r.T + t, size_m, size_m, resolution_m)
    ground_a = ground & np.isfinite(e_aligned)
    da = e_aligned[ground_a] - e_truth[ground_a]
    res.update({"elevation_ground_rmse_aligned_m": _rmse(da),
                "elevation_ground_mean_aligned_m": float(da.mean()) if da.size else float("nan")})
    res.update({"elevation_resolution_m": resolution_m, "elevation_cells_compared": int(both.sum()),
                "elevation_rmse_m": _rmse(d),
                "elevation_p95_abs_m": float(np.percentile(np.abs(d), 95)) if d.size else float("nan"),
                "elevation_median_m": float(np.median(d)) if d.size else float("nan"),
                "elevation_cells_over_1m": int(np.sum(np.abs(d) > 1.0)),
                "elevation_ground_cells": int(ground.sum()), "elevation_ground_rmse_m": _rmse(dg),
                "elevation_ground_mean_m": float(dg.mean()) if dg.size else float("nan"),
                "elevation_ground_p95_abs_m": float(np.percentile(np.abs(dg), 95)) if dg.size else float("nan")})
    return res


def _markdown(result):
    lines = ["| stand (m) | walk (m) | scans | ATE prior | ATE odometry (unaligned / aligned) | ATE with loops "
             "(unaligned / aligned) | mean position error (x, y, z) | loops (cand. / acc. / outl.) | elevation RMSE all "
             "cells / ground cells / ground aligned | ground mean error | cells > 1 m |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["runs"]:
        lines.append("| {:.0f} | {:.1f} | {} | {:.3f} | {:.3f} / {:.3f} | {:.3f} / {:.3f} | ({}) | {} / {} / {} | "
                     "{:.3f} / {:.3f} / {:.3f} | {:+.3f} | {} of {} |".format(
                         r["stand_m"], r["trajectory_length_m"], r["scans"], r["ate_prior_m"], r["ate_without_loops_m"],
                         r["ate_without_loops_aligned_m"], r["ate_with_loops_m"], r["ate_with_loops_aligned_m"],
                         ", ".join("{:+.3f}".format(v) for v in r["mean_position_error_m"]), r["loop_candidates"],
                         r["loops_accepted"], r["loops_rejected_outlier"], r["elevation_rmse_m"],
                         r["elevation_ground_rmse_m"], r["elevation_ground_rmse_aligned_m"], r["elevation_ground_mean_m"],
                         r["elevation_cells_over_1m"], r["elevation_cells_compared"]))
    lines += ["", "ATE target {} m with loops: unaligned {}, aligned {}".format(
        TARGETS["ate_with_loops_m"], "met" if result["meets_ate_target_unaligned"] else "NOT met",
        "met" if result["meets_ate_target_aligned"] else "NOT met")]
    return "\n".join(lines) + "\n"


def _run(args):
    if args.quick:
        runs = [evaluate_walk(size_m=24.0, seed=1, beams=32, horizontal_samples=256, gyro=not args.no_gyro)]
    else:
        runs = [evaluate_walk(size_m=s, seed=args.seed, gyro=not args.no_gyro) for s in args.sizes]
    lim = TARGETS["ate_with_loops_m"]
    # Unaligned: in the map frame, which the first scan fixes (its pose is the truth there).
    # Aligned: after the rigid Horn alignment, the usual ATE definition (Sturm et al. 2012),
    # and what the paper's comparison with a survey scanner measures.
    result = {"runs": runs, "targets": TARGETS,
              "meets_ate_target_unaligned": all(r["ate_with_loops_m"] <= lim for r in runs),
              "meets_ate_target_aligned": all(r["ate_with_loops_aligned_m"] <= lim for r in runs)}
    return emit_result(result, args.json, _markdown(result))


def register(subparsers):
    """Adds ``sylva eval map_building`` to the evaluation sub-verbs."""
    p = subparsers.add_parser("map_building", help="map-building trajectory and elevation accuracy on simulated walks")
    p.add_argument("--json", help="write the figures to this file")
    p.add_argument("--quick", action="store_true", help="one small stand with a coarse sensor")
    p.add_argument("--sizes", type=float, nargs="+", default=[34.0, 40.0, 46.0],
                   help="square stand sizes (m); 34/40/46 m give 153/219/303 m walks")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--no-gyro", action="store_true",
                   help="deskew without the simulated gyro (the in-sweep rotation estimated from each scan)")
    p.set_defaults(func=_run)
