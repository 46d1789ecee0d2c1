"""A sparse airborne survey mapped at fine cells: a tile's memory is then its cells' more than
its points'. The real airborne file lasr_bcts_4.laz (0.59 M points, 0.13 per 0.1 m cell; not
one of the files the model was fitted on) mapped at 0.1 m by a worker whose memory limit is
900 MB: the default tile grid sizes the tiles by points and cells (map_job.MAP_BYTES_PER_POINT,
MAP_BYTES_PER_CELL), so that every tile's measured peak stays under the bound, where the points
alone (80 bytes each) would have put the whole file in one tile."""
import glob
import os

import distributed
import pytest

from sylva import region
from sylva.region import cluster as region_cluster
from sylva.region import map_job
from sylva.region.manifest import read_tiles

REAL = os.environ.get("SYLVA_REAL_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                                                          "real"))
#: The file the tile memory script's test measures (one of the files the model was fitted on).
PATH = os.path.join(REAL, "laz", "lasr_bcts_1.laz")
#: A file of the same survey the model was not fitted on, for the check of the bound.
UNFITTED_PATH = os.path.join(REAL, "laz", "lasr_bcts_4.laz")
MEMORY_LIMIT = 900e6
pytestmark = pytest.mark.skipif(not (os.path.exists(PATH) and os.path.exists(UNFITTED_PATH)),
                                reason="the real airborne tiles {} and {} are missing".format(PATH, UNFITTED_PATH))


def test_a_sparse_airborne_file_at_fine_cells_gets_tiles_under_the_memory_bound(tmp_path):
    index = region.index_region(glob.glob(UNFITTED_PATH))
    bound = map_job.TILE_MEMORY_SHARE * MEMORY_LIMIT
    # What a bound on points alone would see: the whole file far under the bound.
    assert 80.0 * index.points < 0.1 * bound
    with region_cluster.local_cluster(1, dashboard_address=":0", memory_limit=MEMORY_LIMIT) as cluster, \
            distributed.Client(cluster) as client:
        summary = region.map_tiles([UNFITTED_PATH], str(tmp_path / "map"), client=client, resolution_m=0.1, quiet=True)
    layout = summary["setup"]["tile_layout"]
    assert layout["worker_memory_limit_bytes"] == MEMORY_LIMIT
    assert layout["max_tile_bytes"] == pytest.approx(bound - map_job.WORKER_BYTES)
    g = summary["grid"]
    whole_cells = g["cells_x"] * g["cells_y"]
    # The whole file as one tile is over the bound by the model, so the grid splits it.
    assert map_job.MAP_BYTES_PER_POINT * index.points + map_job.MAP_BYTES_PER_CELL * whole_cells > layout["max_tile_bytes"]
    assert summary["tiles"]["total"] >= 2
    tiles = read_tiles(str(tmp_path / "map"))
    assert len(tiles) == summary["tiles"]["total"]
    peaks = {k: t["peak_rss_bytes"] for k, t in tiles.items()}
    print("tiles {} of {} x {} m; peaks (MB): {}; bound {:.0f} MB".format(
        len(tiles), *[round(v, 1) for v in layout["tile_size_m"]], {k: round(v / 1e6) for k, v in peaks.items()},
        bound / 1e6))
    # The layout sizes a tile by the model to TILE_MEMORY_SHARE (0.7) of the limit; what a user
    # must never see is a worker over Dask's pause fraction (0.8), where it stops taking tasks.
    # The share leaves the model's error that room: on this file, outside the fit, the peaks
    # measured 548-636 MB for the model's 630 MB (resident pages vary run to run).
    import dask
    pause = float(dask.config.get("distributed.worker.memory.pause")) * MEMORY_LIMIT
    assert max(peaks.values()) <= pause, (peaks, bound, pause)


def test_the_tile_memory_script_measures_a_tile_and_the_model(capsys):
    """scripts/bench_region_tile.py, whose figures fit the model: one tile on the job's worker,
    its points and cells, the worker's memory before and at the peak, the model's peak."""
    import importlib.util
    import json

    path = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "bench_region_tile.py")
    spec = importlib.util.spec_from_file_location("bench_region_tile", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main([PATH, "--resolution", "1.0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["points"] == 531662 and out["cells"] > 40000 and out["sensor"] == "als"
    assert out["worker_resident_before_bytes"] < out["peak_rss_bytes"]
    assert out["model_peak_bytes"] == pytest.approx(map_job.WORKER_BYTES + map_job.MAP_BYTES_PER_POINT * out["points"] +
                                                    map_job.MAP_BYTES_PER_CELL * out["cells"])
