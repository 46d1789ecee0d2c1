"""Reading the points of one x-y box from the files that overlap it, streamed in chunks so
that a tile never holds a whole file."""
import numpy as np

from .. import core
from .. import io as sio

#: Points per streamed chunk (the readers' own default block).
CHUNK_POINTS = 1 << 20


def read_box(paths, lo, hi, origin, chunk_points=CHUNK_POINTS):
    """The points with lo <= (x, y) < hi (absolute coordinates) of the files `paths`, as a core.PointCloud
    re-centred on `origin` (stored = absolute - origin, in double). Each file is streamed;
    only the box's points are kept. Returns (cloud or None when the box holds no point,
    points read from the files)."""
    origin = np.asarray(origin, dtype=float)
    lo = np.asarray(lo, dtype=float) - origin[:2]
    hi = np.asarray(hi, dtype=float) - origin[:2]
    parts = []
    scanned = 0
    for path in paths:
        for chunk in sio.PointCloudReader(path, read_attributes=False, chunk_points=chunk_points):
            xyz = np.asarray(chunk.xyz)
            scanned += len(xyz)
            shift = np.asarray(chunk.origin) - origin
            x = xyz[:, 0] + shift[0]
            y = xyz[:, 1] + shift[1]
            keep = (x >= lo[0]) & (x < hi[0]) & (y >= lo[1]) & (y < hi[1])
            if keep.any():
                parts.append(xyz[keep] + shift)
    if not parts:
        return None, scanned
    pts = parts[0] if len(parts) == 1 else np.concatenate(parts)
    del parts
    cloud = core.PointCloud(np.ascontiguousarray(pts))
    cloud.origin = origin
    return cloud, scanned
