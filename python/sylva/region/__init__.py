"""Regional scale: maps and tree inventories of many point cloud tiles on Dask distributed.

``map_tiles(inputs, out_dir, client=...)`` maps LAS/LAZ/... files tile by tile, each tile on
a Dask worker through the same ``mapping.MapPipeline`` that ``sylva map`` runs, and mosaics
the tiles into one Cloud-Optimized GeoTIFF per layer. ``detect_tiles`` does the same for
the stand inventory. Both take a ``distributed.Client`` (or start a LocalCluster), keep a
manifest in the output folder and skip the tiles it records on a rerun. See docs/region.md.
"""
from .cluster import JobInterrupted, open_client
from .detect_job import detect_tiles
from .inputs import expand_inputs, index_region
from .map_job import DEFAULT_TILE_SIZE_M, MAP_LAYERS, map_tiles
from .tiling import RegionGrid

__all__ = ["map_tiles", "detect_tiles", "JobInterrupted", "open_client", "expand_inputs", "index_region", "RegionGrid",
           "MAP_LAYERS", "DEFAULT_TILE_SIZE_M"]
