"""Python API of sylva.sim and the ``sylva sim world`` verb."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import sylva
from sylva import sim


def small_config(seed=1, layout="alley"):
    c = sim.ForestConfig()
    c.size_x_m = 20.0
    c.size_y_m = 20.0
    c.layout = layout
    c.seed = seed
    return c


def test_config_yaml_round_trip_and_validation():
    c = small_config(5)
    c.terrain.slope_deg = 9.0
    c.apply_clutter_level("high")
    d = sim.ForestConfig.from_yaml(c.to_yaml())
    assert d.seed == 5 and d.terrain.slope_deg == 9.0 and d.logs_per_ha == c.logs_per_ha
    c.alley_width_m = 2.0
    with pytest.raises(ValueError, match="alley_width_m"):
        c.validate()
    with pytest.raises(ValueError, match="alley_width_m"):
        sim.ForestWorld.generate(c)
    with pytest.raises(ValueError, match="clutter"):
        c.apply_clutter_level("extreme")
    with pytest.raises(ValueError):
        sim.ForestConfig.from_yaml("no_such_field: 1\n")


def test_world_determinism_and_truth():
    a = sim.ForestWorld.generate(small_config(3))
    b = sim.ForestWorld.generate(small_config(3))
    c = sim.ForestWorld.generate(small_config(4))
    assert a.ground_truth_json() == b.ground_truth_json()
    assert a.ground_truth_json() != c.ground_truth_json()
    assert len(a.trees) > 10
    t = a.trees[0]
    assert 0.2 <= t.dbh_m <= 0.5 and t.height_m > 5
    arr = a.trees_arrays()
    assert arr["position"].shape == (len(a.trees), 2)
    np.testing.assert_allclose(arr["dbh_m"], [t.dbh_m for t in a.trees])
    # Vectorised terrain height equals the scalar one.
    xs = np.linspace(0, 20, 7)
    ys = np.linspace(0, 20, 7)
    h = a.terrain_height(xs, ys)
    assert h.shape == (7,)
    assert h[3] == pytest.approx(a.terrain_height(xs[3], ys[3]))
    truth = json.loads(a.ground_truth_json())
    assert truth["format"] == "sylva.sim.ground_truth"
    assert len(truth["trees"]) == len(a.trees)
    assert truth["trees"][0]["dbh_m"] == pytest.approx(a.trees[0].dbh_m)
    grid = truth["terrain"]["grid"]
    assert grid["heights_rows_y"][4][6] == pytest.approx(a.terrain_height(6 * 0.5, 4 * 0.5), abs=1e-4)


def test_ground_truth_map_layers():
    w = sim.ForestWorld.generate(small_config(2))
    g = w.ground_truth_map(0.1)
    for layer in ("terrain_height", "surface_class", "trunk_diameter", "obstacle", "tree_id", "object_height"):
        assert g.has(layer)
    cls = np.asarray(g["surface_class"])
    assert cls.shape == (200, 200)
    assert (cls == int(sim.SurfaceClass.TRUNK)).sum() > 0
    dia = np.asarray(g["trunk_diameter"])
    assert np.all(np.isnan(dia[cls != int(sim.SurfaceClass.TRUNK)]))
    # Alley (y in [8, 12]) has no obstacles.
    obst = np.asarray(g["obstacle"])
    assert obst[81:119, :].sum() == 0


def test_raycast_and_scan():
    c = small_config(6, "uniform")
    w = sim.ForestWorld.generate(c)
    z = float(w.terrain_height(10.0, 10.0))
    hit = w.raycast([10.0, 10.0, z + 1.5], [0.0, 0.0, -1.0])
    assert hit is not None and hit.surface_class == sim.SurfaceClass.GROUND
    assert hit.range_m == pytest.approx(1.5, abs=5e-3)
    box = sim.Primitive.box([12.0, 10.0, z + 1.5], [0.5, 0.5, 0.5])
    hit = w.raycast([10.0, 10.0, z + 1.5], [1.0, 0.0, 0.0], 100.0, 0, [box])
    assert hit.surface_class == sim.SurfaceClass.MACHINE
    assert hit.range_m == pytest.approx(1.5, abs=1e-9)

    model = sim.LidarModel.ouster_os1_64()
    model.horizontal_samples = 256
    lidar = sim.LidarSimulator(model)
    pose = sylva.core.Pose3.from_rpy([10.0, 10.0, z + 1.6], 0.0, 0.0, 0.0)
    s1 = lidar.scan(w, pose, None, 7, frame="world")
    s2 = lidar.scan(w, pose, None, 7, frame="world")
    assert len(s1.cloud) > 1000
    np.testing.assert_array_equal(s1.cloud.xyz, s2.cloud.xyz)
    assert len(s1.surface_class) == len(s1.cloud)
    assert len(s1.cloud.timestamp) == len(s1.cloud)
    with pytest.raises(ValueError, match="frame"):
        lidar.scan(w, pose, None, 7, frame="map")
    vlp = sim.LidarModel.vlp16()
    assert vlp.beams == 16
    assert sim.LidarModel.from_yaml(vlp.to_yaml()).horizontal_samples == vlp.horizontal_samples


def test_handheld_walk_small():
    c = small_config(8)
    c.size_x_m = c.size_y_m = 12.0
    w = sim.ForestWorld.generate(c)
    walk = sim.HandheldWalkConfig()
    walk.lane_spacing_m = 6.0
    walk.keyframe_spacing_m = 4.0
    walk.lidar.horizontal_samples = 256
    stages = []
    run = sim.simulate_handheld_walk(w, walk, lambda s, f: stages.append((s, f)))
    assert len(run.cloud) > 2000
    assert len(run.surface_class) == len(run.cloud)
    assert len(run.trajectory) >= 3
    assert stages and stages[-1][1] == 1.0
    assert run.walk_length_m > 20


def test_cli_sim_world_without_cloud(tmp_path):
    env = dict(os.environ)
    out = tmp_path / "w"
    r = subprocess.run([sys.executable, "-m", "sylva", "sim", "world", "-o", str(out), "--seed", "3",
                        "--density", "0.05", "--layout", "unstructured", "--size", "20,16", "--clutter", "low",
                        "--no-cloud"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    truth = json.loads((out / "ground_truth.json").read_text())
    assert truth["stand"]["layout"] == "unstructured"
    assert truth["stand"]["size_y_m"] == 16
    cfg = sim.ForestConfig.load(str(out / "world.yaml"))
    assert cfg.seed == 3 and cfg.density_trees_per_m2 == 0.05
    # Regenerating from world.yaml gives the identical world.
    assert sim.ForestWorld.generate(cfg).ground_truth_json() == (out / "ground_truth.json").read_text()
    bad = subprocess.run([sys.executable, "-m", "sylva", "sim", "world", "-o", str(out), "--size", "abc"],
                         capture_output=True, text=True, env=env)
    assert bad.returncode == 1 and "--size" in bad.stderr


def test_cli_sim_world_writes_las(tmp_path):
    if not hasattr(sylva, "io") or not hasattr(sylva.io, "write_point_cloud"):
        # The verb must refuse rather than write another format.
        r = subprocess.run([sys.executable, "-m", "sylva", "sim", "world", "-o", str(tmp_path / "x"),
                            "--size", "10,10"], capture_output=True, text=True)
        assert r.returncode == 1 and "LAS writing is unavailable" in r.stderr
        return
    out = tmp_path / "w"
    walk = sim.HandheldWalkConfig()
    walk.lidar.horizontal_samples = 256
    walk.keyframe_spacing_m = 5.0
    walk.save(str(tmp_path / "walk.yaml"))
    r = subprocess.run([sys.executable, "-m", "sylva", "sim", "world", "-o", str(out), "--size", "12,12",
                        "--walk-config", str(tmp_path / "walk.yaml")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cloud = sylva.io.read_point_cloud(str(out / "mapping_cloud.las"))
    assert len(cloud) > 1000
    for name in ("world.yaml", "ground_truth.json", "walk.yaml"):
        assert (out / name).exists()
