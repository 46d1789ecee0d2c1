"""Shared setup of the console tests: a small simulated stand (30 x 30 m forest alley at the
paper's density, 0.2 m cells, seeded) built by the console's own stand builder, and a
console server started with the real command (``python -m sylva console``)."""
import contextlib
import functools
import os
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

import numpy as np

SEED = 3


@functools.lru_cache(maxsize=None)
def stand_folder():
    """A simulated stand folder, built once per test process (about 20 s)."""
    from sylva.console.stand import build_demo_stand

    folder = os.path.join(tempfile.mkdtemp(prefix="sylva-console-"), "stand")
    build_demo_stand(folder, seed=SEED, size_m=30.0, clutter="low", resolution_m=0.2, progress=False)
    return folder


def fresh_copy(tmp_path):
    """A copy of the stand folder the test may change (corrections, harvest files)."""
    dst = str(tmp_path / "stand")
    shutil.copytree(stand_folder(), dst)
    return dst


@contextlib.contextmanager
def running_console(folder, *extra, timeout_s=60.0):
    """`sylva console --map folder --port 0 ...` in a subprocess; yields (url, process)."""
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "sylva", "console", "--map", folder, "--port", "0", "--planning-time", "2"] + list(extra)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        url = None
        t_end = time.monotonic() + timeout_s
        while url is None:
            line = proc.stdout.readline()
            if line.startswith("http://"):
                url = line.strip()
            elif not line and proc.poll() is not None:
                raise RuntimeError("sylva console ended: " + proc.stderr.read()[-3000:])
            if time.monotonic() > t_end:
                raise TimeoutError("sylva console printed no URL in {} s".format(timeout_s))
        yield url, proc
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


def alive(url):
    base = url.split("?")[0].rstrip("/")
    try:
        with urllib.request.urlopen(base + "/api/stand", timeout=10) as r:
            return r.status == 200
    except urllib.error.HTTPError as e:
        return e.code == 401


def obstacle_square(folder, size_m=1.6):
    """Centre of a size_m square of the stand's map with the most obstacle cells from the
    traversability and no detected stem or wall (understory or a log the operator would mark
    traversable; walls are obstacles whatever the traversability says), and their number."""
    from sylva import mapping

    grid = mapping.load_map(os.path.join(folder, "map.sylvamap"))
    occ = np.nan_to_num(np.asarray(grid["occupancy"], float)) >= 0.5
    stem = np.asarray(grid["stem"], float) > 0.5 if grid.has("stem") else np.zeros_like(occ)
    if grid.has("wall"):
        stem |= np.nan_to_num(np.asarray(grid["wall"], float)) > 0.5
    n = int(round(size_m / grid.resolution))
    best, where = -1, None
    for iy in range(2, grid.cells_y - n - 2, 2):
        for ix in range(2, grid.cells_x - n - 2, 2):
            if stem[iy - 2:iy + n + 2, ix - 2:ix + n + 2].any():
                continue
            c = int(occ[iy:iy + n, ix:ix + n].sum())
            if c > best:
                best, where = c, (ix, iy)
    assert best > 0, "the stand has no obstacle area away from the stems"
    lo = np.asarray(grid.min_corner, float) + np.array(where) * grid.resolution
    return lo + size_m / 2, best


def square(centre, half):
    x, y = centre
    return [[x - half, y - half], [x + half, y - half], [x + half, y + half], [x - half, y + half]]


def mission_tree_ids(folder, count=3):
    """Ids (in the console's tree list) of the trees the demo would select on this stand:
    detected trees at the alley edge that the machine reaches."""
    from sylva.console.stand import Stand

    return Stand(folder, progress=False).demo_selection(count)
