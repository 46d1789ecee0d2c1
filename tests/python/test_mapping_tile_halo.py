"""Exact tiling at the default configuration: a tile mapped from the points of its core plus a
halo of mapping.required_halo_m(config), in the region's frame (elevation.frame_origin_m),
equals the map of the whole region in its core, cell for cell and layer for layer."""
import os

import numpy as np
import pytest

import sylva
from sylva import mapping

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                                "data", "real")
AIRBORNE = os.path.join(REAL, "laz", "lasr_bcts_1.laz")
RES = 0.1
SIZE = 36.0
CORNER = np.array([2600000.0, 1200000.0])  # projected coordinates, as a survey's


def region_cloud(seed=5):
    """A 36 m stand on a 0.01 m coordinate lattice (as LAS files store it, so that many returns
    lie exactly on cell borders): wavy sloping ground, uniformly sampled trunks, bushes, and a
    crown patch with no ground return under it (floating cells the repair fills)."""
    rng = np.random.default_rng(seed)
    n = int(SIZE * SIZE * 250)
    xy = rng.uniform(0, SIZE, (n, 2))
    hole = (np.abs(xy[:, 0] - 18.0) < 3.5) & (np.abs(xy[:, 1] - 27.5) < 3.5)  # ground unseen under a crown
    xy = xy[~hole]

    def ground(x, y):
        return 500.0 + 0.12 * x + 0.3 * np.sin(x / 3.0) * np.cos(y / 4.0)

    parts = [np.column_stack([xy, ground(xy[:, 0], xy[:, 1]) + rng.normal(0, 0.01, len(xy))])]
    for cx, cy, d in ((18.05, 6.0, 0.45), (8.0, 18.02, 0.3), (18.0, 18.0, 0.6), (27.3, 27.1, 0.25), (30.0, 9.0, 0.38)):
        m = int(np.pi * d * 12 * 1200)
        h, a = rng.uniform(0, 12, m), rng.uniform(0, 2 * np.pi, m)
        r = d / 2 * (1 - 0.4 * h / 12)
        tx, ty = cx + r * np.cos(a), cy + r * np.sin(a)
        parts.append(np.column_stack([tx, ty, ground(tx, ty) + h]))
    crown = np.column_stack([rng.uniform(14.5, 21.5, 60000), rng.uniform(24.0, 31.0, 60000), np.zeros(60000)])
    crown[:, 2] = ground(crown[:, 0], crown[:, 1]) + rng.uniform(7.0, 10.0, len(crown))
    parts.append(crown)
    for bx, by in ((5.0, 30.0), (17.6, 17.9), (26.0, 17.5)):  # bushes, one at a tile corner
        b = np.column_stack([bx + rng.normal(0, 0.4, 3000), by + rng.normal(0, 0.4, 3000), np.zeros(3000)])
        b[:, 2] = ground(b[:, 0], b[:, 1]) + rng.uniform(0.1, 1.2, len(b))
        parts.append(b)
    xyz = np.vstack(parts)
    xyz = xyz[(xyz[:, 0] >= 0) & (xyz[:, 0] < SIZE) & (xyz[:, 1] >= 0) & (xyz[:, 1] < SIZE)]
    xyz[:, :2] += CORNER
    return np.round(xyz, 2)


def bounds(corner, res, c0, c1):
    """bounds_m that give exactly the cells [c0, c1) (x, y) of the region's lattice."""
    lo = corner + np.asarray(c0) * res
    hi = lo + (np.asarray(c1) - np.asarray(c0) - 0.5) * res
    return [lo[0], lo[1], hi[0], hi[1]]


def map_box(xyz, corner, cfg, c0, c1, needed=None):
    """The map of the cells [c0, c1) from the points they hold; with `needed` = (n0, n1),
    only the cells [n0, n1) are needed (elevation.needed_box_m)."""
    res = cfg.elevation.resolution_m
    cfg.elevation.bounds_m = bounds(corner, res, c0, c1)
    cfg.elevation.needed_box_m = bounds(corner, res, *needed) if needed else []
    lo = corner + (np.asarray(c0) - 1) * res
    hi = corner + (np.asarray(c1) + 1) * res
    keep = (xyz[:, 0] >= lo[0]) & (xyz[:, 0] < hi[0]) & (xyz[:, 1] >= lo[1]) & (xyz[:, 1] < hi[1])
    origin = np.array([corner[0], corner[1], 0.0])
    cloud = sylva.core.PointCloud(xyz[keep] - origin)
    cloud.origin = origin
    return mapping.MapPipeline(cfg).run(cloud).map


LAYERS = ("elevation", "wall", "slope", "step_height", "traversability", "occupancy")


def tiled_differences(xyz, halo_m, cfg=None, tile_m=18.0, core_only=False):
    """Cells of each layer where the tiles' cores differ from the map of the whole. With
    `core_only`, each tile is mapped with its core as the needed box, and every cell outside
    its core must be unknown."""
    cfg = cfg or mapping.MapPipelineConfig()
    res = cfg.elevation.resolution_m
    corner = np.floor(xyz[:, :2].min(axis=0))
    cfg.elevation.frame_origin_m = [corner[0], corner[1], float(xyz[:, 2].min())]
    cells = np.floor((xyz[:, :2].max(axis=0) - corner) / res).astype(int) + 1
    whole = map_box(xyz, corner, cfg, (0, 0), cells)
    h, k = int(round(halo_m / res)), int(round(tile_m / res))
    diff = {name: 0 for name in LAYERS}
    for ty in range(0, cells[1], k):
        for tx in range(0, cells[0], k):
            core0, core1 = np.array([tx, ty]), np.minimum([tx + k, ty + k], cells)
            h0, h1 = np.maximum(core0 - h, 0), np.minimum(core1 + h, cells)
            tile = map_box(xyz, corner, cfg, h0, h1, (core0, core1) if core_only else None)
            o, n = core0 - h0, core1 - core0
            for name in LAYERS:
                a = np.asarray(whole[name])[core0[1]:core1[1], core0[0]:core1[0]]
                t = np.asarray(tile[name])
                b = t[o[1]:o[1] + n[1], o[0]:o[0] + n[0]]
                same = (a == b) | (np.isnan(a) & np.isnan(b))
                diff[name] += int((~same).sum())
                if core_only:
                    outside = np.ones(t.shape, dtype=bool)
                    outside[o[1]:o[1] + n[1], o[0]:o[0] + n[0]] = False
                    diff[name] += int((~np.isnan(t[outside])).sum())
    cfg.elevation.needed_box_m = []
    return diff, whole


@pytest.fixture(scope="module")
def cloud():
    return region_cloud()


def test_tiles_with_the_required_halo_equal_the_whole_map(cloud):
    halo = mapping.required_halo_m(mapping.MapPipelineConfig())
    diff, whole = tiled_differences(cloud, halo)
    assert diff == {name: 0 for name in LAYERS}
    # The stand exercises what makes tiling hard: trunks, floating cells, cells on borders.
    wall = np.asarray(whole["wall"])
    assert (wall > 0.5).sum() > 50
    assert (np.asarray(whole["ground_repaired"]) > 0.5).sum() > 200


def test_tiles_computed_for_their_core_only_equal_the_whole_map(cloud):
    # elevation.needed_box_m: every stage computes only as far around the core as the stages
    # after it read; the core is bit for bit the map of the whole, the rest unknown.
    halo = mapping.required_halo_m(mapping.MapPipelineConfig())
    diff, _ = tiled_differences(cloud, halo, core_only=True)
    assert diff == {name: 0 for name in LAYERS}


def test_a_tile_mapped_for_its_core_reports_its_core_cells_and_no_missing_data(cloud):
    # The report's cell counts are of the needed cells: a core with a halo wider than itself
    # (the regional tiles' case) is covered by points, so the map says nothing is unknown for
    # want of data, and it counts the cells the elevation is needed in (the core grown by the
    # reach of the stages after the elevation mapper), not the tile's.
    cfg = mapping.MapPipelineConfig()
    res = cfg.elevation.resolution_m
    corner = np.floor(cloud[:, :2].min(axis=0))
    cfg.elevation.frame_origin_m = [corner[0], corner[1], float(cloud[:, 2].min())]
    cells = np.floor((cloud[:, :2].max(axis=0) - corner) / res).astype(int) + 1
    core0, core1 = cells // 2 - 20, cells // 2 + 20
    cfg.elevation.bounds_m = bounds(corner, res, (0, 0), cells)
    cfg.elevation.needed_box_m = bounds(corner, res, core0, core1)
    origin = np.array([corner[0], corner[1], 0.0])
    pc = sylva.core.PointCloud(cloud - origin)
    pc.origin = origin
    result = mapping.MapPipeline(cfg).run(pc)
    rep = result.elevation
    assert 40 * 40 < rep.cells < 0.1 * cells.prod()
    assert rep.cells_with_points > 0.9 * rep.cells
    assert not [w for w in result.warnings if "cells hold a point" in w], result.warnings


def test_a_needed_box_without_the_halo_shows_the_seams(cloud):
    # The needed box does not make a halo unnecessary: the core's cells read the halo's points.
    diff, _ = tiled_differences(cloud, 2.0, core_only=True)
    assert diff["elevation"] > 0


def test_needed_box_is_checked():
    cfg = mapping.MapPipelineConfig()
    cfg.elevation.needed_box_m = [0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="needed_box_m"):
        mapping.MapPipeline(cfg)
    cfg.elevation.needed_box_m = [0.0, 0.0, float("inf"), 1.0]
    with pytest.raises(ValueError, match="needed_box_m"):
        mapping.MapPipeline(cfg)
    cfg.elevation.needed_box_m = [2.0, 0.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="needed_box_m"):
        mapping.MapPipeline(cfg)


def test_a_halo_of_the_local_stages_only_shows_the_seams(cloud):
    # 2 m covers the outlier filter, the walls, the hole filling and the traversability, but
    # not the repair's reach across the crown that hides the ground.
    diff, _ = tiled_differences(cloud, 2.0)
    assert diff["elevation"] > 0 and diff["traversability"] > 0


@pytest.mark.skipif(not os.path.isfile(AIRBORNE), reason="shared real data (../shared/data/real) not present")
def test_airborne_tiles_with_the_required_halo_equal_the_whole_map():
    # The parameters sylva map chooses for the file (the morphological ground filter, 1 m cells),
    # on a real survey tile cut into 100 m tiles.
    profile = mapping.profile_cloud_file(AIRBORNE)
    cfg = mapping.map_config_for(profile, mapping.MapSetupRequest("auto", 1.0)).config
    assert cfg.elevation.ground_filter == "smrf"
    c = sylva.io.read_point_cloud(AIRBORNE)
    xyz = np.asarray(c.xyz, dtype=np.float64) + np.asarray(c.origin)[None, :]
    halo = mapping.required_halo_m(cfg)
    diff, whole = tiled_differences(xyz, halo, cfg, tile_m=100.0)
    assert diff == {name: 0 for name in LAYERS}
    assert (np.asarray(whole["ground_repaired"]) > 0.5).sum() > 1000
    # Each tile computed for its core only: SMRF's openings over the halo, the rest near the core.
    diff, _ = tiled_differences(xyz, halo, cfg, tile_m=100.0, core_only=True)
    assert diff == {name: 0 for name in LAYERS}


def test_stage_reaches_sum_to_the_halo():
    cfg = mapping.MapPipelineConfig()
    stages = mapping.stage_reaches(cfg)
    names = [s.stage for s in stages]
    assert names[0] == "outlier_removal" and names[-1] == "occupancy"
    assert mapping.required_halo_m(cfg) == pytest.approx(max(s.total_m for s in stages))
    for s in stages:
        assert s.reach_m >= 0 and s.total_m >= s.reach_m and s.why
    # The halo is a whole number of cells and grows with the repair's reach.
    halo = mapping.required_halo_m(cfg)
    assert halo / RES == pytest.approx(round(halo / RES))
    cfg.elevation.repair_envelope_radius_m += 2.0
    assert mapping.required_halo_m(cfg) == pytest.approx(halo + 2.0)
    cfg.elevation.outlier_removal = "statistical"
    with pytest.raises(ValueError, match="statistical"):
        mapping.required_halo_m(cfg)


def test_frame_origin_is_checked():
    cfg = mapping.MapPipelineConfig()
    cfg.elevation.frame_origin_m = [1.0, 2.0]
    with pytest.raises(ValueError, match="frame_origin_m"):
        mapping.MapPipeline(cfg)
    cfg.elevation.frame_origin_m = [1.0, float("nan"), 0.0]
    with pytest.raises(ValueError, match="frame_origin_m"):
        mapping.MapPipeline(cfg)
