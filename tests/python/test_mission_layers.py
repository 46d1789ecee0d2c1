"""The obstacle layers the mission plans on (sylva.demo_mission.add_mission_layers): trunks
in the drive occupancy, trunks and arm-height returns (not low clutter) in the arm layer."""
import numpy as np
import pytest

from sylva import core, demo_mission as dm, mapping


def _grid():
    g = mapping.GridMap.from_bounds([0.0, 0.0], [6.0, 6.0], 0.2)
    g.set("elevation", np.zeros((g.cells_y, g.cells_x), np.float32))
    g.set("occupancy", np.zeros((g.cells_y, g.cells_x), np.float32))
    stem = np.zeros((g.cells_y, g.cells_x), np.float32)
    stem[15, 15] = 1.0  # a trunk at (3.1, 3.1)
    g.set("stem", stem)
    return g


def test_mission_layers_mark_trunks_and_arm_height_but_not_low_clutter():
    g = _grid()
    pts = []
    for k in range(8):
        pts.append([1.1, 1.1, 0.2 + 0.01 * k])  # a log
        pts.append([4.9, 1.1, 1.4 + 0.01 * k])  # a bush at arm height
        pts.append([1.1, 4.9, 9.0 + 0.01 * k])  # crown
    cloud = core.PointCloud(np.asarray(pts, float))
    assert dm.add_mission_layers(g, cloud) is None  # the default arm layer: stems only
    arm = np.asarray(g["arm_occupancy"])
    assert arm[15, 15] == 1.0 and arm[16, 15] == 0.0 and arm.sum() == 1.0
    report = dm.add_mission_layers(g, cloud, arm_band=True)
    drive, arm = np.asarray(g["drive_occupancy"]), np.asarray(g["arm_occupancy"])
    at = lambda layer, x, y: layer[int(y / 0.2), int(x / 0.2)]  # noqa: E731
    assert at(drive, 3.1, 3.1) == 1.0 and at(drive, 3.3, 3.1) == 1.0  # trunk grown by 0.3 m
    assert at(drive, 3.7, 3.1) == 0.0
    assert np.asarray(g["occupancy"]).max() == 0.0  # the traversability occupancy is kept as it was
    assert at(arm, 3.1, 3.1) == 1.0 and at(arm, 4.9, 1.1) == 1.0
    assert at(arm, 1.1, 1.1) == 0.0 and at(arm, 1.1, 4.9) == 0.0
    assert report.band_cells == 1 and report.stem_cells == 1


def test_mission_layers_need_the_map_layers():
    g = mapping.GridMap.from_bounds([0.0, 0.0], [2.0, 2.0], 0.2)
    with pytest.raises(ValueError, match="occupancy"):
        dm.add_mission_layers(g, core.PointCloud(np.zeros((3, 3))))
    cfg = mapping.HeightBandObstacleConfig()
    cfg.min_height_m, cfg.max_height_m = 2.0, 1.0
    with pytest.raises(ValueError, match="min_height_m"):
        mapping.HeightBandObstacles(cfg)


def test_detected_stems_become_obstacles_for_the_arm_and_the_drive():
    g = _grid()
    dm.add_mission_layers(g)
    at = lambda layer, x, y: np.asarray(g[layer])[int(y / 0.2), int(x / 0.2)]  # noqa: E731
    assert at("arm_occupancy", 1.5, 4.5) == 0.0
    added = dm.add_detected_stems(g, [{"x": 1.5, "y": 4.5, "dbh_m": 0.45}, {"x": 2.0, "y": 2.0, "dbh_m": float("nan")}])
    assert added >= 4
    assert at("arm_occupancy", 1.5, 4.5) == 1.0 and at("drive_occupancy", 1.5, 4.5) == 1.0
    assert at("stem", 2.0, 2.0) == 0.0  # no DBH: not marked
    with pytest.raises(ValueError, match="diameter"):
        mapping.mark_stems(g, np.array([[1.0, 1.0, -0.2]]))
