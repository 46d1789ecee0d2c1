"""A regional map tiled on Dask equals the single-process map of the whole region.

The region: a simulated 24 x 24 m stand scanned from nine terrestrial stations, delivered as
four LAS files with projected coordinates and their own offsets, crossed by tile borders
through trees. The tiled job runs on a 2-worker LocalCluster; the reference maps the merged
cloud in one MapPipeline call on the same grid.

The configuration is the one whose stages have exact arithmetic and bounded support in
today's mapper (docs/region.md, "What makes a tiled map equal"): cells of 0.125 m, points
on a 2^-10 m lattice, no voxel filter (its lattice follows each tile's lowest z) and no stem
fit (a stem group has no size bound). The halo of 3 m is more than the sum of the remaining
stages' reach (0.2 m outliers, 0.3 m column holes, 0.5 m hole filling, 0.45 m
traversability) plus the repair's reach on this terrain; a halo of 0 must break seams.
"""
import os
import sys

import numpy as np
import pytest
from osgeo import gdal

sys.path.insert(0, os.path.dirname(__file__))
import region_setup  # noqa: E402

from sylva import mapping, region  # noqa: E402

RES = 0.125
LAS_SCALE = 2.0 ** -10
OFFSET = [512000.0, 6200000.0, 300.0]
SIZE = 24.0
LAYERS = ("elevation", "traversability", "occupancy")


def exact_config():
    cfg = mapping.MapPipelineConfig()
    cfg.elevation.resolution_m = RES
    cfg.elevation.downsample_voxel_m = 0.0
    cfg.elevation.stem_fit = False
    return cfg


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    return region_setup.station_survey(tmp_path_factory.mktemp("region"), SIZE, OFFSET, LAS_SCALE)


@pytest.fixture(scope="module")
def client():
    with region_setup.local_client(2) as c:
        yield c


@pytest.fixture(scope="module")
def reference(survey):
    idx = region.index_region(survey["paths"])
    grid = region.RegionGrid(idx.min, idx.max, RES, 8.0, 0.0)
    cfg = exact_config()
    cfg.elevation.bounds_m = grid.map_bounds((0, 0, grid.cells_x, grid.cells_y))
    result = mapping.MapPipeline(cfg).run(region_setup.merged_cloud(survey["paths"], idx.origin))
    return {name: np.asarray(result.map[name]).copy() for name in LAYERS}


def tiled(survey, client, tile_size_m, halo_m, name):
    out = str(survey["dir"] / name)
    summary = region.map_tiles(survey["paths"], out, client=client, config=exact_config(), tile_size_m=tile_size_m,
                               halo_m=halo_m, quiet=True)
    layers = {}
    for layer in LAYERS:
        path = os.path.join(out, layer + ".tif")
        assert gdal.Open(path).GetMetadata("IMAGE_STRUCTURE").get("LAYOUT") == "COG", path
        g = mapping.read_geotiff(path)
        layers[layer] = np.asarray(g[g.layers[0]])
    return summary, layers


def seam_differences(ref, got):
    out = {}
    for layer in LAYERS:
        a, b = ref[layer], got[layer]
        assert a.shape == b.shape, layer
        known = np.isfinite(a) & np.isfinite(b)
        out[layer] = {"nan_pattern": int((np.isfinite(a) != np.isfinite(b)).sum()),
                      "max_abs": float(np.abs(a - b)[known].max()) if known.any() else 0.0}
    return out


def trees_on_borders(survey, summary):
    g = summary["grid"]
    edge = g["tile_cells"] * g["resolution_m"]
    rel = survey["trees_xy"] - np.asarray(g["min"])
    dist = np.abs(rel - np.round(rel / edge) * edge).min(axis=1)
    return int((dist < 0.5 * survey["dbh"]).sum())


@pytest.mark.parametrize("tile_size_m", [8.0, 12.0])
def test_tiled_map_equals_single_process_map(survey, client, reference, tile_size_m):
    summary, got = tiled(survey, client, tile_size_m, 3.0, "tiles_{:g}".format(tile_size_m))
    g = summary["grid"]
    assert summary["tiles"]["total"] == g["tiles_x"] * g["tiles_y"] >= 4
    assert trees_on_borders(survey, summary) >= 2, "the tile borders must cut through stems"
    d = seam_differences(reference, got)
    assert d["elevation"]["nan_pattern"] == 0 and d["elevation"]["max_abs"] <= 1e-4, d
    # Heights are stored relative to each tile's lowest point: float rounding of 1e-7 m
    # reaches the plane fits; the score may move by that much, never the obstacle decision.
    assert d["traversability"]["nan_pattern"] == 0 and d["traversability"]["max_abs"] <= 1e-5, d
    assert d["occupancy"]["nan_pattern"] == 0 and d["occupancy"]["max_abs"] == 0.0, d


def test_without_a_halo_the_seams_show(survey, client, reference):
    _, got = tiled(survey, client, 8.0, 0.0, "no_halo")
    d = seam_differences(reference, got)
    assert d["elevation"]["max_abs"] > 1e-3 or d["occupancy"]["max_abs"] > 0, d
