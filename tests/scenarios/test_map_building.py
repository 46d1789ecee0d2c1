"""Scenario: a short seeded handheld walk through a small simulated stand -> scans directory
(with the walk's gyro stream) -> `sylva build-map` (odometry, loop closures, pose graph) -> the map and the trajectory
agree with the ground truth. Coarse sensor (32 x 256) so that it runs in well under 30 s."""
import json
import os
import subprocess
import sys

import numpy as np

import sylva  # noqa: F401
from sylva import io, localization, sim


def _sequence(tmp_path):
    forest = sim.ForestConfig()
    forest.size_x_m = forest.size_y_m = 20.0
    forest.density_trees_per_m2 = 0.12
    forest.layout = "uniform"
    forest.seed = 11
    forest.apply_clutter_level("low")
    world = sim.ForestWorld.generate(forest)
    cfg = sim.ScanSequenceConfig()
    cfg.walk.lidar.beams = 32
    cfg.walk.lidar.horizontal_samples = 256
    cfg.walk.lane_spacing_m = 6.0
    cfg.max_length_m = 44.0
    cfg.seed = 5
    seq = sim.simulate_scan_sequence(world, cfg)
    d = tmp_path / "scans"
    localization.write_scan_directory(str(d), list(seq.scans), list(seq.time_s), list(seq.ground_truth),
                                      list(seq.odometry), localization.GyroStream(seq.gyro_time_s, seq.gyro_rate_radps))
    return world, seq, d


def test_build_map_cli_on_a_seeded_walk(tmp_path):
    world, seq, scans = _sequence(tmp_path)
    out = tmp_path / "map.las"
    summary = tmp_path / "summary.json"
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-m", "sylva", "build-map", "--scans", str(scans), "-o", str(out),
                        "--json", str(summary)], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "build map: odometry" in r.stderr  # progress
    assert "with the gyro (gyro.csv)" in r.stderr
    s = json.loads(summary.read_text())
    assert s["scans"] == len(seq) and s["gyro"] is True
    assert s["loops_accepted"] >= 2
    # With the gyro the coarse sensor's odometry drifts ~0.08 m over 44 m (~0.14 m without);
    # loops + gravity must cut that, and the map's shape (aligned) must be good to a few cm.
    assert s["ate_m"] < 0.1, s
    assert s["ate_m"] < s["ate_odometry_m"], s
    assert s["ate_aligned_m"] < 0.04, s
    # The map: ground points on the true terrain.
    cloud = io.read_point_cloud(str(out))
    xyz = np.asarray(cloud.xyz) + np.asarray(cloud.origin)
    inner = (xyz[:, 0] > 2) & (xyz[:, 0] < 18) & (xyz[:, 1] > 2) & (xyz[:, 1] < 18)
    xyz = xyz[inner][::5]
    dz = np.array([p[2] - world.terrain_height(p[0], p[1]) for p in xyz])
    ground = np.abs(dz) < 0.3
    assert ground.sum() > 500
    assert np.mean(np.abs(dz[ground]) < 0.08) > 0.8
    # The trajectory CSV has one row per scan.
    traj = localization.read_pose_csv(str(tmp_path / "map_trajectory.csv"))
    assert len(traj) == len(seq)
