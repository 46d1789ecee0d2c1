"""Python API of sylva.perception beyond test_perception.py: the stem fitter's stem fit, the
new detector / sweep config fields, stand tiles with stems on tile borders, and the
evaluation's sweep dump + replay (sylva eval detection --replay) on a hand-made sweep."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sylva import perception
from sylva.evaluation import detection


def _stem(x, y, r, z_top=4.0, arc=2 * np.pi, noise=0.003, seed=0, step=0.02):
    rng = np.random.default_rng(seed)
    z = np.arange(0.0, z_top, step)
    a = np.arange(-arc / 2, arc / 2, step / r)
    zz, aa = np.meshgrid(z, a)
    rr = r + rng.normal(0, noise, zz.shape)
    return np.c_[(x + rr * np.cos(aa)).ravel(), (y + rr * np.sin(aa)).ravel(), zz.ravel()]


def _ground(x0, y0, x1, y1, z=0.0):
    g = np.mgrid[x0:x1:0.05, y0:y1:0.05].reshape(2, -1).T
    return np.c_[g, np.full(len(g), z)]


def test_stem_fitter_fit_stem_axis_and_dbh():
    pts = _stem(1.0, 2.0, 0.15)
    fit = perception.StemFitter().fit_stem(pts, pts[:, 2].tolist(), 0.4, 3.0, 0.2)
    assert fit.axis_ok
    np.testing.assert_allclose(fit.base_xy, [1.0, 2.0], atol=0.005)
    np.testing.assert_allclose(fit.lean_per_m, [0.0, 0.0], atol=0.005)
    assert fit.dbh_m == pytest.approx(0.30, abs=0.005)
    assert fit.breast_height.ok and fit.breast_height.height_m == pytest.approx(1.3)
    assert len(fit.slices) == 14
    with pytest.raises(ValueError, match="heights"):
        perception.StemFitter().fit_stem(pts, [0.0, 1.0])


def test_elliptic_section_on_a_one_sided_elliptic_stem():
    # Semi-axes 0.2 (1 +- 0.08), major axis towards the viewer (+x): the near half only. The
    # circle of that half is ~4 cm too small; the elliptic section gives the mean diameter.
    rng = np.random.default_rng(4)
    t = np.linspace(-np.pi / 2, np.pi / 2, 150)
    z = np.arange(0.3, 3.0, 0.02)
    tt, zz = np.meshgrid(t, z)
    x = 0.2 * 1.08 * np.cos(tt) + rng.normal(0, 0.005, tt.shape)
    y = 0.2 * 0.92 * np.sin(tt)
    pts = np.c_[x.ravel(), y.ravel(), zz.ravel()]
    fit = perception.StemFitter().fit_stem(pts, pts[:, 2].tolist(), 0.4, 3.0, 0.2)
    assert fit.breast_height.diameter_m < 0.38
    s = fit.breast_section
    assert s.ok and s.height_m == pytest.approx(1.3) and s.num_slices >= 15
    assert fit.dbh_m == pytest.approx(s.mean_diameter_m)
    assert s.mean_diameter_m == pytest.approx(0.40, abs=0.01)
    assert s.ellipticity == pytest.approx(0.08, abs=0.03) and abs(s.major_azimuth_rad) < 0.2
    off = perception.StemFitterConfig()
    off.elliptic_section = False
    fit2 = perception.StemFitter(off).fit_stem(pts, pts[:, 2].tolist(), 0.4, 3.0, 0.2)
    assert not fit2.breast_section.ok and fit2.dbh_m == pytest.approx(fit2.breast_height.diameter_m)


def test_new_config_fields_roundtrip_and_validation():
    d = perception.TreeDetectorConfig()
    assert d.fit_on_all_points is True and d.stem.ransac_max_points == 1000
    d.fit_on_all_points = False
    d.stem.ransac_max_points = 400
    back = perception.TreeDetectorConfig.from_yaml(d.to_yaml())
    assert back.fit_on_all_points is False and back.stem.ransac_max_points == 400
    with pytest.raises(ValueError, match="ransac_max_points"):
        perception.StemFitterConfig.from_yaml("ransac_max_points: 2\n")
    s = perception.MachineSweepConfig()
    assert s.slew_accept_rad == pytest.approx(0.1) and s.yaw_integral_gain_per_s2 == pytest.approx(1.0)
    s.slew_accept_rad = 0.05
    assert perception.MachineSweepConfig.from_yaml(s.to_yaml()).slew_accept_rad == pytest.approx(0.05)
    with pytest.raises(ValueError, match="slew_accept_rad"):
        perception.MachineSweepConfig.from_yaml("slew_accept_rad: 0.001\n")
    with pytest.raises(ValueError, match="max_cabin_rate_radps"):
        perception.MachineSweepConfig.from_yaml("max_cabin_rate_radps: 0.1\n")
    # The tuck pose: NaN, the kinematics' retracted arm (a YAML round trip keeps it NaN); or one of its own.
    assert s.tuck_arm is True and math.isnan(s.tuck_boom_rad) and math.isnan(s.tuck_dipper_rad)
    assert math.isnan(perception.MachineSweepConfig.from_yaml(s.to_yaml()).tuck_boom_rad)
    s.tuck_boom_rad, s.tuck_dipper_rad = 1.0, -2.6
    assert perception.MachineSweepConfig.from_yaml(s.to_yaml()).tuck_dipper_rad == pytest.approx(-2.6)
    with pytest.raises(ValueError, match="tuck_boom_rad and tuck_dipper_rad"):
        perception.MachineSweepConfig.from_yaml("tuck_boom_rad: 1.0\n")
    s.tuck_arm = False
    assert perception.MachineSweepConfig.from_yaml(s.to_yaml()).tuck_arm is False
    with pytest.raises(ValueError, match="tuck_rate_radps"):
        perception.MachineSweepConfig.from_yaml("tuck_rate_radps: 0\n")


def test_stand_stems_on_tile_borders_reported_once():
    # Stems centred exactly on the 6 m tile borders (x = 6, y = 6 and the corner): each tile
    # estimates them a hair apart; every stem must come out exactly once.
    stems = [(6.0, 3.0, 0.15), (3.0, 6.0, 0.12), (6.0, 6.0, 0.2), (9.0, 9.0, 0.1), (6.0, 9.5, 0.18)]
    cloud = np.vstack([_ground(0, 0, 12, 12)] + [_stem(x, y, r, seed=i) for i, (x, y, r) in enumerate(stems)])
    cfg = perception.StandDetectorConfig()
    cfg.tile_size_m = 6.0
    res = perception.StandDetector(cfg).detect(cloud)
    pos = res.arrays()["positions"][:, :2]
    assert len(pos) == len(stems), pos
    for x, y, _ in stems:
        assert np.sum(np.linalg.norm(pos - [x, y], axis=1) < 0.05) == 1, (x, y, pos)
    one = perception.StandDetectorConfig()
    one.tile_size_m = 30.0
    assert len(perception.StandDetector(one).detect(cloud).trees) == len(stems)


def test_first_point_voxel_mask_matches_the_cpp_cap():
    p = np.array([[0, 0, 0], [0.001, 0.001, 0.001], [0.5, 0, 0], [0.501, 0, 0], [0.2, 0.2, 0.2]])
    m = detection.first_point_voxel_mask(p, 0.1)
    assert m.tolist() == [True, False, True, False, True]
    assert detection.first_point_voxel_mask(p, 0.0).all()


def _fake_sweep(path, clutter="medium"):
    """A saved machine sweep: two stems seen from one side in the local frame, map = local
    shifted by (10, 20); the second true stem is hidden (no points): counted unseen."""
    loc = np.vstack([_ground(-1, -3.5, 7, 3.5), _stem(3.0, 0.5, 0.15, arc=np.pi, seed=1),
                     _stem(4.2, -1.0, 0.2, arc=np.pi, seed=2)])
    T = np.eye(4)
    T[:2, 3] = [10.0, 20.0]
    trees_local = np.array([[3.0, 0.5], [4.2, -1.0], [2.0, -2.0]])
    np.savez_compressed(
        path, local_xyz=loc, map_T_local=T, expected_map=np.array([13.0, 20.0]), expected_in_local=np.array([3.0, 0.0]),
        target_id=0, density=0.1, clutter=clutter, sweep_status="ok", assembler_voxel_m=0.0,
        tree_id=np.array([0, 1, 2]), tree_position=trees_local + [10.0, 20.0], tree_base_z=np.zeros(3),
        tree_breast_height_center=np.c_[trees_local + [10.0, 20.0], np.full(3, 1.3)],
        tree_dbh_m=np.array([0.30, 0.40, 0.25]), tree_ellipticity=np.zeros(3), tree_ellipse_azimuth_rad=np.zeros(3))


def test_replay_machine_patches_scores_a_saved_sweep(tmp_path):
    _fake_sweep(tmp_path / "a.npz")
    _fake_sweep(tmp_path / "b.npz", clutter="low")
    res = detection.replay_machine_patches(str(tmp_path))
    assert res["sweeps"] == 2
    m = res["machine_patches"]
    assert m["true_positives"] == 4 and m["false_positives"] == 0 and m["false_negatives"] == 0
    assert m["unseen_true_stems"] == 2 and m["recall_all"] == pytest.approx(4 / 6)
    assert m["position_error_m"] < 0.02
    med = res["machine_patches_medium_clutter"]
    assert med["true_positives"] == 2
    rec = res["patches"][0]
    assert rec["tp"] == 2 and rec["unseen"] == 1 and len(rec["detections"]) == 2
    assert {d["source"] for d in rec["detections"]} <= {"stem", "cluster"}
    # The assembler cap emulated on the raw sweep still finds both stems.
    capped = detection.replay_machine_patches(str(tmp_path), assembler_voxel_m=0.02)
    assert capped["machine_patches"]["true_positives"] == 4
    # A detector config that cannot find anything: every seen stem is a miss.
    cfg = perception.TreeDetectorConfig()
    cfg.use_stem_search = False
    cfg.min_cluster_points = 10 ** 6
    none = detection.replay_machine_patches(str(tmp_path), cfg)
    assert none["machine_patches"]["true_positives"] == 0 and none["machine_patches"]["false_negatives"] == 4


def test_eval_detection_cli_replay_and_bad_clutter(tmp_path):
    _fake_sweep(tmp_path / "a.npz")
    out = tmp_path / "r.json"
    p = subprocess.run([sys.executable, "-m", "sylva", "eval", "detection", "--replay", str(tmp_path), "--json", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert json.loads(out.read_text())["machine_patches"]["true_positives"] == 2
    p = subprocess.run([sys.executable, "-m", "sylva", "eval", "detection", "--clutter", "extreme"],
                       capture_output=True, text=True)
    assert p.returncode == 1 and "extreme" in p.stderr


def test_a_trunk_clustered_with_its_bushes_is_one_tree():
    """A patch of the handheld map (sylva::sim, 0.1 trees/m^2, medium clutter) where a 0.26 m
    trunk stands between two bushes: the paper's cluster step sees trunk and bushes as one blob
    centred 0.6 m off the trunk, whose own stem fit finds nothing. The detector reports the
    trunk once: no detection lies farther than the merge distance from every true stem."""
    world, cloud = detection.make_stand(24.0, 0.1, "medium", 1)
    xyz = np.asarray(cloud.xyz) + np.asarray(cloud.origin)
    centre = np.array([5.03, 19.11])
    patch = xyz[np.all(np.abs(xyz[:, :2] - centre) <= 3.0, axis=1)]
    r = perception.TreeDetector().detect(patch)
    true_xy = np.asarray(world.trees_arrays()["position"])[:, :2]
    det_xy = r.arrays()["positions"][:, :2]
    off = [np.linalg.norm(true_xy - p, axis=1).min() for p in det_xy]
    assert len(det_xy) >= 3 and max(off) < perception.TreeDetectorConfig().merge_distance_m, (det_xy, off)
    assert r.stats["merged_duplicates"] >= 1
