"""A folder of sylva.standgen as the simulator's world (sylva.standgen_world): the world's stems
stand on stems.csv's axes (checked against the stand's own stem points, which standgen
samples from its axis curve), its terrain is terrain.asc, the frame is the caller's, and a
bad folder gets an error naming the file and what is wrong."""
import copy
import os
import shutil

import numpy as np
import pytest

from sylva import sim, standgen, standgen_world

ORIGIN = np.array([2600000.0, 1200000.0, 500.0])  # standgen's default frame origin
FRAME = ORIGIN + np.array([-1.0, 2.0, -3.0])  # a map frame that is not the stand's corner


@pytest.fixture(scope="module")
def stand_dir(tmp_path_factory):
    c = standgen.StandConfig(seed=4, size_x_m=24.0, size_y_m=20.0)
    c.sensor.range_noise_m = 0.0
    c.sensor.outlier_share = 0.0
    stand = standgen.generate(c)
    folder = str(tmp_path_factory.mktemp("standgen_world"))
    stand.write(folder)
    return folder, stand


def test_the_world_holds_every_stem_stump_and_log_in_the_callers_frame(stand_dir):
    folder, stand = stand_dir
    world, stems = standgen_world.load_world(folder, FRAME)
    assert len(world.trees) == len(stems) == len(stand.stems) > 10
    assert len(world.stumps) == len(stand.clutter["stumps"])
    for t, s in zip(world.trees, stems):
        # Breast-height centre and base: the row's (rounded to 0.1 mm in stems.csv).
        np.testing.assert_allclose(t.breast_height_center, np.array([s["x"], s["y"], s["z"]]) - FRAME, atol=2e-4)
        np.testing.assert_allclose([t.position[0], t.position[1], t.base_z],
                                   np.array([s["base_x"], s["base_y"], s["base_z"]]) - FRAME, atol=1e-9)
        assert t.dbh_m == pytest.approx(s["dbh_m"])
        assert t.lean_rad == pytest.approx(np.radians(s["lean_deg"]), abs=2e-3)
    lo, hi = np.asarray(world.stand_min), np.asarray(world.stand_max)
    # The grid covers the stand and every listed base (half a cell beyond the outer cell centres).
    grid_lo, grid_hi = stand.terrain_grid_extent(0.25)
    assert np.all(grid_lo <= ORIGIN[:2]) and np.all(grid_hi >= ORIGIN[:2] + np.array([24.0, 20.0]))
    np.testing.assert_allclose(lo, grid_lo - FRAME[:2] - 0.125)
    np.testing.assert_allclose(hi, grid_hi - FRAME[:2] + 0.125)


def test_the_terrain_is_terrain_asc_and_close_to_standgens_function(stand_dir):
    folder, stand = stand_dir
    world, _ = standgen_world.load_world(folder, FRAME)
    x_ll, y_ll, cs, h = standgen_world.read_terrain_asc(os.path.join(folder, "terrain.asc"))
    # At a cell centre the world's height is the file's.
    j, i = 17, 33
    assert world.terrain_height(x_ll + (i + 0.5) * cs - FRAME[0], y_ll + (j + 0.5) * cs - FRAME[1]) == \
        pytest.approx(h[j, i] - FRAME[2], abs=1e-9)
    # Between them the bilinear surface stays near standgen's own terrain function.
    rng = np.random.default_rng(0)
    xy = ORIGIN[:2] + rng.uniform([0.5, 0.5], [23.5, 19.5], size=(400, 2))
    ours = world.terrain_height(xy[:, 0] - FRAME[0], xy[:, 1] - FRAME[1]) + FRAME[2]
    assert np.abs(ours - stand.terrain_height(xy[:, 0], xy[:, 1])).max() < 0.03


def test_the_stems_stand_on_the_true_axes_above_breast_height(stand_dir):
    """standgen samples a stem's points around its axis curve; where the whole circumference
    is seen, their centroid in a slice is the axis point. Curved and leaning stems included."""
    folder, stand = stand_dir
    world, stems = standgen_world.load_world(folder, FRAME)
    checked = 0
    for k, s in enumerate(stems):
        if s["form"] != "single" or float(s["visible_fraction"]) < 1.0 or s["height_m"] < 12.0:
            continue
        pts = stand.xyz[(stand.classes == 1) & (stand.objects == int(s["tree_id"]))] - FRAME
        for h in (3.0, 6.0):
            z = s["base_z"] - FRAME[2] + h
            band = pts[np.abs(pts[:, 2] - z) < 0.3]
            if len(band) < 80:
                continue
            axis = np.asarray(world.trees[k].stem_axis)
            kk = int(np.searchsorted(axis[:, 2], z))
            a, b = axis[kk - 1], axis[kk]
            p = a + (z - a[2]) / (b[2] - a[2]) * (b - a)
            assert np.hypot(*(band[:, :2].mean(axis=0) - p[:2])) < 0.03, (k, h)
            checked += 1
    assert checked >= 5


def test_a_ray_meets_the_stem_at_its_radius(stand_dir):
    folder, _ = stand_dir
    world, stems = standgen_world.load_world(folder, FRAME)
    t = max(world.trees, key=lambda tr: tr.dbh_m)
    c = np.asarray(t.breast_height_center)
    hit = world.raycast(c - np.array([5.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 10.0)
    assert hit is not None and hit.object_id == t.id
    assert hit.range_m == pytest.approx(5.0 - 0.5 * t.dbh_m, abs=0.02)  # the axis leans a little across the ray


def test_bad_folders_are_named(stand_dir, tmp_path):
    folder, _ = stand_dir
    with pytest.raises(OSError, match="no stems.csv"):
        standgen_world.load_world(str(tmp_path), FRAME)
    bad = tmp_path / "holes"
    shutil.copytree(folder, bad)
    lines = (bad / "terrain.asc").read_text().splitlines()
    row = lines[10].split()
    row[4] = "-9999"
    lines[10] = " ".join(row)
    (bad / "terrain.asc").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"terrain.asc: 1 NODATA cell\(s\) .* data row 5 \(from the top\), column 5"):
        standgen_world.load_world(str(bad), FRAME)
    off = tmp_path / "off"
    shutil.copytree(folder, off)
    text = (off / "stems.csv").read_text().splitlines()
    cols = text[1].split(",")
    cols[6] = str(float(cols[6]) + 100.0)  # base_x 100 m east of the stand
    text[1] = ",".join(cols)
    (off / "stems.csv").write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match=r"stems.csv: row 2 \(stem id 0\): the base \(2600\d+\.\d+, 1200\d+\.\d+\) "
                                         r"lies outside terrain.asc's grid"):
        standgen_world.load_world(str(off), FRAME)
    cols[6] = "east"
    text[1] = ",".join(cols)
    (off / "stems.csv").write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match="row 2: column 'base_x'"):
        standgen_world.load_world(str(off), FRAME)


def test_the_terrain_grid_holds_a_listed_base_outside_the_stand(stand_dir, tmp_path):
    # A leaner is in the inventory when its breast-height position is in the stand, so its
    # base can stand outside it (standgen's 0.14 trees/m^2 seed 3 listed a 15.6 deg leaner
    # based 0.14 m south of the stand): terrain.asc must cover that base, by whole cells, and
    # only where a base needs it.
    _, stand = stand_dir
    moved = copy.deepcopy(stand)
    rec = moved.stems[0]
    rec["base_x"], rec["base_y"] = ORIGIN[0] + 3.0, ORIGIN[1] - 0.14
    folder = str(tmp_path / "leaner")
    moved.write(folder)
    x_ll, y_ll, cs, h = standgen_world.read_terrain_asc(os.path.join(folder, "terrain.asc"))
    grid_lo, grid_hi = moved.terrain_grid_extent(0.25)
    assert y_ll == pytest.approx(ORIGIN[1] - 0.25)  # one cell more to the south
    assert (x_ll, y_ll) == pytest.approx(tuple(grid_lo))
    assert h.shape == (int(round((grid_hi[1] - y_ll) / cs)), int(round((grid_hi[0] - x_ll) / cs)))
    # The new southern row holds the terrain function's heights at its cell centres.
    xs = x_ll + (np.arange(h.shape[1]) + 0.5) * cs
    np.testing.assert_allclose(h[0], moved.terrain_height(xs, np.full_like(xs, y_ll + 0.5 * cs)), atol=1e-4)
    world, stems = standgen_world.load_world(folder, FRAME)
    np.testing.assert_allclose(world.trees[0].position, np.array([rec["base_x"], rec["base_y"]]) - FRAME[:2], atol=1e-9)
    # On every side the grid holds the stand and every base, and one cell less would not: the
    # fewest whole cells (the north, east and west sides have no base outside the stand).
    bases = np.array([[r["base_x"], r["base_y"]] for r in moved.stems])
    need_lo = np.minimum(ORIGIN[:2], bases.min(axis=0))
    need_hi = np.maximum(ORIGIN[:2] + np.array([24.0, 20.0]), bases.max(axis=0))
    assert np.all(grid_lo <= need_lo) and np.all(grid_lo + 0.25 > need_lo)
    assert np.all(grid_hi >= need_hi) and np.all(grid_hi - 0.25 < need_hi)
    assert grid_hi[1] == pytest.approx(stand.terrain_grid_extent(0.25)[1][1])
    with pytest.raises(ValueError, match="resolution must be a positive number"):
        moved.terrain_grid_extent(0.0)
    # A bad cell size is refused before the folder is begun.
    for bad in (0.0, -0.25, float("nan"), "fine"):
        target = tmp_path / "bad_resolution"
        with pytest.raises(ValueError, match=r"grid_resolution_m \(--grid-resolution"):
            moved.write(str(target), grid_resolution_m=bad)
        assert not target.exists()


def test_a_terrain_grid_from_python():
    g = sim.TerrainGrid(np.array([1.0, 2.0]), 0.5, np.array([[0.0, 1.0, 2.0], [0.5, 1.5, 2.5]]))
    assert (g.nodes_x, g.nodes_y) == (3, 2)
    assert g.height(1.25, 2.25) == pytest.approx(0.75)
    np.testing.assert_allclose(g.gradient(1.25, 2.25), [2.0, 1.0])
    with pytest.raises(ValueError, match="hole"):
        sim.TerrainGrid(np.zeros(2), 0.5, np.array([[0.0, np.nan], [0.0, 0.0]]))
