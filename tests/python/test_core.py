import subprocess
import sys

import numpy as np
import pytest

import sylva


def test_version_matches_extension():
    assert sylva.__version__ == sylva._sylva.__version__
    assert sylva.__version__.count(".") == 2


def test_cli_version_prints_version():
    out = subprocess.run([sys.executable, "-m", "sylva", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "sylva " + sylva.__version__


def test_point_cloud_xyz_is_a_view():
    xyz = np.arange(12, dtype=np.float64).reshape(4, 3)
    cloud = sylva.core.PointCloud(xyz)
    view = cloud.xyz
    assert view.shape == (4, 3)
    view[0, 0] = 42.0
    assert cloud.xyz[0, 0] == 42.0


def test_point_cloud_rejects_bad_shape():
    with pytest.raises(ValueError, match="shape"):
        sylva.core.PointCloud(np.zeros((4, 2)))


def test_pose2_compose():
    a = sylva.core.Pose2(1.0, 2.0, 0.5)
    b = a * a.inverse()
    assert abs(b.x) < 1e-12 and abs(b.y) < 1e-12 and abs(b.yaw_rad) < 1e-12


def test_grid_map_layers_are_views():
    g = sylva.mapping.GridMap([0.0, 0.0], 0.5, 4, 3)
    g.add("elevation", 0.0)
    layer = g["elevation"]
    assert layer.shape == (3, 4) and layer.dtype == np.float32
    layer[2, 3] = 7.0
    assert g.at_position("elevation", [1.9, 1.4]) == 7.0
    with pytest.raises(ValueError, match="no layer"):
        g["missing"]
