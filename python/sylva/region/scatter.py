"""How a tile gets the points of its core + halo: read straight from the files it overlaps
(the readers' box filter), or from spills written by one scatter task per file.

A direct read decodes a file once per tile that overlaps it: cheap for LAS (a box-filtered
read skips most of a file's points at a few nanoseconds each), costly for LAZ or when a file
feeds many tiles (a 1 km airborne file under 100 m tiles would be decoded by over a hundred
tiles). The scatter decodes every file once and appends each point to the spill of every
tile whose read box holds it; a tile then reads only its spills, at the price of writing and
reading them. plan_reads() picks the cheaper of the two for the job from the files' formats
and how many tiles each feeds. Either way a tile gets float64 x, y, z relative to the
region's origin, computed the same way, in file then chunk order: the same points in the same
order."""
import os
import resource
import time

import numpy as np

from .. import io as sio

#: Points per streamed chunk (the readers' own default block).
CHUNK_POINTS = 1 << 20
#: Threads a reader of a tile or scatter task decodes on (ReadOptions.threads): the task runs
#: on one worker thread, one per core, so its reads take that core alone.
READ_THREADS = 1

SPILL_DIR = "spill"

#: CPU per point (us) of decoding a file, by format, measured on this machine's cores with
#: one thread: LAS 0.04 (a 5 M-point file of the benchmark survey whole; 0.02 per point
#: looked at under a box filter), LAZ 0.3 (lasr_bcts_1.laz). Other formats are assumed
#: costly to parse (DECODE_US_OTHER), so that files of them feeding several tiles are scattered.
DECODE_US_PER_POINT = {"las": 0.04, "laz": 0.3}
DECODE_US_OTHER = 1.0

#: CPU per point (us) of the scatter beyond the decode: cell indices, per-tile masks, the
#: spill written and read back (0.19 us per point measured outside Dask on a 5 M-point file
#: of the benchmark survey, the spill's read about 0.01 more).
SCATTER_US_PER_POINT = 0.2


def plan_reads(files, tiles_files):
    """"direct" when decoding every file once for each tile that overlaps it costs less CPU
    than decoding each file once plus the scatter, else "scatter". `files`: the region's
    FileInfo list; `tiles_files`: for each tile to do, the indices of the files it overlaps."""
    def decode_us(f):
        return DECODE_US_PER_POINT.get(f.format, DECODE_US_OTHER) * f.points

    direct = sum(decode_us(files[i]) for overlapping in tiles_files for i in overlapping)
    used = {i for overlapping in tiles_files for i in overlapping}
    scatter = sum(decode_us(files[i]) + SCATTER_US_PER_POINT * files[i].points for i in used)
    return "direct" if direct <= scatter else "scatter"


def spill_path(out_dir, tile_key, file_index):
    """The spill of input file `file_index` for tile `tile_key`:
    OUT_DIR/spill/TILE_KEY/NNNNNN.f64, raw float64 x, y, z triples relative to the region's
    origin."""
    return os.path.join(out_dir, SPILL_DIR, tile_key, "{:06d}.f64".format(file_index))


def _axis_members(cells, n_cells, tiles, tile_cells, margin):
    """For cell indices `cells` along one axis: {tile: mask of the cells its read box (core
    +- margin cells) holds}, for the tiles the chunk reaches (a halo of any width: a point
    goes to every tile whose read box holds it)."""
    own = np.clip(cells // tile_cells, 0, tiles - 1)
    reach = -(-margin // tile_cells)  # tiles a read box reaches beyond its core, per side
    out = {}
    for t in range(max(0, int(own.min()) - reach), min(tiles, int(own.max()) + reach + 1)):
        c0 = t * tile_cells
        c1 = n_cells if t == tiles - 1 else (t + 1) * tile_cells
        lo = -np.inf if t == 0 else c0 - margin  # the first and last tiles hold what lies beyond the grid
        hi = np.inf if t == tiles - 1 else c1 + margin
        mask = (cells >= lo) & (cells < hi)
        if mask.any():
            out[t] = mask
    return out


def scatter_file(task):
    """Runs on a worker: streams one file and writes the spill of each tile in task["tiles"]
    (keys of the tiles still to map). Returns the points spilled per tile, the points read,
    and the task's wall and CPU time."""
    t0, r0 = time.monotonic(), resource.getrusage(resource.RUSAGE_SELF)
    g = task["grid"]
    origin = np.asarray(task["origin"], dtype=float)
    gx0, gy0 = np.asarray(g["min"]) - origin[:2]
    r, kx, ky, margin = g["resolution_m"], g["tile_cells"], g["tile_cells_y"], g["halo_cells"] + 1
    wanted = set(task["tiles"])
    handles, counts = {}, {}
    read = 0
    try:
        for chunk in sio.PointCloudReader(task["path"], read_attributes=False, chunk_points=CHUNK_POINTS,
                                          threads=READ_THREADS):
            xyz = np.asarray(chunk.xyz)
            read += len(xyz)
            if len(xyz) == 0:
                continue
            pts = xyz + (np.asarray(chunk.origin) - origin)
            cx = np.floor((pts[:, 0] - gx0) / r).astype(np.int64)
            cy = np.floor((pts[:, 1] - gy0) / r).astype(np.int64)
            # A point goes to tile (tx, ty) when column tx's and row ty's read boxes hold it;
            # boolean selection keeps the file's point order in every spill.
            cols = _axis_members(cx, g["cells_x"], g["tiles_x"], kx, margin)
            rows = _axis_members(cy, g["cells_y"], g["tiles_y"], ky, margin)
            for ty, in_row in rows.items():
                for tx, in_col in cols.items():
                    key = "{}_{}".format(tx, ty)
                    if key not in wanted:
                        continue
                    sel = in_row & in_col
                    n = int(np.count_nonzero(sel))
                    if n == 0:
                        continue
                    f = handles.get(key)
                    if f is None:
                        path = spill_path(task["out_dir"], key, task["file_index"])
                        os.makedirs(os.path.dirname(path), exist_ok=True)
                        f = handles[key] = open(path + ".part", "wb")
                        counts[key] = 0
                    pts[sel].tofile(f)
                    counts[key] += n
    finally:
        for f in handles.values():
            f.close()
    for key in handles:  # complete spills only under the final name (a retried task rewrites)
        path = spill_path(task["out_dir"], key, task["file_index"])
        os.replace(path + ".part", path)
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    return {"spilled": counts, "points_read": read, "time_s": time.monotonic() - t0,
            "cpu_s": r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime, "worker_pid": os.getpid()}


def read_spills(out_dir, tile_key, file_indices):
    """The tile's points from its spills, in file order, as (N, 3) float64 (None if none)."""
    paths = [spill_path(out_dir, tile_key, fi) for fi in file_indices]
    paths = [p for p in paths if os.path.exists(p)]
    out = _Points(sum(os.path.getsize(p) // 24 for p in paths), "the spills of tile " + tile_key)
    for path in paths:
        with open(path, "rb") as f:
            f.readinto(out.next_block(os.path.getsize(path) // 24))
    return out.points()


def read_box(paths, box, origin, points_max):
    """The points of the files `paths` whose absolute x, y lie in `box` ([x0, y0, x1, y1],
    closed), in file then chunk order, relative to `origin` exactly as the scatter computes
    them, as (N, 3) float64 (None if none). `points_max`: at least the files' points (their
    headers' counts)."""
    origin = np.asarray(origin, dtype=float)
    out = _Points(points_max, ", ".join(paths))
    for path in paths:
        for chunk in sio.PointCloudReader(path, read_attributes=False, chunk_points=CHUNK_POINTS, xy_box=list(box),
                                          threads=READ_THREADS):
            xyz = np.asarray(chunk.xyz)
            if len(xyz):
                np.add(xyz, np.asarray(chunk.origin) - origin, out=out.next_block(len(xyz)))
    return out.points()


class _Points:
    """The tile's points written in place, block after block, into one array of at most
    `capacity` points: no list of parts joined by a copy. The array's pages that no point
    reaches are never touched, so a capacity of a whole file's points costs no memory."""

    def __init__(self, capacity, source):
        self.array = np.empty((int(capacity), 3), dtype=np.float64)
        self.size = 0
        self.source = source

    def next_block(self, n):
        if self.size + n > len(self.array):
            raise OSError("{}: more points than the headers say ({} > {}); was a file changed during the "
                          "job?".format(self.source, self.size + n, len(self.array)))
        block = self.array[self.size:self.size + n]
        self.size += n
        return block

    def points(self):
        return self.array[:self.size] if self.size else None


def tile_points(task):
    """A tile task's points (None if none): read from its files' boxes or from its spills,
    as the job planned (task["reads"]: plan_reads)."""
    if task["reads"] == "direct":
        return read_box(task["paths"], task["read_box"], task["origin"], task["points_max"])
    return read_spills(task["out_dir"], task["key"], task["file_indices"])
