"""Faults of a regional job: a worker process killed mid-run (its tile is retried on a new
worker and the result is the same: the map, and the stand inventory), and an interrupted job
(Ctrl-C) whose rerun maps only the tiles the manifest does not hold."""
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
from sylva.region.detect_job import choose_stand_config, job_dir  # noqa: E402
from sylva.region.manifest import read_tiles  # noqa: E402

TILE_M = 3.0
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
    return read_tiles(out)


@pytest.fixture(scope="module")
def clean(survey, client):
    out = str(survey["dir"] / "clean")
    summary = region.map_tiles(survey["paths"], out, client=client, tile_size_m=TILE_M, halo_m=HALO_M, quiet=True)
    assert summary["tiles"]["total"] >= 16
    return {"out": out, "summary": summary, "layers": layers_of(out)}


def run_killing_a_worker(job_dir, run):
    """Runs run(client) on a new 2-worker LocalCluster while a thread kills (SIGKILL) a worker
    busy with a tile once two tiles are recorded in job_dir. Returns (run's result, what was
    killed: pid, the tiles it held, tiles done at that moment)."""
    killed = {}

    def kill_a_busy_worker(c, pid_of):
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if len(manifest_tiles(job_dir)) >= 2:
                for addr, keys in c.processing().items():
                    tiles = [k.rsplit("-", 1)[-1] for k in keys if k.startswith("sylva-region-") and "-read-" not in k]
                    if tiles and addr in pid_of:
                        killed.update(pid=pid_of[addr], tiles=tiles, tiles_done=len(manifest_tiles(job_dir)))
                        os.kill(pid_of[addr], signal.SIGKILL)
                        return
            time.sleep(0.02)

    with region_setup.local_client(2) as c:
        pid_of = c.run(os.getpid)
        killer = threading.Thread(target=kill_a_busy_worker, args=(c, pid_of))
        killer.start()
        try:
            result = run(c)
        finally:
            killer.join()
    assert killed, "no worker was killed"
    assert killed["tiles_done"] < result["tiles"]["total"], "the kill came after the job"
    done = manifest_tiles(job_dir)
    for tile in killed["tiles"]:  # the tiles the dead worker held were done by another process
        assert done[tile]["worker_pid"] != killed["pid"], (tile, killed)
    return result, killed


def test_a_worker_killed_mid_run_has_its_tiles_retried(survey, clean):
    out = str(survey["dir"] / "killed")
    run_killing_a_worker(out, lambda c: region.map_tiles(survey["paths"], out, client=c, tile_size_m=TILE_M,
                                                         halo_m=HALO_M, quiet=True))
    assert_same(clean["layers"], layers_of(out))


@pytest.fixture(scope="module")
def clean_inventory(survey, client):
    """The inventory of an undisturbed job: detector tiles of 4 m, region tiles of 4 m."""
    cfg, _, _, _ = choose_stand_config(region.index_region(survey["paths"]))
    cfg.tile_size_m = 4.0
    csv_path = str(survey["dir"] / "inventory" / "clean.csv")
    summary = region.detect_tiles(survey["paths"], csv_path, client=client, config=cfg, tile_size_m=4.0, quiet=True)
    assert summary["tiles"]["total"] >= 16 and summary["trees"] >= 5
    with open(csv_path) as f:
        return {"config": cfg, "summary": summary, "csv": f.read()}


def test_a_worker_killed_mid_inventory_has_its_tiles_retried(survey, clean_inventory):
    out = str(survey["dir"] / "inventory" / "killed.csv")
    got, _ = run_killing_a_worker(job_dir(out), lambda c: region.detect_tiles(
        survey["paths"], out, client=c, config=clean_inventory["config"], tile_size_m=4.0, quiet=True))
    with open(out) as f:
        assert f.read() == clean_inventory["csv"]
    assert got["trees"] == clean_inventory["summary"]["trees"]


def interrupt_and_rerun(cmd, job_dir, total):
    """Runs the command `cmd`, interrupts it (SIGINT to its process group, as Ctrl-C in a
    terminal) once two tiles are recorded in job_dir, checks it stops with status 130 and
    says how to resume, reruns it to the end. Returns the tiles recorded before the rerun."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(manifest_tiles(job_dir)) < 2 and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the job ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "run the same command again" in err, err
    first = len(manifest_tiles(job_dir))
    assert 2 <= first < total, (first, total)
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    return first


def assert_rerun_did_only_the_missing_tiles(summary, first, total):
    assert summary["tiles"]["processed_this_run"] == total - first
    assert summary["tiles"]["from_manifest"] == first


def test_an_interrupted_job_reruns_only_the_missing_tiles(survey, clean):
    out = str(survey["dir"] / "interrupted")
    cmd = [sys.executable, "-m", "sylva", "map", *survey["paths"], "-o", out, "--tile-size", str(TILE_M),
           "--halo", str(HALO_M), "--workers", "2"]
    total = clean["summary"]["tiles"]["total"]
    first = interrupt_and_rerun(cmd, out, total)
    with open(os.path.join(out, "summary.json")) as f:
        assert_rerun_did_only_the_missing_tiles(json.load(f), first, total)
    assert_same(clean["layers"], layers_of(out))


def test_an_interrupted_inventory_reruns_only_the_missing_tiles(survey, clean_inventory):
    out = str(survey["dir"] / "inventory" / "interrupted.csv")
    yaml = survey["dir"] / "inventory" / "detector_tiles.yaml"
    yaml.write_text("tile_size_m: 4.0\n")  # the parameters chosen from the data, 4 m detector tiles
    cmd = [sys.executable, "-m", "sylva", "detect", *survey["paths"], "-o", out, "--mode", "stand", "--config",
           str(yaml), "--tile-size", "4", "--workers", "2"]
    total = clean_inventory["summary"]["tiles"]["total"]
    first = interrupt_and_rerun(cmd, job_dir(out), total)
    with open(os.path.splitext(out)[0] + "_summary.json") as f:
        assert_rerun_did_only_the_missing_tiles(json.load(f), first, total)
    with open(out) as f:
        assert f.read() == clean_inventory["csv"]
