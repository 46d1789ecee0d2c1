"""sylva.region without a cluster: inputs, the tile grid, the manifest, bad input."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sylva
from sylva import io as sio
from sylva import mapping, region
from sylva.region.manifest import Manifest


def write_las(path, points, crs_wkt=None):
    cloud = sylva.core.PointCloud(np.ascontiguousarray(points, dtype=float))
    sio.write_point_cloud(str(path), cloud, crs_wkt=crs_wkt)
    return str(path)


def plane(x0, y0, size, n=2000, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, size, (n, 2)) + [x0, y0]
    return np.column_stack([xy, 0.05 * xy[:, 0]])


def test_inputs_expand_files_folders_and_globs(tmp_path):
    a = write_las(tmp_path / "a.las", plane(0, 0, 5))
    b = write_las(tmp_path / "b.las", plane(5, 0, 5))
    (tmp_path / "notes.txt.bak").write_text("not a cloud")
    assert region.expand_inputs([str(tmp_path)]) == [a, b]
    assert region.expand_inputs([str(tmp_path / "*.las"), a]) == [a, b]  # each file once
    with pytest.raises(OSError, match="no such file"):
        region.expand_inputs([str(tmp_path / "missing.las")])
    with pytest.raises(OSError, match="matches no file"):
        region.expand_inputs([str(tmp_path / "*.laz")])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(OSError, match="holds no point cloud file"):
        region.expand_inputs([str(empty)])


def test_index_reads_headers_and_rejects_mixed_coordinate_systems(tmp_path):
    a = write_las(tmp_path / "a.las", plane(100, 200, 5))
    b = write_las(tmp_path / "b.las", plane(105, 200, 5))
    idx = region.index_region([a, b])
    assert idx.points == 4000
    assert idx.min[0] >= 100 and idx.max[0] <= 110
    assert np.all(idx.origin == np.floor(idx.min))
    wkt = 'LOCAL_CS["a local frame"]'
    c = write_las(tmp_path / "c.las", plane(110, 200, 5), crs_wkt=wkt)
    d = write_las(tmp_path / "d.las", plane(115, 200, 5), crs_wkt='LOCAL_CS["another frame"]')
    with pytest.raises(ValueError, match="different coordinate systems"):
        region.index_region([c, d])
    assert region.index_region([a, c]).crs_wkt == wkt


def test_grid_cores_partition_the_region_and_bounds_give_exact_cells():
    grid = region.RegionGrid([10.0, 20.0], [53.27, 41.0], 0.1, 12.0, 1.5)
    assert (grid.cells_x, grid.cells_y) == (433, 211)
    ref = mapping.GridMap.from_bounds(np.array([10.0, 20.0]), np.array([53.27, 41.0]), 0.1)
    assert (ref.cells_x, ref.cells_y) == (grid.cells_x, grid.cells_y)
    cover = np.zeros((grid.cells_y, grid.cells_x), int)
    for t in grid.tiles():
        cx0, cy0, cx1, cy1 = t.core
        cover[cy0:cy1, cx0:cx1] += 1
        hx0, hy0, hx1, hy1 = t.halo
        assert hx0 == max(0, cx0 - 15) and hx1 == min(grid.cells_x, cx1 + 15)
        b = grid.map_bounds(t.halo)
        g = mapping.GridMap.from_bounds(np.array(b[:2]), np.array(b[2:]), 0.1)
        assert (g.cells_x, g.cells_y) == (hx1 - hx0, hy1 - hy0)
    assert np.all(cover == 1)
    # 433 cells = 3 tiles of 120 + 73: the remainder is more than half a tile, its own tile;
    # 211 = 120 + 91: likewise. 2001 cells of 100 m tiles at 0.1 m: the 1-cell sliver joins.
    assert (grid.tiles_x, grid.tiles_y) == (4, 2)
    sliver = region.RegionGrid([0.0, 0.0], [200.0, 50.0], 0.1, 100.0, 10.0)
    assert (sliver.cells_x, sliver.tiles_x, sliver.tiles_y) == (2001, 2, 1)
    assert sliver.tiles()[-1].core == (1000, 0, 2001, 501)


def test_rectangular_tiles_partition_the_region():
    grid = region.RegionGrid([0.0, 0.0], [400.0, 400.0], 0.1, (400.1, 200.1), 45.3)
    assert (grid.cells_x, grid.cells_y, grid.tiles_x, grid.tiles_y) == (4001, 4001, 1, 2)
    assert [t.core for t in grid.tiles()] == [(0, 0, 4001, 2001), (0, 2001, 4001, 4001)]
    assert [t.halo for t in grid.tiles()] == [(0, 0, 4001, 2454), (0, 1548, 4001, 4001)]
    assert grid.tile_size_xy_m == pytest.approx((400.1, 200.1))
    assert grid.to_dict()["tile_cells_y"] == 2001


class _File:
    """A file's header facts as the layout reads them (FileInfo's points and x-y bounds)."""

    def __init__(self, x0, y0, x1, y1, points):
        self.min, self.max, self.points = np.array([x0, y0, 0.0]), np.array([x1, y1, 0.0]), points


def _survey(size_m, file_m, points_per_file, skip=()):
    n = int(size_m // file_m)
    return [_File(i * file_m, j * file_m, (i + 1) * file_m, (j + 1) * file_m, points_per_file)
            for j in range(n) for i in range(n) if (i, j) not in skip]


def test_the_default_layout_reads_the_fewest_points_under_the_memory_bound():
    """A 400 x 400 m survey of 16 files, 45.3 m halo: two 400 x 200 m strips read 1.23 times
    the points where four 200 m squares read 1.51; under a bound below a strip's points,
    squares (three strips would fit, but one worker would get two of them: 89 M points
    against 60 M); one worker and no bound: one tile."""
    from sylva.region.tiling import choose_tile_size

    files = _survey(400.0, 100.0, 5e6)
    lo, hi = np.array([0.0, 0.0]), np.array([400.0, 400.0])
    edges, fig = choose_tile_size(files, lo, hi, 0.1, 45.3, 2, 1e12, 1.0)
    assert sorted(edges) == pytest.approx([200.1, 400.1])
    assert fig["tiles"] == 2 and fig["points_read_over_points"] == pytest.approx((400 + 2 * 45.3) / 400, abs=2e-3)
    edges, fig = choose_tile_size(files, lo, hi, 0.1, 45.3, 2, 45e6, 1.0)
    assert edges == pytest.approx((200.1, 200.1))
    assert fig["tiles"] == 4 and fig["points_read_over_points"] == pytest.approx(((200 + 45.3) / 200) ** 2, abs=2e-3)
    assert fig["largest_tile_points_estimate"] <= 45e6
    edges, fig = choose_tile_size(files, lo, hi, 0.1, 45.3, 1, 1e12, 1.0)
    assert edges == pytest.approx((400.1, 400.1)) and fig["points_read_over_points"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="--tile-size"):
        choose_tile_size(files, lo, hi, 0.1, 45.3, 2, 1e6, 1.0)


def test_the_layout_bounds_a_sparse_surveys_tiles_by_their_cells():
    """A sparse survey at fine cells (0.02 points per 0.1 m cell): its points alone fit one
    tile, its cells do not; with bytes per cell the largest tile's estimate (points and cells
    of core + halo, clipped to the region) stays under the bound."""
    from sylva.region.tiling import choose_tile_size

    files = _survey(400.0, 100.0, 2e4)
    lo, hi = np.array([0.0, 0.0]), np.array([400.0, 400.0])
    edges, fig = choose_tile_size(files, lo, hi, 0.1, 45.3, 1, 1.0e9, 60.0)
    assert fig["tiles"] == 1
    edges, fig = choose_tile_size(files, lo, hi, 0.1, 45.3, 1, 1.0e9, 60.0, 115.0)
    heaviest = fig["largest_tile_memory_estimate"]
    assert fig["tiles"] >= 2 and heaviest["bytes"] <= 1.0e9
    assert heaviest["bytes"] == pytest.approx(60.0 * heaviest["points"] + 115.0 * heaviest["cells"])
    grid = region.RegionGrid(lo, hi, 0.1, edges, 45.3)
    cells = max((t.halo[2] - t.halo[0]) * (t.halo[3] - t.halo[1]) for t in grid.tiles())
    assert heaviest["cells"] == pytest.approx(cells, rel=1e-6)
    with pytest.raises(ValueError, match="per cell"):
        choose_tile_size(files, lo, hi, 0.1, 45.3, 1, 1.0e8, 60.0, 115.0)


def test_the_layout_counts_no_points_where_the_survey_has_none():
    """An L-shaped survey (the top right 200 x 200 m without files): a halo over the gap reads
    nothing, so the estimate of the points read is what the files' boxes hold."""
    from sylva.region.tiling import PointDensity, choose_tile_size

    files = _survey(400.0, 100.0, 5e6, skip={(2, 2), (3, 2), (2, 3), (3, 3)})
    lo, hi = np.array([0.0, 0.0]), np.array([400.0, 400.0])
    density = PointDensity(files, lo, hi)
    assert density.points_in(200.0, 200.0, 400.0, 400.0) == pytest.approx(0.0, abs=1.0)
    assert density.points_in(0.0, 0.0, 150.0, 100.0) == pytest.approx(7.5e6)
    edges, fig = choose_tile_size(files, lo, hi, 0.1, 45.3, 2, 1e12, 1.0)
    # Two strips: one halo 45.3 m over 200 m of files, the other over 400 m, at 500 points/m^2.
    assert fig["tiles"] == 2
    assert fig["points_read_estimate"] == pytest.approx(60e6 + 500 * 45.3 * 600, rel=2e-3)


def test_grid_rejects_bad_sizes():
    with pytest.raises(ValueError, match="whole number"):
        region.RegionGrid([0, 0], [10, 10], 0.1, 12.05, 1.0)
    with pytest.raises(ValueError, match="--halo"):
        region.RegionGrid([0, 0], [10, 10], 0.1, 5.0, -1.0)
    with pytest.raises(ValueError, match="--tile-size"):
        region.RegionGrid([0, 0], [10, 10], 0.1, 0.0, 1.0)


def test_scatter_sends_a_point_to_every_tile_whose_read_box_holds_it():
    """Halos narrower and wider than a tile: the tiles a cell goes to are those whose core
    +- margin holds it (the first and last tiles also what lies beyond the grid)."""
    from sylva.region.scatter import _axis_members

    cells = np.arange(-3, 53)
    for margin in (1, 4, 12, 25):
        got = _axis_members(cells, 50, 5, 10, margin)
        for t in range(5):
            lo = -np.inf if t == 0 else 10 * t - margin
            hi = np.inf if t == 4 else 10 * (t + 1) + margin
            want = (cells >= lo) & (cells < hi)
            assert np.array_equal(got.get(t, np.zeros_like(want)), want), (margin, t)


@pytest.mark.parametrize("tile_size_m", [5.0, (9.0, 4.0)])
def test_a_tile_read_from_its_files_gets_the_points_of_its_spills_in_the_same_order(tmp_path, tile_size_m):
    """The two ways a tile gets its points (scatter.plan_reads) give the same float64
    coordinates in the same order over every cell of its core + halo, square tiles or not."""
    from sylva.region.scatter import read_box, read_spills, scatter_file

    paths = [write_las(tmp_path / "{}_{}.las".format(i, j), plane(512000.3 + 7 * i, 6200000.6 + 7 * j, 7, 4000,
                                                                    seed=3 * i + j))
             for j in range(2) for i in range(2)]
    index = region.index_region(paths)
    grid = region.RegionGrid(index.min, index.max, 0.1, tile_size_m, 1.3)
    out = str(tmp_path / "job")
    keys = [t.key for t in grid.tiles()]
    for i, f in enumerate(index.files):
        scatter_file({"path": f.path, "file_index": i, "out_dir": out, "origin": index.origin.tolist(),
                      "grid": grid.to_dict(), "tiles": keys})
    for t in grid.tiles():
        lo, hi = grid.read_box(t.halo)
        spilled = read_spills(out, t.key, range(len(paths)))
        direct = read_box(paths, [lo[0], lo[1], hi[0], hi[1]], index.origin, index.points)
        x0, y0 = np.asarray(grid.cell_corner(t.halo[0], t.halo[1])) - index.origin[:2]
        x1, y1 = np.asarray(grid.cell_corner(t.halo[2], t.halo[3])) - index.origin[:2]

        def in_cells(p):
            return p[(p[:, 0] >= x0) & (p[:, 0] < x1) & (p[:, 1] >= y0) & (p[:, 1] < y1)]

        assert len(in_cells(direct)) > 1000
        np.testing.assert_array_equal(in_cells(direct), in_cells(spilled), err_msg=t.key)


def test_reads_are_planned_from_the_files_formats_and_how_many_tiles_each_feeds():
    from sylva.region.inputs import FileInfo
    from sylva.region.scatter import plan_reads

    def files(fmt):
        return [FileInfo("f{}".format(i), 5_000_000, [0, 0, 0], [1, 1, 1], "", fmt, 1, 0) for i in range(4)]

    one_each = [[0], [1], [2], [3]]
    every_tile_every_file = [[0, 1, 2, 3]] * 4
    assert plan_reads(files("las"), one_each) == "direct"
    assert plan_reads(files("laz"), one_each) == "direct"
    assert plan_reads(files("las"), every_tile_every_file) == "direct"  # LAS decodes at 0.04 us a point
    assert plan_reads(files("laz"), every_tile_every_file) == "scatter"  # LAZ at 0.3: decode once
    assert plan_reads(files("xyz"), every_tile_every_file) == "scatter"


def test_manifest_refuses_another_job_and_forgets_lost_tiles(tmp_path):
    job = {"kind": "map", "grid": {"resolution_m": 0.1}, "config": "a"}
    m = Manifest(str(tmp_path), job)
    m.save()
    (tmp_path / "t.tif").write_bytes(b"x")
    m.record("0_0", {"files": ["t.tif"]})
    m.record("1_0", {"files": ["gone.tif"]})
    with open(tmp_path / "tiles.jsonl", "a") as f:
        f.write('{"tile": "2_0", "fil')  # a line cut short by a kill
    again = Manifest(str(tmp_path), job)
    assert again.done("0_0")
    assert not again.done("1_0")  # its file is missing: redo it
    assert not again.done("2_0")
    with pytest.raises(ValueError, match="grid.resolution_m"):
        Manifest(str(tmp_path), {"kind": "map", "grid": {"resolution_m": 0.2}, "config": "a"})
    (tmp_path / "manifest.json").write_text("{broken")
    with pytest.raises(OSError, match="unreadable manifest"):
        Manifest(str(tmp_path), job)


def test_map_tiles_rejects_bad_options_before_starting_a_cluster(tmp_path):
    a = write_las(tmp_path / "a.las", plane(0, 0, 5))
    cfg = mapping.MapPipelineConfig()
    cfg.elevation.bounds_m = [0.0, 0.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="bounds_m"):
        region.map_tiles([a], str(tmp_path / "out"), config=cfg, tile_size_m=5, halo_m=1)
    with pytest.raises(ValueError, match="layer 'nope'"):
        region.map_tiles([a], str(tmp_path / "out"), tile_size_m=5, halo_m=1, layers=["nope"])
    with pytest.raises(OSError, match="no such file"):
        region.map_tiles([a], str(tmp_path / "out"), tile_size_m=5, halo_m=1, corrections=str(tmp_path / "c.geojson"))
    with pytest.raises(ValueError, match="--scheduler or --workers"):
        with region.open_client(scheduler="tcp://127.0.0.1:1", workers=2):
            pass


def test_detect_tiles_rejects_bad_options_before_starting_a_cluster(tmp_path):
    a = write_las(tmp_path / "a.las", plane(0, 0, 5))
    b = write_las(tmp_path / "b.las", plane(5, 0, 5))
    out = str(tmp_path / "trees.csv")
    with pytest.raises(ValueError, match="whole number of the stand detector's 20 m tiles"):
        region.detect_tiles([a, b], out, tile_size_m=30)
    with pytest.raises(ValueError, match="--halo must be >= 0"):
        region.detect_tiles([a, b], out, halo_m=-1)
    with pytest.raises(OSError, match="no such file"):
        region.detect_tiles([a, b], out, config_path=str(tmp_path / "none.yaml"))
    cfg = sylva.perception.StandDetectorConfig()
    cfg.tile_anchor_xy_m = [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match="tile_anchor_xy_m must be empty or two finite numbers"):
        cfg.validate()
    for args, message in (([a, b, "--mode", "local"], "need --mode stand"),
                          ([a, "--tile-size", "40", "--expected", "1,2"], "--expected is for --mode local")):
        proc = subprocess.run([sys.executable, "-m", "sylva", "detect", *args, "-o", out], capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode != 0 and message in proc.stderr, proc.stderr


def test_stand_candidates_and_detections_travel_as_dicts():
    state = {"position": [1.0, 2.0, 3.0], "breast_height_xy": [1.1, 2.1], "dbh_m": float("nan"),
             "grasp_diameter_m": 0.25, "height_m": 12.5, "stem_top_m": 9.5, "snag": False, "score": 0.75, "gravity_alignment": 0.9,
             "ellipse_semi_axes_m": [0.2, 0.1], "ellipse_angle_rad": 0.3, "num_points": 40, "num_slices": 5,
             "search_slice_m": 0.1, "fit_slice_m": 0.25, "source": 1, "tile": 7, "in_core": True}
    c = sylva.perception.StandTileCandidate.from_dict(state)
    back = c.to_dict()
    assert np.isnan(back.pop("dbh_m")) and back == {k: v for k, v in state.items() if k != "dbh_m"}
    import pickle
    assert pickle.loads(pickle.dumps(c)).tile == 7
    with pytest.raises(ValueError, match="position must hold 3 numbers"):
        sylva.perception.TreeDetection.from_dict(dict(state, position=[1.0]))
    with pytest.raises(ValueError, match="source must be 0 or 1"):
        sylva.perception.TreeDetection.from_dict(dict(state, source=5))
    with pytest.raises(ValueError, match="TreeDetection state: no 'snag'"):
        sylva.perception.TreeDetection.from_dict({k: v for k, v in state.items() if k != "snag"})


def test_a_scheduler_without_workers_is_an_error_naming_it_not_the_clients_memory():
    # The default tile grid is sized for the workers' memory: with no worker there is none
    # to size it for (this machine's memory would be a guess about another machine's).
    distributed = pytest.importorskip("distributed")
    from sylva.region.cluster import worker_resources
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        with pytest.raises(OSError, match="no Dask worker joined the scheduler .* --tile-size"):
            worker_resources(client, wait_s=0.5)
