"""The regional map of the four adjacent airborne LAZ tiles of a real survey
(../shared/data/real/laz/lasr_bcts_1..4.laz, each with its own offset) equals the
single-process map of the merged files.

The parameters are those chosen once from the data (airborne at 1 m: the morphological ground
filter), the halo the job's default, mapping.required_halo_m, every tile in the region's frame
(elevation.frame_origin_m). Tiles of 200 m and 300 m (5 and 4 tiles along the survey's
1063 m): every elevation, traversability and occupancy cell of
the COG mosaic equals the single-process map written by the same GeoTIFF writer, bit for bit."""
import glob
import os
import sys

import numpy as np
import pytest
from osgeo import gdal

sys.path.insert(0, os.path.dirname(__file__))
import region_setup  # noqa: E402

from sylva import mapping, region  # noqa: E402
from sylva.region.map_job import choose_config  # noqa: E402

REAL = os.environ.get("SYLVA_REAL_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                                                          "real"))
PATHS = sorted(glob.glob(os.path.join(REAL, "laz", "lasr_bcts_*.laz")))
LAYERS = ("elevation", "traversability", "occupancy")
pytestmark = pytest.mark.skipif(len(PATHS) != 4,
                                reason="the real survey tiles lasr_bcts_1..4.laz are not in {}".format(REAL))


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    index = region.index_region(PATHS)
    assert len({tuple(np.floor(f.min)) for f in index.files}) == 4  # four offsets
    cfg, setup = choose_config(index, resolution_m=1.0)
    assert setup["sensor"] == "als", setup["choices"]
    d = tmp_path_factory.mktemp("region_real")
    grid = region.RegionGrid(index.min, index.max, 1.0, 1100.0, 0.0)
    ref_cfg = mapping.MapPipelineConfig.from_yaml(cfg.to_yaml())
    ref_cfg.elevation.frame_origin_m = [float(index.min[0]), float(index.min[1]), float(index.min[2])]
    ref_cfg.elevation.bounds_m = grid.map_bounds((0, 0, grid.cells_x, grid.cells_y))
    ref = mapping.MapPipeline(ref_cfg).run(region_setup.merged_cloud(PATHS, index.origin)).map
    assert np.isfinite(np.asarray(ref["elevation"])).mean() > 0.9  # a real map, not an empty one
    refs = {}
    for layer in LAYERS:  # the single-process map through the same GeoTIFF writer (float32)
        refs[layer] = str(d / ("single_" + layer + ".tif"))
        mapping.write_geotiff(ref, layer, refs[layer])
    return {"index": index, "config": cfg, "grid": grid, "dir": d, "refs": refs}


@pytest.fixture(scope="module")
def client():
    with region_setup.local_client(2) as c:
        yield c


@pytest.mark.parametrize("tile_size_m", [200.0, 300.0])
def test_tiled_map_of_four_real_files_equals_the_single_process_map(survey, client, tile_size_m):
    index, grid = survey["index"], survey["grid"]
    out = survey["dir"] / "tiles_{:g}".format(tile_size_m)
    summary = region.map_tiles(PATHS, str(out), client=client, config=survey["config"], tile_size_m=tile_size_m,
                               quiet=True)
    assert summary["tiles"]["total"] == {200.0: 5, 300.0: 4}[tile_size_m]
    assert summary["scatter"]["points_read"] == index.points == 2834350
    halo = summary["setup"]["required_halo_m"]
    assert summary["grid"]["halo_cells"] == halo > 10.0
    assert tile_size_m + 2 * halo < grid.cells_y  # a middle tile sees a part of the survey only
    for layer in LAYERS:
        path = str(out / (layer + ".tif"))
        ds = gdal.Open(path)
        assert ds.GetMetadata("IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        gt = ds.GetGeoTransform()
        assert gt[0] == index.min[0] and gt[1] == 1.0
        assert abs(gt[3] - (index.min[1] + grid.cells_y)) < 1e-6
        got, want = mapping.read_geotiff(path), mapping.read_geotiff(survey["refs"][layer])
        a, b = np.asarray(got[got.layers[0]]), np.asarray(want[want.layers[0]])
        differ = ~((a == b) | (np.isnan(a) & np.isnan(b)))
        assert not differ.any(), "{}: {} cells differ".format(layer, int(differ.sum()))


def test_the_halo_script_measures_the_seams_of_smaller_halos(capsys):
    """scripts/bench_region_halo.py on the four files at 1 m, 200 m tiles: without a halo the
    seams show; with 10 m (of the exact 51 m) every cell of this survey equals the
    single-process map (docs/region.md quotes both), for 1.08 x the points instead of 1.39."""
    import importlib.util
    import json

    path = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "bench_region_halo.py")
    spec = importlib.util.spec_from_file_location("bench_region_halo", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(PATHS + ["--resolution", "1", "--tile-size", "200", "--halos", "0,10"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["exact_halo_m"] > 40.0 and [h["halo_m"] for h in out["halos"]] == [0.0, 10.0]
    none, ten = out["halos"]
    assert none["elevation"]["cells_differ"] > 0 and none["elevation"]["max_abs"] > 0.2
    for layer in LAYERS:
        assert ten[layer]["cells_differ"] == 0, (layer, ten[layer])
    assert 1.0 < none["points_read_over_points"] < ten["points_read_over_points"] < 1.1


def test_the_needed_box_script_maps_a_tile_for_its_core_only(capsys):
    """scripts/bench_region_needed_box.py on one real file at 1 m: a 100 m core with the exact
    halo mapped whole and for its core only (elevation.needed_box_m) gives the same core cells
    in every layer (docs/region.md quotes its CPU figures on the benchmark survey)."""
    import importlib.util
    import json

    path = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "bench_region_needed_box.py")
    spec = importlib.util.spec_from_file_location("bench_region_needed_box", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main([PATHS[0], "--core", "40", "40", "140", "140", "--resolution", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["layers"] >= len(LAYERS) and out["layers_differ"] == [] and out["layers_equal"] == out["layers"]
    assert out["tile_cells"][0] > out["core_cells"][0] == 100
    for run in out["runs"].values():
        assert run["points"] == out["points"] > 0 and run["map_cpu_s"] > 0
    with pytest.raises(ValueError, match="holds no cell"):
        script.main([PATHS[0], "--core", "5000", "5000", "5100", "5100", "--resolution", "1"])
