"""The tile grid of a regional job: one cell lattice over the union of the files' bounds,
cut into square tiles of whole cells, each read with a halo of whole cells."""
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
    own lattice: GridMap.from_bounds of the same bounds), tiles of `tile_cells` cells and a
    halo of `halo_cells` cells on each side."""

    def __init__(self, bounds_min, bounds_max, resolution_m, tile_size_m, halo_m):
        if not resolution_m > 0:
            raise ValueError("--resolution must be > 0, got {}".format(resolution_m))
        if not tile_size_m > 0:
            raise ValueError("--tile-size must be > 0, got {}".format(tile_size_m))
        if not halo_m >= 0:
            raise ValueError("--halo must be >= 0, got {}".format(halo_m))
        tile_cells = tile_size_m / resolution_m
        if abs(tile_cells - round(tile_cells)) > 1e-6 or round(tile_cells) < 1:
            raise ValueError("--tile-size {} m is not a whole number of {} m cells".format(tile_size_m, resolution_m))
        self.resolution_m = float(resolution_m)
        self.tile_cells = int(round(tile_cells))
        self.halo_cells = int(math.ceil(halo_m / resolution_m - 1e-9))
        self.min = np.asarray(bounds_min[:2], dtype=float)
        extent = (np.asarray(bounds_max[:2], dtype=float) - self.min) / self.resolution_m
        # A point exactly on the maximum belongs to the last cell (GridMap::fromBounds).
        self.cells_x = int(math.floor(extent[0])) + 1
        self.cells_y = int(math.floor(extent[1])) + 1
        self.tiles_x = self._count(self.cells_x)
        self.tiles_y = self._count(self.cells_y)

    def _count(self, cells):
        """Tiles along an axis: a remainder of less than half a tile joins the last tile (a
        sliver tile would read its whole halo for a few cells of core), so the last core
        holds up to 1.5 tiles."""
        k = self.tile_cells
        n = max(1, cells // k)
        return n + 1 if cells - n * k > k // 2 else n

    def _core_range(self, i, tiles, cells):
        k = self.tile_cells
        return i * k, cells if i == tiles - 1 else (i + 1) * k

    @property
    def tile_size_m(self):
        """Edge of a tile's core in metres (a whole number of cells; the last tile of a row
        or column may be up to 1.5 times as long)."""
        return self.tile_cells * self.resolution_m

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
            y0, y1 = self._core_range(ty, self.tiles_y, self.cells_y)
            for tx in range(self.tiles_x):
                x0, x1 = self._core_range(tx, self.tiles_x, self.cells_x)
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
        corner (absolute x, y in m), the cell size, the cell and tile counts and the tile
        and halo widths in cells."""
        return {"min": self.min.tolist(), "resolution_m": self.resolution_m, "cells_x": self.cells_x,
                "cells_y": self.cells_y, "tile_cells": self.tile_cells, "halo_cells": self.halo_cells,
                "tiles_x": self.tiles_x, "tiles_y": self.tiles_y}
