"""The whole mapping step (MapPipeline) and the `sylva map` command."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sylva
from sylva import mapping


def synthetic_stand(seed=0):
    """A 6 x 6 m sloped ground patch with one 0.4 m trunk at (3, 3), 0.1 m cells."""
    rng = np.random.default_rng(seed)
    n = 60000
    xy = rng.uniform(0.0, 6.0, size=(n, 2))
    z = 0.1 * xy[:, 0] + rng.normal(0.0, 0.01, n)
    ground = np.column_stack([xy, z])
    angle = rng.uniform(0, 2 * np.pi, 20000)
    height = rng.uniform(0.0, 4.0, 20000)
    trunk = np.column_stack([3.0 + 0.2 * np.cos(angle), 3.0 + 0.2 * np.sin(angle), 0.3 + height])
    return sylva.core.PointCloud(np.vstack([ground, trunk]))


def test_pipeline_marks_trunk_as_obstacle_and_ground_free():
    result = mapping.MapPipeline().run(synthetic_stand())
    grid = result.map
    for layer in ("elevation", "traversability", "occupancy"):
        assert grid.has(layer)
    assert grid.at_position("occupancy", [3.0, 3.19]) == 1.0
    assert grid.at_position("occupancy", [1.0, 1.0]) == 0.0
    z = grid.at_position("elevation", [1.05, 1.05]) + grid.geo_origin[2]
    assert abs(z - 0.105) < 0.03
    assert result.occupancy.obstacle_cells > 0 and result.occupancy.free_cells > 0


def test_pipeline_config_yaml_round_trip_and_errors():
    config = mapping.MapPipelineConfig()
    config.elevation.resolution_m = 0.25
    config.occupancy.obstacle_below = 0.4
    back = mapping.MapPipelineConfig.from_yaml(config.to_yaml())
    assert back.elevation.resolution_m == 0.25
    assert back.occupancy.obstacle_below == pytest.approx(0.4)
    with pytest.raises(ValueError, match="elevation.resolution"):
        mapping.MapPipelineConfig.from_yaml("elevation:\n  resolution: 0.2\n")
    with pytest.raises(ValueError):
        mapping.MapPipelineConfig.from_yaml("elevation:\n  resolution_m: -1\n")


def test_sylva_map_command_writes_every_output(tmp_path):
    cloud_path = str(tmp_path / "stand.las")
    sylva.io.write_point_cloud(cloud_path, synthetic_stand())
    out = tmp_path / "maps"
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", cloud_path, "-o", str(out), "--resolution", "0.1"],
                          capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    for name in ("elevation.tif", "traversability.tif", "occupancy.tif", "elevation.png", "traversability.png",
                 "occupancy.png", "map.sylvamap", "summary.json"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["map"]["resolution_m"] == 0.1
    assert summary["cells"]["obstacle"] > 0
    assert "elevation" in summary["parameters"]
    loaded = mapping.load_map(str(out / "map.sylvamap"))
    assert loaded.cells_x == summary["map"]["cells_x"]


def test_sylva_map_command_reports_bad_input(tmp_path):
    bad = tmp_path / "bad.las"
    bad.write_bytes(b"LASF" + b"\0" * 50)
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", str(bad), "-o", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert "bad.las" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", str(tmp_path / "missing.las"), "-o", "x"],
                          capture_output=True, text=True)
    assert proc.returncode == 1 and "no such file" in proc.stderr
