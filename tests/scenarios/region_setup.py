"""Simulated survey regions for the regional-job tests and benchmark: a forest world of the
sylva simulator scanned by ray casting (terrestrial stations on a grid, optionally an
airborne pass) and written as adjacent LAS tiles, like a delivered survey."""
import contextlib
import os

import distributed
import numpy as np

import sylva
from sylva import io as sio
from sylva import sim
from sylva.region import cluster as region_cluster


def forest_world(size_m, seed, density=0.05):
    cfg = sim.ForestConfig()
    cfg.size_x_m = float(size_m)
    cfg.size_y_m = float(size_m)
    cfg.seed = int(seed)
    cfg.density_trees_per_m2 = float(density)
    return sim.ForestWorld.generate(cfg)


def _keep_hits(world, origins, directions, seed):
    """Hit points of the rays inside the world's area (the terrain extends beyond it)."""
    ranges, _ = world.raycast_many(origins, directions, 120.0, seed)
    hit = np.isfinite(ranges)
    p = origins[hit] + directions[hit] * ranges[hit][:, None]
    c = world.config
    inside = (p[:, 0] >= 0) & (p[:, 0] < c.size_x_m) & (p[:, 1] >= 0) & (p[:, 1] < c.size_y_m)
    return p[inside]


def station_scan(world, size_m, spacing_m, rays_per_station, seed):
    """Terrestrial stations every spacing_m at 1.6 m above the terrain, rays uniform over the
    lower hemisphere and up to 30 deg above the horizon (stems seen from all sides)."""
    rng = np.random.default_rng(seed)
    xs = np.arange(spacing_m / 2, size_m, spacing_m)
    parts = []
    for i, (sx, sy) in enumerate((x, y) for x in xs for y in xs):
        z = float(world.terrain_height(sx, sy)) + 1.6
        u = rng.uniform(-1.0, 0.5, rays_per_station)  # cos of the zenith distance from below
        az = rng.uniform(0.0, 2 * np.pi, rays_per_station)
        s = np.sqrt(1.0 - u * u)
        d = np.column_stack([s * np.cos(az), s * np.sin(az), u])
        o = np.tile([sx, sy, z], (rays_per_station, 1))
        parts.append(_keep_hits(world, o, d, seed * 1000 + i))
    return np.vstack(parts)


def airborne_scan_box(world, box, points_per_m2, seed, chunk=2_000_000):
    """Airborne-like returns over box (x0, y0, x1, y1): rays up to 20 deg off nadir from 60 m
    above the ground, aimed uniformly over the box (one return per ray: the first surface)."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = box
    n = int(points_per_m2 * (x1 - x0) * (y1 - y0))
    parts = []
    for k in range(0, n, chunk):
        m = min(chunk, n - k)
        target = rng.uniform((x0, y0), (x1, y1), (m, 2))
        ang = rng.uniform(-0.35, 0.35, m)
        az = rng.uniform(0.0, 2 * np.pi, m)
        d = np.column_stack([np.sin(ang) * np.cos(az), np.sin(ang) * np.sin(az), -np.cos(ang)])
        ground = np.asarray(world.terrain_height(target[:, 0], target[:, 1]))
        o = np.column_stack([target, ground]) - d * (60.0 / np.cos(ang))[:, None]
        p = _keep_hits(world, o, d, seed * 7919 + k)
        # Oblique rays reach crowns beyond the box: keep the box's returns only.
        parts.append(p[(p[:, 0] >= x0) & (p[:, 0] < x1) & (p[:, 1] >= y0) & (p[:, 1] < y1)])
    return np.vstack(parts)


def write_tiles(points_abs, out_dir, file_size_m, offset, las_scale):
    """Adjacent LAS files of file_size_m x file_size_m, each with its own re-centring origin
    (its own header offset), coordinates quantized to las_scale. Returns the paths."""
    os.makedirs(out_dir, exist_ok=True)
    p = points_abs + np.asarray(offset, dtype=float)
    rel = points_abs[:, :2]
    if las_scale:
        p = np.round(p / las_scale) * las_scale
    ix = np.floor(rel[:, 0] / file_size_m).astype(int)
    iy = np.floor(rel[:, 1] / file_size_m).astype(int)
    paths = []
    for a in np.unique(ix):
        for b in np.unique(iy):
            m = (ix == a) & (iy == b)
            if not m.any():
                continue
            path = os.path.join(out_dir, "tile_{}_{}.las".format(a, b))
            cloud = sylva.core.PointCloud(np.ascontiguousarray(p[m]))
            sio.write_point_cloud(path, cloud, las_scale=np.array([las_scale] * 3))
            paths.append(path)
    return paths


def station_survey(out_dir, size_m, offset, las_scale, seed=5, density=0.08, rays_per_station=110000):
    """A simulated size_m x size_m stand scanned from terrestrial stations 8 m apart, written
    as four adjacent LAS files with `offset` added (projected coordinates); returns the paths
    and the stems' absolute x-y and DBH."""
    world = forest_world(size_m, seed=seed, density=density)
    pts = station_scan(world, size_m, 8.0, rays_per_station, seed=1)
    paths = write_tiles(pts, os.path.join(str(out_dir), "las"), size_m / 2, offset, las_scale)
    trees = world.trees_arrays()
    return {"dir": out_dir, "paths": paths, "trees_xy": trees["position"] + np.asarray(offset[:2]),
            "dbh": trees["dbh_m"]}


def merged_cloud(paths, origin):
    """Every point of the files in one cloud re-centred on `origin`, computed as the regional
    job computes a tile's points (stored + file origin - origin, in double)."""
    parts = []
    for path in paths:
        c = sio.read_point_cloud(path, read_attributes=False)
        parts.append(np.asarray(c.xyz) + (np.asarray(c.origin) - origin))
    cloud = sylva.core.PointCloud(np.ascontiguousarray(np.vstack(parts)))
    cloud.origin = np.asarray(origin, dtype=float)
    return cloud


@contextlib.contextmanager
def local_client(workers=2):
    """A distributed.Client of the job's own LocalCluster of `workers` single-threaded processes."""
    cluster = region_cluster.local_cluster(workers, dashboard_address=":0")
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
