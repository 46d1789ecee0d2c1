"""The input files of a regional job: TILES arguments (files, folders, globs) expanded to
files, and each file's header facts (bounds, point count, origin, CRS), read without
reading the points."""
import glob
import os

import numpy as np

from .. import io as sio

#: Extensions a folder is searched for (the formats sylva.io reads).
CLOUD_EXTENSIONS = (".las", ".laz", ".pcd", ".ply", ".xyz", ".txt", ".pts", ".csv")


def expand_inputs(args):
    """Files named by `args` (files, folders, glob patterns), sorted within each argument,
    each once. OSError for a missing file or a pattern or folder that matches nothing."""
    files = []
    for arg in args:
        if os.path.isdir(arg):
            found = sorted(os.path.join(arg, n) for n in os.listdir(arg)
                           if n.lower().endswith(CLOUD_EXTENSIONS) and os.path.isfile(os.path.join(arg, n)))
            if not found:
                raise OSError("{}: folder holds no point cloud file ({})".format(arg, ", ".join(CLOUD_EXTENSIONS)))
        elif glob.has_magic(arg):
            found = sorted(p for p in glob.glob(arg) if os.path.isfile(p))
            if not found:
                raise OSError("{}: the pattern matches no file".format(arg))
        elif os.path.isfile(arg):
            found = [arg]
        else:
            raise OSError("{}: no such file".format(arg))
        files.extend(found)
    seen, out = set(), []
    for f in files:
        key = os.path.realpath(f)
        if key not in seen:
            seen.add(key)
            out.append(os.path.abspath(f))
    if not out:
        raise ValueError("no input point cloud given")
    return out


class FileInfo:
    """Header facts of one input file, in absolute (source) coordinates."""

    def __init__(self, path, points, bounds_min, bounds_max, crs_wkt, fmt, size, mtime_ns):
        self.path = path
        self.points = int(points)
        self.min = np.asarray(bounds_min, dtype=float)
        self.max = np.asarray(bounds_max, dtype=float)
        self.crs_wkt = crs_wkt
        self.format = fmt
        self.size = int(size)
        self.mtime_ns = int(mtime_ns)

    def overlaps(self, lo, hi):
        """True when the file's x-y bounds meet the box [lo, hi] (closed)."""
        return bool(self.min[0] <= hi[0] and self.max[0] >= lo[0] and self.min[1] <= hi[1] and self.max[1] >= lo[1])

    def to_dict(self):
        """The facts as a JSON-ready dict (the job's manifest): path, points, min and max
        (absolute x, y, z in m), format, size (bytes) and mtime_ns, so that a changed file
        makes another job."""
        return {"path": self.path, "points": self.points, "min": self.min.tolist(), "max": self.max.tolist(),
                "format": self.format, "size": self.size, "mtime_ns": self.mtime_ns}


def _scan_bounds(path):
    """Bounds and count of a file whose header has none (XYZ/CSV): one streaming pass."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    n = 0
    for chunk in sio.PointCloudReader(path, read_attributes=False):
        xyz = np.asarray(chunk.xyz)
        if len(xyz) == 0:
            continue
        o = np.asarray(chunk.origin)
        lo = np.minimum(lo, xyz.min(axis=0) + o)
        hi = np.maximum(hi, xyz.max(axis=0) + o)
        n += len(xyz)
    return n, lo, hi


def index_file(path):
    """FileInfo from the header (a bounds pass for text formats). OSError on unreadable files."""
    reader = sio.PointCloudReader(path, read_attributes=False)
    info = reader.info
    lo, hi = np.asarray(info.min, dtype=float), np.asarray(info.max, dtype=float)
    points = info.point_count
    fmt = info.format.name.lower()
    crs = info.crs_wkt
    del reader
    if not info.point_count_known or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        points, lo, hi = _scan_bounds(path)
    st = os.stat(path)
    return FileInfo(path, points, lo, hi, crs, fmt, st.st_size, st.st_mtime_ns)


class RegionIndex:
    """Every input file's header facts and the region they cover together."""

    def __init__(self, files):
        self.files = [f for f in files if f.points > 0]
        self.empty_files = [f.path for f in files if f.points == 0]
        if not self.files:
            raise ValueError("no input file holds points: {}".format(", ".join(self.empty_files)))
        crs = {f.crs_wkt for f in self.files if f.crs_wkt}
        if len(crs) > 1:
            named = [(os.path.basename(f.path), f.crs_wkt[:60]) for f in self.files if f.crs_wkt]
            raise ValueError("the input files are in different coordinate systems: {}; reproject them to one "
                             "first".format("; ".join("{} ({}...)".format(n, w) for n, w in named[:4])))
        self.crs_wkt = crs.pop() if crs else ""
        self.min = np.min([f.min for f in self.files], axis=0)
        self.max = np.max([f.max for f in self.files], axis=0)
        # The re-centring origin: the union's minimum floored to whole metres, as the LAS
        # reader does for one file, so that one file gives `sylva map`'s own origin.
        self.origin = np.floor(self.min)

    @property
    def points(self):
        """Points of all files together (their headers' counts)."""
        return sum(f.points for f in self.files)

    def overlapping(self, lo, hi):
        """The FileInfo of the files whose x-y bounds meet the box [lo, hi] (absolute x, y in
        m, closed), in input order."""
        return [f for f in self.files if f.overlaps(lo, hi)]

    def to_dict(self):
        """The index as a JSON-ready dict: the files (FileInfo.to_dict()), the files
        skipped for holding no point, the union's min and max, the origin (absolute, m) and
        the total point count."""
        return {"files": [f.to_dict() for f in self.files], "empty_files": self.empty_files,
                "min": self.min.tolist(), "max": self.max.tolist(), "origin": self.origin.tolist(),
                "points": self.points}


def index_region(paths):
    """RegionIndex of the files (headers only; text files get one bounds pass)."""
    return RegionIndex([index_file(p) for p in paths])

