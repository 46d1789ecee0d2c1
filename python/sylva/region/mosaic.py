"""Mosaics of per-tile GeoTIFFs: one Cloud-Optimized GeoTIFF per layer (GDAL's VRT of the
tiles' band, then its COG driver), values unchanged."""
import os

#: Overview resampling per layer: classes keep their values, fields are averaged.
_RESAMPLING = {"occupancy": "NEAREST"}

#: DEFLATE (every GDAL reads it) at level 1: on the 400 m benchmark's 4000 x 4000-cell layers
#: it costs 1.9 s of CPU per layer against 3.4-4.0 s at GDAL's default level 6, for files 2-3 %
#: larger (uncompressed the pass costs 1.3-1.6 s; ZSTD at level 1 1.6-1.7 s).
_COG_OPTIONS = ["COMPRESS=DEFLATE", "LEVEL=1", "PREDICTOR=YES", "BIGTIFF=IF_SAFER", "NUM_THREADS=ALL_CPUS"]


def _gdal():
    try:
        from osgeo import gdal
    except ImportError as exc:
        raise OSError("the mosaic needs GDAL's Python bindings (Debian: apt-get install python3-gdal): {}".format(exc))
    gdal.UseExceptions()
    return gdal


def mosaic_layers(tile_files, out_dir, layers, grid, origin, crs_wkt):
    """Writes out_dir/<layer>.tif for each layer (band i + 1 of every tile file) over the
    whole region grid; returns {layer: file name}."""
    gdal = _gdal()
    missing = [p for p in tile_files if not os.path.exists(p)]
    if missing:
        raise OSError("tile files missing: {}".format(", ".join(missing[:5])))
    r = grid.resolution_m
    x0, y0 = grid.min
    bounds = (x0, y0, x0 + grid.cells_x * r, y0 + grid.cells_y * r)
    outputs = {}
    for band, layer in enumerate(layers, start=1):
        vrt_path = os.path.join(out_dir, "tiles", layer + ".vrt")
        vrt = gdal.BuildVRT(vrt_path, tile_files, bandList=[band], outputBounds=bounds, xRes=r, yRes=r,
                            resolution="user", srcNodata="nan", VRTNodata="nan")
        if vrt is None:
            raise OSError("{}: GDAL could not build the mosaic of layer {}".format(vrt_path, layer))
        first = gdal.Open(tile_files[0])
        src_band = first.GetRasterBand(band)
        out_band = vrt.GetRasterBand(1)
        out_band.SetDescription(layer)
        for k, v in (src_band.GetMetadata() or {}).items():
            out_band.SetMetadataItem(k, v)
        for k, v in (first.GetMetadata() or {}).items():
            vrt.SetMetadataItem(k, v)
        # The mosaic's own geometry: the region grid's minimum corner in the map frame.
        vrt.SetMetadataItem("SYLVA_MIN_CORNER", "%.17g %.17g" % (x0 - origin[0], y0 - origin[1]))
        if crs_wkt:
            vrt.SetProjection(crs_wkt)
        first = None
        vrt.FlushCache()
        out = os.path.join(out_dir, layer + ".tif")
        tmp = out + ".part"
        gdal.Translate(tmp, vrt, format="COG", creationOptions=_COG_OPTIONS + [
            "RESAMPLING=" + _RESAMPLING.get(layer, "AVERAGE")])
        vrt = None
        os.replace(tmp, out)
        outputs[layer] = os.path.basename(out)
    return outputs
