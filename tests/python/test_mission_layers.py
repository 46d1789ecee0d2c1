"""What the mission adds to the map before it plans (sylva.planning.add_planning_layers, and
sylva.demo_mission.add_detected_stems over it): trunks in the drive layer, trunks only in the
arm layer, the stand detection's stems marked."""
import numpy as np
import pytest

from sylva import demo_mission as dm, mapping, planning


def _grid():
    g = mapping.GridMap.from_bounds([0.0, 0.0], [6.0, 6.0], 0.2)
    g.set("elevation", np.zeros((g.cells_y, g.cells_x), np.float32))
    occ = np.zeros((g.cells_y, g.cells_x), np.float32)
    occ[5, 5] = 1.0  # a log at (1.1, 1.1): untraversable, the arm passes over it
    g.set("occupancy", occ)
    stem = np.zeros((g.cells_y, g.cells_x), np.float32)
    stem[15, 15] = 1.0  # a trunk at (3.1, 3.1)
    g.set("stem", stem)
    return g


def at(g, layer, x, y):
    return np.asarray(g[layer])[int(y / 0.2), int(x / 0.2)]


def test_planning_layers_put_trunks_in_the_drive_and_arm_layers_and_clutter_in_the_drive_layer_only():
    g = _grid()
    counts = planning.add_planning_layers(g)
    assert counts["stems_given"] == 0 and counts["stem_cells"] == 1
    assert at(g, "drive_occupancy", 3.1, 3.1) == 1.0 and at(g, "drive_occupancy", 3.3, 3.1) == 1.0  # grown by 0.3 m
    assert at(g, "drive_occupancy", 3.7, 3.1) == 0.0
    assert at(g, "drive_occupancy", 1.1, 1.1) == 1.0 and at(g, "arm_occupancy", 1.1, 1.1) == 0.0  # the log
    arm = np.asarray(g["arm_occupancy"])
    assert arm[15, 15] == 1.0 and arm.sum() == 1.0  # grown by 0.1 m: the cell only at 0.2 m cells
    assert np.asarray(g["occupancy"]).sum() == 1.0  # the traversability occupancy is kept as it was
    cfg = planning.PlanningLayersConfig()
    cfg.arm_stem_margin_m = 0.25
    planning.add_planning_layers(g, None, cfg)
    assert at(g, "arm_occupancy", 3.3, 3.1) == 1.0


def test_planning_layers_need_the_occupancy_and_valid_stems():
    g = mapping.GridMap.from_bounds([0.0, 0.0], [2.0, 2.0], 0.2)
    with pytest.raises(ValueError, match="occupancy"):
        planning.add_planning_layers(g)
    g = _grid()
    with pytest.raises(ValueError, match="diameter"):
        planning.add_planning_layers(g, np.array([[1.0, 1.0, -0.2]]))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        planning.add_planning_layers(g, np.zeros((2, 2)))


def test_detected_stems_become_obstacles_for_the_arm_and_the_drive():
    g = _grid()
    planning.add_planning_layers(g)
    assert at(g, "arm_occupancy", 1.5, 4.5) == 0.0
    counts = dm.add_detected_stems(g, [{"x": 1.5, "y": 4.5, "dbh_m": 0.45}, {"x": 2.0, "y": 2.0, "dbh_m": float("nan")}])
    assert counts["stems_given"] == 1 and counts["stem_cells_marked"] >= 4
    assert at(g, "arm_occupancy", 1.5, 4.5) == 1.0 and at(g, "drive_occupancy", 1.5, 4.5) == 1.0
    assert at(g, "stem", 2.0, 2.0) == 0.0  # no DBH: not marked
    # The same stems again: the same layers.
    before = np.asarray(g["drive_occupancy"]).copy()
    assert dm.add_detected_stems(g, [{"x": 1.5, "y": 4.5, "dbh_m": 0.45}])["stem_cells_marked"] == 0
    assert np.array_equal(before, np.asarray(g["drive_occupancy"]))
