"""Python API of the point cloud -> elevation map conversion (sylva.mapping.ElevationMapper)."""
import os
import tempfile

import numpy as np
import pytest

import sylva

mapping = sylva.mapping

LAYERS = ["elevation", "elevation_raw", "point_count", "min_z", "max_z", "cluster_count", "ground_spread",
          "ground_repaired"]


def sloped_ground(n=60000, seed=0, size=5.0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, size, size=(n, 2))
    z = 0.2 * xy[:, 0] - 0.1 * xy[:, 1] + rng.normal(0.0, 0.01, n)
    return np.column_stack([xy, z])


def test_config_defaults_and_yaml_round_trip():
    c = mapping.ElevationMapperConfig()
    assert c.resolution_m == pytest.approx(0.1)  # paper
    assert c.ground_cluster == "lowest"
    c.cluster_tolerance_m = 0.15
    c.ground_cluster = "largest"
    c.bounds_m = [0.0, 0.0, 2.0, 3.0]
    back = mapping.ElevationMapperConfig.from_yaml(c.to_yaml())
    assert back.cluster_tolerance_m == pytest.approx(0.15)
    assert back.ground_cluster == "largest"
    assert list(back.bounds_m) == [0.0, 0.0, 2.0, 3.0]


@pytest.mark.parametrize("field,value", [("resolution_m", 0.0), ("ground_cluster", "middle"),
                                         ("cluster_tolerance_m", -1.0), ("repair", "maybe"),
                                         ("min_cluster_size", 0)])
def test_bad_config_names_the_field(field, value):
    c = mapping.ElevationMapperConfig()
    setattr(c, field, value)
    with pytest.raises(ValueError, match=field):
        mapping.ElevationMapper(c)


def test_compute_map_layers_and_report():
    xyz = sloped_ground()
    cloud = sylva.core.PointCloud(xyz)
    report = mapping.ElevationReport()
    m = mapping.ElevationMapper().compute_map(cloud, report)
    for layer in LAYERS:
        assert layer in m
    elev = np.asarray(m["elevation"])
    assert elev.shape == (m.cells_y, m.cells_x)
    # Truth at cell centres.
    ix, iy = np.meshgrid(np.arange(m.cells_x), np.arange(m.cells_y))
    cx = m.min_corner[0] + (ix + 0.5) * m.resolution
    cy = m.min_corner[1] + (iy + 0.5) * m.resolution
    truth = 0.2 * cx - 0.1 * cy
    inner = np.s_[1:-1, 1:-1]
    err = (elev - truth)[inner]
    assert np.isfinite(err).all()
    assert np.sqrt(np.mean(err ** 2)) < 0.02
    assert report.points_in == len(xyz)
    assert report.cells == m.cells_x * m.cells_y
    assert report.to_dict()["cells_with_data"] == report.cells_with_data
    assert np.nanmax(np.asarray(m["ground_repaired"])) == 0.0


def test_numpy_input_and_progress():
    stages = []
    m = mapping.ElevationMapper().compute_map(sloped_ground(20000), progress=lambda s, f: stages.append((s, f)))
    assert ("cluster", 1.0) in stages and ("repair", 1.0) in stages
    assert m.resolution == pytest.approx(0.1)


def test_floating_layer_is_repaired_and_deterministic():
    xyz = sloped_ground(80000, seed=1)
    hole = (xyz[:, 0] > 2.0) & (xyz[:, 0] < 3.0) & (xyz[:, 1] > 2.0) & (xyz[:, 1] < 3.0)
    rng = np.random.default_rng(2)
    layer = np.column_stack([rng.uniform(2.0, 3.0, 3000), rng.uniform(2.0, 3.0, 3000), np.full(3000, 3.0)])
    cloud = np.vstack([xyz[~hole], layer])
    c1 = mapping.ElevationMapperConfig()
    c1.num_threads = 1
    c2 = mapping.ElevationMapperConfig()
    c2.num_threads = 2
    r = mapping.ElevationReport()
    m1 = mapping.ElevationMapper(c1).compute_map(cloud, r)
    m2 = mapping.ElevationMapper(c2).compute_map(cloud)
    for layer_name in LAYERS:
        a, b = np.asarray(m1[layer_name]), np.asarray(m2[layer_name])
        assert a.tobytes() == b.tobytes(), layer_name
    idx = m1.index([2.55, 2.55])
    assert idx is not None
    ix, iy = idx
    assert np.asarray(m1["ground_repaired"])[iy, ix] == 1.0
    assert np.asarray(m1["elevation_raw"])[iy, ix] == pytest.approx(3.0, abs=0.05)
    assert np.asarray(m1["elevation"])[iy, ix] == pytest.approx(0.2 * 2.55 - 0.1 * 2.55, abs=0.06)
    assert r.repaired_cells > 50


def test_empty_cloud_is_a_value_error():
    with pytest.raises(ValueError, match="empty"):
        mapping.ElevationMapper().compute_map(sylva.core.PointCloud())


def test_compute_from_file_matches_memory():
    xyz = sloped_ground(30000, seed=3)
    cloud = sylva.core.PointCloud(xyz)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "ground.las")
        sylva.io.write_point_cloud(path, cloud)
        m_file = mapping.ElevationMapper().compute_from_file(path)
    m_mem = mapping.ElevationMapper().compute_map(cloud)
    p = np.array([2.05, 2.05])
    a = m_file.at_position("elevation", p + np.asarray(m_mem.geo_origin)[:2] - np.asarray(m_file.geo_origin)[:2])
    b = m_mem.at_position("elevation", p)
    assert a + m_file.geo_origin[2] == pytest.approx(b + m_mem.geo_origin[2], abs=0.01)


def test_compute_from_missing_file_is_os_error():
    with pytest.raises(OSError):
        mapping.ElevationMapper().compute_from_file("/nonexistent/cloud.las")


def test_single_ground_return_under_a_branch_is_ground():
    # Dense sloped ground except under a 1 x 1 m branch layer at 1.6 m, where every cell holds
    # one ground return only (too few for a cluster): the worst cells of simulated stands.
    xyz = sloped_ground(80000, seed=3)
    under = (xyz[:, 0] > 2.0) & (xyz[:, 0] < 3.0) & (xyz[:, 1] > 2.0) & (xyz[:, 1] < 3.0)
    gx, gy = np.meshgrid(np.arange(2.05, 3.0, 0.1), np.arange(2.05, 3.0, 0.1))
    single = np.column_stack([gx.ravel(), gy.ravel(), 0.2 * gx.ravel() - 0.1 * gy.ravel()])
    rng = np.random.default_rng(4)
    bx, by = rng.uniform(2.0, 3.0, 4000), rng.uniform(2.0, 3.0, 4000)
    branch = np.column_stack([bx, by, 0.2 * bx - 0.1 * by + 1.6])
    cloud = np.vstack([xyz[~under], single, branch])
    c = mapping.ElevationMapperConfig()
    assert c.sparse_ground
    r = mapping.ElevationReport()
    m = mapping.ElevationMapper(c).compute_map(cloud, r)
    assert r.sparse_ground_cells >= 64
    assert r.to_dict()["sparse_ground_cells"] == r.sparse_ground_cells
    elev = np.asarray(m["elevation"])
    for x in np.arange(2.15, 2.9, 0.1):
        for y in np.arange(2.15, 2.9, 0.1):
            ix, iy = m.index([x, y])
            assert elev[iy, ix] == pytest.approx(0.2 * x - 0.1 * y, abs=0.03)
