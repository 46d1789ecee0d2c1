"""Trunks are obstacles whatever the ground estimate does (layer "wall")."""
import numpy as np

import sylva
from sylva import mapping


def uniform_trunk_on_slope(diameter=0.577, slope=0.3, size=8.0, seed=7):
    """Ground and bark sampled uniformly (no occlusion: ground returns under the trunk too), a
    tapering trunk 15 m high at the centre of a 30 % slope."""
    rng = np.random.default_rng(seed)
    n = int(size * size * 1500)
    xy = rng.uniform(0, size, (n, 2))
    z = slope * xy[:, 0] + rng.normal(0, 0.01, n)
    m = int(np.pi * diameter * 15 * 1500)
    h = rng.uniform(0, 15, m)
    a = rng.uniform(0, 2 * np.pi, m)
    r = diameter / 2 * (1 - 0.5 * h / 15)
    tx, ty, tz = size / 2 + r * np.cos(a), size / 2 + r * np.sin(a), slope * size / 2 + h
    keep = tz >= slope * tx
    return sylva.core.PointCloud(np.vstack([np.column_stack([xy, z]), np.column_stack([tx, ty, tz])[keep]]))


def inside_obstacle_share(grid, centre, diameter):
    occ = np.asarray(grid["occupancy"])
    r = grid.resolution
    xs = grid.min_corner[0] + (np.arange(grid.cells_x) + 0.5) * r
    ys = grid.min_corner[1] + (np.arange(grid.cells_y) + 0.5) * r
    inside = np.hypot(xs[None, :] - centre[0], ys[:, None] - centre[1]) <= diameter / 2
    return float(np.mean(occ[inside] > 0.5))


def test_ground_under_a_thick_trunk_on_a_slope_does_not_erase_it():
    cloud = uniform_trunk_on_slope()
    centre = [4.0 - cloud.origin[0], 4.0 - cloud.origin[1]]
    off = mapping.MapPipelineConfig()
    off.elevation.walls = False
    free = mapping.MapPipeline(off).run(cloud)
    # Without walls every cell of the trunk carries the ground: the failure walls fix.
    assert free.map.at_position("occupancy", centre) == 0.0
    result = mapping.MapPipeline(mapping.MapPipelineConfig()).run(cloud)
    assert result.map.at_position("occupancy", centre) == 1.0
    assert inside_obstacle_share(result.map, centre, 0.577) >= 0.9
    assert result.occupancy.forced_obstacle_cells > 0
    assert result.elevation.wall_cells > 0
    # The elevation stays the ground: the wall is a layer, not a height.
    z = result.map.at_position("elevation", centre) + result.map.geo_origin[2]
    assert abs(z - 0.3 * 4.0) < 0.1
    open_ground = [1.5 - cloud.origin[0], 1.5 - cloud.origin[1]]
    assert result.map.at_position("occupancy", open_ground) == 0.0
    assert result.map.at_position("wall", open_ground) == 0.0


def test_an_operators_traversable_correction_frees_a_wall():
    cloud = uniform_trunk_on_slope()
    o = cloud.origin
    centre = [4.0 - o[0], 4.0 - o[1]]
    corrections = mapping.MapCorrections()
    corrections.add(np.array([[3.5, 3.5], [4.5, 3.5], [4.5, 4.5], [3.5, 4.5]]), "traversable",
                    "a falsely detected wall")
    result = mapping.MapPipeline(mapping.MapPipelineConfig()).run(cloud, corrections)
    assert result.map.at_position("wall", centre) == 1.0  # the wall stays in its layer, for display
    assert result.map.at_position("occupancy", centre) == 0.0
    assert inside_obstacle_share(result.map, [centre[0], centre[1]], 0.577) == 0.0
    assert result.occupancy.corrected_cells == 100
    blocked = mapping.MapCorrections()
    blocked.add(np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]), "not_traversable")
    result = mapping.MapPipeline(mapping.MapPipelineConfig()).run(cloud, blocked)
    assert result.map.at_position("occupancy", [1.5 - o[0], 1.5 - o[1]]) == 1.0
    assert result.map.at_position("occupancy", centre) == 1.0  # the wall, outside every polygon
