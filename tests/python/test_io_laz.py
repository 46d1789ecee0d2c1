"""LAZ against an independent decoder: laz-perf (npm, a WASM build of a LASzip decoder) run under
node. For every real LAZ file, `sylva convert X.laz X.las` must give the points laz-perf decodes,
field by field; the LAS decompressions shipped beside four of them must equal sylva's reading of
the LAZ; and laz-perf must read back, record for record, the LAZ sylva writes for every point
format it writes (0-3, 6-8, with extra bytes and scanner-channel switches). Also: sylva.io reads
LAZ into numpy like LAS, and `sylva map` gives the same map from a LAZ as from its LAS."""
import os
import pathlib
import struct
import subprocess
import sys

import numpy as np
import pytest

import sylva
from sylva import io as sio

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "laz-perf"))
import lazperf_env  # noqa: E402

REAL = pathlib.Path(os.environ.get("SYLVA_REAL_DATA_DIR", HERE.parents[2] / "shared" / "data" / "real"))
LAZ_FILES = ["treels_pine_plot", "lidr_topography", "spanner_mls_sparse", "lidr_dbh_slice", "treecompr_tree",
             "lasr_bcts_1", "lasr_bcts_2", "lasr_bcts_3", "lasr_bcts_4"]
WITH_LAS = ["treels_pine_plot", "lidr_topography", "spanner_mls_sparse", "lidr_dbh_slice"]
RECORD_SIZE = [20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67]
COMPARED = ["X", "Y", "Z", "intensity", "return_number", "number_of_returns", "classification", "gps_time",
            "red", "green", "blue", "nir", "scan_angle", "user_data", "point_source_id", "scanner_channel",
            "classification_flags", "scan_direction_flag", "edge_of_flight_line", "extra_bytes"]

needs_real = pytest.mark.skipif(not (REAL / "laz" / "lidr_dbh_slice.laz").is_file(),
                                reason="real data absent: {}".format(REAL))


@pytest.fixture(scope="module")
def lazperf():
    try:
        return lazperf_env.ensure()
    except lazperf_env.LazPerfUnavailable as exc:
        pytest.skip(str(exc))


def unpack_records(raw, fmt, rl):
    """The fields of raw LAS records (bytes), independently of sylva: numpy views at the LAS 1.4
    R15 byte offsets."""
    r = np.frombuffer(raw, np.uint8).reshape(-1, rl)
    f = {}
    f["X"], f["Y"], f["Z"] = (r[:, i:i + 4].copy().view("<i4")[:, 0] for i in (0, 4, 8))
    f["intensity"] = r[:, 12:14].copy().view("<u2")[:, 0]
    if fmt <= 5:
        f["return_number"] = r[:, 14] & 7
        f["number_of_returns"] = (r[:, 14] >> 3) & 7
        f["scan_direction_flag"] = (r[:, 14] >> 6) & 1
        f["edge_of_flight_line"] = r[:, 14] >> 7
        f["classification"] = r[:, 15] & 31
        f["classification_flags"] = r[:, 15] >> 5
        f["scanner_channel"] = np.zeros(len(r), np.uint8)
        f["scan_angle"] = r[:, 16].view(np.int8).astype(np.int16)
        f["user_data"] = r[:, 17]
        f["point_source_id"] = r[:, 18:20].copy().view("<u2")[:, 0]
        if fmt in (1, 3, 4, 5):
            f["gps_time"] = r[:, 20:28].copy().view("<f8")[:, 0]
        rgb_at = 20 if fmt == 2 else 28
    else:
        f["return_number"] = r[:, 14] & 15
        f["number_of_returns"] = r[:, 14] >> 4
        f["classification_flags"] = r[:, 15] & 15
        f["scanner_channel"] = (r[:, 15] >> 4) & 3
        f["scan_direction_flag"] = (r[:, 15] >> 6) & 1
        f["edge_of_flight_line"] = r[:, 15] >> 7
        f["classification"] = r[:, 16]
        f["user_data"] = r[:, 17]
        f["scan_angle"] = r[:, 18:20].copy().view("<i2")[:, 0]
        f["point_source_id"] = r[:, 20:22].copy().view("<u2")[:, 0]
        f["gps_time"] = r[:, 22:30].copy().view("<f8")[:, 0]
        rgb_at = 30
    if fmt in (2, 3, 5, 7, 8, 10):
        f["red"], f["green"], f["blue"] = (r[:, rgb_at + i:rgb_at + i + 2].copy().view("<u2")[:, 0] for i in (0, 2, 4))
    if fmt in (8, 10):
        f["nir"] = r[:, rgb_at + 6:rgb_at + 8].copy().view("<u2")[:, 0]
    f["extra_bytes"] = r[:, RECORD_SIZE[fmt]:]
    return f


def las_records(path):
    """Point records of an uncompressed LAS file, read byte by byte from its header."""
    b = pathlib.Path(path).read_bytes()
    offset, = struct.unpack_from("<I", b, 96)
    fmt = b[104] & 0x3F
    rl, = struct.unpack_from("<H", b, 105)
    n, = struct.unpack_from("<I", b, 107)
    if b[25] >= 4:
        n64, = struct.unpack_from("<Q", b, 247)
        n = n64 or n
    assert b[104] & 0xC0 == 0, "{} is compressed".format(path)
    return b[offset:offset + n * rl], fmt, rl


def assert_same_fields(a, b, label):
    for name in COMPARED:
        if name not in a and name not in b:
            continue
        assert name in a and name in b, "{}: field {} only on one side".format(label, name)
        x, y = np.asarray(a[name]), np.asarray(b[name])
        assert x.shape == y.shape, "{}: {} shape {} vs {}".format(label, name, x.shape, y.shape)
        if x.dtype.kind == "f":  # GPS time: bit for bit, NaN included
            x, y = x.view(np.uint64), y.view(np.uint64)
        bad = np.flatnonzero((x != y).reshape(len(x), -1).any(axis=1)) if x.size else []
        assert len(bad) == 0, "{}: {} differs at {} points, first at point {}: {} vs {}".format(
            label, name, len(bad), bad[0], x[bad[0]], y[bad[0]])


@needs_real
def test_sylva_convert_gives_the_points_laz_perf_decodes(lazperf, tmp_path):
    for name in LAZ_FILES:
        laz = REAL / "laz" / (name + ".laz")
        ref = tmp_path / (name + ".lazperf")
        summary = lazperf_env.run(["decode", laz, ref], lazperf)
        out = tmp_path / (name + ".las")
        report = sio.convert_point_cloud(str(laz), str(out))
        assert report.record_copy and report.points_written == summary["points"], name
        raw, fmt, rl = las_records(out)
        assert (fmt, rl) == (summary["point_format"], summary["record_length"]), name
        ref_raw = ref.read_bytes()
        assert_same_fields(unpack_records(ref_raw, fmt, rl), unpack_records(raw, fmt, rl), name)
        assert raw == ref_raw, name  # and every other byte of the records too


@needs_real
def test_the_command_line_convert_matches_laz_perf(lazperf, tmp_path):
    laz = REAL / "laz" / "lidr_dbh_slice.laz"  # LAS 1.4, format 1 with 28 extra bytes
    out = tmp_path / "dbh.las"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.run([sys.executable, "-m", "sylva", "convert", str(laz), str(out)], capture_output=True,
                          text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "1,369" in proc.stderr and "records copied unchanged" in proc.stderr, proc.stderr
    ref = tmp_path / "dbh.lazperf"
    lazperf_env.run(["decode", laz, ref], lazperf)
    raw, fmt, rl = las_records(out)
    assert_same_fields(unpack_records(ref.read_bytes(), fmt, rl), sio.read_las_fields(str(out)), "cli")


@needs_real
def test_laz_reads_into_numpy_exactly_like_its_las(tmp_path):
    for name in WITH_LAS:
        laz, las = REAL / "laz" / (name + ".laz"), REAL / (name + ".las")
        assert sio.detect_format(str(laz)) == sio.CloudFormat.LAZ
        a, b = sio.read_las_fields(str(laz)), sio.read_las_fields(str(las))
        assert_same_fields(a, b, name)
        raw, fmt, rl = las_records(las)
        assert_same_fields(unpack_records(raw, fmt, rl), a, name + " (independent unpacking)")
        ca, cb = sio.read_point_cloud(str(laz)), sio.read_point_cloud(str(las))
        np.testing.assert_array_equal(ca.xyz, cb.xyz)
        np.testing.assert_array_equal(ca.origin, cb.origin)
        for attr in ("intensity", "classification", "return_number", "timestamp"):
            np.testing.assert_array_equal(getattr(ca, attr), getattr(cb, attr))


def synthetic_las(path, fmt, n, extra, seed):
    """A LAS file written byte by byte (not by sylva) whose every field varies: pulses of several
    returns sharing a GPS time, time jumps, scanner channel switches (formats 6-8), grey and
    coloured RGB, NIR, constant and changing extra bytes."""
    rng = np.random.default_rng(seed)
    rl = RECORD_SIZE[fmt] + extra
    r = np.zeros((n, rl), np.uint8)
    xyz = np.cumsum(rng.integers(-300, 300, (n, 3)), axis=0).astype("<i4") + np.array([100000, -5000, 3000], "<i4")
    r[:, 0:12] = xyz.view(np.uint8).reshape(n, 12)
    r[:, 12:14] = rng.integers(0, 65535, n).astype("<u2").view(np.uint8).reshape(n, 2)
    nret = rng.integers(1, 6 if fmt <= 5 else 16, n)
    ret = np.minimum(rng.integers(1, 6, n), nret)
    t = np.cumsum(rng.integers(0, 3, n) * 1e-5) + 3e8 + np.where(rng.random(n) < 0.003, 1e4, 0).cumsum()
    if fmt <= 5:
        r[:, 14] = (ret & 7) | ((nret & 7) << 3) | ((np.arange(n) // 97 % 2) << 6)
        r[:, 15] = rng.choice([1, 2, 2, 6, 33], n)
        r[:, 16] = rng.integers(-20, 20, n).astype(np.int8).view(np.uint8)
        r[:, 17] = np.where(rng.random(n) < 0.05, rng.integers(0, 255, n), 0)
        r[:, 18:20] = np.repeat(rng.integers(0, 65535, n // 200 + 1), 200)[:n].astype("<u2").view(np.uint8).reshape(n, 2)
        if fmt in (1, 3):
            r[:, 20:28] = t.astype("<f8").view(np.uint8).reshape(n, 8)
        rgb_at = 20 if fmt == 2 else 28
    else:
        channel = np.repeat(rng.integers(0, 4, n // 40 + 1), 40)[:n]
        r[:, 14] = (ret & 15) | ((nret & 15) << 4)
        r[:, 15] = channel << 4 | ((np.arange(n) // 97 % 2) << 6) | np.where(rng.random(n) < 0.01, 3, 0)
        r[:, 16] = rng.choice([1, 2, 2, 6, 40, 200], n)
        r[:, 17] = np.where(rng.random(n) < 0.05, rng.integers(0, 255, n), 0)
        r[:, 18:20] = rng.integers(-3000, 3000, n).astype("<i2").view(np.uint8).reshape(n, 2)
        r[:, 20:22] = np.repeat(rng.integers(0, 65535, n // 200 + 1), 200)[:n].astype("<u2").view(np.uint8).reshape(n, 2)
        r[:, 22:30] = t.astype("<f8").view(np.uint8).reshape(n, 8)
        rgb_at = 30
    if fmt in (2, 3, 7, 8):
        colour = (np.cumsum(rng.integers(-40, 40, (n, 4)), axis=0) + 30000).astype("<u2")
        grey = rng.random(n) < 0.2
        colour[grey, 1] = colour[grey, 0]
        colour[grey, 2] = colour[grey, 0]
        width = 8 if fmt == 8 else 6
        r[:, rgb_at:rgb_at + width] = colour.view(np.uint8).reshape(n, 8)[:, :width]
    if extra:
        r[:, RECORD_SIZE[fmt]:] = rng.integers(0, 255, (n, extra)) * (np.arange(extra) % 2)
    minor = 2 if fmt <= 3 else 4
    hsize = 227 if minor == 2 else 375
    h = bytearray(hsize)
    h[0:4] = b"LASF"
    h[24], h[25] = 1, minor
    struct.pack_into("<HIIBHI", h, 94, hsize, hsize, 0, fmt, rl, n if fmt <= 5 else 0)
    struct.pack_into("<3d3d", h, 131, 0.001, 0.001, 0.001, 600000.0, 5200000.0, 100.0)
    lo, hi = xyz.min(axis=0) * 0.001 + [600000.0, 5200000.0, 100.0], xyz.max(axis=0) * 0.001 + [600000.0, 5200000.0, 100.0]
    struct.pack_into("<6d", h, 179, hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])
    if minor == 4:
        struct.pack_into("<Q", h, 247, n)
    pathlib.Path(path).write_bytes(bytes(h) + r.tobytes())
    return r.tobytes()


def test_laz_perf_reads_every_format_sylva_writes(lazperf, tmp_path):
    for fmt in (0, 1, 2, 3, 6, 7, 8):
        for extra in (0, 5):
            las = tmp_path / "f{}_{}.las".format(fmt, extra)
            raw = synthetic_las(las, fmt, 30011, extra, seed=fmt * 10 + extra)
            laz = tmp_path / "f{}_{}.laz".format(fmt, extra)
            # Chunks of 7,000: several full chunks and a short last one.
            report = sio.convert_point_cloud(str(las), str(laz), laz_chunk_size=7000)
            assert report.record_copy and report.points_written == 30011
            assert sio.detect_format(str(laz)) == sio.CloudFormat.LAZ
            assert laz.stat().st_size < 0.8 * las.stat().st_size
            ref = tmp_path / "f{}_{}.lazperf".format(fmt, extra)
            summary = lazperf_env.run(["decode", laz, ref], lazperf)
            assert (summary["points"], summary["point_format"]) == (30011, fmt)
            label = "format {} extra {}".format(fmt, extra)
            assert_same_fields(unpack_records(raw, fmt, RECORD_SIZE[fmt] + extra),
                               unpack_records(ref.read_bytes(), fmt, RECORD_SIZE[fmt] + extra), label)
            assert ref.read_bytes() == raw, label
            back = tmp_path / "back.las"
            sio.convert_point_cloud(str(laz), str(back))
            assert las_records(back)[0] == raw, label


def test_xy_box_and_threads_from_python(tmp_path):
    las = tmp_path / "b.las"
    synthetic_las(las, 1, 20000, 0, seed=3)
    laz = tmp_path / "b.laz"
    sio.convert_point_cloud(str(las), str(laz))
    full = sio.read_point_cloud(str(laz), threads=1)
    xy = full.xyz[:, :2] + full.origin[:2]
    box = (float(np.median(xy[:, 0])), float(xy[:, 1].min()), float(xy[:, 0].max()), float(np.median(xy[:, 1])))
    inside = (xy[:, 0] >= box[0]) & (xy[:, 0] <= box[2]) & (xy[:, 1] >= box[1]) & (xy[:, 1] <= box[3])
    part, report = sio.read_point_cloud_with_report(str(laz), xy_box=box, threads=2)
    np.testing.assert_array_equal(part.xyz, full.xyz[inside])
    assert report.points_outside_box == int((~inside).sum())
    fields = sio.read_las_fields(str(laz), xy_box=box)
    assert len(fields["X"]) == int(inside.sum())
    with pytest.raises(OSError, match="xy box"):
        sio.read_point_cloud(str(laz), xy_box=(0.0, 0.0, 1.0, 1.0))
    with pytest.raises(OSError, match="not a LAS or LAZ"):
        (tmp_path / "t.xyz").write_text("1 2 3\n")
        sio.read_las_fields(str(tmp_path / "t.xyz"))


@needs_real
def test_map_of_a_laz_is_the_map_of_its_las(tmp_path):
    from sylva import mapping
    config = mapping.MapPipelineConfig()
    for name in WITH_LAS:  # every shipped LAZ that has its LAS beside it (about 5 s in all)
        a = mapping.MapPipeline(config).run_from_file(str(REAL / "laz" / (name + ".laz")))
        b = mapping.MapPipeline(config).run_from_file(str(REAL / (name + ".las")))
        assert list(a.map.layers) == list(b.map.layers), name
        assert "elevation" in a.map.layers, name
        np.testing.assert_array_equal(a.map.min_corner, b.map.min_corner, err_msg=name)
        for layer in a.map.layers:
            x, y = np.asarray(a.map[layer]), np.asarray(b.map[layer])
            assert x.shape == y.shape, (name, layer)
            np.testing.assert_array_equal(x, y, err_msg="{}: {}".format(name, layer))  # NaN (unknown) cells too


@needs_real
def test_sylva_map_decodes_a_laz_once_with_the_map_of_two_passes():
    # profile_and_map_file (sylva map's call) keeps the profile pass's coordinates of a LAZ
    # for the map; that map equals the one of a second decoding pass and the one of the LAS.
    from sylva import mapping
    for name in WITH_LAS:
        once = mapping.ProfileAndMapRequest()
        twice = mapping.ProfileAndMapRequest()
        twice.single_pass_max_points = 0
        maps = [mapping.profile_and_map_file(str(REAL / "laz" / (name + ".laz")), once),
                mapping.profile_and_map_file(str(REAL / "laz" / (name + ".laz")), twice),
                mapping.profile_and_map_file(str(REAL / (name + ".las")), once)]
        ref = maps[0].result.map
        assert "elevation" in ref.layers, name
        for other in maps[1:]:
            m = other.result.map
            assert list(m.layers) == list(ref.layers), name
            np.testing.assert_array_equal(m.min_corner, ref.min_corner, err_msg=name)
            for layer in ref.layers:
                np.testing.assert_array_equal(np.asarray(m[layer]), np.asarray(ref[layer]),
                                              err_msg="{}: {}".format(name, layer))
            assert other.result.warnings == maps[0].result.warnings, name


@needs_real
def test_sylva_map_command_takes_a_laz_file(tmp_path):
    import json
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    summaries = []
    for cloud in (REAL / "laz" / "treels_pine_plot.laz", REAL / "treels_pine_plot.las"):
        out = tmp_path / cloud.suffix[1:]
        proc = subprocess.run([sys.executable, "-m", "sylva", "map", str(cloud), "-o", str(out), "--quiet"],
                              capture_output=True, text=True, env=env, timeout=600)
        assert proc.returncode == 0, proc.stderr
        assert (out / "elevation.tif").is_file()
        summaries.append(json.loads((out / "summary.json").read_text()))
    assert summaries[0]["cells"] == summaries[1]["cells"]
