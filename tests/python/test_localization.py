"""Python API of scan-to-map localization (sylva.localization, part A)."""
import math

import numpy as np
import pytest

import sylva

loc = sylva.localization
core = sylva.core


def scene(seed=0, trunks=True):
    """Sloped bumpy ground plus vertical cylinders: every direction is constrained."""
    rng = np.random.default_rng(seed)
    g = np.mgrid[-12:12:0.15, -12:12:0.15].reshape(2, -1).T
    g = g + rng.uniform(-0.03, 0.03, g.shape)
    z = 0.03 * g[:, 0] + 0.1 * np.sin(0.3 * g[:, 1])
    parts = [np.column_stack([g, z])]
    if trunks:
        for cx, cy, r in [(4, 2, 0.2), (-3, 5, 0.3), (6, -4, 0.25), (-7, -6, 0.2), (1, -9, 0.35), (-10, 3, 0.3), (9, 8, 0.2)]:
            a, h = np.meshgrid(np.arange(0, 2 * math.pi, 0.12), np.arange(0, 6, 0.1))
            parts.append(np.column_stack([cx + r * np.cos(a.ravel()), cy + r * np.sin(a.ravel()), h.ravel()]))
    return np.vstack(parts)


def transform(pose, pts):
    m = pose.matrix()
    return pts @ m[:3, :3].T + m[:3, 3]


def test_voxel_map_nearest_and_normals():
    vm = loc.VoxelMap.from_points(scene(trunks=False))
    assert len(vm) > 1000
    assert vm.points.shape == (vm.size, 3) and vm.normals.shape == (vm.size, 3)
    up = vm.normals[np.asarray(vm.normal_valid)][:, 2]
    assert np.mean(up > 0.97) > 0.95
    i, d = vm.nearest([0.0, 0.0, 0.0])
    assert d == pytest.approx(np.min(np.linalg.norm(vm.points, axis=1)))
    assert vm.knn([0.0, 0.0, 0.0], 3)[0] == i


def test_icp_recovers_transform_and_reports_health():
    vm = loc.VoxelMap.from_points(scene())
    truth = core.Pose3.from_rpy([0.8, -0.5, 0.2], 0.01, -0.01, 0.1)
    src = loc.voxel_downsample(transform(truth.inverse(), scene(1)), 0.3)
    cfg = loc.IcpConfig()
    cfg.robust_kernel = "huber"
    cfg.max_correspondence_distance_m = 2.0
    cfg.max_pose_jump_m = 3.0
    r = loc.PointToPlaneIcp(cfg).align(vm, src, core.Pose3())
    assert r.status == loc.IcpStatus.OK and r.ok(), r
    assert np.linalg.norm(r.pose.translation - truth.translation) < 0.02
    assert r.covariance.shape == (6, 6) and np.all(np.linalg.eigvalsh(r.covariance) > 0)
    assert r.health["converged"] and not r.health["degenerate"]
    far = loc.PointToPlaneIcp().align(vm, src, core.Pose3.from_rpy([80.0, 0, 0], 0, 0, 0))
    assert far.status == loc.IcpStatus.TOO_FEW_CORRESPONDENCES and not far.ok()
    flat = loc.PointToPlaneIcp().align(loc.VoxelMap.from_points(scene(trunks=False)),
                                       loc.voxel_downsample(scene(1, trunks=False), 0.3), core.Pose3())
    assert flat.status == loc.IcpStatus.DEGENERATE and flat.health["degenerate"]


def test_config_yaml_and_bad_values():
    c = loc.IcpLocalizerConfig()
    c.icp.max_iterations = 9
    c.scan_voxel_size_m = 0.3
    back = loc.IcpLocalizerConfig.from_yaml(c.to_yaml())
    assert back.icp.max_iterations == 9 and back.scan_voxel_size_m == pytest.approx(0.3)
    with pytest.raises(ValueError, match="robust_kernel"):
        loc.IcpConfig.from_yaml("robust_kernel: tukey\n")
    with pytest.raises(ValueError, match="voxel_size_m"):
        loc.voxel_downsample(np.zeros((3, 3)), 0.0)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        loc.PointToPlaneIcp().align(loc.VoxelMap.from_points(scene()), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="fine_candidates"):
        loc.RelocalizerConfig.from_yaml("fine_candidates: 50\n")


def test_deskew_moves_points_by_the_motion():
    cloud = core.PointCloud(np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    cloud.timestamp = [0.0, 1.0]
    motion = loc.SensorMotion.from_velocity([2.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    out = loc.deskew_scan(cloud, motion, 0.0)
    assert out.xyz[0] == pytest.approx([1.0, 0.0, 0.0])
    assert out.xyz[1] == pytest.approx([3.0, 0.0, 0.0])  # measured 2 m further along
    with pytest.raises(ValueError, match="timestamps"):
        loc.deskew_scan(core.PointCloud(np.zeros((2, 3))), motion, 0.0)


def test_localizer_tracks_a_sensor_in_the_scene():
    vm = loc.VoxelMap.from_points(scene())
    cfg = loc.IcpLocalizerConfig()
    cfg.min_range_m = 0.5
    cfg.scan_voxel_size_m = 0.3
    lz = loc.IcpLocalizer(vm, cfg)
    assert lz.update(core.PointCloud(scene(1)), 0.0).status == loc.LocalizationStatus.NOT_INITIALIZED
    lz.initialize(core.Pose3(), 0.0)
    for k in range(1, 4):
        truth = core.Pose3.from_rpy([0.3 * k, 0.1 * k, 0.0], 0.0, 0.0, 0.02 * k)
        scan = core.PointCloud(transform(truth.inverse(), scene(k)))
        r = lz.update(scan, 0.1 * k)
        assert r.ok(), (r.status_name, r.icp)
        assert np.linalg.norm(r.pose.translation - truth.translation) < 0.03
    with pytest.raises(ValueError, match="empty"):
        loc.IcpLocalizer(loc.VoxelMap(), cfg)


def test_localize_cli_takes_map_and_scans_as_options_or_arguments(tmp_path):
    import subprocess
    import sys

    def run(*args):
        return subprocess.run([sys.executable, "-m", "sylva", "localize", *args, "-o", str(tmp_path / "t.csv")],
                              capture_output=True, text=True, timeout=120)

    missing = str(tmp_path / "nomap.las")
    p = run("--map", missing, "--scans", str(tmp_path))
    assert p.returncode != 0 and "nomap.las: no such file" in p.stderr, p.stderr
    p = run(missing, str(tmp_path))
    assert p.returncode != 0 and "nomap.las: no such file" in p.stderr, p.stderr
    p = run("--scans", str(tmp_path))
    assert p.returncode != 0 and "no map" in p.stderr, p.stderr
    p = run("a.las", str(tmp_path), "--map", "b.las")
    assert p.returncode != 0 and "map given twice" in p.stderr, p.stderr
