"""The independent stand model (sylva.standgen): seeded determinism, ground truth that agrees
with the points it describes (stem sections at the stated position and diameter, ground
points on the terrain function), the files it writes and reads back, and clear errors on bad
configuration."""
import json
import os

import numpy as np
import pytest

from sylva import standgen
from sylva.standgen import surfaces
from sylva.standgen.las import read_las


def _config(seed=5, size=20.0, **kw):
    c = standgen.StandConfig(seed=seed, size_x_m=size, size_y_m=size, **kw)
    return c


@pytest.fixture(scope="module")
def clean_stand():
    """A stand without range noise (the bark and section shapes stay)."""
    c = _config(seed=11, size=24.0)
    c.sensor.range_noise_m = 0.0
    c.sensor.outlier_share = 0.0
    return standgen.generate(c)


def test_same_seed_same_stand_other_seed_other_stand():
    a = standgen.generate(_config(seed=3, size=12.0))
    b = standgen.generate(_config(seed=3, size=12.0))
    c = standgen.generate(_config(seed=4, size=12.0))
    assert len(a.xyz) > 10000
    np.testing.assert_array_equal(a.xyz, b.xyz)
    np.testing.assert_array_equal(a.classes, b.classes)
    assert a.stems == b.stems
    assert len(a.xyz) != len(c.xyz) or not np.array_equal(a.xyz, c.xyz)


def test_every_part_of_the_model_is_sampled(clean_stand):
    present = set(np.unique(clean_stand.classes))
    for name in ("ground", "stem", "branch", "foliage", "shrub", "herb", "sapling", "stump", "log", "debris"):
        assert surfaces.CLASS_NAMES.index(name) in present, name


def _circle_fit(p):
    a = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
    c = np.linalg.lstsq(a, (p ** 2).sum(axis=1), rcond=None)[0]
    return c[:2], np.sqrt(c[2] + c[0] ** 2 + c[1] ** 2)


def test_stem_points_lie_at_the_stated_diameter_around_the_stated_axis(clean_stand):
    s = clean_stand
    checked = 0
    for st in s.stems:
        if st["visible_fraction"] < 1.0 or st["form"] == "low_fork":
            continue
        # The axis at 1.3 m: through the stated point, along the stated lean.
        az, lean = np.radians(st["lean_azimuth_deg"]), np.radians(st["lean_deg"])
        d = np.array([np.sin(lean) * np.cos(az), np.sin(lean) * np.sin(az), np.cos(lean)])
        c = np.array([st["x"], st["y"], st["z"]])
        p = s.xyz[(s.classes == surfaces.STEM) & (s.objects == st["tree_id"])] - c
        along = p @ d
        near = np.abs(along) < 0.1
        q = p[near] - along[near, None] * d
        if len(q) < 40:
            continue
        e1 = np.cross(d, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        centre, r = _circle_fit(np.column_stack([q @ e1, q @ e2]))
        assert np.hypot(*centre) < 0.005, (st, centre)
        assert abs(2 * r - st["dbh_m"]) < 0.008, (st, 2 * r)
        # Mean distance from the axis = the mean section radius (bark furrows have zero mean).
        assert abs(2 * np.mean(np.linalg.norm(q, axis=1)) - st["dbh_m"]) < 0.008, st
        checked += 1
    assert checked >= 10


def test_ground_points_lie_on_the_terrain_function(clean_stand):
    s = clean_stand
    g = s.xyz[s.classes == surfaces.GROUND]
    dz = g[:, 2] - s.terrain_height(g[:, 0], g[:, 1])
    # Litter roughness (8 mm) is the only departure from the terrain function without range noise.
    assert abs(np.mean(dz)) < 0.001
    assert 0.005 < np.std(dz) < 0.011
    assert np.max(np.abs(dz)) < 0.06


def test_stems_stand_on_the_terrain_and_inside_the_plot(clean_stand):
    s = clean_stand
    lo = s.origin[:2]
    for st in s.stems:
        assert lo[0] <= st["x"] < lo[0] + 24.0 and lo[1] <= st["y"] < lo[1] + 24.0
        assert abs(st["base_z"] - float(s.terrain_height(st["base_x"], st["base_y"]))) < 1e-6
        assert abs(st["z"] - st["base_z"] - 1.3) < 1e-9
        assert 0.02 < st["dbh_m"] < 1.0 and st["height_m"] > 1.3


def test_written_folder_reads_back(tmp_path, clean_stand):
    s = clean_stand
    paths = s.write(str(tmp_path / "stand"), las_classes="asprs")
    back = standgen.Stand.load(str(tmp_path / "stand"))
    np.testing.assert_allclose(back.xyz, s.xyz, atol=0.0006)
    np.testing.assert_array_equal(back.classes, s.classes)
    x = s.origin[0] + np.random.default_rng(0).uniform(0, 24, 100)
    y = s.origin[1] + np.random.default_rng(1).uniform(0, 24, 100)
    np.testing.assert_allclose(back.terrain_height(x, y), s.terrain_height(x, y), atol=1e-5)
    assert [r["dbh_m"] for r in back.stems] == [r["dbh_m"] for r in s.stems]
    _, cls = read_las(paths["cloud"])
    np.testing.assert_array_equal(cls, surfaces.ASPRS[s.classes])
    with open(paths["stems"]) as f:
        assert len(f.read().strip().splitlines()) == len(s.stems) + 1
    # The terrain grid holds the function at its cell centres.
    with open(paths["terrain"]) as f:
        head = [next(f) for _ in range(6)]
        grid = np.loadtxt(f)
    cell = float(head[4].split()[1])
    xc = s.origin[0] + 0.5 * cell
    yc = s.origin[1] + (grid.shape[0] - 0.5) * cell
    assert abs(grid[0, 0] - float(s.terrain_height(xc, yc))) < 1e-3
    truth = json.load(open(paths["ground_truth"]))
    assert truth["points"] == len(s.xyz) and truth["frame"]["heights"] == "absolute"


def test_sylva_reads_the_cloud_with_its_projected_coordinates(tmp_path):
    from sylva import io

    s = standgen.generate(_config(seed=2, size=10.0))
    paths = s.write(str(tmp_path / "s"))
    cloud = io.read_point_cloud(paths["cloud"])
    xyz = np.asarray(cloud.xyz, dtype=np.float64) + np.asarray(cloud.origin)
    assert len(xyz) == len(s.xyz)
    np.testing.assert_allclose(xyz, s.xyz, atol=0.001)
    assert np.all(np.asarray(cloud.classification) == 0)  # unclassified unless asked


def test_normalised_heights_put_the_ground_at_zero():
    c = _config(seed=6, size=14.0, heights="normalised")
    c.terrain.slope_percent = 40.0
    s = standgen.generate(c)
    g = s.xyz[s.classes == surfaces.GROUND]
    assert abs(np.median(g[:, 2])) < 0.01
    assert np.all(s.terrain_height(g[:, 0], g[:, 1]) == 0.0)
    assert all(abs(st["base_z"]) < 1e-6 for st in s.stems)


def test_a_steep_stand_has_the_slope_asked_for():
    c = _config(seed=7, size=30.0)
    c.terrain.slope_percent = 30.0
    c.terrain.relief_rms_m = 0.0
    c.terrain.valley_depth_m = 0.0
    c.terrain.pit_mounds_per_ha = 0.0
    c.terrain.rut_depth_m = 0.0
    s = standgen.generate(c)
    xs = s.origin[0] + np.array([5.0, 25.0])
    ys = s.origin[1] + np.array([5.0, 25.0])
    gx, gy = np.meshgrid(xs, ys)
    z = s.terrain_height(gx, gy)
    grad = np.hypot((z[0, 1] - z[0, 0]) / 20.0, (z[1, 0] - z[0, 0]) / 20.0)
    assert abs(grad - 0.30) < 1e-6


def test_bad_configuration_is_refused_with_the_field_named(tmp_path):
    with pytest.raises(ValueError, match="trees_per_ha"):
        standgen.generate(standgen.StandConfig(trees_per_ha=-1.0))
    with pytest.raises(ValueError, match="sensor.preset"):
        c = standgen.StandConfig()
        c.sensor.preset = "als"
        standgen.generate(c)
    with pytest.raises(ValueError, match="heights"):
        standgen.generate(standgen.StandConfig(heights="relative"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("size_x_m: 40\ncrowns: 3\n")
    with pytest.raises(ValueError, match="bad.yaml.*crowns"):
        standgen.StandConfig.load(str(bad))
    with pytest.raises(OSError, match="ground_truth.json"):
        standgen.Stand.load(str(tmp_path))


def test_config_round_trips_through_yaml(tmp_path):
    c = _config(seed=9, size=33.0, heights="normalised")
    c.terrain.slope_percent = 25.0
    c.sensor.preset = "tls"
    path = str(tmp_path / "stand.yaml")
    c.save(path)
    back = standgen.StandConfig.load(path)
    assert back == c
    assert os.path.getsize(path) > 100


def test_command_line_writes_a_stand(tmp_path):
    from sylva import cli

    out = tmp_path / "cli"
    assert cli.main(["sim", "standgen", "-o", str(out), "--size", "12", "--seed", "4", "--slope", "30",
                     "--sensor", "tls", "--heights", "normalised"]) == 0
    for name in ("cloud.las", "ground_truth.json", "stems.csv", "terrain.asc", "stand.yaml", "points_truth.npz"):
        assert (out / name).is_file(), name
    back = standgen.StandConfig.load(str(out / "stand.yaml"))
    assert back.terrain.slope_percent == 30.0 and back.sensor.preset == "tls" and back.heights == "normalised"
    assert cli.main(["sim", "standgen", "-o", str(tmp_path / "x"), "--trees-per-ha", "-5"]) == 1
