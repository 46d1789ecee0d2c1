"""Faults of a regional job: a worker process killed mid-run (its tile is retried on a new
worker and the result is the same), and an interrupted job (Ctrl-C) whose rerun maps only
the tiles the manifest does not hold."""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import region_setup  # noqa: E402

from sylva import mapping, region  # noqa: E402

TILE_M = 4.0
HALO_M = 1.0
LAYERS = ("elevation", "traversability", "occupancy")


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    d = tmp_path_factory.mktemp("faults")
    world = region_setup.forest_world(16.0, seed=9, density=0.1)
    pts = region_setup.station_scan(world, 16.0, 8.0, 60000, seed=2)
    paths = region_setup.write_tiles(pts, str(d / "las"), 8.0, [400000.0, 5000000.0, 100.0], 0.001)
    return {"dir": d, "paths": paths}


@pytest.fixture(scope="module")
def client():
    with region_setup.local_client(2) as c:
        yield c


def layers_of(out):
    res = {}
    for layer in LAYERS:
        g = mapping.read_geotiff(os.path.join(out, layer + ".tif"))
        res[layer] = np.asarray(g[g.layers[0]]).copy()
    return res


def assert_same(a, b):
    for layer in LAYERS:
        np.testing.assert_array_equal(a[layer], b[layer], err_msg=layer)


def manifest_tiles(out):
    try:
        with open(os.path.join(out, "manifest.json")) as f:
            return json.load(f)["tiles"]
    except (OSError, ValueError, KeyError):
        return {}


@pytest.fixture(scope="module")
def clean(survey, client):
    out = str(survey["dir"] / "clean")
    summary = region.map_tiles(survey["paths"], out, client=client, tile_size_m=TILE_M, halo_m=HALO_M, quiet=True)
    assert summary["tiles"]["total"] >= 16
    return {"out": out, "summary": summary, "layers": layers_of(out)}


def test_a_worker_killed_mid_run_has_its_tiles_retried(survey, clean):
    out = str(survey["dir"] / "killed")
    killed = {}

    def kill_when_started():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            done = manifest_tiles(out)
            if len(done) >= 2:
                # Both workers are busy while tiles remain: either one dies mid-tile.
                victim = pids[0]
                killed.update(pid=victim, tiles_done=len(done))
                os.kill(victim, signal.SIGKILL)
                return
            time.sleep(0.05)

    with region_setup.local_client(2) as c:
        pids = sorted(c.run(os.getpid).values())
        killer = threading.Thread(target=kill_when_started)
        killer.start()
        try:
            summary = region.map_tiles(survey["paths"], out, client=c, tile_size_m=TILE_M, halo_m=HALO_M, quiet=True)
        finally:
            killer.join()
    assert killed, "the worker was not killed"
    assert killed["tiles_done"] < summary["tiles"]["total"], "the kill came after the job"
    worker_pids = {int(p) for p in summary["workers"]}
    assert len(worker_pids - set(pids)) >= 1, "no tile ran on the restarted worker: {}".format(summary["workers"])
    assert_same(clean["layers"], layers_of(out))


def test_an_interrupted_job_reruns_only_the_missing_tiles(survey, clean):
    out = str(survey["dir"] / "interrupted")
    cmd = [sys.executable, "-m", "sylva", "map", *survey["paths"], "-o", out, "--tile-size", str(TILE_M),
           "--halo", str(HALO_M), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(manifest_tiles(out)) < 3 and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal reaches the whole process group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "run the same command again" in err, err
    first = len(manifest_tiles(out))
    total = clean["summary"]["tiles"]["total"]
    assert 3 <= first < total, (first, total)

    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    assert summary["tiles"]["processed_this_run"] == total - first
    assert summary["tiles"]["from_manifest"] == first
    assert_same(clean["layers"], layers_of(out))
