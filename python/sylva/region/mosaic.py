"""Mosaics of per-tile GeoTIFFs: one Cloud-Optimized GeoTIFF per layer (GDAL's VRT of the
tiles' band, then its COG driver), values unchanged. Each layer is its own task: the layers
of a job run in parallel on the cluster's workers once the last tile is written."""
import os
import time

from .tile_jobs import cpu_s

#: Overview resampling per layer: classes keep their values, fields are averaged.
_RESAMPLING = {"occupancy": "NEAREST"}

#: CPU of each layer's COG pass relative to the others (seconds per 16 M-cell layer of the
#: 400 m benchmark, docs/benchmarks/region.json): the continuous fields compress and average
#: slower than the step heights and the occupancy classes. The layer tasks start in this
#: order, the dearest first, so that the cheap ones fill in at the end: with six layers on two
#: workers the span is then about half the CPU (3.6 s of 7.3 s), where the band order left
#: three dear layers on one worker (4.3 s).
_RELATIVE_CPU = {"roughness": 1.54, "slope": 1.42, "traversability": 1.36, "elevation": 1.35, "step_height": 0.82,
                 "occupancy": 0.65}

#: DEFLATE (every GDAL reads it) at level 1: on the 400 m benchmark's 4000 x 4000-cell layers
#: it costs 1.9 s of CPU per layer against 3.4-4.0 s at GDAL's default level 6, for files 2-3 %
#: larger (uncompressed the pass costs 1.3-1.6 s; ZSTD at level 1 1.6-1.7 s).
_COG_OPTIONS = ["COMPRESS=DEFLATE", "LEVEL=1", "PREDICTOR=YES", "BIGTIFF=IF_SAFER"]


def _gdal():
    try:
        from osgeo import gdal
    except ImportError as exc:
        raise OSError("the mosaic needs GDAL's Python bindings (Debian: apt-get install python3-gdal): {}".format(exc))
    gdal.UseExceptions()
    return gdal


def layer_tasks(tile_files, out_dir, layers, grid, origin, crs_wkt, threads):
    """One mosaic_layer() task per layer (band i + 1 of every tile file) over the whole
    region grid. `threads`: GDAL's compression threads per layer (NUM_THREADS)."""
    missing = [p for p in tile_files if not os.path.exists(p)]
    if missing:
        raise OSError("tile files missing: {}".format(", ".join(missing[:5])))
    r = grid.resolution_m
    x0, y0 = grid.min
    bounds = [float(x0), float(y0), float(x0 + grid.cells_x * r), float(y0 + grid.cells_y * r)]
    return [{"tile_files": list(tile_files), "out_dir": os.path.abspath(out_dir), "layer": layer, "band": band,
             "bounds": bounds, "resolution_m": r, "min_corner_local": [float(x0 - origin[0]), float(y0 - origin[1])],
             "crs_wkt": crs_wkt, "threads": threads}
            for band, layer in enumerate(layers, start=1)]


def mosaic_layer(task):
    """Writes out_dir/<layer>.tif from the tiles' band `band` (a task of layer_tasks(); runs
    on a worker or in the client). Returns the file name and the layer's CPU and wall
    seconds: the VRT, and the COG pass (reading the tiles, compressing, overviews)."""
    gdal = _gdal()
    t0, c0 = time.monotonic(), cpu_s()
    layer, band, r = task["layer"], task["band"], task["resolution_m"]
    vrt_path = os.path.join(task["out_dir"], "tiles", layer + ".vrt")
    vrt = gdal.BuildVRT(vrt_path, task["tile_files"], bandList=[band], outputBounds=task["bounds"], xRes=r, yRes=r,
                        resolution="user", srcNodata="nan", VRTNodata="nan")
    if vrt is None:
        raise OSError("{}: GDAL could not build the mosaic of layer {}".format(vrt_path, layer))
    first = gdal.Open(task["tile_files"][0])
    src_band = first.GetRasterBand(band)
    out_band = vrt.GetRasterBand(1)
    out_band.SetDescription(layer)
    for k, v in (src_band.GetMetadata() or {}).items():
        out_band.SetMetadataItem(k, v)
    for k, v in (first.GetMetadata() or {}).items():
        vrt.SetMetadataItem(k, v)
    # The mosaic's own geometry: the region grid's minimum corner in the map frame.
    vrt.SetMetadataItem("SYLVA_MIN_CORNER", "%.17g %.17g" % tuple(task["min_corner_local"]))
    if task["crs_wkt"]:
        vrt.SetProjection(task["crs_wkt"])
    first = None
    vrt.FlushCache()
    t1, c1 = time.monotonic(), cpu_s()
    out = os.path.join(task["out_dir"], layer + ".tif")
    tmp = out + ".part"
    gdal.Translate(tmp, vrt, format="COG", creationOptions=_COG_OPTIONS + [
        "NUM_THREADS={}".format(task["threads"]), "RESAMPLING=" + _RESAMPLING.get(layer, "AVERAGE")])
    vrt = None
    os.replace(tmp, out)
    return {"layer": layer, "file": os.path.basename(out), "vrt_cpu_s": c1 - c0, "cog_cpu_s": cpu_s() - c1,
            "cpu_s": cpu_s() - c0, "time_s": time.monotonic() - t0, "vrt_s": t1 - t0, "worker_pid": os.getpid()}


def mosaic_layers(tile_files, out_dir, layers, grid, origin, crs_wkt, client=None, job_key="job"):
    """Writes out_dir/<layer>.tif for each layer over the whole region grid: on `client`'s
    workers, one task per layer in parallel (one compression thread each: the parallelism
    is across layers), else one after the other in this process (GDAL's threads on every
    core). `job_key` names the tasks on the cluster. Returns ({layer: file name},
    [mosaic_layer() figures of each layer])."""
    if client is None:
        figures = [mosaic_layer(t) for t in layer_tasks(tile_files, out_dir, layers, grid, origin, crs_wkt, "ALL_CPUS")]
    else:
        tasks = layer_tasks(tile_files, out_dir, layers, grid, origin, crs_wkt, 1)
        # Dask runs the higher priority first; a layer not in _RELATIVE_CPU counts as the dearest.
        futures = [client.submit(mosaic_layer, t, pure=False, retries=2, priority=_RELATIVE_CPU.get(t["layer"], 2.0),
                                 key="sylva-region-{}-mosaic-{}".format(job_key, t["layer"])) for t in tasks]
        try:
            figures = client.gather(futures)
        finally:
            for fut in futures:
                fut.release()
    return {f["layer"]: f["file"] for f in figures}, figures
