"""The tile grid of a regional job: one cell lattice over the union of the files' bounds,
cut into rectangular tiles of whole cells, each read with a halo of whole cells."""
import math

import numpy as np


class Tile:
    """One tile: its core cells [cx0, cx1) x [cy0, cy1) of the region lattice and the cells
    it is computed on (core + halo, clipped to the region)."""

    def __init__(self, tx, ty, core, halo):
        self.tx, self.ty = tx, ty
        self.core = core  # (cx0, cy0, cx1, cy1)
        self.halo = halo

    @property
    def key(self):
        """The tile's name in the manifest and in file names: "TX_TY"."""
        return "{}_{}".format(self.tx, self.ty)

    @property
    def core_shape(self):
        """(rows, columns) of the tile's core cells: (cy1 - cy0, cx1 - cx0)."""
        cx0, cy0, cx1, cy1 = self.core
        return cy1 - cy0, cx1 - cx0


class RegionGrid:
    """Cells of `resolution_m` from the region's minimum corner (the single-process map's
    own lattice: GridMap.from_bounds of the same bounds), tiles of `tile_cells` x
    `tile_cells_y` cells and a halo of `halo_cells` cells on each side. `tile_size_m`: the
    tile edge (m), one number for square tiles or (along x, along y)."""

    def __init__(self, bounds_min, bounds_max, resolution_m, tile_size_m, halo_m):
        if not resolution_m > 0:
            raise ValueError("--resolution must be > 0, got {}".format(resolution_m))
        edges = list(tile_size_m) if isinstance(tile_size_m, (list, tuple)) else [tile_size_m, tile_size_m]
        if len(edges) != 2:
            raise ValueError("the tile size is one edge or two (x, y), got {}".format(tile_size_m))
        if not halo_m >= 0:
            raise ValueError("--halo must be >= 0, got {}".format(halo_m))
        self.resolution_m = float(resolution_m)
        self.tile_cells, self.tile_cells_y = (self._whole_cells(e) for e in edges)
        self.halo_cells = int(math.ceil(halo_m / resolution_m - 1e-9))
        self.min = np.asarray(bounds_min[:2], dtype=float)
        extent = (np.asarray(bounds_max[:2], dtype=float) - self.min) / self.resolution_m
        # A point exactly on the maximum belongs to the last cell (GridMap::fromBounds).
        self.cells_x = int(math.floor(extent[0])) + 1
        self.cells_y = int(math.floor(extent[1])) + 1
        self.tiles_x = self._count_along(self.cells_x, self.tile_cells)
        self.tiles_y = self._count_along(self.cells_y, self.tile_cells_y)

    def _whole_cells(self, edge_m):
        if not edge_m > 0:
            raise ValueError("--tile-size must be > 0, got {}".format(edge_m))
        cells = edge_m / self.resolution_m
        if abs(cells - round(cells)) > 1e-6 or round(cells) < 1:
            raise ValueError("--tile-size {} m is not a whole number of {} m cells".format(edge_m, self.resolution_m))
        return int(round(cells))

    @staticmethod
    def _count_along(cells, k):
        """Tiles of `k` cells along an axis of `cells` cells: a remainder of less than half a
        tile joins the last tile (a sliver tile would read its whole halo for a few cells of
        core), so the last core holds up to 1.5 tiles."""
        n = max(1, cells // k)
        return n + 1 if cells - n * k > k // 2 else n

    @staticmethod
    def _core_range(i, tiles, cells, k):
        return i * k, cells if i == tiles - 1 else (i + 1) * k

    @property
    def tile_size_m(self):
        """Edge of a tile's core along x in metres (a whole number of cells; the last tile of
        a row may be up to 1.5 times as long)."""
        return self.tile_cells * self.resolution_m

    @property
    def tile_size_xy_m(self):
        """Edges of a tile's core (along x, along y) in metres."""
        return self.tile_cells * self.resolution_m, self.tile_cells_y * self.resolution_m

    @property
    def halo_m(self):
        """Width of the halo in metres: the halo asked for, rounded up to whole cells."""
        return self.halo_cells * self.resolution_m

    def tiles(self):
        """Every Tile of the grid, row by row from the minimum corner (ty, then tx), its
        halo clipped to the region's cells."""
        h = self.halo_cells
        out = []
        for ty in range(self.tiles_y):
            y0, y1 = self._core_range(ty, self.tiles_y, self.cells_y, self.tile_cells_y)
            for tx in range(self.tiles_x):
                x0, x1 = self._core_range(tx, self.tiles_x, self.cells_x, self.tile_cells)
                core = (x0, y0, x1, y1)
                halo = (max(0, core[0] - h), max(0, core[1] - h), min(self.cells_x, core[2] + h),
                        min(self.cells_y, core[3] + h))
                out.append(Tile(tx, ty, core, halo))
        return out

    def cell_corner(self, cx, cy):
        """Absolute coordinates of the lower-left corner of cell (cx, cy)."""
        return self.min[0] + cx * self.resolution_m, self.min[1] + cy * self.resolution_m

    def map_bounds(self, cells):
        """ElevationMapperConfig.bounds_m (absolute) that give exactly the cells
        [c0, c1): GridMap::fromBounds makes floor(extent / res) + 1 cells, so the maximum is
        set half a cell short of the last cell's far edge."""
        cx0, cy0, cx1, cy1 = cells
        x0, y0 = self.cell_corner(cx0, cy0)
        r = self.resolution_m
        return [x0, y0, x0 + (cx1 - cx0 - 0.5) * r, y0 + (cy1 - cy0 - 0.5) * r]

    def read_box(self, cells, margin_cells=1):
        """Absolute x-y box of the points a computation on `cells` needs, with a margin so that
        points on the edges are never lost to rounding (the mapper ignores those outside)."""
        cx0, cy0, cx1, cy1 = cells
        x0, y0 = self.cell_corner(cx0 - margin_cells, cy0 - margin_cells)
        x1, y1 = self.cell_corner(cx1 + margin_cells, cy1 + margin_cells)
        return np.array([x0, y0]), np.array([x1, y1])

    def to_dict(self):
        """The grid as a JSON-ready dict (in the job's manifest and summary): the minimum
        corner (absolute x, y in m), the cell size, the cell and tile counts, the tile edges
        in cells (``tile_cells`` along x, ``tile_cells_y`` along y) and the halo's width in
        cells."""
        return {"min": self.min.tolist(), "resolution_m": self.resolution_m, "cells_x": self.cells_x,
                "cells_y": self.cells_y, "tile_cells": self.tile_cells, "tile_cells_y": self.tile_cells_y,
                "halo_cells": self.halo_cells,
                "tiles_x": self.tiles_x, "tiles_y": self.tiles_y}


class PointDensity:
    """Where a region's points lie, from the files' headers alone: each file's points spread
    evenly over its x-y bounds, summed on a raster of at most `cells` x `cells` cells.
    points_in(box) is then exact for boxes on the raster's lines and linear in between."""

    def __init__(self, files, bounds_min, bounds_max, cells=256):
        self.min = np.asarray(bounds_min[:2], dtype=float)
        extent = np.maximum(np.asarray(bounds_max[:2], dtype=float) - self.min, 1e-9)
        self.n = int(cells)
        self.step = extent / self.n
        edges = [self.min[a] + self.step[a] * np.arange(self.n + 1) for a in (0, 1)]
        raster = np.zeros((self.n, self.n))
        for f in files:
            share = []
            for a in (0, 1):
                lo, hi = float(f.min[a]), float(f.max[a])
                if hi - lo < 1e-9:  # a file on a line: its points in the raster cell that holds it
                    w = np.zeros(self.n)
                    w[min(self.n - 1, max(0, int((lo - self.min[a]) / self.step[a])))] = 1.0
                else:
                    w = np.clip(np.minimum(edges[a][1:], hi) - np.maximum(edges[a][:-1], lo), 0, None) / (hi - lo)
                share.append(w)
            raster += f.points * np.outer(share[1], share[0])
        # Summed-area table with a zero first row and column: sat[j, i] = points below y_j, left of x_i.
        self.sat = np.zeros((self.n + 1, self.n + 1))
        self.sat[1:, 1:] = raster.cumsum(0).cumsum(1)

    def _cumulative(self, x, y):
        """Points left of x and below y (arrays), bilinear between the raster's lines."""
        u = np.clip((np.asarray(x) - self.min[0]) / self.step[0], 0, self.n)
        v = np.clip((np.asarray(y) - self.min[1]) / self.step[1], 0, self.n)
        i = np.minimum(u.astype(int), self.n - 1)
        j = np.minimum(v.astype(int), self.n - 1)
        fu, fv = u - i, v - j
        s = self.sat
        return ((1 - fv) * ((1 - fu) * s[j, i] + fu * s[j, i + 1]) + fv * ((1 - fu) * s[j + 1, i] + fu * s[j + 1, i + 1]))

    def points_in(self, x0, y0, x1, y1):
        """Estimated points in the boxes [x0, x1] x [y0, y1] (absolute m; arrays or numbers)."""
        c = self._cumulative
        return c(x1, y1) - c(x0, y1) - c(x1, y0) + c(x0, y0)


def _axis_boxes(grid, cells, k, tiles):
    """Read-box edges (absolute m) along one axis of `tiles` tiles of `k` cells: the tiles'
    cores plus the halo, clipped to the region, plus the read margin of one cell."""
    i = np.arange(tiles)
    c0 = i * k
    c1 = np.where(i == tiles - 1, cells, (i + 1) * k)
    h = grid.halo_cells
    lo, hi = np.maximum(0, c0 - h) - 1, np.minimum(cells, c1 + h) + 1
    return lo * grid.resolution_m, hi * grid.resolution_m


def choose_tile_size(files, bounds_min, bounds_max, resolution_m, halo_m, workers, max_tile_bytes, bytes_per_point,
                     bytes_per_cell=0.0):
    """The tile edges (along x, along y; m) that put the fewest points on the busiest of
    `workers` workers, among the grids of at least `workers` tiles whose largest tile (core +
    halo) takes at most `max_tile_bytes`, a tile of P points and C cells taking
    `bytes_per_point` * P + `bytes_per_cell` * C. The busiest worker's points are the
    points read (tiles and halos together) over the workers, or as many of the largest
    tiles as a worker gets (ceil(tiles / workers)) when the tiles do not spread evenly; ties
    go to fewer points read, then to the smaller largest tile. The points are estimated from
    the files' headers (PointDensity): a halo beyond the survey's bounds, or over a gap
    between its files, reads none; the cells are the tile's core + halo clipped to the
    region. Returns (edges, figures: the estimates of the points read, of the largest tile's
    points, of the bytes, points and cells of the tile that takes the most memory, of the
    busiest worker's points, and the tile count)."""
    if not max_tile_bytes > 0:
        raise ValueError("the memory bound of a tile must be > 0 bytes, got {}".format(max_tile_bytes))
    if not (bytes_per_point >= 0 and bytes_per_cell >= 0 and bytes_per_point + bytes_per_cell > 0):
        raise ValueError("the bytes per point and per cell must be >= 0 and not both 0, got {} and {}".format(
            bytes_per_point, bytes_per_cell))
    workers = max(1, int(workers))
    whole = RegionGrid(bounds_min, bounds_max, resolution_m, resolution_m, halo_m)
    density = PointDensity(files, whole.min, whole.cell_corner(whole.cells_x, whole.cells_y))
    total = float(density.sat[-1, -1])
    # Tiles narrower than the halo read more halo than core: the search stops at that width.
    limit = [max(1, c // max(1, whole.halo_cells)) for c in (whole.cells_x, whole.cells_y)]
    ox, oy = whole.min

    seen = {}

    def evaluate(nx, ny):
        # Edges of whole cells for about nx x ny tiles; the grid those edges lay (a remainder
        # under half a tile joins the last) may have a tile fewer or more.
        kx, ky = -(-whole.cells_x // nx), -(-whole.cells_y // ny)
        if (kx, ky) not in seen:
            seen[kx, ky] = _layout(kx, ky)
        return seen[kx, ky]

    def _layout(kx, ky):
        nx, ny = RegionGrid._count_along(whole.cells_x, kx), RegionGrid._count_along(whole.cells_y, ky)
        if nx * ny < workers:
            return None
        x0, x1 = _axis_boxes(whole, whole.cells_x, kx, nx)
        y0, y1 = _axis_boxes(whole, whole.cells_y, ky, ny)
        X0, Y0 = np.meshgrid(ox + x0, oy + y0)
        X1, Y1 = np.meshgrid(ox + x1, oy + y1)
        pts = density.points_in(X0, Y0, X1, Y1)
        # The mapped cells: core + halo clipped to the region, the read box without its margin.
        cells = np.outer(np.round((y1 - y0) / resolution_m) - 2, np.round((x1 - x0) / resolution_m) - 2)
        tile_bytes = bytes_per_point * pts + bytes_per_cell * cells
        k = int(np.argmax(tile_bytes))
        read, largest = float(pts.sum()), float(pts.max())
        busiest = max(read / workers, -(-nx * ny // workers) * largest)
        return (busiest, read, largest, nx * ny, (round(kx * resolution_m, 9), round(ky * resolution_m, 9)),
                float(tile_bytes.flat[k]), float(pts.flat[k]), float(cells.flat[k]))

    def fits(found):
        return found is not None and found[5] <= max_tile_bytes

    best = None
    for nx in range(1, limit[0] + 1):
        lo, hi = max(1, -(-workers // nx)), limit[1]
        if lo > hi:
            continue
        # Rows only add halos to the points read: the fewest rows bound this column count's
        # busiest worker from below (the points read over the workers).
        first = evaluate(nx, lo)
        if first is not None and best is not None and first[1] / workers > best[0]:
            continue
        if not fits(evaluate(nx, hi)):
            continue
        # The largest tile shrinks as rows are added: the fewest rows that fit, by bisection.
        while lo < hi:
            mid = (lo + hi) // 2
            if fits(evaluate(nx, mid)):
                hi = mid
            else:
                lo = mid + 1
        # More rows may spread the tiles more evenly: rows are added while the points read
        # over the workers stay under the best so far.
        for ny in range(lo, limit[1] + 1):
            found = evaluate(nx, ny)
            if found is None:
                continue
            if best is not None and found[1] / workers > best[0]:
                break
            if fits(found) and (best is None or found[:4] < best[:4]):
                best = found
    if best is None:
        raise ValueError("no tile grid of tiles at least one halo ({:g} m) wide keeps a tile under {:.2f} GB ({:g} "
                         "bytes per point and {:g} per cell) and gives {} worker(s) a tile each; give --tile-size, "
                         "or workers with more memory".format(whole.halo_m, max_tile_bytes / 1e9, bytes_per_point,
                                                              bytes_per_cell, workers))
    return best[4], {"points_read_estimate": best[1], "points_read_over_points": best[1] / total if total else 0.0,
                     "largest_tile_points_estimate": best[2], "busiest_worker_points_estimate": best[0],
                     "tiles": best[3], "largest_tile_memory_estimate": {"bytes": best[5], "points": best[6],
                                                                        "cells": best[7]}}
