"""A regional map tiled on Dask equals the single-process map of the whole region, at the
default configuration.

The region: a simulated 48 x 48 m stand scanned from terrestrial stations 8 m apart, delivered
as four LAS files with projected coordinates (0.001 m lattice) and their own offsets, crossed
by tile borders through trees. The parameters are those `sylva map` chooses from the data
(0.1 m cells, voxel filter, stem fits, the floating-cell repair). The tiled job runs on a
2-worker LocalCluster with its default halo, mapping.required_halo_m (the sum of the stages'
reach, docs/mapping_elevation.md), and every tile in the region's frame
(elevation.frame_origin_m); tiles of 16 m and 24 m, so that a tile's core plus halo stops short
of the region and the bounded stages are what makes the seams exact. The reference maps
the merged cloud in one MapPipeline call on the same grid and frame. With no halo the seams
must show.
"""
import os
import sys

import numpy as np
import pytest
from osgeo import gdal

sys.path.insert(0, os.path.dirname(__file__))
import region_setup  # noqa: E402

from sylva import mapping, region  # noqa: E402
from sylva.region.map_job import choose_config  # noqa: E402

OFFSET = [512000.0, 6200000.0, 300.0]
SIZE = 48.0
LAYERS = ("elevation", "traversability", "occupancy")


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    s = region_setup.station_survey(tmp_path_factory.mktemp("region"), SIZE, OFFSET, 0.001, rays_per_station=40000)
    s["index"] = region.index_region(s["paths"])
    s["config"], s["setup"] = choose_config(s["index"])
    return s


@pytest.fixture(scope="module")
def client():
    with region_setup.local_client(2) as c:
        yield c


@pytest.fixture(scope="module")
def reference(survey):
    idx = survey["index"]
    grid = region.RegionGrid(idx.min, idx.max, survey["config"].elevation.resolution_m, 8.0, 0.0)
    cfg = mapping.MapPipelineConfig.from_yaml(survey["config"].to_yaml())
    cfg.elevation.frame_origin_m = [float(idx.min[0]), float(idx.min[1]), float(idx.min[2])]
    cfg.elevation.bounds_m = grid.map_bounds((0, 0, grid.cells_x, grid.cells_y))
    result = mapping.MapPipeline(cfg).run(region_setup.merged_cloud(survey["paths"], idx.origin))
    return {name: np.asarray(result.map[name]).copy() for name in LAYERS}


def tiled(survey, client, tile_size_m, halo_m, name):
    out = str(survey["dir"] / name)
    summary = region.map_tiles(survey["paths"], out, client=client, config=survey["config"], tile_size_m=tile_size_m,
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


@pytest.mark.parametrize("tile_size_m", [16.0, 24.0])
def test_tiled_map_equals_single_process_map_at_the_defaults(survey, client, reference, tile_size_m):
    assert survey["setup"]["sensor"] == "ground" and survey["config"].elevation.resolution_m == 0.1
    assert survey["config"].elevation.downsample_voxel_m > 0 and survey["config"].elevation.stem_fit
    summary, got = tiled(survey, client, tile_size_m, None, "tiles_{:g}".format(tile_size_m))
    g = summary["grid"]
    assert summary["setup"]["required_halo_m"] == g["halo_cells"] * g["resolution_m"] > 10.0
    assert summary["tiles"]["total"] == g["tiles_x"] * g["tiles_y"] >= 4
    # A corner tile's core plus halo stops short of the region's far sides: the stages' bounds
    # are what is tested.
    assert tile_size_m + summary["setup"]["required_halo_m"] < SIZE
    assert trees_on_borders(survey, summary) >= 2, "the tile borders must cut through stems"
    d = seam_differences(reference, got)
    print("seams at {:g} m tiles: {}".format(tile_size_m, d))
    assert d["elevation"]["nan_pattern"] == 0 and d["elevation"]["max_abs"] <= 1e-4, d
    assert d["traversability"]["nan_pattern"] == 0 and d["traversability"]["max_abs"] <= 1e-5, d
    assert d["occupancy"]["nan_pattern"] == 0 and d["occupancy"]["max_abs"] == 0.0, d


def test_without_a_halo_the_seams_show(survey, client, reference):
    _, got = tiled(survey, client, 16.0, 0.0, "no_halo")
    d = seam_differences(reference, got)
    assert d["elevation"]["max_abs"] > 1e-3 or d["occupancy"]["max_abs"] > 0, d


def test_the_default_tile_layout_reads_the_fewest_points_and_is_exact(survey, client, reference):
    """Without a tile size the job lays the grid that reads the fewest points for its 2
    workers: two 48 x 24 m strips (1.64 times the points with the 15.4 m halo, where four 24 m
    squares read 2.70), each within the workers' memory; the map equals the single-process
    map as the square tiles' does. A rerun resumes that grid and maps nothing."""
    summary, got = tiled(survey, client, None, None, "tiles_default")
    layout, g = summary["setup"]["tile_layout"], summary["grid"]
    assert layout["tiles"] == summary["tiles"]["total"] == 2 and layout["workers"] == 2
    assert sorted([g["tiles_x"], g["tiles_y"]]) == [1, 2]
    assert layout["largest_tile_memory_estimate"]["bytes"] <= layout["max_tile_bytes"]
    assert layout["points_read_over_points"] == pytest.approx(summary["tiles"]["points_in_halo_total"] / survey["index"].points,
                                                              rel=0.1)
    d = seam_differences(reference, got)
    assert d["elevation"]["nan_pattern"] == 0 and d["elevation"]["max_abs"] <= 1e-4, d
    assert d["traversability"]["nan_pattern"] == 0 and d["traversability"]["max_abs"] <= 1e-5, d
    assert d["occupancy"]["nan_pattern"] == 0 and d["occupancy"]["max_abs"] == 0.0, d
    assert summary["mosaic"]["on_workers"]
    again, _ = tiled(survey, client, None, None, "tiles_default")
    assert again["tiles"]["processed_this_run"] == 0 and again["grid"] == g
    assert again["setup"]["tile_layout"]["rule"].startswith("the grid of the job this run resumes")
