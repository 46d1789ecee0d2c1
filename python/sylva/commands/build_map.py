"""``sylva build-map --scans DIR -o map.las``: LiDAR odometry, loop closures and a pose
graph over a scans directory (scan_NNNNNN.las + odometry.csv / trajectory.csv / gyro.csv, see
docs/map_building.md); writes the map cloud (LAS/LAZ/PCD/PLY/XYZ by extension), the optimised
trajectory (CSV) and a JSON summary."""
import json
import os
import sys

from .. import io, localization
from ..mapping_job import StageProgress


def _run(args):
    if not os.path.isdir(args.scans):
        raise OSError("{}: not a directory (expected a scans directory)".format(args.scans))
    config = localization.MapBuilderConfig.load(args.config) if args.config else localization.MapBuilderConfig()
    if args.no_loops:
        config.loop_closure = False
    if args.voxel is not None:
        if not args.voxel > 0:
            raise ValueError("--voxel must be > 0, got {}".format(args.voxel))
        config.map_voxel_size_m = args.voxel
    config.validate()
    directory = localization.ScanDirectory.open(args.scans)
    progress = StageProgress(quiet=args.quiet)
    use_gyro = directory.has_gyro() and not args.no_gyro
    print("sylva build-map: {} scans from {}{}{}".format(
        len(directory), args.scans, " with the odometry prior" if directory.has_odometry() and not args.no_prior else "",
        " with the gyro (gyro.csv)" if use_gyro else ""), file=sys.stderr)
    out = localization.build_map_from_directory(directory, config, not args.no_prior, progress, use_gyro=use_gyro)
    io.write_point_cloud(args.output, out.map)
    trajectory_path = args.trajectory or os.path.splitext(args.output)[0] + "_trajectory.csv"
    indices = directory.indices
    localization.write_pose_csv(trajectory_path, [localization.StampedPose(indices[i], out.times[i], out.poses[i])
                                                  for i in range(len(out.poses))])
    rep = out.report
    summary = {
        "scans": rep.scans, "gyro": use_gyro, "map_points": len(out.map), "trajectory_length_m": rep.trajectory_length_m,
        "odometry_failures": rep.odometry_failures, "loop_candidates": rep.loop_candidates,
        "loops_accepted": rep.loops_accepted, "loops_rejected_outlier": rep.loops_rejected_outlier,
        "graph_converged": rep.graph.converged, "odometry_s": rep.odometry_time_s, "loop_s": rep.loop_time_s,
        "optimization_s": rep.optimization_time_s, "map": os.path.abspath(args.output),
        "trajectory": os.path.abspath(trajectory_path),
    }
    if directory.has_trajectory():
        truth = {p.index: p.pose for p in directory.trajectory()}
        if all(i in truth for i in indices) and len(indices) >= 3:
            gt = [truth[i] for i in indices]
            summary["ate_m"] = localization.absolute_trajectory_error(out.poses, gt, False)
            summary["ate_aligned_m"] = localization.absolute_trajectory_error(out.poses, gt, True)
            summary["ate_odometry_m"] = localization.absolute_trajectory_error(out.odometry_poses, gt, False)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)
    print("sylva build-map: {} points, {:.1f} m trajectory, {} loops ({} rejected); wrote {} and {}".format(
        summary["map_points"], summary["trajectory_length_m"], rep.loops_accepted, rep.loops_rejected_outlier,
        args.output, trajectory_path), file=sys.stderr)
    if "ate_m" in summary:
        print("sylva build-map: trajectory error vs trajectory.csv: {:.3f} m (odometry alone {:.3f} m)".format(
            summary["ate_m"], summary["ate_odometry_m"]), file=sys.stderr)
    return 0


def register(subparsers):
    """Adds ``sylva build-map`` to the command's verbs."""
    p = subparsers.add_parser("build-map", help="build a map cloud from a scans directory (odometry + loop closures)",
                              description="LiDAR odometry, loop closures and pose-graph optimisation over "
                                          "DIR/scan_NNNNNN.las (with DIR/odometry.csv as the motion prior).")
    p.add_argument("--scans", required=True,
                   help="scans directory (scan_NNNNNN.las, odometry.csv, trajectory.csv, gyro.csv)")
    p.add_argument("-o", "--output", required=True, help="map cloud to write (.las, .laz, .pcd, .ply, .xyz)")
    p.add_argument("--trajectory", help="optimised trajectory CSV (default: <output>_trajectory.csv)")
    p.add_argument("--config", help="MapBuilderConfig YAML")
    p.add_argument("--voxel", type=float, help="map voxel size in metres (default 0.05)")
    p.add_argument("--no-loops", action="store_true", help="odometry only (no loop closure search)")
    p.add_argument("--no-prior", action="store_true", help="ignore odometry.csv (constant-velocity guesses)")
    p.add_argument("--no-gyro", action="store_true",
                   help="ignore gyro.csv (each sweep's rotation estimated from the scan itself)")
    p.add_argument("--json", help="write the summary to this file")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_run)
