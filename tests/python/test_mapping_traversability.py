"""Python API of traversability, occupancy, corrections, iterators and export."""
import math
import os
import struct

import numpy as np
import pytest

import sylva

mapping = sylva.mapping


def plane_map(n=40, res=0.1, slope_deg=0.0):
    g = mapping.GridMap(np.array([0.0, 0.0]), res, n, n)
    g.add("elevation", 0.0)
    ys, xs = np.mgrid[0:n, 0:n]
    g["elevation"][:] = (math.tan(math.radians(slope_deg)) * (xs + 0.5) * res).astype(np.float32)
    return g


def forest_map():
    """12 m x 12 m stand at 0.1 m: bumpy 12 deg slope with three 3 m trunks."""
    g = mapping.GridMap(np.array([0.0, 0.0]), 0.1, 120, 120)
    ys, xs = np.mgrid[0:120, 0:120]
    px, py = (xs + 0.5) * 0.1, (ys + 0.5) * 0.1
    z = math.tan(math.radians(12)) * px + 0.05 * np.sin(3.0 * px) * np.cos(2.0 * py)
    trunks = [((3.0, 3.0), 0.12), ((8.0, 4.0), 0.25), ((6.0, 9.0), 0.18)]
    inside = np.zeros_like(z, dtype=bool)
    clear = np.full_like(z, 1e9)
    for (cx, cy), r in trunks:
        d = np.hypot(px - cx, py - cy)
        z = np.where(d <= r, z + 3.0, z)
        inside |= d <= r
        clear = np.minimum(clear, d - r)
    g.set("elevation", z.astype(np.float32))
    return g, inside, clear > 0.8


def test_traversability_trunks_and_open_ground():
    g, trunk, open_ground = forest_map()
    cfg = mapping.TraversabilityConfig()
    assert cfg.patch_radius_m == 0.3 and cfg.weight_step == 0.8 and cfg.weight_slope == 0.2
    result = mapping.Traversability(cfg).compute(g)
    assert result.cells == 120 * 120
    for layer in ("slope", "roughness", "step_height", "traversability"):
        assert layer in g
    occ = mapping.Occupancy().compute(g)
    o = np.asarray(g["occupancy"])
    assert occ.obstacle_cells == int((o == 1).sum())
    assert (o[trunk] == 1).mean() >= 0.99
    assert (o[open_ground] == 0).mean() >= 0.98
    slope = np.asarray(g["slope"])[open_ground]
    assert abs(np.median(slope) - math.radians(12)) < math.radians(2)


def test_config_yaml_round_trip_and_errors():
    cfg = mapping.TraversabilityConfig()
    cfg.critical_step_m = 0.33
    cfg.unknown_policy = "free"
    back = mapping.TraversabilityConfig.from_yaml(cfg.to_yaml())
    assert back.critical_step_m == 0.33 and back.unknown_policy == "free"
    with pytest.raises(ValueError, match="unknown_policy"):
        mapping.TraversabilityConfig.from_yaml("unknown_policy: sometimes\n")
    with pytest.raises(ValueError, match="patch_radius_m"):
        mapping.TraversabilityConfig.from_yaml("patch_radius_m: -1\n")
    oc = mapping.OccupancyConfig.from_yaml("unknown_as: unknown\n")
    assert oc.unknown_as == "unknown"
    with pytest.raises(ValueError):
        mapping.Traversability().compute(mapping.GridMap(np.zeros(2), 0.1, 4, 4))  # no elevation layer


def test_occupancy_unknown_stays_nan_when_asked():
    g = plane_map(10)
    g["elevation"][:] = np.nan
    mapping.Traversability().compute(g)
    assert np.isnan(np.asarray(g["traversability"])).all()
    cfg = mapping.OccupancyConfig()
    cfg.unknown_as = "unknown"
    r = mapping.Occupancy(cfg).compute(g)
    assert r.unknown_cells == 100 and np.isnan(np.asarray(g["occupancy"])).all()


def test_corrections_apply_and_survive_recompute(tmp_path):
    g = plane_map(40)
    g.geo_origin = np.array([100.0, 200.0, 0.0])
    g["elevation"][18:22, 18:22] += 1.0  # a bush
    corr = mapping.MapCorrections()
    corr.add(np.array([[101.5, 201.5], [102.5, 201.5], [102.5, 202.5], [101.5, 202.5]]), "traversable", "bush")
    corr.add(sylva.core.Polygon2.rectangle(0.4, 0.4, np.array([103.5, 203.5])), mapping.CorrectionMode.NOT_TRAVERSABLE)
    path = tmp_path / "edits.geojson"
    corr.save(str(path))
    loaded = mapping.MapCorrections.load(str(path))
    assert len(loaded) == 2 and loaded.corrections[0].note == "bush"
    assert loaded.corrections[1].mode == mapping.CorrectionMode.NOT_TRAVERSABLE
    r = mapping.Traversability().compute(g, loaded)
    assert r.corrected_cells > 100
    t = np.asarray(g["traversability"])
    assert t[20, 20] == 1.0 and t[35, 35] == 0.0
    mapping.Traversability().compute(g)
    assert np.asarray(g["traversability"])[20, 20] < 0.5
    with pytest.raises(ValueError):
        corr.add(np.array([[0.0, 0.0], [1.0, 1.0]]), "traversable")
    with pytest.raises(ValueError):
        corr.add(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), "drivable")
    with pytest.raises(OSError):
        mapping.MapCorrections.from_geojson('{"type": "FeatureCollection", "features": [')


def brute_polygon(g, poly):
    out = []
    for iy in range(g.cells_y):
        for ix in range(g.cells_x):
            if poly.contains(g.position(ix, iy)):
                out.append((ix, iy))
    return sorted(out)


def test_iterator_functions_match_brute_force():
    g = mapping.GridMap(np.array([-1.0, 2.0]), 0.25, 30, 20)
    poly = sylva.core.Polygon2([np.array(v) for v in ([0.0, 2.5], [5.0, 3.0], [3.0, 8.0], [-2.0, 6.0])])
    cells = mapping.polygon_cells(g, poly)
    assert cells.shape[1] == 2 and cells.dtype.kind == "i"
    assert sorted(map(tuple, cells.tolist())) == brute_polygon(g, poly)
    circle = mapping.circle_cells(g, np.array([2.0, 4.0]), 1.0)
    expect = sorted((ix, iy) for iy in range(g.cells_y) for ix in range(g.cells_x)
                    if np.hypot(*(g.position(ix, iy) - np.array([2.0, 4.0]))) <= 1.0)
    assert sorted(map(tuple, circle.tolist())) == expect
    line = mapping.line_cells(g, np.array([-0.9, 2.1]), np.array([6.3, 6.8]))
    assert tuple(line[0]) == (0, 0) and len(line) >= 29
    assert np.abs(np.diff(line, axis=0)).sum(axis=1).max() <= 2
    assert mapping.submap_cells(g, np.array([28, 18]), np.array([5, 5])).shape == (4, 2)


def test_geotiff_png_and_native_map(tmp_path):
    g, _, _ = forest_map()
    g.geo_origin = np.array([2600000.0, 1200000.0, 500.0])
    mapping.Traversability().compute(g)
    mapping.Occupancy().compute(g)
    tif = str(tmp_path / "traversability.tif")
    mapping.write_geotiff(g, "traversability", tif)
    info = mapping.read_raster_info(tif)
    assert info.driver == "GTiff" and (info.width, info.height, info.bands) == (120, 120, 1)
    assert info.geotransform == pytest.approx([2600000.0, 0.1, 0.0, 1200012.0, 0.0, -0.1])
    back = mapping.read_geotiff(tif)
    np.testing.assert_array_equal(np.asarray(back["traversability"]), np.asarray(g["traversability"]))
    multi = str(tmp_path / "all.tif")
    mapping.write_geotiff(g, ["elevation", "occupancy"], multi)
    back = mapping.read_geotiff(multi)
    assert back.layers == ["elevation", "occupancy"]
    np.testing.assert_allclose(np.asarray(back["elevation"]), np.asarray(g["elevation"]), atol=1e-4)

    png = tmp_path / "trav.png"
    mapping.write_png(g, "traversability", str(png), colormap="red_green", min=0.0, max=1.0, scale=2)
    head = png.read_bytes()[:24]
    assert head[1:4] == b"PNG"
    w, h = struct.unpack(">II", head[16:24])
    assert (w, h) == (240 + mapping.png_colour_bar_width(), 240)
    with pytest.raises(ValueError):
        mapping.write_png(g, "traversability", str(png), colormap="jet")

    native = str(tmp_path / "map.sylvamap")
    mapping.save_map(g, native)
    back = mapping.load_map(native)
    assert back.layers == g.layers
    for name in g.layers:
        a, b = np.asarray(g[name]), np.asarray(back[name])
        assert a.tobytes() == b.tobytes(), name
    data = open(native, "rb").read()
    with open(native, "wb") as f:
        f.write(data[: len(data) // 2])
    with pytest.raises(OSError, match="truncated"):
        mapping.load_map(native)
