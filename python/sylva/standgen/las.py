"""A minimal LAS 1.2 writer and reader (point format 0) in numpy, so that the stand model
needs nothing of sylva's C++ side; the file is also an independent check of sylva's reader."""
import struct

import numpy as np

_POINT0 = np.dtype([("x", "<i4"), ("y", "<i4"), ("z", "<i4"), ("intensity", "<u2"), ("flags", "u1"),
                    ("classification", "u1"), ("scan_angle", "i1"), ("user_data", "u1"), ("point_source_id", "<u2")])
_HEADER_SIZE = 227
SCALE = 0.001


def write_las(path, xyz, classification=None, intensity=None, system_identifier="sylva.standgen"):
    """Writes points (N, 3, float64) as LAS 1.2 point format 0 with 1 mm resolution; the
    offset is the floored minimum, so projected coordinates (1e6-1e7 m) keep full precision."""
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if not len(xyz):
        raise ValueError("write_las: {}: no points to write".format(path))
    if not np.all(np.isfinite(xyz)):
        raise ValueError("write_las: {}: points must be finite".format(path))
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    offset = np.floor(lo)
    q = np.round((xyz - offset) / SCALE)
    if q.max() > 2 ** 31 - 1:
        raise ValueError("write_las: {}: extent {} m too large for 1 mm LAS integers".format(path, hi - lo))
    rec = np.zeros(len(xyz), dtype=_POINT0)
    rec["x"], rec["y"], rec["z"] = q[:, 0], q[:, 1], q[:, 2]
    rec["flags"] = 0b00001001  # return 1 of 1
    if classification is not None:
        rec["classification"] = np.asarray(classification, dtype=np.uint8) & 31
    if intensity is not None:
        rec["intensity"] = np.asarray(intensity, dtype=np.uint16)
    # Bounds from the stored (rounded) coordinates, so that they contain every point exactly.
    stored = q * SCALE + offset
    lo, hi = stored.min(axis=0), stored.max(axis=0)
    header = bytearray(_HEADER_SIZE)
    struct.pack_into("<4sHHIHH8sBB32s32sHHHIIBHI5I", header, 0,
                     b"LASF", 0, 0, 0, 0, 0, b"\0" * 8, 1, 2,
                     system_identifier.encode()[:32].ljust(32, b"\0"), b"sylva.standgen".ljust(32, b"\0"),
                     0, 0, _HEADER_SIZE, _HEADER_SIZE, 0, 0, _POINT0.itemsize, min(len(xyz), 2 ** 32 - 1),
                     min(len(xyz), 2 ** 32 - 1), 0, 0, 0, 0)
    struct.pack_into("<12d", header, 131, SCALE, SCALE, SCALE, offset[0], offset[1], offset[2],
                     hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])
    with open(path, "wb") as f:
        f.write(bytes(header))
        f.write(rec.tobytes())


def read_las(path):
    """Reads what write_las wrote (LAS 1.2, format 0): (xyz float64, classification)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < _HEADER_SIZE or data[:4] != b"LASF":
        raise OSError("{}: not a LAS file".format(path))
    offset_to_points = struct.unpack_from("<I", data, 96)[0]
    fmt, length, count = struct.unpack_from("<BHI", data, 104)
    if fmt != 0 or length != _POINT0.itemsize:
        raise OSError("{}: point format {} / record length {}: only format 0 (20 bytes) is read here".format(
            path, fmt, length))
    scale = np.array(struct.unpack_from("<3d", data, 131))
    offset = np.array(struct.unpack_from("<3d", data, 155))
    end = offset_to_points + count * length
    if end > len(data):
        raise OSError("{}: file holds {} bytes, the header's {} points need {}".format(path, len(data), count, end))
    rec = np.frombuffer(data, dtype=_POINT0, count=count, offset=offset_to_points)
    xyz = np.column_stack([rec["x"], rec["y"], rec["z"]]).astype(np.float64) * scale + offset
    return xyz, rec["classification"].copy()
