"""sylva.io: point cloud files from Python (LAS, PCD, PLY, XYZ/CSV)."""
import os
import struct

import numpy as np
import pytest

import sylva

REAL = os.environ.get("SYLVA_REAL_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "real"))


def _cloud(n=100):
    xyz = np.column_stack([np.arange(n) * 0.01, np.arange(n) * -0.02, np.sin(np.arange(n))])
    cloud = sylva.core.PointCloud(np.round(xyz, 3))
    cloud.origin = np.array([612000.0, 5234000.0, 400.0])
    cloud.intensity = [float(i) for i in range(n)]
    cloud.classification = [i % 5 for i in range(n)]
    return cloud


def test_las_round_trip_keeps_origin_and_attributes(tmp_path):
    path = str(tmp_path / "a.las")
    src = _cloud()
    sylva.io.write_point_cloud(path, src, crs_wkt='PROJCS["test"]')
    assert sylva.io.detect_format(path) == sylva.io.CloudFormat.LAS
    back, report = sylva.io.read_point_cloud_with_report(path)
    assert isinstance(report, sylva.io.ReadReport)
    assert report.points_in_header == 100 and report.points_read == 100
    assert report.points_dropped_nonfinite == 0 and report.warnings == []
    np.testing.assert_allclose(back.xyz + back.origin, src.xyz + src.origin, atol=1e-9, rtol=0)
    assert list(back.classification) == list(src.classification)
    absolute = sylva.io.read_point_cloud(path, recentre=False)
    assert np.all(absolute.origin == 0)
    np.testing.assert_allclose(absolute.xyz, src.xyz + src.origin, atol=1e-9, rtol=0)


def test_reader_iterates_chunks(tmp_path):
    path = str(tmp_path / "b.las")
    sylva.io.write_point_cloud(path, _cloud(250))
    with sylva.io.PointCloudReader(path, chunk_points=100) as reader:
        assert reader.info.point_count == 250
        assert reader.info.las_point_format == 1
        first = reader.read_chunk(100)
        assert len(first) == 100
        rest = list(reader)
    assert sum(len(c) for c in rest) == 150
    assert reader.report.points_read == 250


@pytest.mark.parametrize("name", ["lidr_topography.las", "laz/lidr_topography.laz"])
def test_iteration_uses_the_readers_chunk_size(name):
    # The chunk size is chosen where the reader is opened: iteration, read_chunk() without a size
    # and the whole-file read all use it; read_chunk(n) reads n at most.
    path = os.path.join(REAL, name)
    if not os.path.exists(path):
        pytest.skip("real data absent: " + path)
    chunk = 20000
    with sylva.io.PointCloudReader(path, chunk_points=chunk) as reader:
        assert reader.options.chunk_points == chunk
        sizes = [len(c) for c in reader]
    total = 73403
    assert sizes == [chunk] * (total // chunk) + [total % chunk]
    with sylva.io.PointCloudReader(path, options=sylva.io.ReadOptions.from_yaml("chunk_points: 30000\n")) as reader:
        assert len(reader.read_chunk()) == 30000
        assert len(reader.read_chunk(5)) == 5
        assert [len(c) for c in reader] == [30000, total - 60005]
        assert reader.read_chunk() is None


def test_text_reader_iterates_in_its_chunk_size(tmp_path):
    path = tmp_path / "c.xyz"
    path.write_text("".join("{} {} 1\n".format(i, -i) for i in range(25)))
    assert [len(c) for c in sylva.io.PointCloudReader(str(path), chunk_points=10)] == [10, 10, 5]


def test_read_chunk_of_zero_points_is_an_error(tmp_path):
    path = str(tmp_path / "z.las")
    sylva.io.write_point_cloud(path, _cloud(20))
    reader = sylva.io.PointCloudReader(path)
    with pytest.raises(ValueError, match="max_points"):
        reader.read_chunk(0)
    with pytest.raises(ValueError, match="chunk_points"):
        sylva.io.PointCloudReader(path, chunk_points=0)


def test_text_nan_dropped_and_counted(tmp_path):
    path = tmp_path / "n.xyz"
    path.write_text("x y z intensity\n1 2 3 4\nnan 1 1 1\n5 6 7 8\n")
    cloud, report = sylva.io.read_point_cloud_with_report(str(path))
    assert len(cloud) == 2
    assert report.points_dropped_nonfinite == 1
    assert report.format == sylva.io.CloudFormat.XYZ
    assert len(report.warnings) == 1
    assert list(cloud.intensity) == [4.0, 8.0]


def test_bad_files_raise_oserror_naming_file_and_offset(tmp_path):
    bad = tmp_path / "bad.las"
    bad.write_bytes(b"LASX" + bytes(300))
    with pytest.raises(OSError, match=r"bad\.las \(byte offset 0\): wrong magic"):
        sylva.io.read_point_cloud(str(bad))
    empty = tmp_path / "empty.xyz"
    empty.write_text("# nothing\n")
    with pytest.raises(OSError, match="empty cloud"):
        sylva.io.read_point_cloud(str(empty))
    malformed = tmp_path / "m.csv"
    malformed.write_text("x,y,z\n1,2,3\n1,2,x\n")
    with pytest.raises(OSError, match="line 3"):
        sylva.io.read_point_cloud(str(malformed))
    with pytest.raises(ValueError):
        sylva.io.write_point_cloud(str(tmp_path / "e.las"), sylva.core.PointCloud())


def test_pcd_ply_round_trip(tmp_path):
    src = _cloud(40)
    for name in ("c.pcd", "c.ply"):
        path = str(tmp_path / name)
        sylva.io.write_point_cloud(path, src)
        back = sylva.io.read_point_cloud(path)
        np.testing.assert_allclose(back.xyz + back.origin, src.xyz + src.origin, atol=1e-8, rtol=0)


def test_las_writer_streams(tmp_path):
    path = str(tmp_path / "s.las")
    opts = sylva.io.WriteOptions()
    opts.las_point_format = 6
    with sylva.io.LasWriter(path, opts, np.array([100.0, 200.0, 0.0])) as w:
        for k in range(3):
            w.write(sylva.core.PointCloud(np.full((10, 3), float(k))))
    info = sylva.io.PointCloudReader(path).info
    assert info.point_count == 30 and info.las_version_minor == 4 and info.las_point_format == 6


def test_read_options_yaml():
    o = sylva.io.ReadOptions.from_yaml("recentre: false\n")
    assert o.recentre is False
    with pytest.raises(ValueError):
        sylva.io.ReadOptions.from_yaml("chunk_points: 0\n")


def test_real_topography_origin_precision():
    path = os.path.join(REAL, "lidr_topography.las")
    if not os.path.exists(path):
        pytest.skip("real data absent: " + path)
    cloud = sylva.io.read_point_cloud(path)
    assert len(cloud) == 73403
    np.testing.assert_array_equal(cloud.origin, [273357.0, 5274357.0, 788.0])
    raw = open(path, "rb").read()
    (offset,) = struct.unpack_from("<I", raw, 96)
    x0, y0 = struct.unpack_from("<ii", raw, offset)
    assert abs(cloud.xyz[0, 0] + cloud.origin[0] - (x0 * 0.00025 + 270000.0)) < 1e-6
    assert abs(cloud.xyz[0, 1] + cloud.origin[1] - (y0 * 0.00025 + 5270000.0)) < 1e-6
    assert int(np.sum(np.asarray(cloud.classification) == 2)) == 8159
