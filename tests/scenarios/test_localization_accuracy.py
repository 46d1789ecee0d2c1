"""Scenario: localize a short seeded machine drive (64-beam LiDAR on the machine's back,
rear ~180 deg view, drifting odometry) in a prior map from a simulated handheld walk and
check its accuracy against the simulator's ground truth, every scan accepted.
It asserts the targets (mean <= 0.05 m, max <= 0.20 m); measured 0.018 / 0.066 m
with the sweep-motion estimate of the IcpLocalizer (0.039 / 0.082 m without it). Kept short (< 30 s on 2 cores); the full
150-250 m drives are in `sylva eval localization`.
"""
import numpy as np

import sylva
from sylva.evaluation.localization import build_map, make_world, run_localizer, simulate_drive

INTERIM_MEAN_M = 0.05  # the issue targets
INTERIM_MAX_M = 0.20


def test_localization_accuracy_on_a_short_seeded_drive():
    world = make_world(36.0, 30.0, seed=21)
    vm = sylva.localization.VoxelMap.build(build_map(world, seed=21, keyframe_spacing_m=4.0))
    drive = simulate_drive(world, seed=5, length_m=25.0)
    rows = run_localizer(vm, drive)
    assert len(rows) >= 20
    err = np.array([r["error_m"] for r in rows])
    odo = np.array([r["odometry_error_m"] for r in rows])
    statuses = [r["status"] for r in rows]
    assert statuses.count("ok") == len(rows), statuses
    assert err.mean() <= INTERIM_MEAN_M, err  # issue target 0.05 m
    assert err.max() <= INTERIM_MAX_M, err    # issue target 0.20 m
    assert max(r["yaw_error_rad"] for r in rows) < np.radians(2.0)
    assert odo.max() > 0.05  # the odometry did drift, so the map did the work
