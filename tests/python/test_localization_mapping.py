"""Python API of map building: scan sequences, scans directory, pose graph, odometry,
map builder, ATE, and `sylva build-map` errors."""
import os
import subprocess
import sys

import numpy as np
import pytest

import sylva  # noqa: F401
from sylva import core, localization, sim


def _world():
    f = sim.ForestConfig()
    f.size_x_m = f.size_y_m = 16.0
    f.density_trees_per_m2 = 0.1
    f.layout = "uniform"
    f.apply_clutter_level("none")
    return sim.ForestWorld.generate(f)


def _sequence(length=5.0):
    cfg = sim.ScanSequenceConfig()
    cfg.walk.lidar.beams = 16
    cfg.walk.lidar.horizontal_samples = 256
    cfg.max_length_m = length
    return sim.simulate_scan_sequence(_world(), cfg)


def test_scan_sequence_and_directory_round_trip(tmp_path):
    seq = _sequence()
    assert len(seq) == 6 and len(seq.ground_truth) == 6 and len(seq.odometry) == 6
    assert len(seq.scans[0].timestamp) == len(seq.scans[0])
    cfg = sim.ScanSequenceConfig.from_yaml(sim.ScanSequenceConfig().to_yaml())
    assert cfg.platform == "handheld"
    with pytest.raises(ValueError):
        sim.ScanSequenceConfig.from_yaml("platform: drone\n")
    d = tmp_path / "scans"
    gyro = localization.GyroStream(seq.gyro_time_s, seq.gyro_rate_radps)
    localization.write_scan_directory(str(d), list(seq.scans), list(seq.time_s), list(seq.ground_truth),
                                      list(seq.odometry), gyro)
    assert (d / "scan_000005.las").is_file() and (d / "odometry.csv").is_file() and (d / "gyro.csv").is_file()
    assert np.array_equal(np.asarray(localization.read_gyro_csv(str(d / "gyro.csv")).rates), np.asarray(gyro.rates))
    sd = localization.ScanDirectory.open(str(d))
    assert len(sd) == 6 and sd.has_trajectory() and sd.has_odometry() and sd.has_gyro()
    scan = sd.read_scan(2)
    assert np.max(np.abs(np.asarray(scan.xyz) - np.asarray(seq.scans[2].xyz))) < 6e-4
    traj = sd.trajectory()
    assert traj[3].index == 3 and traj[3].time_s == seq.time_s[3]
    with pytest.raises(OSError):
        localization.ScanDirectory.open(str(tmp_path / "missing"))


def test_gyro_stream_of_a_sequence_deskews_and_bad_streams_are_named():
    seq = _sequence(3.0)
    t, w = np.asarray(seq.gyro_time_s), np.asarray(seq.gyro_rate_radps)
    assert w.shape == (len(t), 3) and t[0] == 0.0 and t[-1] > seq.time_s[-1] + seq.sweep_duration_s
    gyro = localization.GyroStream(t, w, "walk gyro")
    assert len(gyro) == len(t) and gyro.covers(seq.time_s[0], seq.time_s[-1])
    # The stream's rotation over a sweep is the simulator's (up to the gyro's noise and bias).
    k = 2
    sweep = seq.ground_truth[k].inverse() * seq.ground_truth_end[k]
    span = seq.sweep_duration_s * 255 / 256
    got = gyro.rotation(seq.time_s[k], seq.time_s[k] + span)
    r = np.asarray((got.inverse() * sweep).matrix())[:3, :3]
    assert np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)) < 2e-3
    scan = seq.scans[k]
    desk = localization.deskew_scan_with_gyro(scan, localization.SensorMotion(), gyro, seq.time_s[k])
    assert len(desk) == len(scan)
    builder = localization.MapBuilder()
    builder.set_gyro(gyro)
    assert builder.has_gyro()
    for i in range(len(seq)):
        builder.add_scan(seq.scans[i], seq.time_s[i], seq.odometry[i])
    assert len(builder.poses()) == len(seq)
    with pytest.raises(ValueError, match="before the first scan"):
        builder.set_gyro(gyro)
    bad = t.copy()
    bad[5] = bad[4]
    with pytest.raises(ValueError, match="walk gyro.*sample 5"):
        localization.GyroStream(bad, w, "walk gyro")
    with pytest.raises(ValueError, match="rad/s"):
        localization.GyroStream(t, np.degrees(w) * 100.0, "walk gyro")
    late = localization.MapBuilder()
    late.set_gyro(localization.GyroStream(t[:50], w[:50], "short gyro"))
    with pytest.raises(ValueError, match="short gyro"):
        late.add_scan(seq.scans[-1], seq.time_s[-1], seq.odometry[-1])


def test_pose_graph_closes_a_square():
    g = localization.PoseGraph()
    truth = [core.Pose3.from_rpy(np.array(p, dtype=float), 0.0, 0.0, yaw)
             for p, yaw in [((0, 0, 0), 0.0), ((4, 0, 0), np.pi / 2), ((4, 4, 0), np.pi), ((0, 4, 0), -np.pi / 2)]]
    drift = core.Pose3.from_rpy(np.array([0.0, 0.0, 0.0]), 0.0, 0.0, 0.05)
    est = truth[0]
    g.add_node(est)
    for i in range(1, 4):
        meas = truth[i - 1].inverse() * truth[i]
        est = est * drift * meas  # a drifting chain
        g.add_node(est)
        g.add_edge(i - 1, i, meas)
    g.add_edge(3, 0, truth[3].inverse() * truth[0], np.eye(6) * 10.0, True)
    before = localization.absolute_trajectory_error(g.poses(), truth, False)
    r = g.optimize()
    assert r.converged
    after = localization.absolute_trajectory_error(g.poses(), truth, False)
    assert after < 0.2 * before
    with pytest.raises(ValueError):
        g.add_edge(0, 9, truth[0])


def test_map_builder_api():
    seq = _sequence(6.0)
    cfg = localization.MapBuilderConfig()
    cfg.loop_closure = False
    assert "loop_search_radius_m" in cfg.to_yaml()
    b = localization.MapBuilder(cfg)
    for k in range(len(seq)):
        step = b.add_scan(seq.scans[k], seq.time_s[k], seq.odometry[k])
    assert step.registered
    rep = b.optimize()
    assert rep.scans == len(seq)
    m = b.build_map()
    assert len(m) > 1000
    assert localization.absolute_trajectory_error(b.poses(), list(seq.ground_truth), False) < 0.08
    bad = localization.MapBuilderConfig()
    bad.loop_rounds = 0
    with pytest.raises(ValueError):
        localization.MapBuilder(bad)


def test_build_map_cli_errors(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sylva", "build-map", "--scans", str(tmp_path / "nope"), "-o",
                        str(tmp_path / "m.las")], capture_output=True, text=True, env=dict(os.environ))
    assert r.returncode == 1
    assert "not a directory" in r.stderr
    (tmp_path / "empty").mkdir()
    r = subprocess.run([sys.executable, "-m", "sylva", "build-map", "--scans", str(tmp_path / "empty"), "-o",
                        str(tmp_path / "m.las")], capture_output=True, text=True, env=dict(os.environ))
    assert r.returncode == 1
    assert "no scan_" in r.stderr
