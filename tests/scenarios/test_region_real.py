"""The regional job on the four adjacent airborne LAZ tiles of a real survey
(../shared/data/real/laz/lasr_bcts_1..4.laz, each with its own offset).

Exact today: with one tile over the whole region the tile's frame is the single-process
map's, so the job (header index, parameters chosen once from the data, the scatter of four
files with four offsets, the crop and the COG mosaic) must give the single-process map of
the merged files bit for bit. With many tiles the mapper's frame-dependent arithmetic makes
cells differ (docs/region.md); that comparison waits for the anchored frame."""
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


@pytest.mark.skipif(len(PATHS) != 4, reason="the real survey tiles lasr_bcts_1..4.laz are not in {}".format(REAL))
def test_one_tile_over_four_real_files_equals_the_single_process_map(tmp_path):
    index = region.index_region(PATHS)
    assert len({tuple(np.floor(f.min)) for f in index.files}) == 4  # four offsets
    cfg, setup = choose_config(index, resolution_m=1.0)
    assert setup["sensor"] == "als", setup["choices"]
    with region_setup.local_client(2) as client:
        summary = region.map_tiles(PATHS, str(tmp_path / "region"), client=client, config=cfg, tile_size_m=1100.0,
                                   halo_m=10.0, quiet=True)
    assert summary["tiles"]["total"] == 1
    assert summary["scatter"]["points_read"] == index.points == 2834350
    grid = region.RegionGrid(index.min, index.max, 1.0, 1100.0, 10.0)
    ref_cfg = mapping.MapPipelineConfig.from_yaml(cfg.to_yaml())
    ref_cfg.elevation.bounds_m = grid.map_bounds((0, 0, grid.cells_x, grid.cells_y))
    ref = mapping.MapPipeline(ref_cfg).run(region_setup.merged_cloud(PATHS, index.origin)).map
    for layer in LAYERS:
        path = str(tmp_path / "region" / (layer + ".tif"))
        ds = gdal.Open(path)
        assert ds.GetMetadata("IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        gt = ds.GetGeoTransform()
        assert gt[0] == index.min[0] and gt[1] == 1.0
        assert abs(gt[3] - (index.min[1] + grid.cells_y)) < 1e-6
        # The single-process map through the same GeoTIFF writer (absolute heights in float32).
        ref_path = str(tmp_path / ("single_" + layer + ".tif"))
        mapping.write_geotiff(ref, layer, ref_path)
        got, want = mapping.read_geotiff(path), mapping.read_geotiff(ref_path)
        np.testing.assert_array_equal(np.asarray(got[got.layers[0]]), np.asarray(want[want.layers[0]]), err_msg=layer)
    assert np.isfinite(np.asarray(ref["elevation"])).mean() > 0.9  # a real map, not an empty one
