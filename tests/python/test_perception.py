"""Python API of sylva.perception on synthetic stems."""
import numpy as np
import pytest

import sylva
from sylva import perception


def _stem(x, y, r, n_z=200, arc=2 * np.pi, noise=0.003, seed=0):
    rng = np.random.default_rng(seed)
    z = np.repeat(np.linspace(0.0, 5.0, n_z), 40)
    a = np.tile(np.linspace(-arc / 2, arc / 2, 40), n_z)
    rr = r + rng.normal(0, noise, a.size)
    return np.c_[x + rr * np.cos(a), y + rr * np.sin(a), z]


def _ground(size=6.0):
    g = np.mgrid[0:size:0.05, 0:size:0.05].reshape(2, -1).T
    return np.c_[g, np.zeros(len(g))]


def test_config_yaml_roundtrip_and_validation():
    c = perception.TreeDetectorConfig()
    assert c.min_cluster_points == 1000 and c.max_cluster_width_m == 2.5 and c.min_gravity_alignment == 0.8
    c.cluster_tolerance_m = 0.08
    c.stem.breast_height_m = 1.4
    back = perception.TreeDetectorConfig.from_yaml(c.to_yaml())
    assert back.cluster_tolerance_m == pytest.approx(0.08)
    assert back.stem.breast_height_m == pytest.approx(1.4)
    with pytest.raises(ValueError):
        perception.TreeDetectorConfig.from_yaml("ground_mode: plane\n")
    with pytest.raises(ValueError):
        perception.TreeDetectorConfig.from_yaml("no_such_key: 1\n")


def test_detect_two_stems_with_target():
    cloud = np.vstack([_ground(), _stem(1.5, 1.5, 0.15), _stem(4.0, 4.0, 0.1, seed=1)])
    res = perception.TreeDetector().detect(cloud, expected_xy=(3.5, 3.8))
    assert res.status == "ok"
    arr = res.arrays()
    assert arr["positions"].shape == (2, 3)
    order = np.argsort(arr["positions"][:, 0])
    np.testing.assert_allclose(arr["positions"][order, :2], [[1.5, 1.5], [4.0, 4.0]], atol=0.03)
    np.testing.assert_allclose(arr["dbh_m"][order], [0.3, 0.2], atol=0.015)
    assert res.target is not None and abs(res.target.position[0] - 4.0) < 0.05
    assert res.stats["stems"] >= 2
    with pytest.raises(ValueError):
        perception.TreeDetector().detect(np.zeros((5, 2)))


def test_stem_fitter_partial_arc():
    pts = _stem(0.0, 0.0, 0.2, n_z=3, arc=np.pi)[:, :2]
    fit = perception.StemFitter().fit_circle(pts)
    assert fit.ok
    assert fit.diameter_m == pytest.approx(0.4, abs=0.01)
    assert 0.4 < fit.arc_coverage < 0.65


def test_stand_detector_csv(tmp_path):
    cloud = sylva.core.PointCloud(np.vstack([_ground(12.0), _stem(2.0, 3.0, 0.12), _stem(6.1, 6.0, 0.15),
                                             _stem(10.0, 9.0, 0.2)]))
    cfg = perception.StandDetectorConfig()
    cfg.tile_size_m = 6.0
    res = perception.StandDetector(cfg).detect(cloud)
    assert len(res.trees) == 3
    out = tmp_path / "trees.csv"
    res.write_csv(str(out))
    lines = out.read_text().splitlines()
    assert lines[0].startswith("id,x,y,z,dbh_m") and len(lines) == 4
    res.write_geojson(str(tmp_path / "trees.geojson"))
    import json

    gj = json.loads((tmp_path / "trees.geojson").read_text())
    assert len(gj["features"]) == 3


def test_self_filter_and_assembler():
    f = perception.SelfFilter()
    f.set_shapes([perception.BodyShape.box("cabin", np.eye(4), np.array([1.0, 1.0, 1.0]))])
    kept, removed = f.filter(np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]))
    assert removed == 1 and len(kept) == 1
    a = perception.LocalMapAssembler()
    a.set_sensor_extrinsic("lidar", np.eye(4))
    pose = a.sensor_pose("lidar", 0.0, 0.0, 0.3)
    assert pose.shape == (4, 4)
    s = perception.SweepScan()
    s.sensor = "lidar"
    s.cabin_yaw_rad = 0.3
    s.points = np.array([[3.0, 0.0, 0.0], [4.0, 1.0, 0.5]])
    cloud, report = a.assemble([s])
    assert report["scans"] == 1 and len(cloud) == 2


def test_machine_sweep_config_and_body_shapes():
    from sylva import sim

    c = perception.MachineSweepConfig()
    assert c.sensors == ["cabin_left", "cabin_right"]
    assert c.sweep_half_angle_rad == pytest.approx(np.radians(30.0))
    assert c.assembler.cabin_joint_xyz_m == [0.0, 0.0, 0.0]
    c.sweep_rate_radps = 0.2
    c.detector.min_cluster_points = 500
    back = perception.MachineSweepConfig.from_yaml(c.to_yaml())
    assert back.sweep_rate_radps == pytest.approx(0.2) and back.detector.min_cluster_points == 500
    with pytest.raises(ValueError, match="sweep_rate_radps"):
        perception.MachineSweepConfig.from_yaml("sweep_rate_radps: -1\n")
    # A machine without a world has no LiDARs: the sweep runs but reports no scans.
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    shapes = perception.machine_body_shapes(m)
    names = [s.name for s in shapes]
    assert {"chassis", "cabin", "boom", "dipper", "gripper", "wheel_lf", "leg_rr"} <= set(names)
    cab = shapes[names.index("cabin")]
    assert cab.contains([-0.5, 0.0, 2.5]) and not cab.contains([5.0, 0.0, 1.3], 0.1)
    c = perception.MachineSweepConfig()
    c.sweep_half_angle_rad = 0.1
    r = perception.scan_and_detect(m, [5.0, 1.0], c)
    assert r.sweep_status == "no_scans" and r.detection.status == "empty_input"
    assert "no scans" in r.message


def test_known_diameter_stem_fit_on_one_side_of_a_stem():
    # A 0.4 m stem at (5, 0), seen from the origin over 150 degrees, on six rings.
    rng = np.random.default_rng(2)
    pts = [[x, y, 0.0] for x in np.arange(3.0, 7.0, 0.1) for y in np.arange(-2.0, 2.0, 0.1)]
    for z in (0.6, 0.95, 1.3, 1.7, 2.1, 2.5):
        for a in np.radians(np.arange(105.0, 255.0, 1.5)):
            r = 0.2 + rng.normal(0.0, 0.01)
            pts.append([5.0 + r * np.cos(a), r * np.sin(a), z])
    pts = np.asarray(pts)
    f = perception.fit_stem_with_known_diameter(pts, [5.1, 0.05], 0.0, [0.0, 0.0], 0.4)
    assert f.ok, f.why
    assert np.hypot(*(np.asarray(f.centre_at(1.0)) - [5.0, 0.0])) < 0.015
    assert abs(f.ground_z_m) < 0.05
    assert not perception.fit_stem_with_known_diameter(pts, [4.0, 1.5], 0.0, [0.0, 0.0], 0.4).ok
    with pytest.raises(ValueError, match="diameter_m"):
        perception.fit_stem_with_known_diameter(pts, [5.0, 0.0], 0.0, [0.0, 0.0], float("nan"))
